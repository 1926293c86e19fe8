"""Benchmark: the lattice type model under the vertical load (issue "Lattice type model I").

Targets: the dense packing's whole vertical-load analysis (area and friction
iterations included) < 2 s; a 10,000-disk random packing < 60 s; the time and
memory curve from 1e2 to 1e5 disks. Each case runs in its own process so that its
peak memory (max RSS) is its own. Run from the repository root:

    python bench/bench_lattice.py                 # seed packings + curve up to 1e4 disks
    python bench/bench_lattice.py --max-disks 100000
    python bench/bench_lattice.py --kinds deposited   # only the random packings
    python bench/bench_lattice.py --direct-only       # without the low-rank updates
    python bench/bench_lattice.py --kinds deposited --seeds 0-5   # six random packings a size

The random packings' times are a lottery of paths (bench/RESULTS.md): one packing's figure
says little, so ``--seeds`` runs several and prints their median and range. Run it alone
(``taskset -c 0``, the other core idle) for the target's figure: at 10,000 disks the SuperLU
solves stream their factors from memory, and two runs at once take about a fifth longer each
(median 64.8 s against 50.1 s over twelve seeds, session 45).
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import machine_line  # noqa: E402

CASE = r"""
import json, resource, sys, time, warnings
import numpy as np
sys.path.insert(0, {root!r})
import photolattice.lattice as L
from photolattice.lattice import solver
kind, size, seed = {kind!r}, {size!r}, {seed!r}
if {direct_only!r}:
    solver.UPDATE_MIN_UNKNOWNS = 1 << 62   # every tension pass factorises anew
material = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
if kind == "loose":
    packing, load = L.loose_packing(), 268.0
elif kind == "dense":
    packing, load = L.dense_packing(), 268.0
elif kind == "hexagonal":
    side = int(round(np.sqrt(size)))
    packing, load = L.dense_packing(columns=side, rows=side), 268.0 * side / 12
else:
    packing, load = L.deposited_packing(size, rng=seed), 268.0 * np.sqrt(size) / 12
start = time.perf_counter()
row = dict(kind=kind, disks=len(packing), seed=seed)
try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        state = L.solve_vertical_load(packing, material, load)
    # Seed 4.8.2: "(n - 2) contacts sliding in most disks" (dense). Contacts at mu per disk.
    closed = state.held & np.isfinite(state.shear_ratio)
    row_of = {{int(d): k for k, d in enumerate(packing.disk_id)}}
    # Each closed contact once per disk it touches (walls are not disks).
    ends = [(row_of[int(d)], k) for k in np.flatnonzero(closed)
            for d in (state.lattice.contacts.disk[k], state.lattice.contacts.other[k]) if int(d) in row_of]
    disk_rows, contact_rows = np.array(ends, dtype=int).reshape(-1, 2).T
    n_contacts = np.bincount(disk_rows, minlength=len(row_of))
    counts = {{}}
    # At mu within 0.1 %, and within 2 % (the seed's own computations lose up to 2 %, Part I 3.3.2).
    for name, rtol in (("at_mu", 1e-3), ("within_2pct_of_mu", 2e-2)):
        at_mu = closed & (np.abs(state.shear_ratio) >= material.friction_coefficient * (1 - rtol))
        n_at_mu = np.bincount(disk_rows, at_mu[contact_rows].astype(int), minlength=len(row_of))
        counts["contacts_" + name] = int(at_mu.sum())
        counts["disks_with_n_minus_2_" + name] = float(np.mean(n_at_mu >= np.maximum(n_contacts - 2, 1)))
    # The equilibrium targets at every size: the bottom wall carries the load (0.1 %), and each
    # disk's contact forces balance within 1e-6 of it (force; torque over the largest radius).
    seconds = time.perf_counter() - start
    table = L.lattice_contact_table(state)
    rows = np.array([row_of[int(d)] for d in table["disk"]])
    fx = np.bincount(rows, table["fx_N"], minlength=len(packing))
    fy = np.bincount(rows, table["fy_N"], minlength=len(packing))
    torque = np.bincount(rows, (table["x_m"] - packing.x_m[rows]) * table["fy_N"]
                         - (table["y_m"] - packing.y_m[rows]) * table["fx_N"], minlength=len(packing))
    counts.update(bottom_over_load=float(L.wall_force_sums(state)["bottom"] / load),
                  worst_disk_force_over_load=float(np.max(np.hypot(fx, fy)) / load),
                  worst_disk_torque_over_load_r=float(np.max(np.abs(torque)) / (load * packing.r_m.max())),
                  max_relative_residual=state.report["max_relative_residual"])
    row.update(seconds=seconds, ok=True, contacts_closed=int(closed.sum()), **counts,
               max_contact_N=float(np.hypot(state.normal_N[:, 0], state.shear_N[:, 0]).max()),
               **{{k: state.report[k] for k in ("area_iterations", "friction_passes", "factorisations",
                                                 "low_rank_updates", "rounding_floor_solves", "extended_precision_solves",
                                                 "unknowns", "areas_converged",
                                                 "timings_s")}})
