"""The 2 x 2 square of 2.54 mm PSM-1 disks under heavy loads (no target; sessions 38-40).

Four disks at 70 px a radius between four walls, each column carrying V between the platen and
the floor and each row 0.094 V between the side walls (every disk balanced; light field, rim
2 px, blur 0.8 px, noise 1 %: ``tests/analysis/test_pipeline.py``'s square). Each load is fitted
with the blur given (0.8 px) and measured (``auto``); printed: the largest relative error of the
vertical and of the horizontal contact forces, the residuals, the rows' methods. Run from the
repository root:

    python bench/square_heavy.py                 # 134, 300, 400, 500 N a column
    python bench/square_heavy.py --loads 134 300
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "analysis"))

from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from test_pipeline import _square_of_small_disks  # noqa: E402

PSM1 = load_material("psm1")
SIDE_SHARE = 0.094


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loads", type=float, nargs="+", default=[134.0, 300.0, 400.0, 500.0])
    args = parser.parse_args()
    for vertical in args.loads:
        horizontal = SIDE_SHARE * vertical
        image, px_per_m, box = _square_of_small_disks(vertical, horizontal)
        for blur in (0.8, "auto"):
            info = {}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                disks, contacts = analyze_frame(
                    image, image, method="fit", blur_px=blur, radius_range=(56, 87.5), pnd_N_per_m=PSM1.pnd_N_per_m,
                    field="light", px_per_m=px_per_m, box_px=box, fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                    thickness_m=PSM1.thickness_m, info=info)
            row_of = {d: k for k, d in enumerate(disks["disk"])}
            centre_y = np.array([disks["y_px"][row_of[d]] for d in contacts["disk"]])
            vertical_rows = np.abs(np.asarray(contacts["y_px"], float) - centre_y) > 35.0
            magnitude = np.hypot(contacts["fx_N"].astype(float), contacts["fy_N"].astype(float))
            print(f"{vertical:g} N a column, blur {blur} (used {info.get('blur_px', 0.0):.3f} px): vertical within "
                  f"{100 * np.abs(magnitude[vertical_rows] / vertical - 1).max():.2f} %, horizontal within "
                  f"{100 * np.abs(magnitude[~vertical_rows] / horizontal - 1).max():.2f} %, residuals "
                  f"{np.round(np.unique(np.asarray(contacts['residual'], float)), 3).tolist()}, "
                  f"{sorted(set(contacts['method'].astype(str)))}", flush=True)


if __name__ == "__main__":
    main()
