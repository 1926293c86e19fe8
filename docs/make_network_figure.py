"""Draw the README's contact-network picture: the dense packing sheared, as `simulate` gives it.

The seed's dense packing (9 rows of 12 and 11 disks) under 268 N, sheared to 10 % (`simple_shear`):
the rose of its force-bearing contact directions at the end, by count and weighted by normal
force, and its coordination number and anisotropies step by step (compare.network_table, the same measures
`analyze` gives a frame).

Run from the repository root:  python docs/make_network_figure.py
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import lattice  # noqa: E402
from photolattice.compare import closed_contacts, contact_network, network_table  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.plot import plot_contact_rose, plot_network_series  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)

STRAIN = 0.10


def main():
    packing = lattice.dense_packing()
    steps = list(lattice.simple_shear(packing, load_material("quartz"), 268.0, STRAIN))
    disks = {k: np.concatenate([np.asarray(lattice.step_disk_table(s, packing)[k]) for s in steps])
             for k in ("step", "disk", "x_m", "y_m", "r_m")}
    contacts = closed_contacts({k: np.concatenate([np.asarray(s.table[k]) for s in steps]) for k in steps[0].table})
    table = network_table(disks, contacts, by="step")
    table["shear_strain"] = np.array([s.shear_strain for s in steps])
    last = steps[-1].step
    net = contact_network({k: v[disks["step"] == last] for k, v in disks.items()},
                          {k: v[contacts["step"] == last] for k, v in contacts.items()})
    fig = plt.figure(figsize=(17, 5.2), dpi=90)
    grid = fig.add_gridspec(1, 3, width_ratios=(1, 1, 1.6), wspace=0.3)
    when = f"dense packing at {100 * STRAIN:g} % shear"
    plot_contact_rose(net["directions_deg"], anisotropy=net["fabric_anisotropy"], angle_deg=net["fabric_angle_deg"],
                      ax=fig.add_subplot(grid[0], projection="polar"), title=f"{when}: contact directions")
    plot_contact_rose(net["directions_deg"], weights=net["normal_N"], anisotropy=net["force_anisotropy"],
                      angle_deg=net["force_angle_deg"], ax=fig.add_subplot(grid[1], projection="polar"),
                      label="normal force", title="weighted by normal force")
    plot_network_series(table, "shear_strain", ax=fig.add_subplot(grid[2]), xlabel="shear strain (%)", x_scale=100.0,
                        title=f"{len(steps)} steps: the contact network")
    save(fig, "network.png")
    for k in (0, -1):
        print(f"shear strain {100 * table['shear_strain'][k]:.3g} %: Z {table['coordination'][k]:.2f}, "
              f"backbone {table['backbone_coordination'][k]:.2f} ({table['rattlers'][k]} rattlers), "
              f"a {table['fabric_anisotropy'][k]:.2f} at {table['fabric_angle_deg'][k]:.0f} deg, force-weighted "
              f"{table['force_anisotropy'][k]:.2f} at {table['force_angle_deg'][k]:.0f} deg, stress ratio "
              f"{table['stress_ratio'][k]:.2f} at {table['stress_angle_deg'][k]:.0f} deg")


if __name__ == "__main__":
    main()
