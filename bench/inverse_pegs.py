"""The inverse loop of the seed's recommendation 4 (Part I 5.1) on the real PeGS frames.

frame -> detected disks and walls -> full-field fit of the contact forces (measured) ->
the lattice type model of the detected packing, loaded on its platen with the measured
top-wall force -> predicted forces -> comparison. No target: this is the first time the
model meets these data. Needs ../shared/data. Run from the repository root:

    python bench/inverse_pegs.py            # the four Step09 frames
"""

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
from real_fit_pegs import DATA, PX_PER_M, fit_frame  # noqa: E402

#: Contact tolerance of the lattice on the detected packing (fraction of the radii sum).
CONTACT_RTOL = 0.025


def _median_neighbour_gap(disks):
    """Median rim gap between each disk and its nearest neighbour, px."""
    from scipy.spatial import cKDTree

    xy = np.column_stack([disks["x_px"], disks["y_px"]]).astype(float)
    r = np.asarray(disks["r_px"], float)
    dist, idx = cKDTree(xy).query(xy, k=2)
    return float(np.median(dist[:, 1] - r - r[idx[:, 1]]))


def inverse_loop(frame, *, material="psm1"):
    """Measured and predicted tables of one frame, and the comparison."""
    record = load_material(material)
    disks, contacts = fit_frame(frame, material=material)
    other = np.asarray(contacts["other"]).astype(str)
    top = float(np.nansum(np.abs(np.asarray(contacts["fy_N"], float)[other == "top"])))
    # Detected radii sit on the inner edge of the dark rims: touching disks show gaps of 4-6 px
    # (the analysis bridges them with its gap tolerance). For the lattice the disks get half the
    # median gap of each disk's nearest neighbour back, and contacts are found within 2.5 %.
    table = dict(disks)
    table["r_px"] = np.asarray(disks["r_px"], float) + 0.5 * _median_neighbour_gap(disks)
    packing = lattice.packing_from_table(table, px_per_m=PX_PER_M, name="PeGS frame")
    mat = lattice.DiskMaterial(record.youngs_modulus_Pa, record.poisson_ratio, record.friction_coefficient,
                               record.thickness_m, record.name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        state, dropped = lattice.solve_held_disks(packing, mat, top, gap_rtol=CONTACT_RTOL)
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
