"""``photolattice compare``: a measured frame (``analyze``) against a prediction (``simulate``).

Writes ``DIR/contacts.csv`` (the matched contacts), ``DIR/metrics.json``, the pictures and
``DIR/report.html`` (self-contained), all at once or not at all.
"""

import html
import json
import time
from pathlib import Path

import click
import numpy as np

from photolattice import InputError
from photolattice import io as plio
from photolattice.compare import compare_tables, figure_html, metrics_html, provenance_html, report_html, table_html

from ._errors import user_errors
from ._figures import figure_png

HEADLINE = ("matched_disks", "unmatched_disks", "matched_contacts", "matched_contacts_with_measured_force",
            "contacts_in_error_statistics", "magnitude_err_median", "magnitude_err_p90", "angle_err_deg_median",
            "contacts_with_error_bars", "abs_z_median", "predicted_within_2_sigma",
            "rank_correlation", "strong_chain_overlap", "measured_chains", "predicted_chains", "measured_chain_disks",
            "predicted_chain_disks", "chain_disk_overlap", "measured_balance_median", "measured_balance_max",
            "lateral_share_measured", "lateral_share_predicted", "boundaries_differ", "alignment_rms_m")
#: The contact network's measures shown side by side (compare.network; all of them in metrics.json).
NETWORK_SHOWN = ("disks", "rattlers", "contacts", "wall_contacts", "coordination", "backbone_coordination",
                 "fabric_anisotropy", "fabric_angle_deg", "force_anisotropy", "force_angle_deg", "stress_ratio",
                 "stress_angle_deg", "pressure_N_per_m")


def _read(folder, name, what):
    path = Path(folder) / name
    if not path.is_file():
        raise InputError(f"{what} {folder}: no {name}; give the --out folder of `photolattice "
                         f"{'analyze' if what == 'measured folder' else 'simulate'}`")
    return plio.read_table(path)


def _summary(folder):
    path = Path(folder) / "summary.json"
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: malformed JSON ({exc.msg} at line {exc.lineno})") from None


def _require(table, columns, where):
    missing = [c for c in columns if c not in table]
    if missing:
        raise InputError(f"{where}: missing columns {', '.join(missing)}")


def load_measured(folder, frame=None):
    """disks, contacts, summary of an ``analyze`` output, and the frame taken (its first, or
    ``frame``; None for tables without a frame column)."""
    disks = _read(folder, "disks.csv", "measured folder")
    contacts = _read(folder, "contacts.csv", "measured folder")
    _require(disks, ("disk", "x_px", "y_px", "r_px"), f"measured folder {folder}: disks.csv")
    _require(contacts, ("disk", "other", "x_px", "y_px", "fx_N", "fy_N"), f"measured folder {folder}: contacts.csv")
    if "frame" in disks and len(disks["frame"]):
        frames = np.asarray(disks["frame"]).astype(str)
        chosen = frames[0] if frame is None else str(frame)
        if chosen not in set(frames.tolist()):
            present = sorted(set(frames.tolist()), key=lambda f: (len(f), f))
            raise InputError(f"--frame {frame}: measured folder {folder} has frames {', '.join(present[:10])}"
                             + (" ..." if len(present) > 10 else ""))
        disks = {k: np.asarray(v)[frames == chosen] for k, v in disks.items()}
        contacts = {k: np.asarray(v)[np.asarray(contacts["frame"]).astype(str) == chosen] for k, v in contacts.items()}
        frame = int(chosen)
    elif frame is not None:
        raise InputError(f"--frame {frame}: measured folder {folder} has one frame (no frame column)")
    return disks, contacts, _summary(folder), frame


