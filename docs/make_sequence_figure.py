"""Draw the README's sequence picture: a synthetic loading sequence analysed as a lab's would be.

Four frames of one held-out packing (30 disks, r = 70 and 98 px) under 10, 20, 40 and 80 N of
mean contact force, rendered with blur and noise, analysed by the full-field fit, the disks
followed through the frames: the last frame's force chains, the contact force distribution of
all four, and the disks' mean G^2 and pressure frame by frame.

Run from the repository root:  python docs/make_sequence_figure.py
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice.analysis import analyze_frame, link_disks  # noqa: E402
from photolattice.compare import force_chains  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.plot import plot_force_chains, plot_force_distribution, plot_sequence  # noqa: E402
from photolattice.render import render_scene, scene_from_dict, synthetic_scene  # noqa: E402
from readme_figure import save  # noqa: E402  (docs/, beside this script)

LOADS_N = (10.0, 20.0, 40.0, 80.0)


def main():
    psm1 = load_material("psm1")
    frames_disks, frames_contacts = [], []
    for k, load in enumerate(LOADS_N):
        spec = synthetic_scene(30, 70.0, mean_force_N=load, rng=50)
        image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=50 + k)
        height, width = spec["shape"]
        disks, contacts = analyze_frame(image, image, radius_range=(60, 110), pnd_N_per_m=psm1.theoretical_pnd_N_per_m,
                                        px_per_m=spec["px_per_m"], box_px=(12.0, width - 12.0, 12.0, height - 12.0),
                                        method="fit", fringe_constant_N_per_m=psm1.fringe_constant_N_per_m,
                                        thickness_m=psm1.thickness_m, frame=k)
        frames_disks.append(disks)
        frames_contacts.append(contacts)
    disks = {key: np.concatenate([d[key] for d in frames_disks]) for key in frames_disks[0]}
    contacts = {key: np.concatenate([c[key] for c in frames_contacts]) for key in frames_contacts[0]}
    particle, _ = link_disks(disks)
    last_disks, last_contacts = frames_disks[-1], frames_contacts[-1]
    chain = force_chains(last_disks, last_contacts)
    shown = {"x_m": last_disks["x_px"], "y_m": -last_disks["y_px"], "r_m": last_disks["r_px"]}
    fig = plt.figure(figsize=(18, 4.6), dpi=90)
    grid = fig.add_gridspec(1, 4, width_ratios=(0.9, 1.3, 1.1, 1.1), wspace=0.4)
    ax_chains = fig.add_subplot(grid[0])
    plot_force_chains(shown, chain, ax=ax_chains, title=f"force chains at {LOADS_N[-1]:g} N: {chain.max() + 1}")
    ax_chains.set_axis_off()
    plot_force_distribution(contacts, ax=fig.add_subplot(grid[1]), title="contact forces, each frame over its mean")
    plot_sequence(disks, contacts, axes=(fig.add_subplot(grid[2]), fig.add_subplot(grid[3])),
                  title=f"{len(np.unique(particle))} disks followed through {len(LOADS_N)} frames")
    save(fig, "sequence.png")


if __name__ == "__main__":
    main()
