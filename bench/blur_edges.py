"""The camera's blur read from the disks' edges (analysis.blur.estimate_blur_px), against renders
of known blur and on the real PeGS Step09 frames (no target; session 40).

The held-out scene of seed 17 (20 disks, r = 70 / 98 px, rim 3 px, noise 2 %, vignetting 0.3) is
rendered at each blur with point samples and with 4 x 4 samples a pixel; the edge's own sigma is
then sqrt(s^2 + 1/12) (the pixel's box) where the pixels integrate. The scene's own disks are
used, so that detection does not enter. Step09 (../shared/data; skipped where absent): disks
detected in the red channel, the blur read on the red and on the green. Run from the
repository root:

    python bench/blur_edges.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import io as plio  # noqa: E402
from photolattice.analysis import detect_disks  # noqa: E402
from photolattice.analysis.blur import estimate_blur_px  # noqa: E402
from photolattice.render import render_scene, scene_from_dict, synthetic_scene  # noqa: E402

STEP09 = ROOT.parent / "shared" / "data" / "real" / "pegs2"


def main():
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=17)
    x, y, r = (np.array([d[k] for d in spec["disks"]]) for k in ("x_px", "y_px", "r_px"))
    for sigma in (0.0, 0.5, 0.8, 1.2, 2.0):
        for samples in (1, 4):
            image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=sigma, noise=0.02,
                                 vignetting=0.3, rng=17, supersample=samples)
            info = {}
            start = time.perf_counter()
            read = estimate_blur_px(image, x, y, r, info=info)
            print(f"render sigma {sigma:.1f} px, {samples} x {samples} samples a pixel: read {read:.3f} px "
                  f"(with the pixel's box {np.hypot(sigma, np.sqrt(1 / 12)):.3f}), {info['blur_sectors']} "
                  f"sectors of {info['blur_disks']} disks, {time.perf_counter() - start:.2f} s", flush=True)
    for k in (1, 2, 3, 4):
        path = STEP09 / f"Step09-000{k}.jpg"
        if not path.exists():
            print(f"no frame at {path}: Step09 skipped")
            break
        frame = plio.read_image(path)
        disks = detect_disks(frame[..., 0], (40, 85))
        for channel, name in ((0, "red"), (1, "green")):
            info = {}
            read = estimate_blur_px(frame[..., channel], disks["x_px"], disks["y_px"], disks["r_px"], info=info)
            print(f"{path.name} {name}: read {read:.2f} px, {info['blur_sectors']} sectors of {info['blur_disks']} "
                  f"disks, interquartile range {info['blur_spread_px']:.2f} px", flush=True)


if __name__ == "__main__":
    main()