def load_predicted(folder, *, step=None, shear_strain=None):
    """disks, contacts, summary, chosen step of a ``simulate`` output."""
    disks = _read(folder, "disks.csv", "predicted folder")
    contacts = _read(folder, "contacts.csv", "predicted folder")
    _require(contacts, ("step", "shear_strain", "disk", "other", "x_m", "y_m", "fx_N", "fy_N"),
             f"predicted folder {folder}: contacts.csv")
    steps = np.unique(np.asarray(contacts["step"]).astype(int))
    if step is None and shear_strain is None:
        step = int(steps[0])
    elif shear_strain is not None:
        strains = np.array([float(np.asarray(contacts["shear_strain"])[np.asarray(contacts["step"]) == s][0])
                            for s in steps])
        k = int(np.argmin(np.abs(strains - shear_strain)))
        if abs(strains[k] - shear_strain) > 0.01 * max(abs(shear_strain), 1e-5):
            raise InputError(f"predicted folder {folder}: no step at shear strain {shear_strain:g} (nearest "
                             f"{strains[k]:g}); choose one of its steps (steps.csv)")
        step = int(steps[k])
    if step not in steps:
        raise InputError(f"predicted folder {folder}: has no step {step} (it has steps {steps.min()}-{steps.max()})")
    rows = np.asarray(contacts["step"]).astype(int) == step
    contacts = {k: np.asarray(v)[rows] for k, v in contacts.items()}
    if "step" in disks:
        rows = np.asarray(disks["step"]).astype(int) == step
        disks = {k: np.asarray(v)[rows] for k, v in disks.items()}
    return disks, contacts, _summary(folder), step


def predicted_in_pixels(comparison, disks, contacts):
    """The predicted tables moved into the frame's pixels (inverse of the alignment)."""
    a = comparison.alignment
    inv = a.rotation.T

    def to_px(x, y):
        p = (np.column_stack([x, y]) - a.offset) @ inv.T / a.scale
        return p[:, 0], -p[:, 1]

    x, y = to_px(np.asarray(disks["x_m"], float), np.asarray(disks["y_m"], float))
    d = {"disk": np.asarray(disks["disk"]).astype(int), "x_px": x, "y_px": y,
         "r_px": np.asarray(disks["r_m"], float) / a.scale}
    f = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float) @ inv.T
    # Contact points on the rim of the predicted disk, along its line to the lattice point.
    centre = {int(k): (xx, yy, rr) for k, xx, yy, rr in zip(d["disk"], d["x_px"], d["y_px"], d["r_px"])}
    cx, cy = to_px(np.asarray(contacts["x_m"], float), np.asarray(contacts["y_m"], float))
    px, py = [], []
    for k, disk in enumerate(np.asarray(contacts["disk"]).astype(int)):
        x0, y0, r = centre[disk]
        dx, dy = cx[k] - x0, cy[k] - y0
        norm = np.hypot(dx, dy) or 1.0
        px.append(x0 + r * dx / norm)
        py.append(y0 + r * dy / norm)
    c = {"disk": np.asarray(contacts["disk"]).astype(int), "other": np.asarray(contacts["other"]).astype(str),
         "x_px": np.array(px), "y_px": np.array(py), "fx_N": f[:, 0], "fy_N": -f[:, 1]}
    return d, c


def balanced_at_rims(disks_px, contacts_px):
    """The contacts with each disk's forces made exactly balanced (least squares).

    The lattice's contact points lie on the line of centres (off the rim where two disks
    do not quite touch); moved onto the rim for rendering, a disk's forces can lose their
    torque balance by a little, and the renderer needs balanced sets.
    """
    from photolattice.elastic import project_to_equilibrium

    disk = np.asarray(contacts_px["disk"]).astype(int)
    fx, fy = np.asarray(contacts_px["fx_N"], float).copy(), np.asarray(contacts_px["fy_N"], float).copy()
    x, y = np.asarray(contacts_px["x_px"], float), np.asarray(contacts_px["y_px"], float)
    for d, x0, y0 in zip(disks_px["disk"], disks_px["x_px"], disks_px["y_px"]):
        rows = np.flatnonzero(disk == int(d))
        if len(rows) >= 2:
            balanced = project_to_equilibrium((x0, y0), np.column_stack([x[rows], y[rows]]),
                                              np.column_stack([fx[rows], fy[rows]]))
            fx[rows], fy[rows] = balanced[:, 0], balanced[:, 1]
    return dict(contacts_px, fx_N=fx, fy_N=fy)


