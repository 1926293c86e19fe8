"""Benchmark: render a 2000 x 2000 image of 100 disks with 4 contacts each.

Target (issue "Foundation"): < 1 s on this machine (2 cores). Run from the
repository root:  python bench/bench_render.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.scenes import square_packing_scene  # noqa: E402
from photolattice.render import render_scene, scene_from_dict  # noqa: E402


def main(repeats=5):
    rng = np.random.default_rng(0)
    spec = square_packing_scene(10, 10, 99.6, column_loads=rng.uniform(100, 600, 10),
                                row_loads=rng.uniform(50, 300, 10))
    scene = scene_from_dict(spec)
    assert scene.shape == (2000, 2000) and len(scene.disks["disk"]) == 100
    per_disk = np.bincount(scene.contacts["disk"])
    assert np.all(per_disk == 4)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        image = render_scene(scene, bit_depth=16)
        times.append(time.perf_counter() - start)
    assert image.shape == (2000, 2000)
    print(f"render 2000x2000, 100 disks x 4 contacts, 16-bit: best {min(times):.3f} s, "
          f"median {np.median(times):.3f} s over {repeats} runs")
    for opts in ({"blur_px": 1.5, "noise": 0.01, "rim_px": 3.0, "rng": 0}, {"supersample": 2}):
        start = time.perf_counter()
        render_scene(scene, bit_depth=16, **opts)
        print(f"  with {opts}: {time.perf_counter() - start:.3f} s")


if __name__ == "__main__":
    main()
