"""``photolattice analyze``: frames -> disks, contacts and contact forces (seed Part II chapter 4)."""

import time
import warnings
from pathlib import Path

import click
import numpy as np

from photolattice import InputError
from photolattice import io as plio
from photolattice.analysis import (ANALYSIS_CONTACT_COLUMNS, STRESS_COLUMNS, analyze_frame, box_corners, link_disks,
                                   particle_columns, wall_segments)
from photolattice.optics import load_material, material_from_dict, theoretical_pnd

from ._errors import UsageFailure, user_errors
from ._figures import figure_png
from ._network import network_line, network_png, network_rows
from ._options import blur_sigma, frame_selection, leak_pair


def _overlay_png(image, contacts, title, box_px=None, box_tilt_deg=0.0, walls_px=None, disks=None):
    """The frame with its forces, and the walls the contacts were found against: the box's four
    sides (named as their contacts are; turned by its tilt) and the straight walls (``wall1``, ...)."""
    from photolattice.plot import plot_overlay

    height, width = image.shape[:2]
    shown = image.astype(np.float64)
    shown = shown / max(float(np.max(shown)), 1e-12)
    lines, names = [], []
    if box_px is not None:
        (tlx, tly), (trx, try_), (brx, bry), (blx, bly) = box_corners(box_px, box_tilt_deg or 0.0)
        lines += [(tlx, tly, blx, bly), (trx, try_, brx, bry), (tlx, tly, trx, try_), (blx, bly, brx, bry)]
        names += ["left", "right", "top", "bottom"]
    for k, wall in enumerate(walls_px or []):
        lines.append(tuple(wall))
        names.append(f"wall{k + 1}")
    return figure_png(lambda ax: plot_overlay(shown, contacts, ax=ax, title=title, walls_px=lines, wall_names=names,
                                              disks=disks),
                      figsize=(8, 8 * height / width), dpi=120)


def _statistics_png(disks, contacts, name, n_frames):
    """The contact force distribution and G^2 against the disks' pressures, every frame pooled."""
    from photolattice.plot import plot_force_distribution, plot_g2_against_pressure

    frames = f"{n_frames} frames" if n_frames > 1 else "1 frame"

    def draw(axes):
        plot_force_distribution(contacts, ax=axes[0], title=f"{name}: contact forces ({frames})")
        plot_g2_against_pressure(disks, ax=axes[1])

    return figure_png(draw, figsize=(12, 4.8), ncols=2)


class _Unreadable(InputError):
    """A frame that could not be read (reported, and the batch goes on, even for one image)."""


class _Frames:
    """The frames of IMAGE (a file, a multi-page TIFF, a video or a folder), or those of them
    ``selection`` (``--frames``) keeps, read one at a time, each with its number in IMAGE.

    ``single`` says whether one frame is analysed (known once a second is asked for); the
    frames analysed a second time are read again by their numbers (:meth:`again`).
    """

    def __init__(self, path, selection=None):
        self.path = path
        self._first_two = []
        iterator = plio.iter_indexed_frames(path, selection)
        for item in iterator:
            self._first_two.append(item)
            if len(self._first_two) == 2:
                break
        if not self._first_two:
            if selection is None:   # pragma: no cover - every input gives a frame or an error for one
                raise UsageFailure(f"{path}: holds no frames")
            raise UsageFailure(f"--frames {selection}: selects none of the {plio.count_frames(path)} frame(s) of "
                               f"{path} (numbered from 0)")
        self._rest = iterator
        self.single = len(self._first_two) == 1

    def __iter__(self):
        """``(index, label, frame or _Unreadable)``, in order; only once."""
        def numbered():
            yield from self._first_two
            yield from self._rest
        for index, label, frame in numbered():
            if isinstance(frame, Exception):
                frame = _Unreadable(str(frame))
            yield index, label, frame

    def again(self, indices):
        """``(index, label, frame)`` of the frames ``indices``, read again in one pass over IMAGE
        (the frames between are passed over undecoded; a long sequence is not read once per frame)."""
        wanted = set(indices)
        for k, label, frame in plio.iter_indexed_frames(self.path, wanted):
            wanted.discard(k)
            yield k, label, frame
        for k in sorted(wanted):
            yield k, None, InputError(f"{self.path}: has no frame {k} any more")


def _frame_rate(path, given):
    """``(frames per second, where it came from)``: ``--frame-rate``, a video's header, or none."""
    if given is not None:
        if not (given > 0 and np.isfinite(given)):
            raise UsageFailure(f"--frame-rate: must be a number of frames per second > 0, got {given:g}")
        return float(given), "given (--frame-rate)"
    path = Path(path)
    if path.is_file() and path.suffix.lower() in plio.VIDEO_SUFFIXES:
        try:
            rate = plio.video_frame_rate(path)
        except InputError:   # an unreadable film is reported with its frames
            return None, None
        if rate is not None:
            return rate, "the video's header"
    return None, None