def render_prediction(shape, disks_px, contacts_px, *, px_per_m, thickness_m, fringe_constant_N_per_m, field):
    """Fringes (Michell) of the predicted forces, each disk's set made exactly balanced first."""
    from photolattice.render import render_packing

    return render_packing(shape, disks_px, balanced_at_rims(disks_px, contacts_px), px_per_m=px_per_m,
                          thickness_m=thickness_m, fringe_constant_N_per_m=fringe_constant_N_per_m, field=field)


def build_report(outputs, out_dir, *, measured, predicted, image=None, material=None, field="light",
                 inputs=None, parameters=None, started=None):
    """Compare, then queue the matched table, metrics, pictures and report in ``outputs``."""
    from photolattice.plot import (display_step, on_display_grid, plot_contact_rose, plot_force_chains,
                                   plot_force_distributions, plot_force_vectors, plot_overlay)

    m_disks, m_contacts, m_summary = measured
    p_disks, p_contacts, p_summary, step = predicted
    started = time.perf_counter() if started is None else started
    comparison = compare_tables(m_disks, m_contacts, p_disks, p_contacts)
    metrics = dict(comparison.metrics, predicted_step=step,
                   predicted_shear_strain=float(p_contacts["shear_strain"][0]) if len(p_contacts["disk"]) else 0.0)
    meas_d, meas_c = comparison.measured_in_m
    figures = []

    def pair(ax_left, ax_right):
        plot_force_vectors(meas_d, meas_c, ax=ax_left, title="Measured contact forces")
        plot_force_vectors(p_disks, p_contacts, ax=ax_right, title="Predicted contact forces (lattice type model)")

    figures.append((figure_png(lambda axes: pair(*axes), ncols=2, figsize=(13, 6)),
                    "Measured (left) and predicted (right) force chains, line width proportional to "
                    "magnitude (the seed's Fig. 5.12 pair)."))

    def chains(ax_left, ax_right):
        chains_m, chains_p = comparison.chains
        plot_force_chains(meas_d, chains_m, ax=ax_left,
                          title=f"Measured force chains: {metrics['measured_chains']}, "
                                f"{metrics['measured_chain_disks']} disks")
        plot_force_chains(p_disks, chains_p, ax=ax_right,
                          title=f"Predicted force chains: {metrics['predicted_chains']}, "
                                f"{metrics['predicted_chain_disks']} disks")

    figures.append((figure_png(lambda axes: chains(*axes), ncols=2, figsize=(13, 6)),
                    "Force chains as Peters et al. (2005) define them (disks above the mean major principal stress, "
                    "each pointing its major direction within 45 deg at its chain neighbours, three disks at least), "
                    f"measured (left) and predicted (right); their disks overlap by "
                    f"{metrics['chain_disk_overlap']:.2f} (Jaccard, over the matched disks)."))
    d_px, c_px = predicted_in_pixels(comparison, p_disks, p_contacts)
    if image is not None:
        shown = image.astype(np.float64) / max(float(np.max(image)), 1e-12)

        def overlay(ax):
            plot_overlay(shown, {"x_px": m_contacts["x_px"], "y_px": m_contacts["y_px"], "fx_N": m_contacts["fx_N"],
                                 "fy_N": m_contacts["fy_N"]}, ax=ax, title="Measured (red) and predicted (blue)")
            _overlay_predicted(ax, c_px, shown.shape)

        figures.append((figure_png(overlay, figsize=(8, 8 * shown.shape[0] / shown.shape[1])),
                        "Both force chains on the frame: measured in red, predicted in blue."))
        if material is not None:
            # A large frame at about the figure's resolution: the prediction rendered on every
            # step-th pixel (each at its block's centre) beside those pixels of the frame.
            step = display_step(shown.shape)
            gray, (d_coarse, c_coarse) = on_display_grid(shown if shown.ndim == 2 else shown.mean(axis=2),
                                                          (d_px, c_px), step)
            rendered = render_prediction(gray.shape, d_coarse, c_coarse,
                                         px_per_m=1.0 / comparison.alignment.scale / step,
                                         thickness_m=material.thickness_m,
                                         fringe_constant_N_per_m=material.fringe_constant_N_per_m, field=field)

            def side(ax):
                ax.imshow(np.hstack([gray, rendered]), cmap="gray", interpolation="nearest")
                ax.set_axis_off()
                ax.set_title("frame (left) and the fringes of the predicted forces (right, Michell)")

            figures.append((figure_png(side, figsize=(13, 6.5 * shown.shape[0] / shown.shape[1])),
                            "The frame beside the synthetic fringe image rendered from the predicted forces."))

    def scatter(ax):
        t = comparison.contacts
        ax.plot(t["predicted_N"], t["measured_N"], "o", ms=4)
        top = float(np.nanmax(np.concatenate([t["predicted_N"], t["measured_N"]]))) if len(t["disk"]) else 1.0
        ax.plot([0, top], [0, top], "k--", lw=1)
        ax.set_xlabel("predicted force (N)")
        ax.set_ylabel("measured force (N)")
        ax.set_title(f"Matched contacts: rank correlation {metrics['rank_correlation']:.3f}")
        ax.grid(True, alpha=0.3)

    figures.append((figure_png(scatter, figsize=(6, 5.5)), "Measured against predicted magnitude per contact."))
    figures.append((figure_png(lambda ax: plot_force_distributions([meas_c, p_contacts], ["measured", "predicted"],
                                                                   ax=ax), figsize=(6.5, 5)),
                    "The distributions of contact force magnitude, measured and predicted, each over its own mean "
                    "(a disk pair counted once), beside exp(-f / <f>)."))
    network_m, network_p = comparison.networks

    def roses(axes):
        # Measured as bars, predicted as an outline over them, by count and by normal force.
        for ax, weighted in zip(axes, (False, True)):
            for net, side, outline in ((network_m, "measured", False), (network_p, "predicted", True)):
                key = "force" if weighted else "fabric"
                ax = plot_contact_rose(net["directions_deg"], weights=net["normal_N"] if weighted else None,
                                       anisotropy=net[f"{key}_anisotropy"], angle_deg=net[f"{key}_angle_deg"], ax=ax,
                                       label=side, outline=outline, color="tab:red" if outline else None,
                                       title="weighted by normal force" if weighted else
                                       "force-bearing contact directions")

    figures.append((figure_png(roses, ncols=2, figsize=(11, 5.6)),
                    "The roses of the force-bearing contacts' directions, measured (bars, in the predicted frame) "
                    "and predicted (red outline), by count and weighted by normal force, each with Rothenburg and "
                    "Bathurst's fit (1 + a cos 2 (theta - theta_a)) / (2 pi) (measured black, predicted red dashed)."))
    network_side_by_side = {"measure": list(NETWORK_SHOWN), "measured": [network_m[k] for k in NETWORK_SHOWN],
                    "predicted": [network_p[k] for k in NETWORK_SHOWN]}
    table = comparison.contacts
    lists = {k: metrics[k] for k in ("unmatched_measured_disks", "unmatched_predicted_disks",
                                     "unmatched_measured_contacts", "unmatched_predicted_contacts")}
    walls = {"wall": list(metrics["wall_loads"]),
             "measured_N": [v["measured_N"] for v in metrics["wall_loads"].values()],
             "predicted_N": [v["predicted_N"] for v in metrics["wall_loads"].values()],
             "ratio": [np.nan if v["ratio"] is None else v["ratio"] for v in metrics["wall_loads"].values()]}
    provenance = plio.provenance("photolattice compare", parameters or {}, inputs=inputs or [],
                                 timings={"total": time.perf_counter() - started}, results={
                                     k: metrics[k] for k in HEADLINE if k in metrics})
    sections = [
        ("Metrics", metrics_html(metrics, HEADLINE)),
        ("Pictures", "".join(figure_html(png, caption) for png, caption in figures)),
        ("Wall loads (sum of normal forces)", table_html(walls) + _boundaries_html(metrics)),
        ("The contact network (force-bearing contacts: at least 5 % of the mean force; angles in the "
         "predicted frame)", table_html(network_side_by_side)),
        ("Per-contact comparison", table_html(table, ["disk", "other", "predicted_disk", "predicted_other",
                                                      "measured_N", "predicted_N", "magnitude_err",
                                                      "angle_err_deg", "measured_uncertainty_N", "z",
                                                      "method"])),
        ("Not matched", "<pre>" + json.dumps(lists, indent=1) + "</pre>"),
        ("Provenance: measured", provenance_html(m_summary)),
        ("Provenance: predicted", provenance_html(p_summary)),
        ("Provenance: this comparison", provenance_html(provenance)),
    ]
    page = report_html("photolattice comparison: measured vs predicted contact forces", sections)
    outputs.add(out_dir / "contacts.csv", plio.encode_csv(table).encode())
    outputs.add(out_dir / "metrics.json", plio.encode_json(metrics))
    outputs.add(out_dir / "summary.json", plio.encode_json(provenance))
    outputs.add(out_dir / "report.html", page.encode())
    for k, (png, _) in enumerate(figures):
        outputs.add(out_dir / f"figure_{k + 1}.png", png)
    return comparison, metrics


