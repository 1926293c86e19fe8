"""Disk detection on the real frames of ../shared/data (issue "Measure contact forces", item 8).

The reference centres are other tools' detections, not truth (../shared/data/README.md).
Where ours and the reference differ, the image decides: a circle's edge contrast (mean over
3 px inside the rim minus 3 px outside, best radius within 4 px) with its standard error.
Printed per frame: disks found, reference disks within 2 px (PeGS2 Step09) or 5 px (the large
frame), and among those further off, how many fit the image at least as well as the
reference circle (within two standard errors). The validation suite
(tests/validation/test_real_disks.py) uses the same judge. Needs ../shared/data. Run from
the repository root:

    python bench/real_detect.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from photolattice import io as plio  # noqa: E402
from photolattice.analysis import detect_disks  # noqa: E402

SHARED_REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"


def edge_contrast(gray, x, y, r0, half_range=4.0):
    """Best (over radii within ``half_range`` of r0) mean inside minus outside a 3 px band on
    each side of the circle at (x, y), and the standard error of that difference from the
    pixels' scatter: how well a circle sits on an edge of the image, with no reference."""
    gray = np.asarray(gray, dtype=float)
    if gray.ndim == 3:
        gray = gray.mean(axis=2)
    reach = int(r0 + half_range + 6)
    y0, x0 = max(int(y) - reach, 0), max(int(x) - reach, 0)
    window = gray[y0:int(y) + reach, x0:int(x) + reach]
    yy, xx = np.mgrid[y0:y0 + window.shape[0], x0:x0 + window.shape[1]]
    d = np.hypot(xx - x, yy - y)
    best = (-np.inf, 0.0)
    for r in np.arange(r0 - half_range, r0 + half_range + 1e-9, 0.25):
        inner, outer = window[(d > r - 4) & (d < r - 1)], window[(d > r + 1) & (d < r + 4)]
        value = inner.mean() - outer.mean()
        if value > best[0]:
            best = (value, np.sqrt(inner.var() / inner.size + outer.var() / outer.size))
    return best


def at_least_as_good(gray, ours, ours_r, theirs, theirs_r):
    """Our circle's edge contrast is not below the reference's by more than twice the
    standard error of the difference."""
    mine, mine_se = edge_contrast(gray, *ours, ours_r)
    other, other_se = edge_contrast(gray, *theirs, theirs_r)
    return mine >= other - 2 * np.hypot(mine_se, other_se), (round(mine, 1), round(other, 1))


#: Two of the 188 reference circles overlap their neighbours by up to 169 and 191 px (r 117 and
#: 148 px, near the obstacle): detections of nothing. Judged by overlap, not by hand.
REFERENCE_OVERLAP_LIMIT = 0.5


def genuine_circles(reference):
    """Mask of the reference circles left when those overlapping others by more than
    REFERENCE_OVERLAP_LIMIT of their radius are dropped, worst (largest total overlap) first,
    so that a real disk overlapped by a spurious circle is kept."""
    gap = np.hypot(*(reference[:, None, :2] - reference[None, :, :2]).transpose(2, 0, 1))
    excess = reference[:, None, 2] + reference[None, :, 2] - gap - REFERENCE_OVERLAP_LIMIT * reference[:, None, 2]
    np.fill_diagonal(excess, 0.0)
    excess = np.maximum(excess, 0.0)
    keep = np.ones(len(reference), dtype=bool)
    while True:
        total = (excess * keep[None, :]).sum(axis=1) * keep
        if total.max() <= 0:
            return keep
        keep[np.argmax(total)] = False


def judge(red, found, reference, near):
    """Distances of the reference disks to ours, and for those at least ``near`` px (and
    under 30) off, whether ours fits the image at least as well."""
    xy = np.column_stack([found["x_px"], found["y_px"]])
    dist, idx = cKDTree(xy).query(reference[:, :2])
    verdicts = [at_least_as_good(red, xy[idx[j]], found["r_px"][idx[j]], reference[j, :2], reference[j, 2])[0]
                for j in np.flatnonzero((dist >= near) & (dist < 30))]
    return dist, int(np.sum(verdicts)), int(len(verdicts) - np.sum(verdicts))


def detect_and_judge(name, radius_range, near, genuine_only=False):
    """Read a frame and its reference (1-based MATLAB centres), detect in the red channel, judge."""
    frame = plio.read_image(SHARED_REAL / "pegs2" / f"{name}.jpg")
    reference = np.loadtxt(SHARED_REAL / "pegs2" / f"{name}_centers.txt", delimiter=",")
    reference[:, :2] -= 1.0
    if genuine_only:
        reference = reference[genuine_circles(reference)]
    start = time.perf_counter()
    found = detect_disks(frame[..., 0], radius_range)
    elapsed = time.perf_counter() - start
    return (found, reference, elapsed) + judge(frame[..., 0], found, reference, near)


def main():
    if not SHARED_REAL.is_dir():
        sys.exit(f"no real frames at {SHARED_REAL}")
    for k in (1, 2, 3, 4):
        found, reference, elapsed, dist, ours_ok, theirs_better = detect_and_judge(f"Step09-000{k}", (40, 85), 2.0)
        print(f"PeGS2 Step09-000{k}: {len(found['disk'])} found of {len(reference)}, {np.sum(dist < 2)} within "
              f"2 px (median {np.median(dist):.2f}, max {dist.max():.2f}); >= 2 px off: ours at least as good "
              f"{ours_ok}, reference better {theirs_better}; {elapsed:.2f} s")
    found, genuine, elapsed, dist, ours_ok, theirs_better = detect_and_judge("large_188disks", (105, 160), 5.0,
                                                                             genuine_only=True)
    print(f"PeGS2 large frame: {len(found['disk'])} found, {len(genuine)} genuine reference disks of 188: "
          f"{np.sum(dist < 5)} within 5 px (median {np.median(dist):.2f}), {np.sum(dist < 30)} within 30 px; "
          f"5-30 px off: ours at least as good {ours_ok}, reference better {theirs_better}; {elapsed:.1f} s")


if __name__ == "__main__":
    main()
