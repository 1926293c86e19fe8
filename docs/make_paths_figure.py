"""Draw the README's picture of the dense shear test on four paths (`photolattice simulate --paths 4`).

The seed's dense quartz packing under 268 N, sheared to 50 % under loads changed by 0, 1e-12,
2e-12 and 3e-12 of themselves (`lattice.shear_paths`, two processes): the vertical-plane shear
stress ratio, the void ratio and the largest contact force of each path against shear strain,
with the seed's figures marked (Figs. 4.14, 4.20-4.21). About 4 minutes on two cores.

Run from the repository root:  python docs/make_paths_figure.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import photolattice  # noqa: E402

# First, before NumPy: the command line's floating-point loops, so that each path is the one
# photolattice simulate takes.
photolattice.pin_arithmetic()

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from photolattice import lattice  # noqa: E402
from photolattice.plot import plot_paths  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)

QUARTZ = lattice.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
#: The seed's dense figures: the vertical-plane ratio at 0.04 % (4.8.5), the void ratio at 50 %
#: (Fig. 4.20b) and the largest contact forces at 0.01, 0.04 and 10 % (Fig. 4.14).
SEED = {"ratio_vertical": [(0.04, 1.35)], "void_ratio": [(50.0, 0.275)],
        "max_contact_N": [(0.01, 28.069), (0.04, 50.248), (10.0, 53.608)]}


def main():
    results = lattice.shear_paths(lattice.dense_packing(), QUARTZ, 268.0, 0.5, 4, jobs=2,
                                  progress=lambda r: print(f"path {r['path']}: {r['seconds']:.0f} s"
                                                           + (f", {r['failure']}" if r["failure"] else "")))
    drawn = []
    for r in results:
        end = 100 * float(r["steps"]["shear_strain"][-1])
        label = "path 0 (the load as given)" if r["path"] == 0 else f"path {r['path']} (load x (1 + {r['path']}e-12))"
        drawn.append((label + ("" if r["failure"] is None else f", stops at {end:.1f} %"), r["steps"]))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    plot_paths(drawn, axes=axes, title="The dense packing sheared on four paths (photolattice simulate --paths 4)")
    for ax, column in zip(axes, ("ratio_vertical", "void_ratio", "max_contact_N")):
        for k, (gamma, value) in enumerate(SEED[column]):
            ax.plot([gamma], [value], "r*", ms=11, zorder=5, label="the seed" if k == 0 else None)
    # One legend, where the void ratio's panel is empty (small strains, above the start).
    axes[0].get_legend().remove()
    axes[1].legend(fontsize=7, loc="center left")
    save(fig, "paths_dense.png")


if __name__ == "__main__":
    main()
