"""Benchmark: pepe (PyPI ``pepe-granular``) and photolattice's full-field fit on the same frames.

Issue "Full-field force inversion", item 5. Held-out synthetic frames (our renderer,
balanced Newton-consistent forces, light field, blur and noise) in the low-fringe regime
pepe is made for. photolattice runs its whole pipeline (detection, contacts, fit); pepe
gets the true centres and radii (its own detection is a separate tool) and runs its
pipeline: ``initialForceSolve`` (gradient-squared guesses) then ``forceOptimize`` per
particle. pepe is installed only for this, in its own venv (it pins nothing, and needs
numba, lmfit, alphashape, rawpy, colour-science and opencv-contrib):

    python3 -m venv /tmp/pepevenv
    /tmp/pepevenv/bin/pip install pepe-granular numpy scipy lmfit numba matplotlib scikit-image \\
        alphashape rawpy colour-science tqdm scikit-learn IPython opencv-contrib-python-headless
    python bench/bench_pepe.py --pepe-python /tmp/pepevenv/bin/python

pepe's angles, checked against our Michell renderer on single disks (correlation 1.0 for
two- and three-force sets): a contact at beta sits at image angle theta = pi/2 - beta
(x right, y down), and its force points inward rotated by +alpha.
"""

import importlib

# First, before NumPy: the command line's floating-point loops (bench/pinned_arithmetic.py).
importlib.import_module("pinned_arithmetic")

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from photolattice.analysis import analyze_frame  # noqa: E402
from photolattice.optics import load_material  # noqa: E402
from photolattice.render import render_scene, scene_from_dict, synthetic_scene  # noqa: E402

DRIVER = r'''
import json, sys, time
import numpy as np
from pepe.analysis import initialForceSolve, forceOptimize
job = json.load(open(sys.argv[1]))
image = np.load(job["image"])
centers = np.array(job["centers_yx"], dtype=np.float64)
radii = np.array(job["radii"], dtype=np.float64)
t0 = time.perf_counter()
f, a, b = initialForceSolve(image, centers, radii, job["fsigma"], job["px_per_m"], brightfield=True)
guess_s = time.perf_counter() - t0
out = []
for k in range(len(centers)):
    t1 = time.perf_counter()
    try:
        ff, bb, aa, _ = forceOptimize(np.array(f[k], float), np.array(b[k], float), np.array(a[k], float), radii[k],
                                      centers[k], image, job["fsigma"], job["px_per_m"], True,
                                      forceBounds=(0, job["max_force"]))
        err = None
    except Exception as exc:  # pepe's own failures are reported, not fatal
        ff, bb, aa, err = np.zeros(0), np.zeros(0), np.zeros(0), repr(exc)
    out.append({"force": np.asarray(ff, float).tolist(), "beta": np.asarray(bb, float).tolist(),
                "alpha": np.asarray(aa, float).tolist(), "seconds": time.perf_counter() - t1, "error": err})
json.dump({"particles": out, "guess_seconds": guess_s}, open(job["out"], "w"))
'''


def frames(seeds, radius_px, n_disks, mean_force):
    for seed in seeds:
        spec = synthetic_scene(n_disks, radius_px, mean_force_N=mean_force, field="light", rng=seed)
        scene = scene_from_dict(spec)
        image = render_scene(scene, blur_px=0.8, noise=0.01, rim_px=2.0, rng=seed)
        yield seed, spec, scene, image


def truth_table(scene):
    c = scene.contacts
    return {k: np.asarray(c[k]) for k in ("disk", "other", "x_px", "y_px", "fx_N", "fy_N")}


def score(truth, disks_xy, found):
    """Errors of ``found`` (per disk: list of (x, y, fx, fy)) against the true contacts.

    A true contact carrying >= 5 % of the mean force is matched to the found force on the
    same disk whose contact point is nearest, within 20 degrees of rim angle.
    """
    mag = np.hypot(truth["fx_N"], truth["fy_N"])
    judged = mag >= 0.05 * mag[mag > 0].mean()
    rel, ang, got = [], [], 0
    for k in np.flatnonzero(judged):
        d = int(truth["disk"][k])
        cx, cy = disks_xy[d]
        t_angle = np.arctan2(truth["y_px"][k] - cy, truth["x_px"][k] - cx)
        best = None
        for x, y, fx, fy in found.get(d, []):
            diff = abs(np.angle(np.exp(1j * (np.arctan2(y - cy, x - cx) - t_angle))))
            if diff < np.radians(20) and (best is None or diff < best[0]):
                best = (diff, fx, fy)
        if best is None or not np.isfinite(best[1]):
            continue
        got += 1
        f_true = np.array([truth["fx_N"][k], truth["fy_N"][k]])
        f = np.array(best[1:])
        rel.append(abs(np.hypot(*f) - mag[k]) / mag[k])
        cos = np.clip(f @ f_true / (np.hypot(*f) * mag[k] + 1e-300), -1, 1)
        ang.append(np.degrees(np.arccos(cos)))
    n = int(judged.sum())
    return {"judged": n, "found": got, "median": float(np.median(rel)) if rel else np.nan,
            "p90": float(np.percentile(rel, 90)) if rel else np.nan,
            "direction_deg": float(np.median(ang)) if ang else np.nan}


