"""Can the seed's two statements on the dense packing under vertical load both hold?

Part I 4.8.2 gives CR = 1.7 and "(n - 2) contacts sliding in most disks". Eq. 3.21,
CR = C (2 - S) / (3 N), ties them together through the sliding fraction S of the C closed
contacts. This script prints, for our dense packing's solved state, C, N and the contacts per
disk, the S that CR = 1.7 needs, and the CR that "(n - 2) sliding" in every disk (or in a
given fraction of them) would give (a mix by contact ends: about). Run from the repository root:

    python bench/sliding_vs_cr.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import photolattice.lattice as L  # noqa: E402
from photolattice.lattice.contacts import WALL_CODES  # noqa: E402
from photolattice.lattice.tables import constraint_ratio, contact_states  # noqa: E402


def main():
    material = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
    state = L.solve_vertical_load(L.dense_packing(), material, 268.0)
    states = contact_states(state)
    contacts = state.lattice.contacts
    closed = states != "debonded"
    n_disks, n_closed = len(state.packing), int(closed.sum())
    side = np.isin(contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))
    ours = float(np.sum((states == "sliding") | (closed & side))) / n_closed
    per_disk = np.bincount(contacts.disk[closed], minlength=n_disks)
    per_disk += np.bincount(contacts.other[closed & (contacts.other >= 0)], minlength=n_disks)
    every = float(np.maximum(per_disk - 2, 0).sum() / per_disk.sum())
    print(f"disks N = {n_disks}, closed contacts C = {n_closed} (walls included), "
          f"contacts per disk {per_disk.mean():.2f} (histogram {np.bincount(per_disk).tolist()})")
    print(f"ours: S = {ours:.3f}, CR = {constraint_ratio(state):.3f}")
    total = len(contacts.disk)
    print(f"CR = 1.7 needs S = {2 - 1.7 * 3 * n_disks / n_closed:.3f} at C = {n_closed}; "
          f"{2 - 1.7 * 3 * n_disks / total:.3f} with every one of the lattice's {total} contacts closed")
    for fraction in (1.0, 0.6, 0.5):
        s = fraction * every + (1 - fraction) * ours
        print(f"(n - 2) sliding in {fraction:.0%} of the disks (the rest as ours): S about {s:.3f}, "
              f"CR = {n_closed * (2 - s) / (3 * n_disks):.3f}")


if __name__ == "__main__":
    main()
