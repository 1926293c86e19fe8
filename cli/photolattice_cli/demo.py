"""``photolattice demo``: the closed loop on the seed's Part II experiment, from nothing.

Predict (lattice type model) -> render a light-field frame at a camera scale with blur
and noise (Michell) -> analyse it (ROI and full-field fit) -> compare with the
prediction -> report. The renderer and the analysis share physics functions, not code
paths: the analysis sees only the 16-bit frame.
"""

import time
from pathlib import Path

import click
import numpy as np

from photolattice import io as plio
from photolattice import lattice
from photolattice.analysis import ANALYSIS_CONTACT_COLUMNS, analyze_frame
from photolattice.optics import load_material
from photolattice.render import render_scene, scene_from_dict

from ._errors import user_errors
from ._options import blur_sigma
from .compare import build_report

#: Part II 3.3: 0.75-in. PSM-1 disks, 145 lb normal load.
DIAMETER_M = 0.75 * 0.0254
LOAD_N = 145 * 4.4482216152605
#: Part II 5.2: the loose packing is eight columns of six disks; the dense simple stagger is
#: taken in the same box: six rows of 8 and 7 disks (the seed does not give its row count).
COLUMNS, ROWS = 8, 6


def seed_part2_packing(kind):
    if kind == "loose":
        return lattice.loose_packing(columns=COLUMNS, rows=ROWS, diameter_m=DIAMETER_M)
    return lattice.dense_packing(columns=COLUMNS, rows=ROWS, diameter_m=DIAMETER_M)


def scene_of_prediction(packing, contacts, record, *, radius_px, margin_px=30.0):
    """The predicted state as a scene dict (px, y down), forces on each disk at its rim."""
    left, right, bottom, top = packing.box
    s = radius_px / float(np.median(packing.r_m))
    cx = (packing.x_m - left) * s + margin_px
    cy = (top - packing.y_m) * s + margin_px
    row_of = {int(i): k for k, i in enumerate(packing.disk_id)}
    items = []
    for disk, other, x, y, fx, fy in zip(contacts["disk"], contacts["other"], contacts["x_m"], contacts["y_m"],
                                         contacts["fx_N"], contacts["fy_N"]):
        k = row_of[int(disk)]
        dx, dy = (x - left) * s + margin_px - cx[k], (top - y) * s + margin_px - cy[k]
        norm = np.hypot(dx, dy)
        r = packing.r_m[k] * s
        items.append({"disk": int(disk), "other": str(other), "x_px": float(cx[k] + r * dx / norm),
                      "y_px": float(cy[k] + r * dy / norm), "fx_N": float(fx), "fy_N": float(-fy)})
    disks = [{"disk": int(i), "x_px": float(x), "y_px": float(y), "r_px": float(r * s)}
             for i, x, y, r in zip(packing.disk_id, cx, cy, packing.r_m)]
    shape = [int(np.ceil((top - bottom) * s + 2 * margin_px)), int(np.ceil((right - left) * s + 2 * margin_px))]
    box = (margin_px, (right - left) * s + margin_px, margin_px, (top - bottom) * s + margin_px)
    spec = {"shape": shape, "px_per_m": s, "material": record.name, "field": "light", "disks": disks,
            "contacts": items}
    return spec, box


@click.command("demo")
@click.option("--out", "out_dir", default=Path("out/demo"), show_default=True,
              type=click.Path(file_okay=False, path_type=Path), help="Folder for everything the loop writes.")
@click.option("--packing", "packings", type=click.Choice(["dense", "loose", "both"]), default="both",
              show_default=True, help="Which Part II packing(s) to run.")
@click.option("--radius-px", type=float, default=70.0, show_default=True, help="Disk radius in the frame, px.")
@click.option("--noise", type=float, default=0.01, show_default=True, help="Camera noise, fraction of full scale.")
@click.option("--blur", type=float, default=0.8, show_default=True, help="Optical blur (Gaussian sigma), px.")
@click.option("--fit-blur-px", "fit_blur_text", default="auto", show_default=True, metavar="SIGMA|auto",
              help="The blur the full-field fit models (analyze --blur-px): 'auto' measures it from the "
                   "frame's disk edges, as a lab that does not know its camera's would; 0 fits ideal pixels.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the camera noise.")