def boundaries_note(metrics):
    """A sentence where the frame's side walls carry another share of its top wall's load than
    the prediction's (``boundaries_differ``), else None."""
    if not metrics.get("boundaries_differ"):
        return None
    return (f"the frame's side walls carry {metrics['lateral_share_measured']:.2f} of its top wall's load, the "
            f"prediction's {metrics['lateral_share_predicted']:.2f}: the frame was loaded otherwise than the "
            "lattice (frictionless side walls, the whole load on the top platen: Part I 4.4), so its forces differ "
            "from the prediction's for that reason too")


def _boundaries_html(metrics):
    note = boundaries_note(metrics)
    return "" if note is None else f"<p>Note: {html.escape(note)}.</p>"


def _overlay_predicted(ax, contacts_px, shape):
    from matplotlib.collections import LineCollection

    f = np.hypot(contacts_px["fx_N"], contacts_px["fy_N"])
    ok = f > 0
    if not ok.any():
        return
    length = 0.04 * max(shape[:2])
    ux, uy = contacts_px["fx_N"][ok] / f[ok], contacts_px["fy_N"][ok] / f[ok]
    x, y = contacts_px["x_px"][ok], contacts_px["y_px"][ok]
    segments = np.stack([np.column_stack([x, y]), np.column_stack([x + length * ux, y + length * uy])], axis=1)
    ax.add_collection(LineCollection(segments, linewidths=5.0 * f[ok] / f[ok].max(), colors="tab:blue",
                                     alpha=0.7, capstyle="round"))


