"""Full-field fit on the real PeGS Step09 frames (issue "Full-field force inversion", real-frame targets).

Target: the two sides of each disk-disk contact, fitted independently (the per-disk fits,
before Newton's third law joins them: ``fx_raw_N``, ``fy_raw_N``), agree within a median of
15 %. Agreement of a pair: ``|F_a + F_b| / (0.5 (|F_a| + |F_b|))`` (0 when the two sides are
equal and opposite). Also printed: every disk's balance (by construction) and the
per-disk re-rendered residual, the agreement over the pairs whose mean force is at least
5 %, 50 % and 100 % of the frame's mean pair force, and the disagreement's two parts: the
magnitudes' relative difference and the angle between the two lines of action. Each median
comes with its bootstrap 68 % interval over the frame's pairs, and a last row pools the frames'
pairs. The four frames are one packing under a loading sequence, so their pairs are largely the
same contacts at four loads: the pooled interval is narrower than four independent frames' would
be. Dark field, fringes in the green channel, disks in the red; PSM-1 constants assumed; walls
at the disks' bounding box, turned to the camera's tilt. Needs ../shared/data. Run from the
repository root:

    python bench/real_fit_pegs.py               # the four Step09 frames
    python bench/real_fit_pegs.py --pegs-copy   # and the PeGS repository's copy of Step09-0001
    python bench/real_fit_pegs.py --large       # the large frame (no target)
    python bench/real_fit_pegs.py --blur-px auto  # the camera's blur measured from the disks' edges

The large PeGS2 frame (186 disks, r ~ 117-148 px, fringes and disks both in the red channel,
dark field, seen obliquely) has no target of its own. Its hopper's two sides are given as
walls (LARGE_WALLS_PX); the block at the outlet is not, so the few disks on it are fitted
without that contact. The pairs between disks are what its row measures.
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import io as plio  # noqa: E402
from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "real" / "pegs2"
#: The large disks: r = 7.7 mm spans 74 px (data README).
PX_PER_M = 74 / 0.0077


def fit_frame(frame, *, material="psm1", gap_px=None, leak="auto", info=None, blur_px=0.0):
    """Disks and contacts of one frame by the full-field fit (walls at the disks' bounding box)."""
    record = load_material(material)
    red, green = frame[..., 0], frame[..., 1]
    return analyze_frame(red, green, radius_range=(40, 85), pnd_N_per_m=record.pnd_N_per_m, field="dark",
                         px_per_m=PX_PER_M, gap_px=gap_px, box_px="auto", method="fit",
                         fringe_constant_N_per_m=record.fringe_constant_N_per_m, thickness_m=record.thickness_m,
                         leak=leak, info=info, blur_px=blur_px)


#: The large frame's disks: r ~ 117-148 px by the reference circles. Its scale is not given
#: (the data README); r = 7.7 mm at the median 124 px is assumed, which scales every force
#: alike and leaves the two-sided agreement as it is.
LARGE_RADIUS_RANGE = (105, 160)
LARGE_PX_PER_M = 124 / 0.0077
#: The hopper's two sides on the large frame, px: the inner edges of the walls' bands (the
#: edge nearer the disks of each pair of parallel lines that cv2.HoughLinesP finds in the red
#: channel's Canny edges at a quarter of the size), each extended by a quarter of its length
#: both ways. Traced 2026-12-23.
LARGE_WALLS_PX = [(-194.0, 1418.0, 2602.0, 3806.0), (3245.0, 3735.0, 5639.0, 1029.0)]


def fit_large_frame(frame, *, material="psm1", gap_px=None, leak="auto", info=None, blur_px=0.0):
    """Disks and contacts of the large frame by the full-field fit (red channel for both)."""
    record = load_material(material)
    red = frame[..., 0]
    return analyze_frame(red, red, radius_range=LARGE_RADIUS_RANGE, pnd_N_per_m=record.pnd_N_per_m,
                         field="dark", px_per_m=LARGE_PX_PER_M, gap_px=gap_px, walls_px=LARGE_WALLS_PX,
                         method="fit", fringe_constant_N_per_m=record.fringe_constant_N_per_m,
                         thickness_m=record.thickness_m, leak=leak, info=info, blur_px=blur_px)


def two_sided_agreement(contacts, *, with_magnitude=False, with_parts=False, methods=("fit",)):
    """Per disk-disk pair fitted on both sides: |F_a + F_b| / mean(|F_a|, |F_b|).

    A side counts as fitted when its row's ``method`` is one of ``methods``: by default
    ``fit`` only, not ``fit-poor`` (a fit whose fringes miss the image, see the pipeline).

    With ``with_magnitude`` also each pair's mean(|F_a|, |F_b|), N. With ``with_parts`` also
    the two parts of the disagreement: the magnitudes' ``||F_a| - |F_b|| / mean`` and the
    angle between the two lines of action (deg, between F_a and -F_b).
    """
    disk = np.asarray(contacts["disk"]).astype(str)
    other = np.asarray(contacts["other"]).astype(str)
    raw = np.column_stack([np.asarray(contacts["fx_raw_N"], float), np.asarray(contacts["fy_raw_N"], float)])
    method = np.asarray(contacts["method"]).astype(str)
    row = {(d, o): k for k, (d, o) in enumerate(zip(disk, other))}
    values, magnitudes, magnitude_parts, angles = [], [], [], []
    for k, (d, o) in enumerate(zip(disk, other)):
        mate = row.get((o, d))
        if mate is None or mate < k or method[k] not in methods or method[mate] not in methods:
            continue
        a, b = raw[k], raw[mate]
        mean = 0.5 * (np.hypot(*a) + np.hypot(*b))
        if mean > 0 and np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
            values.append(float(np.hypot(*(a + b)) / mean))
            magnitudes.append(float(mean))
            magnitude_parts.append(float(abs(np.hypot(*a) - np.hypot(*b)) / mean))
            cos = -float(a @ b) / max(float(np.hypot(*a) * np.hypot(*b)), 1e-300)
            angles.append(float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))
    out = (np.array(values),)
    if with_magnitude:
        out += (np.array(magnitudes),)
    if with_parts:
        out += (np.array(magnitude_parts), np.array(angles))
    return out if len(out) > 1 else out[0]


