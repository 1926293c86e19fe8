"""Interleaved pairs of two checkouts on the same lattice run: is a speed change a gain?

This machine's speed moves by more than most speed changes save: the dense shear test to 5 %
took 24.4-32.0 s for the same code within minutes (bench/RESULTS.md, session 45). One run of
each checkout says little. This runs ``bench/path_hash.py KIND AMOUNT`` for checkout A and
checkout B alternately on each core given (A B A B ... on the first, B A B A ... on the
second, so that both see the same moments), checks that every run took the same path (the
same hash), and prints each run's wall and CPU time, the sums and the change. From the
repository root:

    python bench/ab_pair.py ../base . dense 0.05                 # 3 pairs a core on cores 0 and 1
    python bench/ab_pair.py ../base . loose 0.1 --pairs 5 --cores 0
"""

import argparse
import concurrent.futures
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
LINE = re.compile(r"(?P<steps>\d+) steps?, [0-9.]+ s, sha256 (?P<hash>[0-9a-f]+)")


#: Runs path_hash in the child and prints the child's own CPU time after it (resource usage
#: of the children of this process would mix the cores' runs).
CHILD = (
    "import resource, runpy, sys\n"
    "sys.path.insert(0, {bench!r})\n"
    "sys.argv = [{script!r}] + {args!r}\n"
    "runpy.run_path({script!r}, run_name='__main__')\n"
    "usage = resource.getrusage(resource.RUSAGE_SELF)\n"
    "print('cpu_s', usage.ru_utime + usage.ru_stime)\n"
)


def run_once(root, kind, amount, core):
    """One path_hash run of ``root`` pinned to ``core``: its hash, steps, wall and CPU seconds."""
    script = str(HERE / "path_hash.py")
    code = CHILD.format(bench=str(HERE), script=script, args=[kind, str(amount), "--root", str(root)])
    command = [sys.executable, "-c", code]
    if core is not None:
        command = ["taskset", "-c", str(core)] + command
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - started
    match = LINE.search(done.stdout)
    cpu = re.search(r"cpu_s ([0-9.]+)", done.stdout)
    if done.returncode != 0 or match is None or cpu is None:
        raise SystemExit(f"path_hash failed for {root} on core {core}:\n{done.stdout}{done.stderr}")
    return {"root": str(root), "core": core, "hash": match["hash"], "steps": int(match["steps"]),
            "wall_s": wall, "cpu_s": float(cpu[1])}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="checkout A (e.g. the base)")
    parser.add_argument("b", help="checkout B (e.g. the change)")
    parser.add_argument("kind", choices=["dense", "loose", "deposited"])
    parser.add_argument("amount", type=float, help="shear strain (dense, loose) or number of disks (deposited)")
    parser.add_argument("--pairs", type=int, default=3, help="pairs a core (default 3)")
    parser.add_argument("--cores", default="0,1", help="cores to pin to, comma-separated (default 0,1)")
    args = parser.parse_args()
    roots = {"A": Path(args.a).resolve(), "B": Path(args.b).resolve()}
    for label, root in roots.items():
        if not (root / "photolattice" / "lattice").is_dir():
            raise SystemExit(f"checkout {label}: {root} has no photolattice/lattice; give a checkout's root")
    cores = [int(c) for c in args.cores.split(",") if c.strip()]
    labelled = list(roots.items())
    runs = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=len(cores)) as pool:
        jobs = []
        for i, core in enumerate(cores):
            order = [labelled[i % 2], labelled[1 - i % 2]] * args.pairs
            jobs.append(pool.submit(lambda order=order, core=core: [
                (label, run_once(root, args.kind, args.amount, core)) for label, root in order]))
        for job in jobs:
            runs += job.result()
    print(f"{'checkout':<9}{'core':>5}{'wall s':>9}{'cpu s':>9}{'steps':>7}  hash")
    for label, r in runs:
        print(f"{label:<9}{r['core']:>5}{r['wall_s']:>9.2f}{r['cpu_s']:>9.2f}{r['steps']:>7}  {r['hash']}")
    hashes = {r["hash"] for _, r in runs}
    for key in ("wall_s", "cpu_s"):
        total = {label: sum(r[key] for lab, r in runs if lab == label) for label in roots}
        print(f"{key[:-2]:>4}: A {total['A']:.2f} s, B {total['B']:.2f} s, B / A {total['B'] / total['A']:.3f}")
    if len(hashes) == 1:
        print(f"the same path in all {len(runs)} runs ({hashes.pop()})")
    else:
        print(f"the paths differ: {sorted(hashes)} (a speed comparison of different paths says little)")


if __name__ == "__main__":
    main()