@click.command("compare")
@click.argument("measured_dir", type=click.Path(file_okay=False, path_type=Path))
@click.argument("predicted_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--image", type=click.Path(exists=True, path_type=Path), default=None,
              help="The measured frame: the file, multi-page TIFF, video or folder of frames the analysis read (with "
                   "--frame, that frame of it; default: the image named in the measured summary.json, if present).")
@click.option("--frame", type=int, default=None,
              help="The measured frame to compare, of an analysis of a sequence (default: its first).")
@click.option("--step", type=int, default=None, help="Predicted step to compare (default: the first).")
@click.option("--shear-strain", type=float, default=None, help="Predicted step nearest this shear strain.")
@click.option("--sequence", "sequence", type=float, nargs=2, default=None, metavar="GAMMA0 DGAMMA",
              help="Compare every measured frame, frame f at shear strain GAMMA0 + f DGAMMA, with the predicted "
                   "step nearest that strain (a filmed shear test against simulate --shear-strain): "
                   "sequence.csv, sequence.png and report.html.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for report.html, metrics.json, contacts.csv and the pictures.")
@user_errors
def compare_command(measured_dir, predicted_dir, image, frame, step, shear_strain, sequence, out_dir):
    """Match a measured frame against a lattice prediction and write a side-by-side report."""
    from photolattice.optics import load_material

    started = time.perf_counter()
    if sequence is not None:
        given = [name for name, value in (("--frame", frame), ("--step", step), ("--shear-strain", shear_strain),
                                          ("--image", image)) if value is not None]
        if given:
            raise InputError(f"--sequence compares every frame with the step at its strain: leave out {', '.join(given)}")
        if not all(np.isfinite(sequence)) or sequence[1] <= 0:
            raise InputError(f"--sequence: need a shear strain GAMMA0 and a strain per frame DGAMMA > 0, got "
                             f"{sequence[0]:g} {sequence[1]:g}")
        from .compare_sequence import run_sequence

        run_sequence(measured_dir, predicted_dir, out_dir, start_strain=float(sequence[0]),
                     strain_per_frame=float(sequence[1]), read=_read, summary_of=_summary, started=started)
        return
    if step is not None and shear_strain is not None:
        raise InputError("--step and --shear-strain: give one of them, not both")
    m_disks, m_contacts, m_summary, frame = load_measured(measured_dir, frame)
    measured = (m_disks, m_contacts, m_summary)
    predicted = load_predicted(predicted_dir, step=step, shear_strain=shear_strain)
    params = m_summary.get("parameters", {})
    if image is None and params.get("image") and Path(params["image"]).exists():
        image = Path(params["image"])      # the analysed file, multi-page TIFF or folder
    shown = None
    if image is not None:
        index = 0 if frame is None else frame
        # Only that frame is decoded (a film or a stack of thousands is passed over up to it).
        found = [f for _, _, f in plio.iter_indexed_frames(image, [index])]
        if not found:
            # Past its end, or a file that gives no frame at all (then its first entry says why).
            first = [f for _, _, f in plio.iter_indexed_frames(image, [0])]
            found = first if first and isinstance(first[0], Exception) else []
        if not found or isinstance(found[0], Exception):
            why = f" ({found[0]})" if found else f" (it has {plio.count_frames(image)} frame(s), numbered from 0)"
            raise InputError(f"--image {image}: cannot read frame {index} of it as an image{why}")
        shown = found[0]
        if shown.ndim == 3:
            # The channel the analysis read its fringes from (PeGS frames: green), so the frame
            # and the predicted fringes are the same kind of picture (gray: the channels' mean).
            shown = plio.select_channel(shown, params.get("fringe_channel") or "gray",
                                        name="the measured analysis's fringe channel")
    material = None
    if params.get("material"):
        try:
            material = load_material(params["material"])
        except InputError:
            material = None
    outputs = plio.OutputSet()
    _, metrics = build_report(outputs, out_dir, measured=measured, predicted=predicted, image=shown,
                              material=material, field=params.get("field", "light"),
                              inputs=[p for p in (image,) if p is not None and Path(p).is_file()],
                              parameters={"measured_dir": str(measured_dir), "predicted_dir": str(predicted_dir),
                                          "image": None if image is None else str(image), "frame": frame,
                                          "step": predicted[3]},
                              started=started)
    outputs.commit()
    click.echo(f"wrote {out_dir}: {metrics['matched_disks']} disks and {metrics['matched_contacts']} contacts "
               f"matched; median magnitude error {metrics['magnitude_err_median']:.1%}, strong-chain overlap "
               f"{metrics['strong_chain_overlap']:.1%}, rank correlation {metrics['rank_correlation']:.3f}")
    note = boundaries_note(metrics)
    if note is not None:
        click.echo(f"note: {note}", err=True)