def balance(disks, contacts):
    """Largest per-disk |sum F_raw| / sum |F_raw| over the fitted disks."""
    disk = np.asarray(contacts["disk"])
    raw = np.column_stack([np.asarray(contacts["fx_raw_N"], float), np.asarray(contacts["fy_raw_N"], float)])
    worst = 0.0
    for d in np.unique(disk):
        f = raw[disk == d]
        if np.all(np.isfinite(f)) and np.hypot(*f.T).sum() > 0:
            worst = max(worst, float(np.hypot(*f.sum(axis=0)) / np.hypot(*f.T).sum()))
    return worst


#: Bootstrap resamples of a frame's pairs for the interval of its median (a fixed seed).
BOOTSTRAP = 4000


def median_interval(values, *, seed=0):
    """The median of ``values`` and its bootstrap 68 % interval (16th-84th percentile of the
    medians of BOOTSTRAP resamples): with about 45 pairs a frame, a median moves by a few
    hundredths when a handful of pairs do."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return None, None
    medians = np.median(np.random.default_rng(seed).choice(values, (BOOTSTRAP, len(values))), axis=1)
    low, high = np.percentile(medians, [16, 84])
    return round(float(np.median(values)), 3), [round(float(low), 3), round(float(high), 3)]


def main():
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gap-px", type=float, default=None,
                        help="contact gap tolerance, px (default: the analysis's own, from the rim offset)")
    parser.add_argument("--large", action="store_true",
                        help="the large frame (large_188disks.jpg) instead of the four Step09 frames")
    parser.add_argument("--no-leak", action="store_true",
                        help="take the polariscope as ideal (the analysis before session 31) instead of "
                             "estimating its leak per frame")
    parser.add_argument("--pegs-copy", action="store_true",
                        help="also the PeGS repository's own copy of Step09-0001 (../shared/data/real/pegs/: "
                             "the same frame, cropped and encoded anew), outside the pooled figure")
    parser.add_argument("--blur-px", default="0", metavar="SIGMA|auto",
                        help="the camera's blur given to the fits, px, or 'auto': measured from each frame's "
                             "disk edges (default 0: ideal pixels)")
    args = parser.parse_args()
    blur_px = args.blur_px if args.blur_px == "auto" else float(args.blur_px)
    rows = []
    names = ["large_188disks.jpg"] if args.large else [f"Step09-000{k}.jpg" for k in (1, 2, 3, 4)]
    paths = [DATA / name for name in names]
    if args.pegs_copy and not args.large:
        paths.append(DATA.parent / "pegs" / "Step09-0001.jpg")
    pooled = []
    for path in paths:
        if not path.exists():
            sys.exit(f"no frame at {path}: this benchmark needs ../shared/data")
        frame = plio.read_image(path)
        start = time.perf_counter()
        fit = fit_large_frame if args.large else fit_frame
        info = {}
        disks, contacts = fit(frame, gap_px=args.gap_px, leak=None if args.no_leak else "auto", info=info,
                              blur_px=blur_px)
        elapsed = time.perf_counter() - start
        agreement, magnitude, magnitude_part, angle = two_sided_agreement(contacts, with_magnitude=True,
                                                                           with_parts=True)
        if path.parent == DATA:
            pooled.append(agreement)
        with_poor = two_sided_agreement(contacts, methods=("fit", "fit-poor"))
        # The same agreement over the stronger pairs: the synthetic targets count contacts
        # carrying >= 5 % of the frame's mean force; the real-frame target counts every pair.
        by_strength = {}
        if len(agreement):
            for fraction in (0.05, 0.5, 1.0):
                strong = magnitude >= fraction * float(np.mean(magnitude))
                by_strength[f"pairs_above_{fraction:g}_mean"] = int(strong.sum())
                by_strength[f"median_above_{fraction:g}_mean"] = round(float(np.median(agreement[strong])), 3)
        residual = np.asarray(contacts["residual"], float)
        per_disk = {int(d): float(residual[np.asarray(contacts["disk"]) == d][0]) for d in np.unique(contacts["disk"])}
        finite = np.array([v for v in per_disk.values() if np.isfinite(v)])
        row = {"frame": path.name, "gap_px": args.gap_px, "seconds": round(elapsed, 1),
               "disks": int(len(disks["disk"])), "contact_rows": int(len(contacts["disk"])),
               "pairs_fitted_both_sides": int(len(agreement)),
               **dict(zip(("median_two_sided", "median_two_sided_68pct"), median_interval(agreement))),
               "p75_two_sided": round(float(np.percentile(agreement, 75)), 3) if len(agreement) else None,
               # With the sides of poor fits (method fit-poor) counted as fitted too.
               "pairs_with_poor_sides": int(len(with_poor)),
               "median_two_sided_with_poor": round(float(np.median(with_poor)), 3) if len(with_poor) else None,
               # The two parts of the disagreement, each as a median over the same pairs.
               "median_magnitude_difference": round(float(np.median(magnitude_part)), 3) if len(agreement) else None,
               "median_line_of_action_deg": round(float(np.median(angle)), 2) if len(agreement) else None,
               **by_strength,
               "worst_disk_balance": balance(disks, contacts),
               "median_disk_residual": round(float(np.median(finite)), 3) if len(finite) else None,
               "max_disk_residual": round(float(np.max(finite)), 3) if len(finite) else None,
               "polariscope_leak": ([round(v, 4) for v in info["polariscope_leak"]]
                                    if info.get("polariscope_leak") is not None else None),
               "polariscope_leak_source": info.get("polariscope_leak_source"),
               "blur_px": info.get("blur_px"), "blur_px_source": info.get("blur_px_source")}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if len(pooled) > 1:
        every = np.concatenate(pooled)
        median, interval = median_interval(every)
        print(json.dumps({"frames": len(pooled), "pairs": int(len(every)), "median_two_sided": median,
                          "median_two_sided_68pct": interval}), flush=True)


if __name__ == "__main__":
    main()
