"""Benchmark: the whole frame analysis (disks, contacts, ROI forces) on held-out synthetic frames.

Issue "Measure contact forces": a 1000 x 1000 frame with 30 disks analysed in < 2 s, and
the ROI-method targets at r = 150 px (a force for >= 70 % of loaded contacts, median
relative magnitude error <= 8 %, median direction error <= 5 degrees). Run from the
repository root:  python bench/bench_analyze.py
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

from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_scene, scene_from_dict, synthetic_scene  # noqa: E402

PSM1 = load_material("psm1")
WALLS = ("top", "bottom", "left", "right")


def frame(n, radius, seed, force=60.0):
    spec = synthetic_scene(n, radius, mean_force_N=force, rng=seed)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=seed)
    return spec, image


def score(spec, contacts):
    pairs = [c for c in spec["contacts"] if c["other"] not in WALLS]
    xy = np.array([[c["x_px"], c["y_px"]] for c in pairs])
    force = np.array([[c["fx_N"], c["fy_N"]] for c in pairs])
    magnitude = np.hypot(*force.T)
    loaded = magnitude > 0.02 * magnitude.max()
    found = np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)
    dist, index = cKDTree(found).query(xy)
    back, _ = cKDTree(xy).query(found)
    read = loaded & (contacts["method"][index].astype(str) == "roi")
    est = np.column_stack([contacts["fx_N"][index], contacts["fy_N"][index]]).astype(float)[read]
    true = force[read]
    rel = np.hypot(*est.T) / np.hypot(*true.T) - 1
    ang = np.degrees(np.arccos(np.clip(np.sum(est * true, axis=1) / (np.hypot(*est.T) * np.hypot(*true.T)), -1, 1)))
    return dict(loaded=int(loaded.sum()), recall=float(np.mean(dist[loaded] < 3)), invented=int(np.sum(back >= 3)),
                read=float(read.sum() / loaded.sum()), mag=float(np.median(np.abs(rel))),
                bias=float(np.median(rel)), ang=float(np.median(ang)))


def main():
    print("speed: 30 disks, r = 70 px (~970 x 970 px)")
    for seed in (3, 4, 5, 6, 7):
        spec, image = frame(30, 70.0, seed)
        start = time.perf_counter()
        _, contacts = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"])
        elapsed = time.perf_counter() - start
        s = score(spec, contacts)
        print(f"  seed {seed}: {image.shape[1]}x{image.shape[0]} {elapsed:.2f} s; contacts recall {s['recall']:.3f}, "
              f"invented {s['invented']}; forces read {s['read']:.2f}, median |dP/P| {s['mag']:.3f}, "
              f"median direction error {s['ang']:.2f} deg")
    print("ROI targets: 12 disks, r = 150 px (small) and 210 px (large)")
    rows = []
    for seed in (11, 12, 13, 14, 15):
        spec, image = frame(12, 150.0, seed)
        _, contacts = analyze_frame(image, image, radius_range=(130, 220), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"])
        s = score(spec, contacts)
        rows.append(s)
        print(f"  seed {seed}: loaded {s['loaded']}, recall {s['recall']:.3f}, invented {s['invented']}, read {s['read']:.2f}, "
              f"median |dP/P| {s['mag']:.3f} (signed {s['bias']:+.3f}), median direction error {s['ang']:.2f} deg")
    print(f"  all: read {np.mean([r['read'] for r in rows]):.2f}, median |dP/P| {np.median([r['mag'] for r in rows]):.3f}, "
          f"median direction error {np.median([r['ang'] for r in rows]):.2f} deg")


if __name__ == "__main__":
    main()
