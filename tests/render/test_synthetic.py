import numpy as np
import pytest

from photolattice.elastic import equilibrium_residual
from photolattice.render import scene_from_dict
from photolattice.render.synthetic import synthetic_scene


@pytest.mark.parametrize("seed", [0, 1])
def test_synthetic_scene_is_jammed_balanced_and_newton_consistent(seed):
    spec = synthetic_scene(24, 40.0, mean_force_N=50.0, friction=0.3, rng=seed)
    scene = scene_from_dict(spec)  # validates rims, Newton pairs and per-disk balance
    d, c = scene.disks, scene.contacts
    assert len(d["disk"]) == 24 and set(np.round(d["r_px"], 6)) == {40.0, 56.0}
    per_disk = np.bincount(c["disk"], minlength=24)
    assert per_disk.mean() > 3.0  # jammed near isostaticity: about four contacts a disk in the bulk
    for k, (cx, cy, r) in enumerate(zip(d["x_px"], d["y_px"], d["r_px"])):
        rows = c["disk"] == k
        points = np.column_stack([c["x_px"][rows], c["y_px"][rows]])
        forces = np.column_stack([c["fx_N"][rows], c["fy_N"][rows]])
        force, torque = equilibrium_residual((cx, cy), points, forces)
        assert np.abs(force).max() < 1e-6 * 50 and abs(torque) < 1e-6 * 50 * r
        n = (points - (cx, cy)) / r
        normal = -(forces * n).sum(axis=1)
        tangential = -forces[:, 0] * n[:, 1] + forces[:, 1] * n[:, 0]
        assert np.all(normal > -1e-6) and np.all(np.abs(tangential) <= 0.3 * normal + 1e-6)
    # tangential parts are present, not all zero
    assert np.abs(spec_tangential(spec)).max() > 1.0


def spec_tangential(spec):
    centres = {d["disk"]: (d["x_px"], d["y_px"]) for d in spec["disks"]}
    out = []
    for row in spec["contacts"]:
        cx, cy = centres[row["disk"]]
        n = np.array([row["x_px"] - cx, row["y_px"] - cy])
        n /= np.hypot(*n)
        out.append(-row["fx_N"] * n[1] + row["fy_N"] * n[0])
    return np.array(out)


def test_synthetic_scene_is_reproducible():
    a = synthetic_scene(10, 30.0, mean_force_N=20.0, rng=5)
    b = synthetic_scene(10, 30.0, mean_force_N=20.0, rng=5)
    assert a == b