def _analyse_one(index, label, frame, frame_leak, settings, jobs):
    """One frame's analysis: its tables, its report, its fringe channel and the warnings it gave
    (InputError as is). A module-level function: frames of a sequence run in worker processes."""
    disk_image = plio.select_channel(frame, settings["disk_channel"], name="--disk-channel")
    fringe_image = plio.select_channel(frame, settings["fringe_channel"], name="--fringe-channel")
    frame_info = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        disks, contacts = analyze_frame(
            disk_image, fringe_image, radius_range=settings["radius_range"], pnd_N_per_m=settings["pnd"],
            field=settings["field"], px_per_m=settings["px_per_m"], disk_diameter_m=settings["disk_diameter"],
            box_px=settings["walls"], box_tilt_deg=settings["box_tilt"], walls_px=settings["segments"], frame=index,
            gap_px=settings["contact_gap"], method=settings["method"],
            fringe_constant_N_per_m=settings["fringe_constant"], thickness_m=settings["thickness"], jobs=jobs,
            leak=frame_leak, blur_px=settings["blur_px"], info=frame_info)
    methods = contacts["method"].astype(str) if len(contacts["method"]) else np.array([])
    report = {"frame": index, "label": label, "disks": int(len(disks["disk"])),
              "contact_rows": int(len(methods)),
              "forces": int(np.sum(np.isin(methods, ("roi", "fit", "fit-poor")))),
              "unreadable": int(np.sum(np.isin(methods, ("roi-unreadable", "fit-failed", "fit-skipped")))),
              "unloaded": int(np.sum(methods == "unloaded")),
              "poor_fits": int(np.sum(methods == "fit-poor"))}
    report.update(frame_info)
    if settings["applied_load"] is not None:
        top = np.asarray(contacts["other"]).astype(str) == "top"
        report["top_wall_force_N"] = float(np.nansum(contacts["normal_N"][top].astype(float))) if top.any() else None
        report["applied_load_N"] = settings["applied_load"]
    return disks, contacts, report, fringe_image, [str(w.message) for w in caught]


def _analyse_job(job):
    """:func:`_analyse_one` in a worker: an InputError comes back as the frame's outcome."""
    index, label, frame, frame_leak, settings = job
    try:
        return _analyse_one(index, label, frame, frame_leak, settings, 1)
    except InputError as exc:
        return InputError(str(exc))


def _analysed(frames, settings, leak, jobs, parallel_frames):
    """``(index, label, outcome)`` for each frame in order: the analysis's tuple, or the exception
    (an unreadable frame, or the InputError its analysis raised)."""
    if not parallel_frames:
        for index, label, frame in frames:
            if isinstance(frame, Exception):
                yield index, label, frame
                continue
            try:
                yield index, label, _analyse_one(index, label, frame, leak, settings, jobs)
            except InputError as exc:
                yield index, label, exc
        return
    import collections
    from concurrent.futures import ProcessPoolExecutor

    # At most 2 x jobs frames read ahead, so memory stays that of a few frames.
    pending = collections.deque()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for index, label, frame in frames:
            if isinstance(frame, Exception):
                pending.append((index, label, frame))
            else:
                pending.append((index, label, pool.submit(_analyse_job, (index, label, frame, leak, settings))))
            while len(pending) > 2 * jobs or (pending and not hasattr(pending[0][2], "result")):
                yield _settled(pending.popleft())
        while pending:
            yield _settled(pending.popleft())


def _settled(item):
    index, label, outcome = item
    return index, label, outcome.result() if hasattr(outcome, "result") else outcome


def _frame_pictures(index, label, fringe_image, disks, contacts, report, *, forces_by, box_auto, box_px, box_tilt,
                    segments, method, field, record, blur_px=0.0):
    """``[(relative path, png)]``: the frame's overlay, and with the fit its re-rendered fringes."""
    frame_box = report.get("box_px") if box_auto else box_px
    frame_tilt = report.get("box_tilt_deg", 0.0) if box_auto else box_tilt
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(str(label)).stem)
    name = f"frame_{index:04d}_{stem}.png"
    pictures = [(Path("overlays") / name,
                 _overlay_png(fringe_image, contacts, f"frame {index} ({label}): {forces_by}", box_px=frame_box,
                              box_tilt_deg=frame_tilt, walls_px=segments, disks=disks))]
    if method == "fit" and len(disks["disk"]):
        # Each frame's re-rendered fringes and misfit, with the leak its fits used.
        frame_leak = report.get("polariscope_leak") if report.get("polariscope_leak_applied") else None
        pictures.append((Path("fits") / name,
                         _refit_png(fringe_image, disks, contacts, field=field, thickness=record.thickness_m,
                                    fringe_constant=record.fringe_constant_N_per_m, leak=frame_leak,
                                    blur_px=_used_blur(report, blur_px))))
    return pictures


