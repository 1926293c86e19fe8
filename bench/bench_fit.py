"""Benchmark: the full-field fit on held-out synthetic frames (issue "Full-field force inversion").

Targets (small-disk radius 70 px): a force for >= 90 % of loaded contacts; median relative
magnitude error <= 2 %, 90th percentile <= 5 %; median direction error <= 2 deg (contacts
carrying >= 5 % of the frame's mean force); <= 50 ms per disk per core. Frames as in the
analysis issue: 20 bidisperse jammed disks (r = 70 / 98 px), mean force 60 N, PSM-1, light
field, 16-bit, dark rims 3 px, blur 0.8 px, noise 2 %, vignetting 0.3; walls given as the
scene's box. Timed: the whole ``analyze_frame(..., method="fit")`` (detection, contacts,
ROI start, fits, reconciliation), one process, best of --repeat runs; and the fit stage alone,
as that time less the same analysis with ``method="roi"``. Run from the repository root:

    python bench/bench_fit.py                  # seeds 17-26, each timed best of 3
    python bench/bench_fit.py --seeds 17 18
    python bench/bench_fit.py --rotate 25      # each scene turned by 25 deg: inclined walls (--wall)
    python bench/bench_fit.py --rotate 0.5 --box-auto
                                               # a camera 0.5 deg askew, the walls found (--box-auto)
    python bench/bench_fit.py --leak -0.2 0.15 # rendered through a polariscope with that leak
    python bench/bench_fit.py --no-leak        # analysed as an ideal polariscope (no leak estimate)
    python bench/bench_fit.py --mean-force 5 --leak -0.2 0.15 --given-leak -0.2 0.15
                                               # weak frames (below one fringe), the leak given
    python bench/bench_fit.py --mean-force 480 --supersample 4 --blur-px 0.8
                                               # 8 x the load, pixels that integrate, the blur given
    python bench/bench_fit.py --mean-force 480 --blur-px auto
                                               # the blur measured from each frame's disk edges
    python bench/bench_fit.py --field dark     # dark-field fringes, the disks from a light-field
                                               # render of the same scene (a two-colour set-up's
                                               # disk channel, as on the PeGS frames)
    python bench/bench_fit.py --field dark --black-level 0.05
                                               # the same with a camera's dark offset under the
                                               # noise, which is then not cut at 0

Each frame's polariscope leak is estimated and, when not negligible, applied (the pipeline's
``leak="auto"``); the line ends with what was estimated.
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine_line  # noqa: E402
from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_scene, rotated_scene, scene_from_dict, synthetic_scene  # noqa: E402

PSM1 = load_material("psm1")


def frame_errors(spec, contacts):
    """Against a synthetic scene's truth: the share of loaded contacts (>= 5 % of the mean force)
    with a fitted force, and their relative magnitude and direction errors (deg)."""
    xy = np.array([[c["x_px"], c["y_px"]] for c in spec["contacts"]])
    force = np.array([[c["fx_N"], c["fy_N"]] for c in spec["contacts"]])
    magnitude = np.hypot(*force.T)
    loaded = magnitude >= 0.05 * magnitude.mean()
    found = np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)
    dist, index = cKDTree(found).query(xy)
    fitted = loaded & (dist < 3.0) & (contacts["method"][index].astype(str) == "fit")
    est = np.column_stack([contacts["fx_N"][index], contacts["fy_N"][index]]).astype(float)[fitted]
    true = force[fitted]
    rel = np.abs(np.hypot(*est.T) / np.hypot(*true.T) - 1)
    # Lines of action (the two sides of a contact share its point, so the sign is the row's side).
    with np.errstate(invalid="ignore", divide="ignore"):
        cosang = np.abs(np.sum(est * true, axis=1)) / (np.hypot(*est.T) * np.hypot(*true.T))
    angle = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    return fitted[loaded].mean(), rel, angle


def synthetic_frame(seed, n_disks=20, rotate_deg=None, leak=None, mean_force_N=60.0, supersample=1):
    """The held-out synthetic scene of ``seed`` and its rendered frame; with ``rotate_deg``,
    the scene turned by that angle and its walls as segments (``spec["walls_px"]``); with
    ``leak``, rendered through a polariscope with that first-order leak (render_packing);
    with ``supersample`` s, each pixel the mean of s x s samples (a camera's pixels integrate
    the light over their area; at 1 the intensity at the pixel's centre, which aliases where
    a fringe is narrower than two pixels: at 8 x the load, next to the strongest contacts)."""
    spec = synthetic_scene(n_disks, 70.0, mean_force_N=mean_force_N, rng=seed)
    if rotate_deg is not None:
        spec, walls = rotated_scene(spec, rotate_deg)
        spec["walls_px"] = walls          # the scene reader ignores keys it does not know
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=seed, leak=leak, supersample=supersample)
    return spec, image


def dark_field_frame(seed, n_disks=20, mean_force_N=60.0, black_level=0.0):
    """The held-out scene of ``seed`` rendered in dark field, and in light field for its disks:
    (spec, disk image, fringe image). Dark-field disks are as dark as the background where they
    carry no load, so a two-colour set-up shows them in another channel (PeGS: red). With
    ``black_level`` the fringes have a camera's dark offset under their noise, which is then not
    cut at 0 (render_packing)."""
    spec, disks_image = synthetic_frame(seed, n_disks, mean_force_N=mean_force_N)
    spec = dict(spec, field="dark")
    fringes = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                           vignetting=0.3, rng=seed, black_level=black_level)
    return spec, disks_image, fringes


def fit_frame(spec, image, method="fit", info=None, leak="auto", box_auto=False, blur_px=0.0, disk_image=None):
    """``analyze_frame(..., method=method)`` on a synthetic frame, walls at the scene's box
    (or its turned walls, ``spec["walls_px"]``), or found from the disks (``box_auto``:
    ``box_px="auto"``, the box turned to the packing's tilt); the disks from ``disk_image`` where
    given (dark field), else from the frame."""
    height, width = spec["shape"]
    walls = dict(walls_px=spec["walls_px"]) if "walls_px" in spec else dict(
        box_px=(12.0, width - 12.0, 12.0, height - 12.0))
    if box_auto:
        walls = dict(box_px="auto")
    return analyze_frame(image if disk_image is None else disk_image, image, radius_range=(60, 105),
                         pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, field=spec.get("field", "light"),
                         px_per_m=spec["px_per_m"], method=method, fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                         thickness_m=PSM1.thickness_m, info=info, leak=leak, blur_px=blur_px, **walls)


def run(seed, n_disks=20, repeat=1, rotate_deg=None, leak=None, analysis_leak="auto", mean_force_N=60.0,
        box_auto=False, blur_px=0.0, supersample=1, field="light", black_level=0.0):
    """Errors and time of one frame; the time is the best of ``repeat`` identical analyses
    (the machine's timing scatters by +-30 % from run to run; the result does not change)."""
    disk_image = None
    if field == "dark":
        spec, disk_image, image = dark_field_frame(seed, n_disks, mean_force_N, black_level)
    else:
        spec, image = synthetic_frame(seed, n_disks, rotate_deg, leak, mean_force_N, supersample)
    elapsed = roi_elapsed = np.inf
    for _ in range(max(int(repeat), 1)):
        start = time.perf_counter()
        info = {}
        disks, contacts = fit_frame(spec, image, info=info, leak=analysis_leak, box_auto=box_auto, blur_px=blur_px,
                                    disk_image=disk_image)
        elapsed = min(elapsed, time.perf_counter() - start)
        # The same analysis up to the fit's start (detection, contacts, ROI readings): the
        # difference is the fit stage, the part that pepe and PeGS time per particle.
        start = time.perf_counter()
        fit_frame(spec, image, method="roi", box_auto=box_auto, disk_image=disk_image)
        roi_elapsed = min(roi_elapsed, time.perf_counter() - start)
    share, rel, angle = frame_errors(spec, contacts)
    n = max(len(disks["disk"]), 1)
    return dict(seed=seed, disks=len(disks["disk"]), share=share, median=np.median(rel),
                p90=np.percentile(rel, 90), angle=np.nanmedian(angle), seconds=elapsed,
                per_disk=elapsed / n, fit_per_disk=max(elapsed - roi_elapsed, 0.0) / n,
                leak=info.get("polariscope_leak"), leak_source=info.get("polariscope_leak_source"),
                blur=info.get("blur_px"),
                box_tilt_deg=info.get("box_tilt_deg"))


def _leak_text(row):
    if row["leak"] is None:
        return f"none ({row['leak_source']})"
    return f"{row['leak'][0]:+.4f} {row['leak'][1]:+.4f} ({row['leak_source']})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(17, 27)))
    parser.add_argument("--repeat", type=int, default=3, help="time each frame this many times, keep the best")
    parser.add_argument("--rotate", type=float, default=None, metavar="DEG",
                        help="turn each scene by DEG: its walls become inclined segments (analyze --wall)")
    parser.add_argument("--leak", type=float, nargs=2, default=None, metavar=("K1", "K2"),
                        help="render the frames through a polariscope with this first-order leak")
    parser.add_argument("--no-leak", action="store_true",
                        help="analyse with the polariscope taken as ideal (no leak estimated)")
    parser.add_argument("--given-leak", type=float, nargs=2, default=None, metavar=("K1", "K2"),
                        help="analyse with this leak given instead of estimated")
    parser.add_argument("--box-auto", action="store_true",
                        help="find the walls from the disks (box_px='auto', turned to the packing's tilt) "
                             "instead of giving the scene's")
    parser.add_argument("--blur-px", default="0", metavar="SIGMA|auto",
                        help="fit with this camera blur given (the frames are rendered with 0.8 px), or "
                             "'auto': measured from each frame's disk edges")
    parser.add_argument("--mean-force", type=float, default=60.0,
                        help="the scenes' mean contact force, N (60: orders up to several fringes; 5: below one)")
    parser.add_argument("--supersample", type=int, default=1, metavar="S",
                        help="render each pixel as the mean of S x S samples, as a camera's pixels integrate "
                             "(1: the pixel's centre, the held-out frames of the targets)")
    parser.add_argument("--field", choices=["light", "dark"], default="light",
                        help="dark: the fringes rendered in dark field, the disks detected on a light-field "
                             "render of the same scene (with --rotate, --leak and --supersample not combined)")
    parser.add_argument("--black-level", type=float, default=0.0, metavar="LEVEL",
                        help="with --field dark: a camera's dark offset under the fringes' noise, fraction of "
                             "full scale (0: none, and the noise on the dark background is cut at 0)")
    args = parser.parse_args()
    if args.black_level and args.field != "dark":
        parser.error("--black-level is for --field dark (the light field's background is at full scale)")
    if args.field == "dark" and (args.rotate is not None or args.leak is not None or args.supersample != 1):
        parser.error("--field dark is rendered upright, through an ideal polariscope, with point samples")
    print(machine_line(), flush=True)
    rows = []
    for seed in args.seeds:
        row = run(seed, repeat=args.repeat, rotate_deg=args.rotate, leak=args.leak,
                  analysis_leak=None if args.no_leak else (tuple(args.given_leak) if args.given_leak else "auto"),
                  mean_force_N=args.mean_force, box_auto=args.box_auto,
                  blur_px=args.blur_px if args.blur_px == "auto" else float(args.blur_px),
                  supersample=args.supersample, field=args.field, black_level=args.black_level)
        rows.append(row)
        print(f"seed {seed}: {row['disks']} disks, forces for {row['share']:.2f} of loaded contacts, median "
              f"{100 * row['median']:.2f} %, p90 {100 * row['p90']:.2f} %, direction {row['angle']:.2f} deg; "
              f"{row['seconds']:.2f} s ({1000 * row['per_disk']:.0f} ms per disk, of which the fit stage "
              f"{1000 * row['fit_per_disk']:.0f}); leak {_leak_text(row)}"
              + (f"; box tilt {row['box_tilt_deg']:+.2f} deg" if args.box_auto else "")
              + (f"; blur measured {row['blur']:.3f} px" if args.blur_px == "auto" else ""), flush=True)
    keys = ("share", "median", "p90", "angle", "per_disk", "fit_per_disk")
    lo = {k: min(r[k] for r in rows) for k in keys}
    hi = {k: max(r[k] for r in rows) for k in keys}
    print(f"all: share {lo['share']:.2f}-{hi['share']:.2f}, median {100 * lo['median']:.2f}-{100 * hi['median']:.2f} %, "
          f"p90 {100 * lo['p90']:.2f}-{100 * hi['p90']:.2f} %, direction {lo['angle']:.2f}-{hi['angle']:.2f} deg, "
          f"{1000 * lo['per_disk']:.0f}-{1000 * hi['per_disk']:.0f} ms per disk (the fit stage "
          f"{1000 * lo['fit_per_disk']:.0f}-{1000 * hi['fit_per_disk']:.0f})")


if __name__ == "__main__":
    main()
