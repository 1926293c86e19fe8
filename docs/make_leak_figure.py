"""Draw the README's polariscope-leak picture: one disk at low fringe orders through an ideal
circular polariscope and through one whose analyser or second quarter-wave plate is slightly
off (the leak the full-field fit estimates per frame), and the difference.

Run from the repository root:  python docs/make_leak_figure.py
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_packing  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)

#: The leak the four PeGS2 Step09 frames give (bench/RESULTS.md, session 31), about.
LEAK = (-0.22, 0.16)


def main():
    psm1 = load_material("psm1")
    px_per_m = 70 / 0.0075
    centre, radius = np.array([100.0, 100.0]), 70.0
    angles = np.radians([90.0, 215.0, 335.0])
    points = centre + radius * np.column_stack([np.cos(angles), -np.sin(angles)])
    inward = (centre - points) / radius
    # Three pushes that balance (their magnitudes from the null space of the force sums).
    weights = np.linalg.svd(inward.T)[2][-1]
    forces = 8.0 * (weights / np.max(np.abs(weights)) * np.sign(weights.sum()))[:, None] * inward
    disks = {"disk": np.array([0]), "x_px": centre[:1], "y_px": centre[1:], "r_px": np.array([radius])}
    contacts = {"disk": np.zeros(3, int), "x_px": points[:, 0], "y_px": points[:, 1], "fx_N": forces[:, 0],
                "fy_N": forces[:, 1]}
    options = dict(px_per_m=px_per_m, thickness_m=psm1.thickness_m,
                   fringe_constant_N_per_m=psm1.fringe_constant_N_per_m, field="dark")
    ideal = render_packing((200, 200), disks, contacts, **options)
    leaky = render_packing((200, 200), disks, contacts, leak=LEAK, **options)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2), dpi=100)
    axes[0].imshow(ideal, cmap="gray", vmin=0, vmax=1)
    axes[0].set_title("ideal circular polariscope (dark field)")
    axes[1].imshow(leaky, cmap="gray", vmin=0, vmax=1)
    axes[1].set_title(f"with a leak k1 {LEAK[0]:+.2f}, k2 {LEAK[1]:+.2f}")
    shown = axes[2].imshow(leaky - ideal, cmap="RdBu", vmin=-0.3, vmax=0.3)
    axes[2].set_title("leaky minus ideal")
    fig.colorbar(shown, ax=axes[2], fraction=0.046, pad=0.03)
    for ax in axes:
        ax.set_axis_off()
    fig.suptitle("One disk, three contacts, orders below one: the leak is first order in N, the fringes second")
    save(fig, "polariscope_leak.png")


if __name__ == "__main__":
    main()