def _borrow_leak(done, frames, settings, jobs, keep):
    """Frames whose own disks could not fix the polariscope's leak (too few above order 0.8)
    take the median of the leaks the batch's other frames estimated and applied, and are
    analysed again with it (read again from the file): the leak belongs to the apparatus, and a
    weakly loaded frame, where it cannot be estimated, is where it matters most."""
    applied = [r["polariscope_leak"] for _, _, r in done.values() if r.get("polariscope_leak_applied")]
    weak = [i for i, (_, _, r) in done.items() if r.get("polariscope_leak") is None]
    if not applied or not weak:
        return
    borrowed = tuple(float(v) for v in np.median(np.array(applied), axis=0))
    for index, label, frame in frames.again(weak):
        reason = done[index][2]["polariscope_leak_source"]
        try:
            if isinstance(frame, Exception):
                raise frame
            outcome = _analyse_one(index, label, frame, borrowed, settings, jobs)
        except InputError as exc:     # keep the frame's analysis without the leak
            click.echo(f"frame {index} ({done[index][2]['label']}): not analysed again with the batch's leak: {exc}",
                       err=True)
            continue
        report = outcome[2]
        report["polariscope_leak_source"] = f"{reason}; the median of the {len(applied)} other frames"
        report["polariscope_leak_disks"] = 0
        keep(index, label, outcome)


def _used_blur(report, blur_px):
    """The blur a frame's fits used: its measured one under 'auto', else the given one."""
    return float(report.get("blur_px", 0.0)) if blur_px == "auto" else float(blur_px)


def _parse_leak(text):
    """--polariscope-leak: 'auto', 'none' or 'K1,K2' -> what analyze_frame's ``leak`` takes."""
    value = str(text).strip().lower()
    if value in ("auto", "none"):
        return None if value == "none" else "auto"
    try:
        return leak_pair(value)
    except UsageFailure:
        raise UsageFailure(f"--polariscope-leak: expected auto, none or two numbers K1,K2 (each |k| < 1), "
                           f"got {text!r}") from None


def _refit_png(image, disks, contacts, *, field, thickness, fringe_constant, leak=None, blur_px=0.0):
    """The frame beside the image rendered (Michell) from the fitted per-disk forces (with the
    polariscope leak and the camera blur the fits used, if any)."""
    from photolattice.plot import display_step, on_display_grid
    from photolattice.render import render_packing

    # Poor fits are drawn too: the picture is where a user sees what went wrong.
    methods = contacts["method"].astype(str)
    fitted = np.isin(methods, ("fit", "fit-poor"))
    failed = set(contacts["disk"][~fitted])
    poor = len(set(contacts["disk"][methods == "fit-poor"]))
    keep_disk = np.array([d not in failed for d in disks["disk"]])
    rows = fitted & np.array([d not in failed for d in contacts["disk"]])
    scale = float(np.median(disks["x_px"] / disks["x_m"])) if len(disks["disk"]) else 1.0
    shown_disks = {k: np.asarray(disks[k])[keep_disk] for k in ("disk", "x_px", "y_px", "r_px")}
    shown_contacts = {"disk": contacts["disk"][rows], "x_px": contacts["x_px"][rows].astype(float),
                      "y_px": contacts["y_px"][rows].astype(float), "fx_N": contacts["fx_raw_N"][rows].astype(float),
                      "fy_N": contacts["fy_raw_N"][rows].astype(float)}
    # A large frame is drawn at about the figure's own resolution: the model rendered on every
    # step-th pixel of the frame beside those same pixels, so the misfit compares point with
    # point. At full size the large PeGS2 frame's picture took 13 s and 3 GB for the same figure.
    step = display_step(image.shape)
    image, (shown_disks, shown_contacts) = on_display_grid(image, (shown_disks, shown_contacts), step)
    rendered = render_packing(image.shape, shown_disks, shown_contacts, px_per_m=scale / step, thickness_m=thickness,
                              fringe_constant_N_per_m=fringe_constant, field=field, leak=leak, blur_px=blur_px / step)
    frame = image.astype(np.float64) / max(float(np.max(image)), 1e-12)
    misfit = _misfit_map(frame, rendered, shown_disks)
    finite = misfit[np.isfinite(misfit)]
    limit = float(np.percentile(np.abs(finite), 99)) if finite.size else 1.0

    def draw(axes):
        axes[0].imshow(np.hstack([frame, rendered]), cmap="gray", interpolation="nearest")
        note = f", {poor} of them poor fits" if poor else ""
        if leak is not None:
            note += f"; polariscope leak k1 {leak[0]:+.3f}, k2 {leak[1]:+.3f}"
        if blur_px > 0:
            note += f"; camera blur {blur_px:g} px"
        axes[0].set_title(f"frame (left) and the fringes of the fitted forces (right): {int(keep_disk.sum())} "
                          f"disks{note}", fontsize=9)
        shown = axes[1].imshow(misfit, cmap="RdBu", vmin=-limit, vmax=limit, interpolation="nearest")
        axes[1].set_title("misfit: frame - fitted fringes (each disk's offset and scale)", fontsize=9)
        axes[1].figure.colorbar(shown, ax=axes[1], fraction=0.046, pad=0.02)
        for ax in axes:
            ax.set_axis_off()

    height, width = image.shape[:2]
    return figure_png(draw, figsize=(17, 5.2 * height / width), dpi=110, ncols=2, width_ratios=(2, 1.2))


