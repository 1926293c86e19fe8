import copy
import json

import numpy as np
import pytest

from photolattice import InputError
from photolattice.render import scene_from_dict, scene_truth_tables


@pytest.fixture
def chain(fixtures_dir):
    return json.loads((fixtures_dir / "scenes" / "chain3.json").read_text())


@pytest.fixture
def four(fixtures_dir):
    return json.loads((fixtures_dir / "scenes" / "four_forces.json").read_text())


def test_material_supplies_thickness_and_fringe_constant(chain):
    scene = scene_from_dict(chain)
    assert scene.thickness_m == pytest.approx(0.00635)
    assert scene.fringe_constant_N_per_m == pytest.approx(16111.7)
    explicit = scene_from_dict({**chain, "thickness_m": 0.003})
    assert explicit.thickness_m == 0.003


def test_newtons_third_law_completes_the_other_side(chain):
    scene = scene_from_dict(chain)
    c = scene.contacts
    assert len(c["disk"]) == 6  # 4 listed, 2 added
    for a, b in ((0, "1"), (1, "2")):
        i = np.flatnonzero((c["disk"] == a) & (c["other"] == b))[0]
        j = np.flatnonzero((c["disk"] == int(b)) & (c["other"] == str(a)))[0]
        assert c["fx_N"][i] == -c["fx_N"][j] and c["fy_N"][i] == -c["fy_N"][j]
        assert (c["x_px"][i], c["y_px"][i]) == (c["x_px"][j], c["y_px"][j])


def test_truth_tables_columns_and_components(four):
    scene = scene_from_dict(four)
    disks, contacts = scene_truth_tables(scene)
    assert list(disks) == ["frame", "disk", "x_px", "y_px", "r_px", "x_m", "y_m", "r_m"]
    assert list(contacts) == ["frame", "disk", "other", "x_px", "y_px", "fx_N", "fy_N",
                              "normal_N", "tangential_N", "method"]
    assert disks["r_m"][0] == pytest.approx(0.75 * 0.0254 / 2)
    magnitude = np.hypot(contacts["fx_N"], contacts["fy_N"])
    np.testing.assert_allclose(np.hypot(contacts["normal_N"], contacts["tangential_N"]), magnitude)
    assert np.all(contacts["normal_N"] > 0)  # every chord force presses into the disk
    assert np.abs(contacts["tangential_N"]).min() > 10  # the fixture has tangential parts
    assert abs(contacts["tangential_N"].sum()) < 1e-6  # torque balance on a disk


def first_line(exc):
    text = str(exc.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize("mutate, field", [
    (lambda s: s.pop("shape"), "shape"),
    (lambda s: s.update(shape=[0, 10]), "scene.shape"),
    (lambda s: s.update(px_per_m="lots"), "scene.px_per_m"),
    (lambda s: s.update(field="polarised"), "scene.field"),
    (lambda s: s["disks"][1].update(r_px=-3), "scene.disks[1].r_px"),
    (lambda s: s["disks"][1].update(r_px=0), "scene.disks[1].r_px"),
    (lambda s: s["disks"][2].pop("y_px"), "scene.disks[2]"),
    (lambda s: s["disks"][2].update(disk=0), "scene.disks[2].disk"),
    (lambda s: s.update(material="unobtainium"), "unknown material"),
    (lambda s: (s.pop("material"), s.update(fringe_constant_N_per_m=1e4)), "thickness_m"),
    (lambda s: s["contacts"][0].update(y_px=s["contacts"][0]["y_px"] - 1.5), "scene.contacts[0]"),
    (lambda s: s["contacts"][0].update(fy_N=250.0), "scene.contacts of disk 0"),
    (lambda s: s["contacts"][1].update(other=7), "scene.contacts[1].other"),
    (lambda s: s["contacts"][1].update(other="ceiling"), "scene.contacts[1].other"),
    (lambda s: s["contacts"][2].update(disk=9), "scene.contacts[2].disk"),
    (lambda s: s["contacts"][3].pop("fx_N"), "scene.contacts[3]"),
    (lambda s: s.update(contacts={"a": 1}), "scene.contacts"),
])
def test_bad_scenes_name_the_field(chain, mutate, field):
    spec = copy.deepcopy(chain)
    mutate(spec)
    with pytest.raises(InputError) as info:
        scene_from_dict(spec)
    assert field in first_line(info)


def test_unbalanced_disk_reports_residuals(chain):
    spec = copy.deepcopy(chain)
    spec["contacts"][0]["fx_N"] = 12.0
    with pytest.raises(InputError) as info:
        scene_from_dict(spec)
    message = first_line(info)
    assert "residual force (12, 0) N" in message and "residual torque" in message


def test_both_sides_must_obey_newtons_third_law(chain):
    spec = copy.deepcopy(chain)
    spec["contacts"].append({"disk": 1, "other": 0, "x_px": 100.0, "y_px": 130.0, "fx_N": 0.0, "fy_N": 290.0})
    with pytest.raises(InputError, match="Newton's third law"):
        scene_from_dict(spec)
    spec["contacts"][-1]["fy_N"] = 300.0
    assert len(scene_from_dict(spec).contacts["disk"]) == 6
