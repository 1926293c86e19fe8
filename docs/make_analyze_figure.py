"""Draw the README's measurement picture: the fixture frame, its ROI forces, and them against the truth.

Run from the repository root:  python docs/make_analyze_figure.py
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import io as plio  # noqa: E402
from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.plot import plot_overlay  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)


def main():
    image = plio.read_image(ROOT / "fixtures" / "images" / "packing.png")
    truth = plio.read_table(ROOT / "fixtures" / "images" / "packing_contacts.csv")
    psm1 = load_material("psm1")
    _, contacts = analyze_frame(image, image, radius_range=(70, 120), pnd_N_per_m=psm1.theoretical_pnd_N_per_m,
                                px_per_m=8398.95)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), dpi=100, gridspec_kw={"width_ratios": [1.1, 1]})
    plot_overlay(image / 255.0, contacts, ax=axes[0], title="fixtures/images/packing.png, ROI method")
    read = contacts["method"].astype(str) == "roi"
    points = np.column_stack([truth["x_px"], truth["y_px"]]).astype(float)
    dist, index = cKDTree(points).query(np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)[read])
    true = np.hypot(truth["fx_N"], truth["fy_N"]).astype(float)[index]
    measured = np.hypot(contacts["fx_N"][read].astype(float), contacts["fy_N"][read].astype(float))
    top = 1.1 * max(true.max(), measured.max())
    axes[1].plot([0, top], [0, top], color="0.6", lw=1)
    axes[1].plot(true, measured, "o")
    axes[1].set_xlabel("rendered contact force (N)")
    axes[1].set_ylabel("measured by the ROI method (N)")
    axes[1].set_title(f"median |error| {np.median(np.abs(measured / true - 1)):.1%} over {read.sum()} contact sides")
    axes[1].set_aspect("equal")
    save(fig, "analyze_fixture.png")


if __name__ == "__main__":
    main()