@click.option("--jobs", type=int, default=1, show_default=True, help="Processes for the full-field fits.")
@user_errors
def demo_command(out_dir, packings, radius_px, noise, blur, fit_blur_text, seed, jobs):
    """The closed loop on the seed's Part II experiment: predict, render, analyse, compare."""
    started = time.perf_counter()
    fit_blur = blur_sigma(fit_blur_text, "--fit-blur-px")
    record = load_material("psm1")
    material = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio, record.friction_coefficient,
                                    record.thickness_m, record.name)
    kinds = ["dense", "loose"] if packings == "both" else [packings]
    summary = {}
    for kind in kinds:
        t0 = time.perf_counter()
        packing = seed_part2_packing(kind)
        state = lattice.solve_vertical_load(packing, material, LOAD_N)
        p_contacts = lattice.lattice_contact_table(state)
        p_disks = lattice.lattice_disk_table(state)
        base = out_dir / kind
        predicted_summary = plio.provenance(
            "photolattice demo: lattice prediction", {"packing": packing.name, "material": record.name,
                                                      "vertical_load_N": LOAD_N},
            results={"constraint_ratio": lattice.constraint_ratio(state), **state.report})
        outputs = plio.OutputSet()
        outputs.add(base / "predicted" / "contacts.csv", plio.encode_csv(p_contacts).encode())
        outputs.add(base / "predicted" / "disks.csv", plio.encode_csv(p_disks).encode())
        outputs.add(base / "predicted" / "summary.json", plio.encode_json(predicted_summary))
        spec, box = scene_of_prediction(packing, p_contacts, record, radius_px=radius_px)
        frame = render_scene(scene_from_dict(spec), bit_depth=16, blur_px=blur, noise=noise, rim_px=2.0,
                             rng=seed)
        outputs.add(base / "frame.png", plio.encode_image(frame, ".png"))
        outputs.commit()
        t_predict = time.perf_counter() - t0
        summary[kind] = {"predict_and_render_s": round(t_predict, 2), "frame_shape": list(frame.shape),
                         "px_per_m": spec["px_per_m"]}
        for method in ("fit", "roi"):
            t1 = time.perf_counter()
            info = {}
            # The camera's blur, which the fit models (the fringes fade where they are finer than
            # it): measured from the frame itself by default, not taken from the renderer.
            disks, contacts = analyze_frame(
                frame, frame, radius_range=(0.8 * radius_px, 1.25 * radius_px), pnd_N_per_m=record.pnd_N_per_m,
                field="light", px_per_m=spec["px_per_m"], box_px=box, method=method,
                fringe_constant_N_per_m=record.fringe_constant_N_per_m, thickness_m=record.thickness_m, jobs=jobs,
                blur_px=fit_blur if method == "fit" else 0.0, info=info)
            parameters = {"image": str(base / "frame.png"), "material": record.name, "method": method,
                          "field": "light", "px_per_m": spec["px_per_m"], "box_px": list(box)}
            results = {}
            if method == "fit":
                parameters["blur_px"] = fit_blur
                results = {k: info[k] for k in ("blur_px", "blur_px_source", "uncertainty_scale",
                                                "uncertainty_scale_pairs") if k in info}
            m_summary = plio.provenance("photolattice demo: analysis", parameters, results=results,
                                        timings={"total": time.perf_counter() - t1})
            outputs = plio.OutputSet()
            outputs.add(base / f"measured_{method}" / "disks.csv", plio.encode_csv(disks).encode())
            outputs.add(base / f"measured_{method}" / "contacts.csv",
                        plio.encode_csv(contacts, ANALYSIS_CONTACT_COLUMNS).encode())
            outputs.add(base / f"measured_{method}" / "summary.json", plio.encode_json(m_summary))
            _, metrics = build_report(
                outputs, base / f"compare_{method}", measured=(disks, contacts, m_summary),
                predicted=(p_disks, p_contacts, predicted_summary, 0), image=frame, material=record,
                field="light", parameters={"packing": kind, "method": method}, started=t1)
            outputs.commit()
            summary[kind][method] = {k: metrics[k] for k in (
                "matched_disks", "unmatched_disks", "matched_contacts", "magnitude_err_median", "magnitude_err_p90",
                "angle_err_deg_median", "rank_correlation", "strong_chain_overlap", "abs_z_median",
                "predicted_within_2_sigma")}
            if method == "fit":
                summary[kind][method]["blur_px"] = info.get("blur_px")
            summary[kind][method]["seconds"] = round(time.perf_counter() - t1, 2)
            m = summary[kind][method]
            blur_note = f", camera blur {m['blur_px']:.2f} px" if method == "fit" and m.get("blur_px") else ""
            click.echo(f"{kind} packing, {method}: {m['matched_contacts']} contacts matched, median magnitude "
                       f"error {m['magnitude_err_median']:.1%} (p90 {m['magnitude_err_p90']:.1%}), direction "
                       f"{m['angle_err_deg_median']:.2f} deg, strong-chain overlap {m['strong_chain_overlap']:.0%}, "
                       f"rank correlation {m['rank_correlation']:.3f}{blur_note} -> "
                       f"{base / f'compare_{method}' / 'report.html'}")
    elapsed = time.perf_counter() - started
    plio.write_json(out_dir / "summary.json", plio.provenance(
        "photolattice demo", {"packings": kinds, "radius_px": radius_px, "noise": noise, "blur_px": blur,
                              "fit_blur_px": fit_blur, "seed": seed, "load_N": LOAD_N},
        timings={"total": elapsed}, results=summary))
    click.echo(f"demo done in {elapsed:.1f} s: {out_dir}")