def _misfit_map(frame, rendered, disks):
    """The frame minus the rendered fringes inside each disk (0.95 r), with each disk's intensity
    offset and scale regressed (what the fit solves for); NaN outside the disks. Where it is
    structured, the model misses: a contact missing, a wall not given, a polariscope leak."""
    misfit = np.full(frame.shape[:2], np.nan)
    for x, y, r in zip(disks["x_px"], disks["y_px"], disks["r_px"]):
        y0, y1 = max(int(y - r), 0), min(int(y + r) + 2, frame.shape[0])
        x0, x1 = max(int(x - r), 0), min(int(x + r) + 2, frame.shape[1])
        yy, xx = np.mgrid[y0:y1, x0:x1]
        inside = (xx - x) ** 2 + (yy - y) ** 2 <= (0.95 * r) ** 2
        if inside.sum() < 3:
            continue
        model = rendered[y0:y1, x0:x1][inside]
        design = np.column_stack([np.ones_like(model), model])
        coef, *_ = np.linalg.lstsq(design, frame[y0:y1, x0:x1][inside], rcond=None)
        patch = misfit[y0:y1, x0:x1]
        patch[inside] = frame[y0:y1, x0:x1][inside] - design @ coef
    return misfit


#: The contacts table's columns: the analysis's, and each side's disk followed through the frames.
TRACKED_CONTACT_COLUMNS = ANALYSIS_CONTACT_COLUMNS + ("particle", "other_particle")


def _with_column_after(table, after, name, values):
    """The table with column ``name`` placed right after ``after``."""
    out = {}
    for key, column in table.items():
        out[key] = column
        if key == after:
            out[name] = values
    return out


def _linking_line(linking, n_particles):
    """One line on how the disks were followed through the frames of a sequence."""
    later = linking[1:]
    moves = [r["median_displacement_px"] for r in later if np.isfinite(r["median_displacement_px"])]
    largest = [r["max_displacement_px"] for r in later if np.isfinite(r["max_displacement_px"])]
    started = sum(r["new"] for r in later)
    line = f"particles: {n_particles} disks followed through {len(linking)} frames"
    if moves:
        line += f" (a median move of {np.median(moves):.2g} px between frames, at most {max(largest):.2g} px)"
    if started:
        line += f"; {started} started after the first frame (not linked to an earlier disk: see particle_linking " \
                "in summary.json)"
    return line


def _chains_by_frame(disks, contacts):
    """Each disk's force chain in its frame (compare.force_chains: Peters et al. 2005; -1 for none)."""
    from photolattice.compare import force_chains

    chain = np.full(len(disks["disk"]), -1, dtype=np.int64)
    d_frame = np.asarray(disks["frame"], dtype=np.int64)
    c_frame = np.asarray(contacts["frame"], dtype=np.int64)
    columns = [k for k in ("disk", "x_px", "y_px", "r_px", "cut_by_border") if k in disks]
    for f in np.unique(d_frame):
        rows, c_rows = d_frame == f, c_frame == f
        chain[rows] = force_chains({k: np.asarray(disks[k])[rows] for k in columns},
                                   {k: np.asarray(contacts[k])[c_rows]
                                    for k in ("disk", "other", "x_px", "y_px", "fx_N", "fy_N")})
    return chain


def _concat(tables):
    tables = [t for t in tables if len(next(iter(t.values()), []))]
    if not tables:
        return None
    return {k: np.concatenate([np.asarray(t[k], dtype=object if k in ("other", "method") else None)
                               for t in tables]) for k in tables[0]}


@click.command("analyze")
@click.argument("image_path", metavar="IMAGE", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for disks.csv, contacts.csv, network.csv, overlay.png, forces.png, network.png, "
                   "summary.json (and fit.png with --method fit).")
