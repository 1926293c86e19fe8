"""Benchmark: a comparison report for a 200-disk frame (issue "Compare", target < 10 s).

The predicted side is a 203-disk hexagonal packing of 0.75 in PSM-1 disks (14 rows of 15 and
14) solved by the lattice type model; the
measured side is the same state written as an ``analyze`` output would be (pixels, y
down, forces with a few per cent of scatter) with the frame rendered from it. What is
timed is ``photolattice compare MEASURED PREDICTED --image FRAME --out DIR``: alignment,
matching, metrics, every picture (the prediction's fringes rendered too) and the page.
Run from the repository root:

    python bench/bench_compare.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from photolattice import io as plio  # noqa: E402
from photolattice import lattice  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_scene, scene_from_dict  # noqa: E402
from photolattice_cli import main as cli  # noqa: E402
from photolattice_cli.demo import scene_of_prediction  # noqa: E402


def main():
    record = load_material("psm1")
    material = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio, record.friction_coefficient,
                                    record.thickness_m, record.name)
    packing = lattice.dense_packing(columns=15, rows=14, diameter_m=0.01905)
    state = lattice.solve_vertical_load(packing, material, 1200.0)
    p_contacts = lattice.lattice_contact_table(state)
    p_disks = lattice.lattice_disk_table(state)
    spec, box = scene_of_prediction(packing, p_contacts, record, radius_px=30.0)
    frame = render_scene(scene_from_dict(spec), bit_depth=16, blur_px=0.8, noise=0.01, rng=0)
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        plio.write_table(tmp / "predicted" / "contacts.csv", p_contacts)
        plio.write_table(tmp / "predicted" / "disks.csv", p_disks)
        disks = {"frame": np.zeros(len(spec["disks"]), int), "disk": [d["disk"] for d in spec["disks"]],
                 "x_px": [d["x_px"] for d in spec["disks"]], "y_px": [d["y_px"] for d in spec["disks"]],
                 "r_px": [d["r_px"] for d in spec["disks"]]}
        c = spec["contacts"]
        scatter = 1 + 0.03 * rng.standard_normal(len(c))
        contacts = {"frame": np.zeros(len(c), int), "disk": [x["disk"] for x in c], "other": [x["other"] for x in c],
                    "x_px": [x["x_px"] for x in c], "y_px": [x["y_px"] for x in c],
                    "fx_N": np.array([x["fx_N"] for x in c]) * scatter,
                    "fy_N": np.array([x["fy_N"] for x in c]) * scatter, "method": ["fit"] * len(c)}
        plio.write_table(tmp / "measured" / "disks.csv", disks)
        plio.write_table(tmp / "measured" / "contacts.csv", contacts)
        plio.write_json(tmp / "measured" / "summary.json", {"parameters": {"material": "psm1", "field": "light"}})
        plio.write_image(tmp / "frame.png", frame)
        times = []
        for _ in range(3):
            start = time.perf_counter()
            result = CliRunner().invoke(cli, ["compare", str(tmp / "measured"), str(tmp / "predicted"), "--image",
                                              str(tmp / "frame.png"), "--out", str(tmp / "cmp")])
            times.append(time.perf_counter() - start)
            assert result.exit_code == 0, result.output
        print(f"{len(packing)} disks, frame {frame.shape[1]} x {frame.shape[0]} px: report in "
              f"best {min(times):.2f} s, median {np.median(times):.2f} s (3 runs); {result.output.strip()}")


if __name__ == "__main__":
    main()
