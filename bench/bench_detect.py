"""Benchmark: disk detection on held-out style synthetic frames.

Part of the analysis issue's speed target (a 1000 x 1000 frame with 30 disks
analysed in < 2 s); today only the detection stage exists. Run from the
repository root:  python bench/bench_detect.py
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

from photolattice.analysis import detect_disks  # noqa: E402
from photolattice.render import render_scene, scene_from_dict, synthetic_scene  # noqa: E402


def main(seeds=(3, 4, 5, 6, 7)):
    rows = []
    for seed in seeds:
        scene = scene_from_dict(synthetic_scene(30, 70.0, mean_force_N=60.0, rng=seed))
        image = render_scene(scene, bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02, vignetting=0.3, rng=seed)
        start = time.perf_counter()
        found = detect_disks(image, (60, 105))
        elapsed = time.perf_counter() - start
        truth = np.column_stack([scene.disks["x_px"], scene.disks["y_px"]])
        dist, idx = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(truth)
        hit = dist < 2
        recall = hit.mean()
        precision = len(set(idx[hit])) / max(len(found["disk"]), 1)
        r_err = np.abs(found["r_px"][idx[hit]] - scene.disks["r_px"][hit])
        rows.append((image.shape, elapsed, recall, precision, np.median(dist[hit]), np.median(r_err)))
        print(f"seed {seed}: {image.shape[1]}x{image.shape[0]}, 30 disks: {elapsed:.2f} s, recall {recall:.3f}, "
              f"precision {precision:.3f}, median centre error {np.median(dist[hit]):.3f} px, "
              f"median radius error {np.median(r_err):.3f} px")
    arr = np.array([r[1:] for r in rows])
    print(f"all: median time {np.median(arr[:, 0]):.2f} s, recall {arr[:, 1].mean():.3f}, "
          f"precision {arr[:, 2].mean():.3f}, centre {np.median(arr[:, 3]):.3f} px, radius {np.median(arr[:, 4]):.3f} px")


if __name__ == "__main__":
    main()
