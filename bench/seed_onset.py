"""Where the shear test reaches the seed's elastic-phase figures, and the disks' shear stiffness.

Issue "Lattice type model II" tabulates our figures beside the seed's at the seed's strains.
Before the first mechanism ours come later. This script asks at what strain our test reaches
each of the seed's early values, so the factor between the two strains can be read off:

- loose (Figs. 4.9b, 4.7a): vertical-plane obliquity atan 0.5 = 26.57 deg, maximum contact
  force 24.639 N and the first mechanism, all at 0.002 %;
- dense (Fig. 4.14): maximum contact force 28.069 N at 0.01 % and 50.248 N at 0.04 %, the
  first mechanism and the peak vertical-plane shear stress ratio 1.35 at 0.04 %.

It also compares one interior disk's truss with the elastic disk it stands for (eq. 3.19):
the work-conjugate compliance of each under the load its bars were sized for (the
disk's own contact forces, scaled to a unit largest force) and under a pure-shear set of
tangential rim forces ``cos(2 theta) t`` (balanced for evenly spaced nodes). The elastic
disk's displacements are those eq. 3.19 uses (:class:`photolattice.elastic.RimDisplacements`
with the Hertz cores of the disk's own normal forces). Run from the repository root:

    python bench/seed_onset.py                      # both packings (about 3 minutes)
    python bench/seed_onset.py --packings loose
    python bench/seed_onset.py --elastic-phase total  # the elastic increments solved whole (session 47)

It also prints, for the same disk over the first elastic increment, how much its truss's strong
bars changed length against how much the elastic disk's chords change under the change of its
forces (``increment_truss_over_elastic``). Loose: 9.1 carried (each increment on the previous
step's bar forces, the truss at the areas eq. 3.19 sized for the vertical load), 1.0 solved
whole. The lengths are the truss's geometry: where the friction redistribution has left initial
bar forces (the dense packing's 88 contacts at mu from step 0), a bar's length is (F - F0) L / (E A)
while eq. 3.19 sizes it by F, so the figure is no measure of the dense disk.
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

import photolattice.lattice as L  # noqa: E402
from bench.machine import machine_line  # noqa: E402
from photolattice.elastic.displacement import RimDisplacements, hertz_core_radius  # noqa: E402

QUARTZ = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")
#: Each packing: how far to shear (past our first mechanism), an interior disk, and the
#: seed's early figures as (name, seed strain, test on a step's row).
RUNS = {
    "loose": (4.5e-4, 65, [
        ("vertical-plane obliquity >= atan 0.5", 2e-5,
         lambda r: r["obliquity_deg"] >= np.degrees(np.arctan(0.5)) - 0.05),
        # The median of contacts sliding at mu (1 + 1e-4) and of a few just short of it: the seed
        # gives the angle to three figures (26.5 deg).
        ("vertical-plane obliquity within 0.5 deg of atan 0.5", 2e-5,
         lambda r: r["obliquity_deg"] >= np.degrees(np.arctan(0.5)) - 0.5),
        ("max contact force >= 24.639 N", 2e-5, lambda r: r["max_contact_N"] >= 24.639),
        ("first mechanism", 2e-5, lambda r: r["mechanism"]),
    ]),
    "dense": (4.5e-3, 51, [
        ("max contact force >= 28.069 N", 1e-4, lambda r: r["max_contact_N"] >= 28.069),
        ("max contact force >= 50.248 N", 4e-4, lambda r: r["max_contact_N"] >= 50.248),
        ("first mechanism", 4e-4, lambda r: r["mechanism"]),
        ("vertical-plane ratio >= 1.35", 4e-4, lambda r: r["ratio_vertical"] >= 1.35),
    ]),
}


def vertical_plane_obliquity(table):
    """Median angle (deg) of the disk-disk contact forces whose normal is nearer horizontal."""
    other = np.asarray(table["other"]).astype(str)
    fx, fy = np.asarray(table["fx_N"], dtype=float), np.asarray(table["fy_N"], dtype=float)
    rows = np.array([o.isdigit() for o in other]) & (np.abs(fx) > np.abs(fy))
    if not rows.any():
        return float("nan")
    return float(np.median(np.degrees(np.arctan2(np.abs(fy[rows]), np.abs(fx[rows])))))


def disk_compliances(state, disk):
    """Truss and elastic compliances (m/N) of one disk: its own load set and pure shear."""
    lattice, packing, material = state.lattice, state.packing, state.material
    e, nu, t = material.youngs_modulus_Pa, material.poisson_ratio, material.thickness_m
    nodes = lattice.disk_nodes[disk]
    slots = np.flatnonzero(nodes >= 0)
    nodes = nodes[slots]
    centre = np.array([packing.x_m[disk], packing.y_m[disk]])
    radius = float(packing.r_m[disk])
    offsets = lattice.node_xy[nodes] - centre
    normals = offsets / np.hypot(offsets[:, 0], offsets[:, 1])[:, None]
    tangents = np.column_stack([-normals[:, 1], normals[:, 0]])
    own = state.slot_forces.reshape(len(packing), -1, 2)[disk, slots]
    normal_force = np.clip(-(own * normals).sum(axis=1), 0.0, None)
    e_star = e / (2 * (1 - nu**2))
    half_width = np.sqrt(4 * np.maximum(normal_force, 1e-9) * (radius / 2) / (np.pi * t * e_star))
    core = hertz_core_radius(half_width, nu)[None]
    rim = RimDisplacements(offsets[None], radius=radius, youngs_modulus=e, poisson_ratio=nu, thickness=t)
    # The disk's truss: its bars' stiffnesses E A / L at the solved areas, weak bars included.
    index = {int(n): k for k, n in enumerate(nodes)}
    stiffness = np.zeros((2 * len(nodes), 2 * len(nodes)))
    for b in np.flatnonzero(lattice.bar_disk == disk):
        i, j = (index[int(n)] for n in lattice.bar_nodes[b])
        d = offsets[j] - offsets[i]
        length = float(np.hypot(*d))
        g = np.zeros(2 * len(nodes))
        g[2 * i:2 * i + 2], g[2 * j:2 * j + 2] = -d / length, d / length
        stiffness += e * state.areas[b] / length * np.outer(g, g)
    theta = np.arctan2(offsets[:, 1], offsets[:, 0])
    loads = {"own contact forces": own / np.max(np.hypot(own[:, 0], own[:, 1])),
             "pure shear cos(2 theta) t": np.cos(2 * theta)[:, None] * tangents}
    out = {}
    for name, force in loads.items():
        elastic = float((rim(force[None], core)[0] * force).sum())
        truss = float(force.ravel() @ np.linalg.lstsq(stiffness, force.ravel(), rcond=None)[0])
        out[name] = {"truss_m_per_N": truss, "elastic_m_per_N": elastic,
                     "truss_over_elastic": round(truss / elastic, 3)}
    out["nodes"] = len(nodes)
    out["residual_force_of_pure_shear_N"] = float(np.abs(loads["pure shear cos(2 theta) t"].sum(axis=0)).max())
    return out


def chord_shortenings(state, disk):
    """The disk's bars: their shortenings (m) in the truss and as chords of the elastic disk
    (``lattice.bar_shortenings``), and whether each is strong (a weak bar's length is the
    truss's geometry's, not eq. 3.19's)."""
    bars, truss, elastic = L.bar_shortenings(state)
    mine = state.lattice.bar_disk[bars] == disk
    return truss[mine], elastic[mine], ~state.weak[bars[mine]]


def increment_ratio(before, after, disk, elastic_phase):
    """|change of the truss's strong bars' lengths| / |change of the elastic disk's chords| over
    one increment. Carried, ``after.u`` is the increment itself (from the carried bar forces);
    whole, the total."""
    truss0, elastic0, strong0 = chord_shortenings(before, disk)
    truss1, elastic1, strong1 = chord_shortenings(after, disk)
    both = strong0 & strong1
    truss = truss1 if elastic_phase == "carried" else truss1 - truss0
    return float(np.linalg.norm(truss[both]) / np.linalg.norm((elastic1 - elastic0)[both]))


def run(kind, elastic_phase="carried"):
    strain, disk, targets = RUNS[kind]
    packing = L.loose_packing() if kind == "loose" else L.dense_packing()
    start = time.perf_counter()
    state = L.solve_vertical_load(packing, QUARTZ, 268.0)
    rows, states = [], []
    for step in L.simple_shear(packing, QUARTZ, 268.0, strain, elastic_phase=elastic_phase):
        if len(states) < 2:
            states.append(step.state)
        rows.append({"shear_strain": step.shear_strain, "mechanism": bool(step.mechanism),
                     "max_contact_N": float(step.measures["max_contact_N"]),
                     "ratio_vertical": float(step.measures["ratio_vertical"]),
                     "obliquity_deg": vertical_plane_obliquity(step.table)})
    out = {"packing": kind, "elastic_phase": elastic_phase, "sheared_to": rows[-1]["shear_strain"],
           "steps": len(rows),
           "seconds": round(time.perf_counter() - start, 1), "figures": [],
           "disk": disk, "disk_compliance": disk_compliances(state, disk),
           "increment_truss_over_elastic": round(increment_ratio(*states, disk, elastic_phase), 3)}
    for name, seed_strain, reached in targets:
        hit = next((r for r in rows if reached(r)), None)
        ours = None if hit is None else hit["shear_strain"]
        out["figures"].append({"figure": name, "seed_strain": seed_strain, "our_strain": ours,
                               "ratio": None if ours is None else round(ours / seed_strain, 1)})
    out["peak_ratio_vertical"] = round(max(r["ratio_vertical"] for r in rows), 3)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--packings", nargs="+", default=["loose", "dense"], choices=sorted(RUNS))
    parser.add_argument("--elastic-phase", choices=["carried", "total"], default="carried",
                        help="simple_shear's elastic_phase")
    args = parser.parse_args()
    print(machine_line(), flush=True)
    for kind in args.packings:
        print(json.dumps(run(kind, args.elastic_phase)), flush=True)


if __name__ == "__main__":
    main()
