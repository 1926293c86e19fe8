"""How far the full-field fit's ``uncertainty_N`` can be trusted (issue "Full-field force inversion", item 3).

``uncertainty_N`` is one standard deviation of a contact's force vector from the Jacobian at the
optimum, with the misfit's variance scaled by its correlation area
(:func:`photolattice.analysis.fit.residual_correlation_area`): u^2 = var(F_x) + var(F_y). Were
it exact, |error| / u for a 2-D Gaussian error would have a median of 0.83 and a 90th
percentile of 1.52 where the error is isotropic, and 0.67 and 1.64 where it lies along one
direction (a Rayleigh and a half-normal distribution; before session 42 this said 2.15, the
90th percentile for a u that is the standard deviation of each component). The magnitude's own
uncertainty (``magnitude_uncertainty_N``, sqrt(n^T C n)) against the magnitude's error, and the
direction's (``direction_uncertainty_deg``) against the angle between the lines of action, are
one-dimensional ratios: calibrated, a median of 0.67 and a 90th percentile of 1.64. Printed:
- held-out synthetic frames (seeds 21-23, as ``bench_fit.py``): |F_raw - F_true| / u over the
  contacts carrying >= 5 % of the frame's mean force;
- the real PeGS Step09 frames (needs ../shared/data; skipped without it): for each disk-disk
  pair fitted on both sides, |F_a + F_b| / sqrt(u_a^2 + u_b^2), which needs no truth. Since
  session 42 each frame widens its bars by this ratio's median over sqrt(ln 2) (pipeline
  ``_calibrate_bars``), so this median is 0.83 or below by construction; the magnitude's and the
  direction's ratios are not set by it.
Run from the repository root:

    python bench/fit_uncertainty.py
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_fit  # noqa: E402
import real_fit_pegs  # noqa: E402
from photolattice import io as plio  # noqa: E402


def synthetic_ratios(seed):
    """(vector, magnitude, direction, final magnitude) ratios: |F_raw - F_true| / u, ||F_raw| -
    |F_true|| / u_magnitude, the angle between their lines of action over u_direction, and the
    final force's ||F| - |F_true|| over final_magnitude_uncertainty_N (where the packing-level
    step gave it)."""
    spec, image = bench_fit.synthetic_frame(seed)
    _, contacts = bench_fit.fit_frame(spec, image)
    truth_xy = np.array([[c["x_px"], c["y_px"]] for c in spec["contacts"]])
    truth = np.array([[c["fx_N"], c["fy_N"]] for c in spec["contacts"]])
    found = np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)
    dist, index = cKDTree(truth_xy).query(found)
    raw = np.column_stack([contacts["fx_raw_N"], contacts["fy_raw_N"]]).astype(float)
    true = truth[index]
    # The nearest truth row may be the other side of the contact (the opposite force).
    error = np.minimum(np.hypot(*(raw - true).T), np.hypot(*(raw + true).T))
    magnitude_error = np.abs(np.hypot(*raw.T) - np.hypot(*true.T))
    angle_error = _line_angle_deg(raw, true)
    final = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    final_error = np.abs(np.hypot(*final.T) - np.hypot(*true.T))
    u_final = np.asarray(contacts["final_magnitude_uncertainty_N"], float)
    u = np.asarray(contacts["uncertainty_N"], float)
    u_magnitude = np.asarray(contacts["magnitude_uncertainty_N"], float)
    u_direction = np.asarray(contacts["direction_uncertainty_deg"], float)
    keep = ((dist < 3.0) & (np.asarray(contacts["method"]).astype(str) == "fit") & np.isfinite(u) & (u > 0)
            & (u_magnitude > 0) & (u_direction > 0) & (np.hypot(*true.T) >= 0.05 * np.hypot(*truth.T).mean()))
    joint = keep & np.isfinite(u_final) & (u_final > 0)
    return (error[keep] / u[keep], magnitude_error[keep] / u_magnitude[keep], angle_error[keep] / u_direction[keep],
            final_error[joint] / u_final[joint])


def _line_angle_deg(a, b):
    """Angle between the lines of action of force rows ``a`` and ``b``, deg (0-90)."""
    cos = np.abs(np.sum(a * b, axis=1)) / np.maximum(np.hypot(*a.T) * np.hypot(*b.T), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def real_ratios(path):
    """(vector, magnitude, direction) ratios over the pairs fitted on both sides: |F_a + F_b| /
    sqrt(u_a^2 + u_b^2), and ||F_a| - |F_b|| and the angle between the two lines of action over
    the magnitude and direction uncertainties combined likewise."""
    _, contacts = real_fit_pegs.fit_frame(plio.read_image(path))
    disk = np.asarray(contacts["disk"]).astype(str)
    other = np.asarray(contacts["other"]).astype(str)
    raw = np.column_stack([contacts["fx_raw_N"], contacts["fy_raw_N"]]).astype(float)
    u = np.asarray(contacts["uncertainty_N"], float)
    u_magnitude = np.asarray(contacts["magnitude_uncertainty_N"], float)
    u_direction = np.asarray(contacts["direction_uncertainty_deg"], float)
    row = {(d, o): k for k, (d, o) in enumerate(zip(disk, other))}
    vector, magnitude, direction = [], [], []
    for k, (d, o) in enumerate(zip(disk, other)):
        mate = row.get((o, d))
        if mate is None or mate < k:
            continue
        combined = np.hypot(u[k], u[mate])
        combined_magnitude = np.hypot(u_magnitude[k], u_magnitude[mate])
        combined_direction = np.hypot(u_direction[k], u_direction[mate])
        if (np.isfinite(combined) and combined > 0 and combined_magnitude > 0 and combined_direction > 0
                and np.all(np.isfinite(raw[[k, mate]]))):
            vector.append(float(np.hypot(*(raw[k] + raw[mate])) / combined))
            magnitude.append(float(abs(np.hypot(*raw[k]) - np.hypot(*raw[mate])) / combined_magnitude))
            direction.append(float(_line_angle_deg(raw[[k]], raw[[mate]])[0] / combined_direction))
    return np.array(vector), np.array(magnitude), np.array(direction)


def summary(name, ratios, exact="median 0.67-0.83, 90th percentile 1.52-1.64"):
    print(f"{name}: {len(ratios)} contacts, median {np.median(ratios):.2f}, 90th percentile "
          f"{np.percentile(ratios, 90):.2f} (exact: {exact})", flush=True)


#: A calibrated one-dimensional error (the magnitude's, the direction's): the half-normal's median and p90.
EXACT_ONE_DIMENSIONAL = "median 0.67, 90th percentile 1.64"


def main():
    warnings.simplefilter("ignore", RuntimeWarning)
    synthetic = [synthetic_ratios(seed) for seed in (21, 22, 23)]
    summary("synthetic seeds 21-23, |F_raw - F_true| / u", np.concatenate([r[0] for r in synthetic]))
    summary("synthetic seeds 21-23, ||F_raw| - |F_true|| / u_magnitude", np.concatenate([r[1] for r in synthetic]),
            EXACT_ONE_DIMENSIONAL)
    summary("synthetic seeds 21-23, line-of-action angle / u_direction", np.concatenate([r[2] for r in synthetic]),
            EXACT_ONE_DIMENSIONAL)
    summary("synthetic seeds 21-23, final ||F| - |F_true|| / final_magnitude_uncertainty_N",
            np.concatenate([r[3] for r in synthetic]), EXACT_ONE_DIMENSIONAL)
    frames = [real_fit_pegs.DATA / f"Step09-000{k}.jpg" for k in (1, 2, 3, 4)]
    if all(path.exists() for path in frames):
        real = [real_ratios(path) for path in frames]
        summary("PeGS Step09-0001..4, |F_a + F_b| / sqrt(u_a^2 + u_b^2)", np.concatenate([r[0] for r in real]))
        summary("PeGS Step09-0001..4, ||F_a| - |F_b|| / sqrt(u_magnitude_a^2 + u_magnitude_b^2)",
                np.concatenate([r[1] for r in real]), EXACT_ONE_DIMENSIONAL)
        summary("PeGS Step09-0001..4, angle between the lines of action / sqrt(u_direction_a^2 + u_direction_b^2)",
                np.concatenate([r[2] for r in real]), EXACT_ONE_DIMENSIONAL)
    else:
        print("PeGS frames not found (../shared/data): real-frame figures skipped")


if __name__ == "__main__":
    main()