except Exception as exc:
    row.update(seconds=time.perf_counter() - start, ok=False, error=f"{{type(exc).__name__}}: {{exc}}"[:300])
row["max_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(row))
"""


def run(kind, size=None, timeout=900, direct_only=False, seed=0):
    code = CASE.format(root=str(ROOT), kind=kind, size=size, direct_only=direct_only, seed=seed)
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return dict(kind=kind, disks=size, seed=seed, ok=False, error=f"timed out after {timeout} s")
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    return (json.loads(lines[-1]) if lines
            else dict(kind=kind, disks=size, seed=seed, ok=False, error=out.stderr[-300:]))


def parse_seeds(text):
    """``"0-5"`` or ``"0,2,7"`` (or both, ``"0-2,7"``) as a list of packing seeds."""
    seeds = []
    for part in text.split(","):
        first, _, last = part.strip().partition("-")
        try:
            seeds += list(range(int(first), int(last) + 1)) if last else [int(first)]
        except ValueError:
            raise argparse.ArgumentTypeError(f"--seeds: {text!r} is not like 0-5 or 0,2,7") from None
    return seeds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-disks", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3, help="runs of the seed packings (best is kept)")
    parser.add_argument("--timeout", type=float, default=900)
    parser.add_argument("--kinds", default="loose,dense,hexagonal,deposited",
                        help="comma-separated cases to run")
    parser.add_argument("--direct-only", action="store_true",
                        help="no low-rank updates: a new factorisation after every tension pass")
    parser.add_argument("--seeds", type=parse_seeds, default=[0],
                        help="random (deposited) packings to run at each size, e.g. 0-5 (default 0)")
    args = parser.parse_args()
    print(machine_line(), flush=True)
    kinds = set(args.kinds.split(","))
    rows = []
    for kind in [k for k in ("loose", "dense") if k in kinds]:
        runs = [run(kind, direct_only=args.direct_only) for _ in range(args.repeat)]
        best = min(runs, key=lambda r: r["seconds"])
        rows.append(best)
        print(json.dumps(best), flush=True)
    for size in (100, 1000, 10_000, 100_000):
        if size > args.max_disks:
            break
        for kind in [k for k in ("hexagonal", "deposited") if k in kinds]:
            for seed in (args.seeds if kind == "deposited" else [0]):
                row = run(kind, size, args.timeout, args.direct_only, seed)
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(f"\n{'case':<12}{'disks':>8}{'seed':>6}{'time s':>10}{'RSS MB':>9}{'areas':>7}{'friction':>10}  result")
    for r in rows:
        result = ("ok" if r.get("areas_converged", True) else "ok, areas not settled") if r.get("ok") \
            else r.get("error", "")[:70]
        seed = r.get("seed", "") if r["kind"] == "deposited" else ""   # the seed packings have none
        print(f"{r['kind']:<12}{r['disks']:>8}{seed:>6}{r.get('seconds', float('nan')):>10.2f}"
              f"{r.get('max_rss_MB', float('nan')):>9.0f}{r.get('area_iterations', ''):>7}"
              f"{r.get('friction_passes', ''):>10}  {result}")
    if len(args.seeds) > 1:
        print(f"\nover seeds {', '.join(map(str, args.seeds))}:")
        for size in sorted({r["disks"] for r in rows if r["kind"] == "deposited"}):
            solved = [r for r in rows if r["kind"] == "deposited" and r["disks"] == size and r.get("ok")]
            times = [r["seconds"] for r in solved]
            unsettled = sum(not r.get("areas_converged", True) for r in solved)
            if times:
                print(f"  {size:>7} disks: median {statistics.median(times):.2f} s, {min(times):.2f}-{max(times):.2f} s, "
                      f"{len(times)} solved, areas not settled in {unsettled}")


if __name__ == "__main__":
    main()
