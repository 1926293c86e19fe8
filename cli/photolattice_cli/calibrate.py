"""``photolattice calibrate fsigma | pnd``: the material constants from calibration images (seed Part II 3.2)."""

import time
from pathlib import Path

import click
import numpy as np

from photolattice import io as plio
from photolattice.analysis import detect_disks
from photolattice.analysis.calibration import centre_order, half_plane_amount
from photolattice.optics import fsigma_from_series, load_material, pnd_from_half_plane, theoretical_pnd

from ._errors import UsageFailure, user_errors
from ._figures import figure_png

#: An image's fringe profile across the disk (centre_order) that the model explains less well
#: than this (r2) is named in a warning: clean calibration frames fit with r2 0.998-0.999, and a
#: misplaced disk (a rim the detection cannot see) with 0.07-0.08.
PROFILE_R2_MIN = 0.9
#: Loads and centre orders whose line through zero explains less than this (R^2) are warned of.
SERIES_R2_MIN = 0.99


def _reading_options(func):
    """The options both calibrations share: field, fringe channel and output folder."""
    func = click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
                        help="Folder for calibration.json, fit.png (and points.csv).")(func)
    func = click.option("--fringe-channel", type=click.Choice(plio.CHANNELS), default="gray",
                        show_default=True, help="Channel to read fringes from.")(func)
    return click.option("--field", type=click.Choice(["light", "dark"]), default="light", show_default=True,
                        help="Polariscope field of the images.")(func)


@click.group("calibrate")
def calibrate_group():
    """Calibrate f_sigma (diametral compression series) or P/Nd (point load on a half-plane)."""


@calibrate_group.command("fsigma")
@click.argument("images", nargs=-1, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--load", "loads", type=float, multiple=True, required=True,
              help="Diametral load of each image (or of each --order), N; repeat the option.")
@click.option("--order", "orders", type=float, multiple=True,
              help="Centre fringe orders read by hand, instead of images; repeat the option.")
@click.option("--disk-diameter", type=float, required=True, help="Physical disk diameter D, m.")
@click.option("--radius-range", type=float, nargs=2, default=None, metavar="MIN MAX",
              help="Disk radius in the images, px (needed with images).")
@_reading_options
@user_errors
def fsigma_command(images, loads, orders, disk_diameter, radius_range, field, fringe_channel, out_dir):
    """f_sigma from disks in diametral compression (loads vertical in the images)."""
    start = time.perf_counter()
    if images and orders:
        raise UsageFailure("give images or --order values, not both")
    if not images and not orders:
        raise UsageFailure("give calibration images (one per --load) or --order values")
    count = len(images) or len(orders)
    if len(loads) != count:
        raise UsageFailure(f"--load: got {len(loads)} loads for {count} {'images' if images else 'orders'}; give one each")
    fits, warned = [], []
    if images:
        if radius_range is None:
            raise UsageFailure("--radius-range: needed to find the disk in the images")
        orders = []
        for path in images:
            frame = plio.select_channel(plio.read_image(path), fringe_channel, name="--fringe-channel")
            found = detect_disks(frame, radius_range)
            if len(found["disk"]) == 0:
                raise UsageFailure(f"{path}: no disk with radius in {radius_range[0]:g}-{radius_range[1]:g} px; check --radius-range")
            k = int(np.argmax(found["r_px"]))
            order, r2 = centre_order(frame, (found["x_px"][k], found["y_px"][k]), found["r_px"][k], field=field)
            orders.append(order)
            fits.append(r2)
            if not r2 >= PROFILE_R2_MIN:
                warned.append(f"{path}: the fringe profile across the disk found at ({found['x_px'][k]:.1f}, "
                              f"{found['y_px'][k]:.1f}) px, radius {found['r_px'][k]:.1f} px, fits with r2 {r2:.2f} "
                              f"only (order {order:.3g}): the disk may be misplaced (a rim the detection cannot "
                              "see) or the load not along the image's vertical; check the image and --radius-range")
    result = fsigma_from_series(loads, orders, disk_diameter)
    if not result["r2"] >= SERIES_R2_MIN:
        warned.append(f"the loads and centre orders are far from proportional (R^2 {result['r2']:.3g}): "
                      "f_sigma is not to be trusted; see points.csv and fit.png")
    for line in warned:
        click.echo(f"warning: {line}", err=True)
    table = {"load_N": np.array(loads), "centre_order": np.array(orders), "residual_N": result["residuals_N"]}
    if fits:
        table["profile_fit_r2"] = np.array(fits)

    def draw(ax):
        n = np.array(orders)
        ax.plot(n, loads, "o", label="calibration points")
        grid = np.linspace(0, n.max() * 1.1, 50)
        ax.plot(grid, result["slope_N_per_fringe"] * grid, "-",
                label=f"P = {result['slope_N_per_fringe']:.4g} N x N (through 0)")
        ax.set_xlabel("centre fringe order N")
        ax.set_ylabel("load P (N)")
        ax.set_title(f"f_sigma = {result['f_sigma_N_per_m']:.5g} N/m per fringe (D = {disk_diameter:g} m)")
        ax.legend()

    summary = plio.provenance("photolattice calibrate fsigma",
                              {"images": [str(p) for p in images], "loads_N": list(loads), "disk_diameter_m": disk_diameter,
                               "field": field, "fringe_channel": fringe_channel},
                              inputs=list(images), timings={"total": time.perf_counter() - start},
                              results=dict({k: v for k, v in result.items() if k != "residuals_N"},
                                           warnings=warned))
    outputs = plio.OutputSet()
    outputs.add(out_dir / "points.csv", plio.encode_csv(table).encode())
    outputs.add(out_dir / "fit.png", figure_png(draw, figsize=(6, 4.5)))
    outputs.add(out_dir / "calibration.json", plio.encode_json(summary))
    outputs.commit()
    click.echo(f"f_sigma = {result['f_sigma_N_per_m']:.6g} N/m per fringe (R^2 {result['r2']:.4f}); "
               f"theoretical P/Nd = pi f_sigma / 2 = {result['theoretical_pnd_N_per_m']:.6g} N/m; wrote {out_dir}")


