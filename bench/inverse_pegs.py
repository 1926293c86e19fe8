"""The inverse loop of the seed's recommendation 4 (Part I 5.1) on the real PeGS frames.

frame -> detected disks and walls -> full-field fit of the contact forces (measured) ->
the lattice type model of the detected packing, loaded on its platen with the measured
top-wall force -> predicted forces -> comparison. No target: this is the first time the
model meets these data. Needs ../shared/data. Run from the repository root:

    python bench/inverse_pegs.py            # the four Step09 frames
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice import io as plio  # noqa: E402
from photolattice import lattice  # noqa: E402
from photolattice.compare import compare_tables  # noqa: E402
from photolattice.optics import load_material  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from real_fit_pegs import DATA, fit_frame  # noqa: E402

def inverse_loop(frame, *, material="psm1"):
    """Measured and predicted tables of one frame, and the comparison."""
    record = load_material(material)
    disks, contacts = fit_frame(frame, material=material)
    other = np.asarray(contacts["other"]).astype(str)
    top = float(np.nansum(np.abs(np.asarray(contacts["fy_N"], float)[other == "top"])))
    # As `photolattice simulate` takes a disks.csv that an analysis wrote: the lattice stands on
    # the analysis's contacts, the radii changed so that those pairs touch (detected rims lie
    # inside the physical ones: touching disks show gaps of 4-6 px), the rattlers left out.
    pairs = [(int(d), o) for d, o in zip(np.asarray(contacts["disk"]), other)
             if o in lattice.WALL_CODES or o.lstrip("-").isdigit()]
    packing = lattice.close_touching_gaps(lattice.packing_from_table(disks, name="PeGS frame"), pairs)
    mat = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio, record.friction_coefficient,
                               record.thickness_m, record.name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        state, dropped = lattice.solve_held_disks(packing, mat, top, pairs=pairs)
    predicted = (lattice.lattice_disk_table(state), lattice.lattice_contact_table(state))
    comparison = compare_tables(disks, contacts, *predicted)
    return comparison, {"measured_top_N": top, "dropped_floating": dropped,
                        "lattice_contacts": int(len(state.lattice.contacts)),
                        "measured_contact_rows": int(len(contacts["disk"]))}


def main():
    import argparse

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4])
    args = parser.parse_args()
    for k in args.frames:
        t0 = time.perf_counter()
        frame = plio.read_image(DATA / f"Step09-000{k}.jpg")
        comparison, extra = inverse_loop(frame)
        m = comparison.metrics
        row = {"frame": f"Step09-000{k}", "seconds": round(time.perf_counter() - t0, 1), **extra,
               **{key: m[key] for key in ("matched_disks", "unmatched_disks", "matched_contacts",
                                          "matched_contacts_with_measured_force", "magnitude_err_median",
                                          "magnitude_err_p90", "angle_err_deg_median", "rank_correlation",
                                          "strong_chain_overlap", "measured_balance_median")},
               "wall_loads": m["wall_loads"]}
        print(json.dumps(row, default=float), flush=True)


if __name__ == "__main__":
    main()
