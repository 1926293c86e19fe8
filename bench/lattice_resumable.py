"""The 1e5-disk point of the lattice curve, in as many sittings as it takes.

One deposited packing (seed 0, the curve's) under the curve's load, 268 N sqrt(n) / 12,
solved with a checkpoint after every area iteration (``solve_vertical_load(checkpoint=)``,
written by ``photolattice.io.write_checkpoint``). Run it again after an interruption and
it continues from the last checkpoint to the result an uninterrupted run gives, bit for
bit (tests/lattice/test_checkpoint.py). Each sitting appends JSON lines to ``log.jsonl``: the
packing's time, one line per area iteration (this sitting's seconds, the analysis's
seconds over every sitting, max RSS), and at the end the whole analysis's figures. Run
from the repository root, pinned to one core as the curve's other points were:

    taskset -c 1 python bench/lattice_resumable.py --disks 100000 --dir ../runs/lattice_1e5

The directory (outside the repository) holds ``checkpoint.npz`` and ``log.jsonl``. The time
of the analysis is the sum over sittings of the time inside ``solve_vertical_load``; each
sitting also rebuilds the packing and its lattice (printed, not counted).
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import json
import resource
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import io as plio  # noqa: E402
from photolattice import lattice as L  # noqa: E402


def rss_mb():
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--disks", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dir", type=Path, required=True, help="folder for checkpoint.npz and log.jsonl")
    args = parser.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    checkpoint_path, log_path = args.dir / "checkpoint.npz", args.dir / "log.jsonl"

    def log(**row):
        row["utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        line = json.dumps(row)
        print(line, flush=True)
        with open(log_path, "a") as fh:
            fh.write(line + "\n")

    t0 = time.perf_counter()
    packing = L.deposited_packing(args.disks, rng=args.seed)
    resume = plio.read_checkpoint(checkpoint_path) if checkpoint_path.is_file() else None
    log(event="sitting", disks=args.disks, seed=args.seed, packing_s=round(time.perf_counter() - t0, 1),
        resume_after=None if resume is None else int(resume["area_iteration"]))
    material = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
    load = 268.0 * np.sqrt(args.disks) / 12
    started = time.perf_counter()
    before = 0.0 if resume is None else float(resume["elapsed_s"])

    def progress(stage, iteration, change):
        log(event="iteration", iteration=iteration, change=change,
            sitting_s=round(time.perf_counter() - started, 1),
            analysis_s=round(before + time.perf_counter() - started, 1), rss_MB=rss_mb())

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        state = L.solve_vertical_load(packing, material, load, progress=progress, resume=resume,
                                      checkpoint=lambda data: plio.write_checkpoint(checkpoint_path, data))
    rep = state.report
    walls = L.wall_force_sums(state)
    log(event="done", disks=args.disks, seed=args.seed,
        analysis_s=round(rep["seconds_before_resume"] + rep["total_s"], 1),
        last_sitting_s=rep["total_s"], area_iterations=rep["area_iterations"],
        areas_converged=rep["areas_converged"], friction_passes=rep["friction_passes"],
        tension_passes=rep["tension_passes"], factorisations=rep["factorisations"],
        low_rank_updates=rep["low_rank_updates"], unknowns=rep["unknowns"],
        timings_s=rep["timings_s"], max_relative_residual=rep["max_relative_residual"],
        bottom_over_load=walls["bottom"] / load, max_rss_MB=rss_mb())
    # Done: a later run starts afresh.
    checkpoint_path.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