@click.option("--material", default="psm1", show_default=True, help="Material preset name (or a JSON file).")
@click.option("--material-file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Material JSON file (overrides --material).")
@click.option("--fringe-constant", type=float, default=None, help="f_sigma, N/m per fringe (overrides the material).")
@click.option("--thickness", type=float, default=None, help="Disk thickness, m (overrides the material).")
@click.option("--pnd", type=float, default=None,
              help="P/Nd constant, N/m per fringe; default pi f_sigma / 2 (the theoretical value).")
@click.option("--disk-diameter", type=float, default=None, help="Physical diameter of the median disk, m (gives the scale).")
@click.option("--px-per-m", type=float, default=None, help="Image scale, pixels per metre.")
@click.option("--radius-range", type=float, nargs=2, required=True, metavar="MIN MAX",
              help="Disk radii to look for, px.")
@click.option("--field", type=click.Choice(["light", "dark"]), default="light", show_default=True,
              help="Polariscope field of the frames.")
@click.option("--method", type=click.Choice(["roi", "fit"]), default="roi", show_default=True,
              help="Force method: the seed's 0.1 d ROI, or a full-field fit of each disk's fringe pattern "
                   "(started from the ROI forces; needs every contact of a disk, walls via --box, --box-auto "
                   "or --wall).")
@click.option("--disk-channel", type=click.Choice(plio.CHANNELS), default="gray", show_default=True,
              help="Channel to find disks in (PeGS frames: red).")
@click.option("--fringe-channel", type=click.Choice(plio.CHANNELS), default="gray", show_default=True,
              help="Channel to read fringes from (PeGS frames: green).")
@click.option("--box", "box_px", type=float, nargs=4, default=None, metavar="LEFT RIGHT TOP BOTTOM",
              help="Wall positions, px: contacts with the walls are measured too.")
@click.option("--box-tilt", "box_tilt", type=float, default=0.0, show_default=True, metavar="DEG",
              help="The --box turned by DEG about its centre (from the image's x axis towards its y axis: "
                   "clockwise on screen), for a camera askew of the box.")
@click.option("--box-auto", is_flag=True,
              help="Walls along the detected disks' bounding box, turned by the tilt (within 3 deg) at which "
                   "the outermost disks of every side line up (a packing in a box whose walls the frame does "
                   "not show, a camera a little askew; each frame's own box, summary.json gives it). Not "
                   "with --box.")
@click.option("--wall", "walls_px", type=float, nargs=4, multiple=True, metavar="X1 Y1 X2 Y2",
              help="A straight wall at any angle, from (X1, Y1) to (X2, Y2) px (an inclined plane, a hopper's "
                   "side, an obstacle's face); repeat for each. Its contacts are named wall1, wall2, ... in "
                   "the order given. With or without --box.")
@click.option("--contact-gap", type=float, default=None,
              help="Rim gap (px) still counted as touching; default max(0.5, 0.002 (r1 + r2)), or, where "
                   "the touching disks' detected rims are systematically apart (real frames), that offset "
                   "plus three times its scatter, read off the packing; where they systematically overlap "
                   "(an oblique view), overlaps up to that overlap plus three times its scatter.")
@click.option("--applied-load", type=float, default=None,
              help="Known load on the top wall, N: reported beside the sum of the top-wall forces.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes: a sequence's frames analysed that many at a time; one frame's disks fitted that "
                   "many at a time (--method fit). The same result for any number.")
@click.option("--polariscope-leak", "leak_text", default="auto", show_default=True, metavar="auto|none|K1,K2",
              help="With --method fit: the polariscope's first-order leak (an analyser or quarter-wave plate "
                   "slightly off adds sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta) to the fringes). 'auto' "
                   "estimates it per frame from the fringed disks (summary.json gives it); 'none' takes the "
                   "polariscope as ideal; K1,K2 gives a calibrated one.")
@click.option("--blur-px", "blur_text", default="0", show_default=True, metavar="SIGMA|auto",
              help="With --method fit: the camera's blur, a Gaussian's standard deviation in pixels. The fitted "
                   "fringes then fade where they are finer than the camera resolves, as near strongly loaded "
                   "contacts (orders of several fringes on small disks); 0 fits ideal pixels. 'auto' measures "
                   "it per frame from the disks' edges against the background (summary.json gives it).")
@click.option("--overlays", type=click.Choice(["first", "all"]), default="first", show_default=True,
              help="overlay.png (and fit.png) of the first frame only, or also one per frame of a sequence "
                   "(overlays/frame_NNNN_NAME.png, each with its own walls; with --method fit also "
                   "fits/frame_NNNN_NAME.png).")
