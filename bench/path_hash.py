"""A fingerprint and the time of one lattice run: to check that a change leaves the path alone.

The dense shear test's path depends on the last digits of its arithmetic (bench/RESULTS.md,
"Simple shear"), so a speed change is checked bit for bit: the SHA-256 of every step's
bar forces, disk positions, constraint ratio and largest force (shear), or of the bar forces,
contact forces and areas (a deposited packing under the vertical load). Run the same command
on two checkouts, side by side, one per core, for a fair time. Since session 29 the lattice
solves with one BLAS thread (``photolattice._shared.blas``), so a run pinned or not takes the
same path; a checkout from before that gives its pinned path only when pinned (``taskset -c N``).
From the repository root:

    python bench/path_hash.py dense 0.05          # simple shear of the dense packing to 5 %
    python bench/path_hash.py loose 0.1
    python bench/path_hash.py deposited 10000     # the vertical load on 10,000 deposited disks
    python bench/path_hash.py dense 0.05 --root ../other-checkout
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import hashlib
import sys
import time
import warnings
from pathlib import Path

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=["dense", "loose", "deposited"])
    parser.add_argument("amount", type=float, help="shear strain (dense, loose) or number of disks (deposited)")
    parser.add_argument("--root", default=str(Path(__file__).resolve().parents[1]),
                        help="the checkout whose photolattice to run (default: this one)")
    args = parser.parse_args()
    sys.path.insert(0, str(Path(args.root).resolve()))
    import photolattice.lattice as L

    quartz = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
    digest = hashlib.sha256()
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if args.kind == "deposited":
            n = int(args.amount)
            state = L.solve_vertical_load(L.deposited_packing(n, rng=0), quartz, 268.0 * np.sqrt(n) / 12)
            for array in (state.bar_forces, state.normal_N, state.shear_N, state.areas):
                digest.update(np.ascontiguousarray(array).tobytes())
            steps = 1
        else:
            packing = L.loose_packing() if args.kind == "loose" else L.dense_packing()
            steps = 0
            for step in L.simple_shear(packing, quartz, 268.0, args.amount):
                digest.update(np.array([step.step, step.shear_strain, step.measures["constraint_ratio"],
                                        step.measures["max_contact_N"]]).tobytes())
                for array in (step.state.bar_forces, step.packing.x_m, step.packing.y_m):
                    digest.update(np.ascontiguousarray(array).tobytes())
                steps += 1
    seconds = time.perf_counter() - start
    print(f"{args.kind} {args.amount:g}: {steps} steps, {seconds:.2f} s, sha256 {digest.hexdigest()[:16]} "
          f"({Path(args.root).resolve()})")


if __name__ == "__main__":
    main()
