"""Benchmark: a filmed shear test in closed loop, through ``photolattice compare --sequence``.

The lattice type model shears the seed's loose packing (Part I, 12 x 8 disks of 2.54 mm, here
in PSM-1 so that the forces show fringes) under its vertical load; the steps nearest a few
strains are rendered as light-field frames (70 px a radius, blur 0.8 px, noise 1 %, one seed per
frame), each frame is analysed by the full-field fit (or the ROI method) as ``analyze`` would,
and the measured sequence is compared with the prediction frame by frame. The renderer uses the
exact Michell disk solution and the analysis its own fit: they share physics, not code paths.
The walls are the step's box (upright): the side walls' turn, gamma H at the top, is under a
pixel up to 0.1 % on this packing. Prints each frame's errors and the network measures of
both sides, and the time of each stage. Run from the repository root:

    python bench/bench_sequence.py
    python bench/bench_sequence.py --strain 0.002 --frames 5 --method roi
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import machine_line  # noqa: E402
from photolattice import io as plio  # noqa: E402
from photolattice import lattice  # noqa: E402
from photolattice.analysis import ANALYSIS_CONTACT_COLUMNS, analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_scene, scene_from_dict  # noqa: E402
from photolattice_cli import main as cli  # noqa: E402
from photolattice_cli.demo import scene_of_prediction  # noqa: E402


def _concat(tables):
    return {k: np.concatenate([np.asarray(t[k], dtype=object if k in ("other", "state", "method") else None)
                               for t in tables]) for k in tables[0]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strain", type=float, default=0.001, help="the test's last shear strain")
    parser.add_argument("--frames", type=int, default=6, help="frames, evenly spaced in strain from 0")
    parser.add_argument("--load", type=float, default=268.0, help="vertical load, N")
    parser.add_argument("--method", choices=["fit", "roi"], default="fit")
    parser.add_argument("--radius-px", type=float, default=70.0)
    args = parser.parse_args()
    print(machine_line(), flush=True)
    record = load_material("psm1")
    material = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio, record.friction_coefficient,
                                    record.thickness_m, record.name)
    initial = lattice.loose_packing()
    t0 = time.perf_counter()
    steps = list(lattice.simple_shear(initial, material, args.load, args.strain))
    t_simulate = time.perf_counter() - t0
    strains = np.array([s.shear_strain for s in steps])
    targets = np.linspace(0.0, args.strain, args.frames)
    chosen = [int(np.argmin(np.abs(strains - g))) for g in targets]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        predicted, measured = tmp / "predicted", tmp / "measured"
        predicted.mkdir()
        measured.mkdir()
        plio.write_table(predicted / "contacts.csv", _concat([s.table for s in steps]))
        plio.write_table(predicted / "disks.csv", _concat([lattice.step_disk_table(s, initial) for s in steps]))
        m_disks, m_contacts, t_render, t_analyse = [], [], 0.0, 0.0
        for frame, k in enumerate(chosen):
            step = steps[k]
            t1 = time.perf_counter()
            spec, box = scene_of_prediction(step.packing, step.table, record, radius_px=args.radius_px)
            image = render_scene(scene_from_dict(spec), bit_depth=16, blur_px=0.8, noise=0.01, rim_px=2.0,
                                 rng=100 + frame)
            t2 = time.perf_counter()
            disks, contacts = analyze_frame(
                image, image, radius_range=(0.8 * args.radius_px, 1.25 * args.radius_px),
                pnd_N_per_m=record.pnd_N_per_m, field="light", px_per_m=spec["px_per_m"], box_px=box,
                method=args.method, fringe_constant_N_per_m=record.fringe_constant_N_per_m,
                thickness_m=record.thickness_m, frame=frame)
            t_render += t2 - t1
            t_analyse += time.perf_counter() - t2
            m_disks.append(disks)
            m_contacts.append({c: contacts[c] for c in ANALYSIS_CONTACT_COLUMNS})
        plio.write_table(measured / "disks.csv", _concat(m_disks))
        plio.write_table(measured / "contacts.csv", _concat(m_contacts))
        out = tmp / "sequence"
        t3 = time.perf_counter()
        per_frame = args.strain / (args.frames - 1)
        result = CliRunner().invoke(cli, ["compare", str(measured), str(predicted), "--sequence", "0",
                                          repr(per_frame), "--out", str(out)])
        t_compare = time.perf_counter() - t3
        if result.exit_code != 0:
            print(result.output)
            raise SystemExit(1)
        table = plio.read_table(out / "sequence.csv")
    print(f"loose 12 x 8, PSM-1, {args.load:g} N, shear to {args.strain:g}: {len(steps)} steps in {t_simulate:.1f} s; "
          f"{args.frames} frames rendered in {t_render:.1f} s, analysed ({args.method}) in {t_analyse:.1f} s, "
          f"compared in {t_compare:.1f} s")
    print(f"{'frame':>5} {'strain %':>9} {'step':>5} {'matched':>8} {'median err':>11} {'rank':>6} "
          f"{'Z m / p':>12} {'a m / p':>14} {'force a m / p':>14} {'stress m / p':>14}")
    for i in range(len(table["frame"])):
        def pair(name, fmt=".3f"):
            return f"{table['measured_' + name][i]:{fmt}} / {table['predicted_' + name][i]:{fmt}}"
        print(f"{table['frame'][i]:>5} {100 * table['shear_strain'][i]:>9.3f} {table['step'][i]:>5} "
              f"{table['matched_contacts'][i]:>8} {table['magnitude_err_median'][i]:>10.2%} "
              f"{table['rank_correlation'][i]:>6.3f} {pair('backbone_coordination', '.2f'):>12} "
              f"{pair('fabric_anisotropy'):>14} {pair('force_anisotropy'):>14} {pair('stress_ratio'):>14}")
    print(json.dumps({"steps": len(steps), "simulate_s": round(t_simulate, 2), "render_s": round(t_render, 2),
                      "analyse_s": round(t_analyse, 2), "compare_s": round(t_compare, 2),
                      "magnitude_err_median": [round(float(v), 4) for v in table["magnitude_err_median"]],
                      "rank_correlation": [round(float(v), 4) for v in table["rank_correlation"]]}))


if __name__ == "__main__":
    main()
