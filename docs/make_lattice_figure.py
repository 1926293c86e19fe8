"""Draw the README's lattice picture: the seed's dense packing under the vertical load.

Run from the repository root:  python docs/make_lattice_figure.py
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import lattice  # noqa: E402
from photolattice.plot import plot_contact_values, plot_force_vectors  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)


def main():
    material = lattice.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
    packing = lattice.dense_packing()
    state = lattice.solve_vertical_load(packing, material, 268.0)
    disks = lattice.lattice_disk_table(state)
    contacts = lattice.lattice_contact_table(state)
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), dpi=100)
    plot_force_vectors(disks, contacts, ax=axes[0], box=packing.box,
                       title="Dense packing, 268 N: contact forces (cf. seed Fig. 4.14a)")
    plot_contact_values(disks, contacts, "shear_ratio", ax=axes[1], box=packing.box, cmap="coolwarm",
                        vmin=0, vmax=0.5, label="shear ratio |S|/N",
                        title=f"Shear ratios (cf. Fig. 4.11a), CR = {lattice.constraint_ratio(state):.2f}")
    save(fig, "lattice_dense.png")


if __name__ == "__main__":
    main()
