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


def test_a_rotated_scene_keeps_every_disk_balanced_and_its_wall_contacts_on_its_walls():
    from photolattice.render import rotated_scene

    spec = synthetic_scene(12, 60.0, mean_force_N=50.0, rng=4)
    same, _ = rotated_scene(spec, 0.0)
    assert same["shape"] == spec["shape"]
    for a, b in zip(same["disks"] + same["contacts"], spec["disks"] + spec["contacts"]):
        for key in ("x_px", "y_px", "fx_N", "fy_N"):
            if key in a:
                assert a[key] == pytest.approx(b[key], abs=1e-9)
    turned, walls = rotated_scene(spec, 37.0)
    h, w = turned["shape"]
    centre = {d["disk"]: np.array([d["x_px"], d["y_px"]]) for d in turned["disks"]}
    for disk, c in centre.items():
        assert 0 < c[0] < w and 0 < c[1] < h
        rows = [k for k in turned["contacts"] if k["disk"] == disk]
        force = np.array([[k["fx_N"], k["fy_N"]] for k in rows])
        arm = np.array([[k["x_px"], k["y_px"]] for k in rows]) - c
        scale = np.abs(force).sum() + 1e-12
        assert np.abs(force.sum(axis=0)).max() <= 1e-9 * scale
        assert abs(np.sum(arm[:, 0] * force[:, 1] - arm[:, 1] * force[:, 0])) <= 1e-9 * scale * 60.0
    names = {"top": 0, "right": 1, "bottom": 2, "left": 3}
    for k in turned["contacts"]:
        if k["other"] in names:
            x1, y1, x2, y2 = walls[names[k["other"]]]
            # distance from the contact point to its wall's line
            d = abs((x2 - x1) * (y1 - k["y_px"]) - (x1 - k["x_px"]) * (y2 - y1)) / np.hypot(x2 - x1, y2 - y1)
            assert d < 0.6