@calibrate_group.command("pnd")
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--load", type=float, required=True, help="The point load, N.")
@click.option("--load-point", type=float, nargs=2, required=True, metavar="X Y", help="Where the load acts, px.")
@click.option("--inward", type=float, nargs=2, default=(0.0, 1.0), show_default=True, metavar="NX NY",
              help="Direction into the half-plane at the load point (image axes, y down).")
@click.option("--px-per-m", type=float, required=True, help="Image scale, pixels per metre.")
@click.option("--window", type=float, nargs=2, required=True, metavar="MIN MAX",
              help="Diameters of the fringe circles to use, px (clear of the contact zone and the far edges).")
@click.option("--material", default=None, help="Material preset whose f_sigma gives the theoretical P/Nd.")
@click.option("--fringe-constant", type=float, default=None, help="f_sigma, N/m per fringe, for the theoretical P/Nd.")
@_reading_options
@user_errors
def pnd_command(image, load, load_point, inward, px_per_m, window, field, fringe_channel, material,
                fringe_constant, out_dir):
    """P/Nd from a known point load on a half-plane (Flamant circles through the load point)."""
    start = time.perf_counter()
    if not 0 < window[0] < window[1]:
        raise UsageFailure(f"--window: need 0 < MIN < MAX, got {window[0]:g} {window[1]:g}")
    frame = plio.select_channel(plio.read_image(image), fringe_channel, name="--fringe-channel")
    found = half_plane_amount(frame, load_point, inward=inward, window_px=window, field=field)
    amount_m = found["amount_px"] / px_per_m
    if amount_m <= 0 or found["fit"] < 0.5:
        raise UsageFailure(f"{image}: no Flamant fringe circles read in the window {window[0]:g}-{window[1]:g} px "
                           f"(fit R^2 {found['fit']:.2f}); check --load-point, --inward and --window")
    pnd = pnd_from_half_plane(load, amount_m)
    f_sigma = fringe_constant
    if f_sigma is None and material is not None:
        f_sigma = load_material(material).fringe_constant_N_per_m
    theory = theoretical_pnd(f_sigma) if f_sigma else None

    def draw(ax):
        d = np.linspace(window[0], window[1], 100)
        ax.plot(d, found["amount_px"] / d, "-", label="fitted N = A / d")
        ax.set_xlabel("fringe circle diameter d (px)")
        ax.set_ylabel("fringe order N")
        ax.set_title(f"P/Nd = {pnd:.5g} N/m" + (f" (theory {theory:.5g})" if theory else ""))
        ax.legend()

    results = {"pnd_N_per_m": pnd, "amount_px": found["amount_px"], "fit_r2": found["fit"],
               "force_angle_deg": found["angle_deg"], "theoretical_pnd_N_per_m": theory,
               "relative_to_theory": (pnd / theory - 1) if theory else None}
    summary = plio.provenance("photolattice calibrate pnd",
                              {"image": str(image), "load_N": load, "load_point_px": list(load_point),
                               "inward": list(inward), "px_per_m": px_per_m, "window_px": list(window), "field": field,
                               "fringe_channel": fringe_channel, "f_sigma_N_per_m": f_sigma},
                              inputs=[image], timings={"total": time.perf_counter() - start}, results=results)
    outputs = plio.OutputSet()
    outputs.add(out_dir / "fit.png", figure_png(draw, figsize=(6, 4.5)))
    outputs.add(out_dir / "calibration.json", plio.encode_json(summary))
    outputs.commit()
    line = f"P/Nd = {pnd:.6g} N/m per fringe (fit R^2 {found['fit']:.3f})"
    if theory:
        line += f"; theoretical pi f_sigma / 2 = {theory:.6g} N/m ({pnd / theory - 1:+.1%})"
    click.echo(line + f"; wrote {out_dir}")
