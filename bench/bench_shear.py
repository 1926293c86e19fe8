"""Benchmark: simple shear of the seed's packings to 50 % (issue "Lattice type model II").

Target: each of the dense and loose packings from 0 to 50 % shear strain in < 60 s on
this machine. Also prints the figures the closing note sets beside the seed's
(first mechanism, void ratios, psi, ratios, maximum contact forces at the seed's
strains, initial shear modulus). Run from the repository root:

    python bench/bench_shear.py                   # both packings to 50 %
    python bench/bench_shear.py --packings dense --strain 0.1
    python bench/bench_shear.py --elastic-per-step 1   # one incremental load per framework step
    python bench/bench_shear.py --area-iterations 1    # one eq. 3.19 area update per step
    python bench/bench_shear.py --no-mechanism-at-flow-load   # reloading until 3.2.2's rules hold
    python bench/bench_shear.py --packings dense --load-change 1e-12   # the load x (1 + 1e-12): another path
    python bench/bench_shear.py --packings loose --root ../other-checkout  # another checkout's code (A/B)
    python bench/bench_shear.py --elastic-phase total   # elastic increments solved whole (session 47)

Each row also gives ``placement_s``: the time spent placing the disks after the framework
increments (``shear._advance``, timed from outside).
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine_line  # noqa: E402

#: photolattice.lattice of the checkout under test (``--root``), imported by main().
L = None
#: Quartz disks (PHYSICS.md section 5): E, nu, mu, thickness.
QUARTZ = (50e9, 0.2, 0.5, 2.54e-3, "quartz")
#: The seed's maximum contact forces (Figs. 4.9 and 4.14), N, at shear strains.
SEED_MAX_FORCE = {"loose": {2e-5: 24.639, 0.1: 30.904, 0.3: 36.690},
                  "dense": {1e-4: 28.069, 4e-4: 50.248, 0.1: 53.608}}


def run(kind, strain, elastic_per_step=10, area_iterations=None, mechanism_at_flow_load=True, load_change=0.0,
        elastic_phase=None):
    packing = L.loose_packing() if kind == "loose" else L.dense_packing()
    steps, failure = [], None
    shear = sys.modules[L.simple_shear.__module__]
    placing = {"s": 0.0}
    advance = shear._advance

    def timed_advance(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return advance(*args, **kwargs)
        finally:
            placing["s"] += time.perf_counter() - t0

    shear._advance = timed_advance
    start = time.perf_counter()
    try:
        extra = {} if area_iterations is None else {"area_iterations": area_iterations}
        extra["mechanism_at_flow_load"] = mechanism_at_flow_load
        if elastic_phase is not None:   # (a checkout before session 47 has only the carried phase)
            extra["elastic_phase"] = elastic_phase
        # The dense test's path is chaotic (bench/RESULTS.md): a load changed in its last digits
        # takes another path through the same physics, as another packing would.
        load = 268.0 * (1.0 + load_change)
        for step in L.simple_shear(packing, L.DiskMaterial(*QUARTZ), load, strain,
                                   elastic_per_step=elastic_per_step, **extra):
            steps.append(step)
    except L.ShearStepError as exc:
        failure = str(exc)
    finally:
        shear._advance = advance
    elapsed = time.perf_counter() - start
    table = L.steps_table(steps)
    g = table["shear_strain"]
    first = next((s for s in steps if s.mechanism), None)
    row = {"packing": kind, "elastic_per_step": elastic_per_step, "area_iterations": area_iterations,
           "mechanism_at_flow_load": mechanism_at_flow_load, "load_change": load_change,
           "elastic_phase": elastic_phase or "carried",
           "seconds": round(elapsed, 1), "placement_s": round(placing["s"], 1),
           "steps": len(steps),
           "reached_shear_strain": float(g[-1]), "failure": failure,
           "wall_normal_placements": int(np.sum(table["wall_normal_placements"])),
           # (columns an older checkout's steps table does not have count as 0)
           "newton_placements": int(np.sum(table.get("newton_placements", 0))),
           "friction_unsettled_solves": int(np.sum(table["friction_unsettled_solves"])),
           "extended_precision_solves": int(np.sum(table["extended_precision_solves"])),
           "force_limit_refusals": int(np.sum(table.get("force_limit_refusals", 0))),
           "max_contact_N_end": round(float(table["max_contact_N"][-1]), 1),
           "max_contact_N_largest": round(float(np.max(table["max_contact_N"])), 1),
           "constraint_ratio_end": round(float(table["constraint_ratio"][-1]), 3),
           "first_mechanism": None if first is None else first.shear_strain,
           "void_ratio_start": float(table["void_ratio"][0]), "void_ratio_end": float(table["void_ratio"][-1]),
           "initial_shear_modulus_MPa": L.initial_shear_modulus(steps) / 1e6,
           "max_contact_N_at": {}}
    for gamma, seed in SEED_MAX_FORCE[kind].items():
        if gamma <= g[-1] * (1 + 1e-9):
            k = int(np.argmin(np.abs(g - gamma)))
            row["max_contact_N_at"][f"{gamma:g}"] = {"ours": round(float(table["max_contact_N"][k]), 3),
                                                     "seed": seed, "at": float(g[k])}
    for gamma in (0.1, 0.3, 0.5):
        if gamma <= g[-1] * (1 + 1e-9):
            k = int(np.argmin(np.abs(g - gamma)))
            row[f"void_ratio_at_{gamma:g}"] = round(float(table["void_ratio"][k]), 4)
    # Per 5 % of strain: the median largest contact force and constraint ratio (a run whose
    # contacts fall apart shows it here: CR well below 1, forces of a few hundred N).
    row["per_5pct"] = {}
    for lo in np.arange(0.0, float(g[-1]), 0.05):
        rows = (g >= lo) & (g < lo + 0.05)
        if rows.any():
            force = float(np.median(table["max_contact_N"][rows]))
            ratio = float(np.median(table["constraint_ratio"][rows]))
            row["per_5pct"][f"{lo:.2f}"] = {"max_contact_N": round(force, 1), "constraint_ratio": round(ratio, 2)}
    if first is not None:
        m = first.measures
        row.update(psi_deg_at_mechanism=round(m["psi_deg"], 2),
                   ratio_vertical_at_mechanism=round(m["ratio_vertical"], 3),
                   ratio_vertical_core_at_mechanism=round(m["ratio_vertical_core"], 3),
                   core_vertical_over_horizontal=round(m["ratio_vertical_core"] / m["ratio_horizontal_core"], 2))
        early = g <= 2 * first.shear_strain
        row["peak_ratio_vertical_to_twice_mechanism"] = round(float(np.nanmax(table["ratio_vertical"][early])), 3)
    if kind == "loose":
        # Obliquity of the vertical-plane (horizontal-normal) contact forces at the seed's 0.002 %.
        k = int(np.argmin(np.abs(g - 2e-5)))
        t = steps[k].table
        other = np.asarray(t["other"]).astype(str)
        rows = np.array([o.isdigit() for o in other])
        horizontal = rows & (np.abs(t["fx_N"]) > np.abs(t["fy_N"]))
        angle = np.degrees(np.arctan2(np.abs(t["fy_N"][horizontal]), np.abs(t["fx_N"][horizontal])))
        row["vertical_plane_obliquity_deg_median"] = round(float(np.median(angle)), 2) if len(angle) else None
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--packings", nargs="+", default=["dense", "loose"], choices=["dense", "loose"])
    parser.add_argument("--strain", type=float, default=0.5)
    parser.add_argument("--elastic-per-step", type=int, default=10,
                        help="simple_shear's cap on elastic increments after a framework increment")
    parser.add_argument("--area-iterations", type=int, default=None,
                        help="simple_shear's eq. 3.19 area updates per step (default: its own)")
    parser.add_argument("--no-mechanism-at-flow-load", dest="mechanism_at_flow_load", action="store_false",
                        help="without simple_shear's mechanism_at_flow_load rule (on by default)")
    parser.add_argument("--load-change", type=float, default=0.0, metavar="EPS",
                        help="shear under 268 N x (1 + EPS): the same test on another path")
    parser.add_argument("--elastic-phase", choices=["carried", "total"], default=None,
                        help="simple_shear's elastic_phase (default: its own, carried)")
    parser.add_argument("--root", default=str(Path(__file__).resolve().parents[1]),
                        help="the checkout whose photolattice to run (default: this one)")
    args = parser.parse_args()
    global L
    sys.path.insert(0, str(Path(args.root).resolve()))
    import photolattice.lattice as lattice
    L = lattice
    print(machine_line(), flush=True)
    for kind in args.packings:
        print(json.dumps(run(kind, args.strain, args.elastic_per_step, args.area_iterations,
                             args.mechanism_at_flow_load, args.load_change, args.elastic_phase)), flush=True)


if __name__ == "__main__":
    main()