def run_photolattice(spec, scene, image, record):
    xs = np.array([d["x_px"] for d in spec["disks"]])
    ys = np.array([d["y_px"] for d in spec["disks"]])
    rs = np.array([d["r_px"] for d in spec["disks"]])
    # The walls touch the outermost disks of the jammed packing.
    box = (float(np.min(xs - rs)), float(np.max(xs + rs)), float(np.min(ys - rs)), float(np.max(ys + rs)))
    t0 = time.perf_counter()
    disks, contacts = analyze_frame(image, image, radius_range=(0.8 * rs.min(), 1.2 * rs.max()),
                                    pnd_N_per_m=record.pnd_N_per_m, field="light", px_per_m=spec["px_per_m"],
                                    box_px=box, method="fit", fringe_constant_N_per_m=record.fringe_constant_N_per_m,
                                    thickness_m=record.thickness_m)
    seconds = time.perf_counter() - t0
    # Our detected disks -> the scene's disk ids (nearest centre).
    true_xy = np.array([[d["x_px"], d["y_px"]] for d in spec["disks"]])
    found = {}
    for k in range(len(contacts["disk"])):
        row = int(np.flatnonzero(disks["disk"] == contacts["disk"][k])[0])
        d = int(np.argmin(np.hypot(*(true_xy - [disks["x_px"][row], disks["y_px"][row]]).T)))
        found.setdefault(d, []).append((float(contacts["x_px"][k]), float(contacts["y_px"][k]),
                                        float(contacts["fx_N"][k]), float(contacts["fy_N"][k])))
    return found, seconds


def run_pepe(pepe_python, spec, image, record, tmp, max_force):
    image_path = tmp / "frame.npy"
    np.save(image_path, np.asarray(image, dtype=np.float64))
    job = {"image": str(image_path), "centers_yx": [[d["y_px"], d["x_px"]] for d in spec["disks"]],
           "radii": [d["r_px"] for d in spec["disks"]], "fsigma": record.fringe_constant_N_per_m,
           "px_per_m": spec["px_per_m"], "out": str(tmp / "pepe_out.json"), "max_force": max_force}
    (tmp / "job.json").write_text(json.dumps(job))
    (tmp / "driver.py").write_text(DRIVER)
    t0 = time.perf_counter()
    done = subprocess.run([pepe_python, str(tmp / "driver.py"), str(tmp / "job.json")], capture_output=True,
                          text=True, timeout=3600)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    result = json.loads((tmp / "pepe_out.json").read_text())
    found = {}
    for k, (p, d) in enumerate(zip(result["particles"], spec["disks"])):
        for f, b, a in zip(p["force"], p["beta"], p["alpha"]):
            theta = np.pi / 2 - b
            x, y = d["x_px"] + d["r_px"] * np.cos(theta), d["y_px"] + d["r_px"] * np.sin(theta)
            direction = theta + np.pi + a
            found.setdefault(k, []).append((x, y, f * np.cos(direction), f * np.sin(direction)))
    per_particle = [p["seconds"] for p in result["particles"]]
    failures = sum(p["error"] is not None for p in result["particles"])
    return found, seconds, per_particle, result["guess_seconds"], failures


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pepe-python", default="/tmp/pepevenv/bin/python")
    parser.add_argument("--seeds", type=int, nargs="+", default=[31, 32, 33])
    parser.add_argument("--radius-px", type=float, default=70.0)
    parser.add_argument("--disks", type=int, default=12)
    parser.add_argument("--mean-force", type=float, default=25.0,
                        help="N; 25 N puts the contacts of these PSM-1 disks at orders of about 0.3-3 "
                             "(pepe's force bounds are set to 0-8 x this)")
    parser.add_argument("--skip-pepe", action="store_true", help="run photolattice's side only")
    args = parser.parse_args()
    record = load_material("psm1")
    for seed, spec, scene, image in frames(args.seeds, args.radius_px, args.disks, args.mean_force):
        truth = truth_table(scene)
        disks_xy = {k: (d["x_px"], d["y_px"]) for k, d in enumerate(spec["disks"])}
        ours, t_ours = run_photolattice(spec, scene, image, record)
        runs = [("photolattice fit", ours, t_ours)]
        if not args.skip_pepe:
            with tempfile.TemporaryDirectory() as tmp:
                theirs, t_pepe, per_particle, guess_s, failures = run_pepe(args.pepe_python, spec, image, record,
                                                                           Path(tmp), 8 * args.mean_force)
            runs.append(("pepe", theirs, t_pepe))
        n = len(spec["disks"])
        for name, found, seconds in runs:
            s = score(truth, disks_xy, found)
            extra = (f", optimise median {np.median(per_particle):.2f} s/particle, guess {guess_s:.2f} s, "
                     f"{failures} failed" if name == "pepe" else "")
            print(f"seed {seed}, {n} disks, r = {args.radius_px:g} px: {name}: forces for {s['found']} of "
                  f"{s['judged']} contacts, median |dF/F| {s['median']:.3f}, p90 {s['p90']:.3f}, direction "
                  f"{s['direction_deg']:.2f} deg; {seconds:.1f} s ({seconds / n:.2f} s/particle{extra})",
                  flush=True)


if __name__ == "__main__":
    main()