@click.option("--frames", "frames_text", default=None, metavar="START:STOP[:STEP]",
              help="Only these frames of a multi-page TIFF, video or folder, numbered from 0 as in Python "
                   "(STOP left out; e.g. 0:1000:10, 500:, or one frame's number); the tables keep each frame's "
                   "own number.")
@click.option("--frame-rate", type=float, default=None, metavar="HZ",
              help="Frames per second of a sequence, for each frame's time (time_s in network.csv and "
                   "summary.json); default: a video's own rate, none for images.")
@click.option("-q", "--quiet", is_flag=True, help="No progress messages.")
@user_errors
def analyze_command(image_path, out_dir, material, material_file, fringe_constant, thickness, pnd,
                    disk_diameter, px_per_m, radius_range, field, method, disk_channel, fringe_channel,
                    box_px, box_tilt, box_auto, walls_px, contact_gap, applied_load, jobs, leak_text, blur_text,
                    overlays, frames_text, frame_rate, quiet):
    """Measure contact forces in IMAGE (a file, a multi-page TIFF, a video or a folder of frames)."""
    start = time.perf_counter()
    record = load_material(str(material_file) if material_file else material)
    if fringe_constant is not None or thickness is not None:
        data = {"name": record.name, "E_Pa": record.youngs_modulus_Pa, "nu": record.poisson_ratio,
                "f_sigma_N_per_m": fringe_constant if fringe_constant is not None else record.fringe_constant_N_per_m,
                "thickness_m": thickness if thickness is not None else record.thickness_m,
                "pnd_N_per_m": record.pnd_N_per_m, "mu": record.friction_coefficient, "source": record.source}
        record = material_from_dict(data, where="material overrides")
    if pnd is None:
        if record.fringe_constant_N_per_m is None:
            raise UsageFailure(f"--material {record.name}: no fringe constant; pass --fringe-constant or --pnd")
        pnd = theoretical_pnd(record.fringe_constant_N_per_m)
        pnd_source = "theoretical pi f_sigma / 2"
    else:
        pnd_source = "given (--pnd)"
    if px_per_m is None and disk_diameter is None:
        raise UsageFailure("forces need a pixel scale: pass --px-per-m or --disk-diameter")
    if not 0 < radius_range[0] < radius_range[1]:
        raise UsageFailure(f"--radius-range: need 0 < MIN < MAX, got {radius_range[0]:g} {radius_range[1]:g}")
    if box_auto and box_px is not None:
        raise UsageFailure("--box-auto: puts the walls along the disks' bounding box; give it or --box, not both")
    if box_tilt and box_px is None:
        raise UsageFailure("--box-tilt: turns the walls of --box; give --box too (--box-auto finds its own tilt)")
    walls = "auto" if box_auto else box_px
    segments = [list(w) for w in walls_px] or None
    if segments is not None:
        try:
            wall_segments(segments)
        except InputError as exc:
            raise UsageFailure(f"--wall: {exc}") from None
    leak = _parse_leak(leak_text)
    if method != "fit" and leak != "auto":
        raise UsageFailure("--polariscope-leak: only the full-field fit models the polariscope; add --method fit")
    blur_px = blur_sigma(blur_text)
    if blur_px != 0 and method != "fit":
        raise UsageFailure("--blur-px: only the full-field fit models the camera's blur; add --method fit")
    settings = dict(disk_channel=disk_channel, fringe_channel=fringe_channel, radius_range=radius_range, pnd=pnd,
                    field=field, px_per_m=px_per_m, disk_diameter=disk_diameter, walls=walls, box_tilt=box_tilt,
                    segments=segments, contact_gap=contact_gap, method=method,
                    fringe_constant=record.fringe_constant_N_per_m, thickness=record.thickness_m,
                    applied_load=applied_load, blur_px=blur_px)
    selection = frame_selection(frames_text)
    frame_rate, frame_rate_source = _frame_rate(image_path, frame_rate)
    frames = _Frames(image_path, selection)
    forces_by = f"{'ROI' if method == 'roi' else 'full-field fit'} forces"

    def tell(report):
        if quiet:
            return
        index, label = report["frame"], report["label"]
        poor = f", {report['poor_fits']} from poor fits (see fit_note)" if report["poor_fits"] else ""
        click.echo(f"frame {index} ({label}): {report['disks']} disks, {report['forces']} forces{poor}, "
                   f"{report['unreadable']} unreadable, {report['unloaded']} unloaded", err=True)
        if report.get("box_tilt_deg"):
            click.echo(f"frame {index} ({label}): walls along the disks' bounding box, turned by "
                       f"{report['box_tilt_deg']:+.2f} deg to line up its outermost disks", err=True)
        if report.get("g2_pressure_rank_correlation") is not None:
            click.echo(f"frame {index} ({label}): the disks' G^2 ranks them as their pressures do with a Spearman "
                       f"correlation of {report['g2_pressure_rank_correlation']:.2f} (disks.csv: g2, pressure_Pa)",
                       err=True)
        if blur_px == "auto" and "blur_px" in report:
            click.echo(f"frame {index} ({label}): camera blur {report['blur_px']:.2f} px, "
                       f"{report['blur_px_source']}", err=True)
        if method == "fit" and report.get("polariscope_leak") is not None:
            k1, k2 = report["polariscope_leak"]
            click.echo(f"frame {index} ({label}): polariscope leak k1 {k1:+.3f}, k2 {k2:+.3f} "
                       f"({report['polariscope_leak_source']})", err=True)

    # Only each frame's tables and report are kept, the first frame's channel for its pictures, and
    # with --overlays all each frame's pictures as they are drawn: a sequence of thousands of frames
    # is read one frame at a time (before, every frame and its fringe channel stayed in memory:
    # 3.6 MB a PeGS frame, so 18 GB for 5,000).
    done, failures, first, drawn = {}, [], {}, {}

    def keep(index, label, outcome):
        disks, contacts, report, fringe_image, messages = outcome
        for message in messages:
            click.echo(f"warning: {message}", err=True)
        done[index] = (disks, contacts, report)
        if not first or index <= first["index"]:
            first.update(index=index, image=fringe_image)
        if overlays == "all":
            drawn[index] = _frame_pictures(index, label, fringe_image, disks, contacts, report, forces_by=forces_by,
                                           box_auto=box_auto, box_px=box_px, box_tilt=box_tilt, segments=segments,
                                           method=method, field=field, record=record, blur_px=blur_px)
        tell(report)

    def failed(index, label, exc, verb):
        failures.append({"frame": index, "label": label, "error": str(exc)})
        click.echo(f"frame {index} ({label}): {verb}: {exc}", err=True)

    # One frame: its disks' fits in ``jobs`` processes. A sequence: ``jobs`` frames at once, each
    # frame's fits in its process (the same result: each frame's analysis is its own).
    parallel_frames = jobs > 1 and not frames.single
    for index, label, outcome in _analysed(frames, settings, leak, jobs, parallel_frames):
        if isinstance(outcome, Exception):
            if frames.single and not isinstance(outcome, _Unreadable):
                raise outcome
            failed(index, label, outcome, "skipped" if isinstance(outcome, _Unreadable) else "failed")
            continue
        keep(index, label, outcome)
    if method == "fit" and leak == "auto":
        _borrow_leak(done, frames, settings, jobs, keep)
    reports = [done[i][2] for i in sorted(done)]
    all_disks = [done[i][0] for i in sorted(done)]
    all_contacts = [done[i][1] for i in sorted(done)]
    first_image = first_contacts = first_disks = first_leak = None
    if done:
        first_disks, first_contacts, first_report = done[min(done)]
        first_image = first["image"]
        # The leak the first frame's fits used, if any (an estimate too small is not applied).
        if first_report.get("polariscope_leak_applied"):
            first_leak = first_report.get("polariscope_leak")
    if not reports:
        raise UsageFailure(f"{image_path}: no frame could be analysed ({failures[0]['error'] if failures else 'none'})")
    disks = _concat(all_disks) or {c: np.array([]) for c in ("frame", "disk", "x_px", "y_px", "r_px", "x_m", "y_m", "r_m",
                                                               "g2", "cut_by_border") + STRESS_COLUMNS}
    contacts = _concat(all_contacts) or {c: np.array([]) for c in ANALYSIS_CONTACT_COLUMNS}
    disks["chain"] = _chains_by_frame(disks, contacts)
    # Each frame numbers its disks afresh: ``particle`` is the same disk in every frame.
    particle, linking = link_disks(disks)
    disks = _with_column_after(disks, "disk", "particle", particle)
    contacts["particle"], contacts["other_particle"] = particle_columns(disks, contacts, particle)
    if len(linking) > 1 and not quiet:
        click.echo(_linking_line(linking, len(np.unique(particle))), err=True)
    # Coordination, rattlers, fabric and stress of each frame's contact network (network.csv).
    # One row per analysed frame, a frame without disks too.
    network, rattler, first_network = network_rows(disks, contacts, "frame", rose="first", track="particle",
                                                   groups=sorted(int(r["frame"]) for r in reports))
    disks = _with_column_after(disks, "chain", "rattler", rattler.astype(np.int64))
    labels = {int(r["frame"]): str(r["label"]) for r in reports}
    timing = {} if frame_rate is None else {"time_s": np.asarray(network["frame"], dtype=np.float64) / frame_rate}
    network = {"frame": network["frame"],
               "label": np.array([labels.get(int(f), "") for f in network["frame"]], dtype=object),
               **timing, **{k: v for k, v in network.items() if k != "frame"}}
    if frame_rate is not None:
        for report in reports:
            report["time_s"] = report["frame"] / frame_rate
    for report in reports:
        rows = np.flatnonzero(network["frame"] == report["frame"])
        if rows.size:
            report["network"] = {k: v[rows[0]].item() if hasattr(v[rows[0]], "item") else v[rows[0]]
                                 for k, v in network.items() if k not in ("frame", "label", "time_s")}
    if len(reports) == 1 and "network" in reports[0] and not quiet:
        click.echo(f"frame {reports[0]['frame']} ({reports[0]['label']}): {network_line(reports[0]['network'])} "
                   "(network.csv)", err=True)
    elapsed = time.perf_counter() - start
    inputs = [image_path] if Path(image_path).is_file() else []
    summary = plio.provenance(
        "photolattice analyze",
        {"image": str(image_path), "material": record.name, "fringe_constant_N_per_m": record.fringe_constant_N_per_m,
         "thickness_m": record.thickness_m, "pnd_N_per_m": pnd, "pnd_source": pnd_source,
         "pnd_report": record.pnd_report(), "px_per_m": px_per_m, "disk_diameter_m": disk_diameter,
         "radius_range_px": list(radius_range), "field": field, "method": method, "disk_channel": disk_channel,
         "fringe_channel": fringe_channel,
         "box_px": "auto" if box_auto else (list(box_px) if box_px else None),
         "box_tilt_deg": None if box_auto else (box_tilt if box_px else None),
         "walls_px": segments,
         "contact_gap_px": contact_gap, "jobs": jobs, "polariscope_leak": leak_text, "blur_px": blur_px,
         "applied_load_N": applied_load, "frames": None if selection is None else str(selection),
         "frame_rate_hz": frame_rate, "frame_rate_source": frame_rate_source},
        inputs=inputs, timings={"total": elapsed},
        results={"frames": reports, "failed_frames": failures, "particle_linking": linking},
    )
    outputs = plio.OutputSet()
    outputs.add(out_dir / "disks.csv", plio.encode_csv(disks).encode())
    outputs.add(out_dir / "contacts.csv", plio.encode_csv(contacts, TRACKED_CONTACT_COLUMNS).encode())
    outputs.add(out_dir / "network.csv", plio.encode_csv(network).encode())
    first_box = reports[0].get("box_px") if box_auto else box_px
    first_tilt = reports[0].get("box_tilt_deg", 0.0) if box_auto else box_tilt
    outputs.add(out_dir / "overlay.png", _overlay_png(first_image, first_contacts, f"{Path(image_path).name}: {forces_by}",
                                                      box_px=first_box, box_tilt_deg=first_tilt, walls_px=segments,
                                                      disks=first_disks))
    if overlays == "all" and not frames.single:
        for index in sorted(drawn):
            for relative, png in drawn[index]:
                outputs.add(out_dir / relative, png)
    if method == "fit" and len(first_disks["disk"]):
        outputs.add(out_dir / "fit.png", _refit_png(first_image, first_disks, first_contacts, field=field,
                                                    thickness=record.thickness_m,
                                                    fringe_constant=record.fringe_constant_N_per_m, leak=first_leak,
                                                    blur_px=_used_blur(first_report, blur_px)))
    outputs.add(out_dir / "forces.png", _statistics_png(disks, contacts, Path(image_path).name, len(reports)))
    if first_network is not None and (len(first_network["directions_deg"]) or len(reports) > 1):
        which = Path(image_path).name if len(reports) == 1 else f"frame {int(network['frame'][0])}"
        outputs.add(out_dir / "network.png", network_png(network, first_network, which=which,
                                                         name=Path(image_path).name, y_down=True, x="frame"))
    if len(reports) > 1:
        from photolattice.plot import plot_sequence

        outputs.add(out_dir / "sequence.png", figure_png(
            lambda axes: plot_sequence(disks, contacts, axes=axes, title=f"{Path(image_path).name}: forces by frame"),
            figsize=(12, 4.5), ncols=2))
    outputs.add(out_dir / "summary.json", plio.encode_json(summary))
    outputs.commit()
    line = f"wrote {out_dir}: {len(reports)} frame(s), {int(sum(r['forces'] for r in reports))} forces in {elapsed:.2f} s"
    if applied_load is not None and reports[0].get("top_wall_force_N") is not None:
        line += f"; top wall {reports[0]['top_wall_force_N']:.4g} N vs applied {applied_load:.4g} N"
    click.echo(line)
