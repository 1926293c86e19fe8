"""The contact network of a packing (compare.network): coordination, rattlers, fabric, stress."""

import numpy as np
import pytest

from photolattice.compare import NETWORK_COLUMNS, contact_network, network_table

COLUMNS = ("disk", "other", "x_m", "y_m", "fx_N", "fy_N")


def _tables(centres, radius=1.0):
    disks = {"disk": np.arange(len(centres)), "x_m": np.array([c[0] for c in centres], dtype=float),
             "y_m": np.array([c[1] for c in centres], dtype=float), "r_m": np.full(len(centres), radius)}
    return disks, {k: [] for k in COLUMNS}


def _press(disks, contacts, a, b, normal, tangential=0.0):
    """Disks a and b pressed together: ``normal`` N along their centres' line, ``tangential`` N
    across it (on b; the opposite on a)."""
    xa, ya, xb, yb = disks["x_m"][a], disks["y_m"][a], disks["x_m"][b], disks["y_m"][b]
    n = np.array([xb - xa, yb - ya]) / np.hypot(xb - xa, yb - ya)
    t = np.array([-n[1], n[0]])
    point = np.array([xa, ya]) + disks["r_m"][a] * n
    on_b = normal * n + tangential * t
    for d, o, f in ((a, b, -on_b), (b, a, on_b)):
        for key, value in zip(COLUMNS, (d, str(o), point[0], point[1], f[0], f[1])):
            contacts[key].append(value)


def _wall(disks, contacts, d, direction, force, name):
    """Disk d pressed by a wall on its side ``direction`` (a unit vector) with ``force`` N."""
    direction = np.asarray(direction, dtype=float)
    point = np.array([disks["x_m"][d], disks["y_m"][d]]) + disks["r_m"][d] * direction
    f = -force * direction
    for key, value in zip(COLUMNS, (d, name, point[0], point[1], f[0], f[1])):
        contacts[key].append(value)


def _square(n_side, force=2.0, radius=1.0):
    """An n x n square packing in a box, every contact pressed by ``force`` N."""
    centres = [(radius * (1 + 2 * i), radius * (1 + 2 * j)) for j in range(n_side) for i in range(n_side)]
    disks, contacts = _tables(centres, radius)
    for j in range(n_side):
        for i in range(n_side):
            k = j * n_side + i
            if i + 1 < n_side:
                _press(disks, contacts, k, k + 1, force)
            if j + 1 < n_side:
                _press(disks, contacts, k, k + n_side, force)
            for cond, direction, name in ((i == 0, (-1, 0), "left"), (i == n_side - 1, (1, 0), "right"),
                                          (j == 0, (0, -1), "bottom"), (j == n_side - 1, (0, 1), "top")):
                if cond:
                    _wall(disks, contacts, k, direction, force, name)
    return disks, contacts


def _square_with_a_dangling_line():
    """A loaded 3 x 3 square packing and a line of two disks (9, 10) off its top right disk."""
    disks, contacts = _square(3)
    for key, value in (("disk", [9, 10]), ("x_m", [7.0, 9.0]), ("y_m", [5.0, 5.0]), ("r_m", [1.0, 1.0])):
        disks[key] = np.concatenate([disks[key], value])
    _press(disks, contacts, 8, 9, 2.0)
    _press(disks, contacts, 9, 10, 2.0)
    return disks, contacts


def _pairs(angles_deg, forces, radius=1.0):
    """Separate pairs of touching disks, one pair per angle, pressed by its force; no walls."""
    centres = []
    for k, angle in enumerate(np.radians(angles_deg)):
        base = np.array([10.0 * k, 0.0])
        centres += [tuple(base), tuple(base + 2 * radius * np.array([np.cos(angle), np.sin(angle)]))]
    disks, contacts = _tables(centres, radius)
    for k, f in enumerate(forces):
        _press(disks, contacts, 2 * k, 2 * k + 1, f)
    return disks, contacts


def test_square_packing_is_isotropic_with_its_closed_form_pressure():
    force, radius = 2.0, 0.5e-3
    net = contact_network(*_square(4, force, radius))
    assert net["disks"] == 16 and net["contacts"] == 24 and net["wall_contacts"] == 16
    assert net["rattlers"] == 0 and net["backbone"].all()
    assert net["coordination"] == pytest.approx(4.0) == net["backbone_coordination"] == net["geometric_coordination"]
    assert net["fabric_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["force_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["stress_ratio"] == pytest.approx(0.0, abs=1e-12)
    # Each disk: four inward forces f at its rim, so its Hill stress is 2 f / (pi R) per unit thickness.
    assert net["pressure_N_per_m"] == pytest.approx(2 * force / (np.pi * radius), rel=1e-12)
    assert net["shear_stress_N_per_m"] == pytest.approx(0.0, abs=1e-9)


def test_hexagonal_directions_are_isotropic():
    net = contact_network(*_pairs([0, 60, 120, 30, 90, 150], np.ones(6)))
    assert net["fabric_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["force_anisotropy"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("theta0", [0.0, 20.0, 90.0, -55.0])
def test_fabric_anisotropy_is_rothenburg_bathursts_a(theta0):
    # Three contacts along theta0 and one across it: R = diag(3/4, 1/4) turned by theta0, a = 1.
    net = contact_network(*_pairs([theta0, theta0, theta0, theta0 + 90], np.ones(4)))
    assert net["fabric_anisotropy"] == pytest.approx(1.0, rel=1e-12)
    assert net["fabric_angle_deg"] == pytest.approx(theta0 % 180.0, abs=1e-9)


@pytest.mark.parametrize("a, theta0", [(0.4, 0.0), (0.7, 35.0), (0.2, -70.0)])
def test_force_weighted_fabric_of_a_cosine_force_distribution(a, theta0):
    # Seven equally spaced directions, normal forces (1 + a cos 2 (theta - theta0)): the
    # force-weighted fabric's anisotropy is a, along theta0, and the contact fabric is isotropic.
    angles = np.arange(7) * 180.0 / 7
    forces = 1 + a * np.cos(2 * np.radians(angles - theta0))
    net = contact_network(*_pairs(angles, forces))
    assert net["fabric_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["force_anisotropy"] == pytest.approx(a, rel=1e-12)
    assert net["force_angle_deg"] == pytest.approx(theta0 % 180.0, abs=1e-9)


def test_stress_force_fabric_relation_for_normal_forces_on_equal_disks():
    rng = np.random.default_rng(4)
    angles = rng.uniform(-90, 90, 25)
    net = contact_network(*_pairs(angles, rng.uniform(0.5, 3.0, 25)))
    assert net["stress_ratio"] == pytest.approx(net["force_anisotropy"] / 2, rel=1e-12)
    assert net["stress_angle_deg"] == pytest.approx(net["force_angle_deg"], abs=1e-9)


def test_tangential_forces_enter_the_stress_not_the_fabric():
    # A horizontal and a vertical pair, each pressed by 1 N, with 0.3 N across: the two
    # tangential forces give one symmetric shear stress (the turns opposite), 0.3 of the pressure
    # at 45 degrees; the fabric and the normal forces stay isotropic.
    disks, contacts = _tables([(0.0, 0.0), (2.0, 0.0), (10.0, 0.0), (10.0, 2.0)])
    _press(disks, contacts, 0, 1, 1.0, 0.3)
    _press(disks, contacts, 2, 3, 1.0, -0.3)
    net = contact_network(disks, contacts)
    assert net["fabric_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["force_anisotropy"] == pytest.approx(0.0, abs=1e-12)
    assert net["stress_ratio"] == pytest.approx(0.3, rel=1e-12)
    assert net["stress_angle_deg"] == pytest.approx(45.0, abs=1e-9)


def test_rattlers_are_taken_out_until_none_is_left():
    # The end disk of the dangling line has one contact; once it is out, so has the one between.
    net = contact_network(*_square_with_a_dangling_line())
    assert net["rattlers"] == 2
    assert list(np.flatnonzero(~net["backbone"])) == [9, 10]
    assert net["contacts"] == 14 and net["coordination"] == pytest.approx((2 * 14 + 12) / 11)
    assert net["backbone_coordination"] == pytest.approx((2 * 12 + 12) / 9)


def test_weak_and_unmeasured_contacts_do_not_bear_force():
    disks, contacts = _square(3, force=2.0)
    geometric = contact_network(disks, contacts)["geometric_coordination"]
    # The force of one contact's two rows to 1 % of the others (under the 5 % floor); another's unmeasured.
    for k in (0, 1):
        contacts["fx_N"][k] *= 0.01
        contacts["fy_N"][k] *= 0.01
    contacts["fx_N"][2] = contacts["fy_N"][2] = contacts["fx_N"][3] = contacts["fy_N"][3] = float("nan")
    net = contact_network(disks, contacts)
    assert net["contacts"] == 12 - 2
    assert net["geometric_coordination"] == geometric
    assert contact_network(disks, contacts, force_floor=0.0)["contacts"] == 12 - 1
    # The two disks with an unmeasured row have no stress: the others' still give one.
    assert np.isfinite(net["stress_ratio"])


def test_pixel_tables_give_the_metre_tables_measures():
    disks, contacts = _square(3, force=2.0, radius=0.5e-3)
    scale = 2.0e4    # px per m
    disks_px = {"disk": disks["disk"], "x_px": disks["x_m"] * scale, "y_px": disks["y_m"] * scale,
                "r_px": disks["r_m"] * scale, "r_m": disks["r_m"]}
    contacts_px = {"disk": contacts["disk"], "other": contacts["other"], "fx_N": contacts["fx_N"],
                   "fy_N": contacts["fy_N"], "x_px": np.array(contacts["x_m"]) * scale,
                   "y_px": np.array(contacts["y_m"]) * scale}
    metres, pixels = contact_network(disks, contacts), contact_network(disks_px, contacts_px)
    for key in NETWORK_COLUMNS:
        assert pixels[key] == pytest.approx(metres[key], rel=1e-12, abs=1e-12), key
    no_scale = dict(disks_px)
    del no_scale["r_m"]
    assert np.isnan(contact_network(no_scale, contacts_px)["pressure_N_per_m"])


def test_mirrored_packing_negates_the_angles():
    rng = np.random.default_rng(9)
    disks, contacts = _pairs(rng.uniform(-80, 80, 9), rng.uniform(1, 2, 9))
    net = contact_network(disks, contacts)
    disks["x_m"] = -disks["x_m"]
    contacts["x_m"] = [-v for v in contacts["x_m"]]
    contacts["fx_N"] = [-v for v in contacts["fx_N"]]
    mirrored = contact_network(disks, contacts)
    for key in ("fabric_anisotropy", "force_anisotropy", "stress_ratio", "coordination"):
        assert mirrored[key] == pytest.approx(net[key], rel=1e-12)
    for key in ("fabric_angle_deg", "force_angle_deg", "stress_angle_deg"):
        assert mirrored[key] == pytest.approx((180.0 - net[key]) % 180.0, abs=1e-9)


def test_network_table_one_row_per_frame():
    a, ca = _square(3)
    b, cb = _pairs([0, 0, 90], [1, 1, 1])
    disks = {k: np.concatenate([np.asarray(a[k]), np.asarray(b[k])]) for k in a}
    contacts = {k: np.concatenate([np.asarray(ca[k]), np.asarray(cb[k])]) for k in ca}
    disks["frame"] = np.repeat([3, 5], [len(a["disk"]), len(b["disk"])])
    contacts["frame"] = np.repeat([3, 5], [len(ca["disk"]), len(cb["disk"])])
    table = network_table(disks, contacts)
    assert list(table["frame"]) == [3, 5]
    for row, (d, c) in enumerate(((a, ca), (b, cb))):
        alone = contact_network(d, c)
        for key in NETWORK_COLUMNS:
            assert table[key][row] == pytest.approx(alone[key], nan_ok=True), key
    with pytest.raises(ValueError, match="step"):
        network_table(disks, contacts, by="step")


def test_empty_frame_and_bad_floor():
    disks, contacts = _tables([(0.0, 0.0)])
    net = contact_network(disks, contacts)
    assert net["rattlers"] == 1 and net["contacts"] == 0 and np.isnan(net["fabric_anisotropy"])
    assert np.isnan(net["stress_ratio"]) and net["coordination"] == 0.0
    with pytest.raises(ValueError, match="force_floor"):
        contact_network(disks, contacts, force_floor=-1)


def test_lattice_packing_stress_is_its_disks_hill_stresses():
    # The dense packing under its load: the network's pressure from the contact rows equals the
    # area mean of lattice_disk_table's stresses (elastic.mean_disk_stresses) times the thickness.
    from photolattice.lattice import dense_packing, lattice_contact_table, lattice_disk_table, solve_vertical_load
    from photolattice.optics import load_material

    quartz = load_material("quartz")
    state = solve_vertical_load(dense_packing(), quartz, 268.0)
    disks, contacts = lattice_disk_table(state), lattice_contact_table(state)
    net = contact_network(disks, contacts)
    area = disks["r_m"] ** 2
    pressure = float(np.sum(area * disks["pressure_Pa"]) / np.sum(area)) * quartz.thickness_m
    assert net["pressure_N_per_m"] == pytest.approx(pressure, rel=1e-9)
    assert net["rattlers"] == 0
    # Mirror symmetry of the packing under vertical load: the stress and the fabric are upright.
    assert net["stress_angle_deg"] == pytest.approx(90.0, abs=1e-6)
    assert net["force_angle_deg"] == pytest.approx(90.0, abs=1e-6)


def _frames(*frames):
    """Frames (disks, contacts) stacked into one pair of tables with a ``frame`` column."""
    disks = {k: np.concatenate([np.asarray(d[k]) for d, _ in frames]) for k in frames[0][0]}
    contacts = {k: np.concatenate([np.asarray(c[k]) for _, c in frames]) for k in frames[0][1]}
    disks["frame"] = np.repeat(np.arange(len(frames)), [len(d["disk"]) for d, _ in frames])
    contacts["frame"] = np.repeat(np.arange(len(frames)), [len(c["disk"]) for _, c in frames])
    return disks, contacts


def _renumbered(disks, contacts, new_id):
    """The same frame with its disks numbered ``new_id[old]`` (as a new frame of a sequence is)."""
    other = [str(new_id[int(o)]) if o.lstrip("-").isdigit() else o for o in np.asarray(contacts["other"]).astype(str)]
    return (dict(disks, disk=new_id[np.asarray(disks["disk"])], particle=np.asarray(disks["disk"])),
            dict(contacts, disk=new_id[np.asarray(contacts["disk"])], other=other))


def test_contacts_made_and_broken_follow_the_particles_not_the_disk_numbers():
    first = _square(3)
    first = (dict(first[0], particle=first[0]["disk"]), first[1])
    weak_d, weak_c = _square(3)
    for k in (0, 1):    # the pair 0-1 drops under the force floor
        weak_c["fx_N"][k] *= 0.01
        weak_c["fy_N"][k] *= 0.01
    shuffle = np.random.default_rng(2).permutation(9)
    second = _renumbered(weak_d, weak_c, shuffle)
    third = _renumbered(*_square(3), np.roll(np.arange(9), 4))
    disks, contacts = _frames(first, second, third)
    table = network_table(disks, contacts, track="particle")
    assert np.isnan(table["contacts_made"][0]) and np.isnan(table["contacts_broken"][0])
    assert (table["contacts_made"][1], table["contacts_broken"][1]) == (0, 1)
    assert (table["contacts_made"][2], table["contacts_broken"][2]) == (1, 0)
    # Without the particles, the renumbered frames' disk ids would name other pairs.
    by_disk = network_table(disks, contacts, track="disk")
    assert by_disk["contacts_made"][1] > 0
    with pytest.raises(ValueError, match="particle"):
        network_table({k: v for k, v in disks.items() if k != "particle"}, contacts, track="particle")


def test_rattler_rows_line_up_with_the_disks_table():
    disks, contacts = _frames(_square(3), _square_with_a_dangling_line())
    order = np.random.default_rng(5).permutation(len(disks["disk"]))
    shuffled = {k: np.asarray(v)[order] for k, v in disks.items()}
    _, rattler = network_table(shuffled, contacts, rattler_rows=True)
    flagged = {(int(f), int(d)) for f, d in zip(shuffled["frame"][rattler], shuffled["disk"][rattler])}
    assert flagged == {(1, 9), (1, 10)}


def test_disks_cut_by_the_border_are_neither_counted_nor_rattlers():
    # The square packing with its corner disk 2 cut by the image border: the eight whole disks
    # keep four contacts each (the cut one's included); the stress is theirs alone.
    disks, contacts = _square(3, force=2.0, radius=0.5e-3)
    disks["cut_by_border"] = (disks["disk"] == 2).astype(int)
    net = contact_network(disks, contacts)
    assert net["border_disks"] == 1 and net["rattlers"] == 0
    assert net["coordination"] == pytest.approx(4.0) == net["backbone_coordination"]
    assert net["pressure_N_per_m"] == pytest.approx(2 * 2.0 / (np.pi * 0.5e-3), rel=1e-12)
    # A line of two disks off the top right one, the first of them cut by the border: the end
    # disk, held by it alone, is a rattler; the cut one, whose other contacts are unseen, is not.
    disks, contacts = _square_with_a_dangling_line()
    disks["cut_by_border"] = (disks["disk"] == 9).astype(int)
    net = contact_network(disks, contacts)
    assert net["rattlers"] == 1 and list(np.flatnonzero(~net["backbone"])) == [10]
    assert net["coordination"] == pytest.approx((4 * 9 + 1 + 1) / 10)


def test_the_force_chains_of_each_frame_are_counted():
    a, ca = _square(3)
    b, cb = _square(3)
    a["chain"] = np.array([0, -1, 1, 0, -1, 1, 0, -1, -1])
    b["chain"] = np.full(9, -1)
    disks, contacts = _frames((a, ca), (b, cb))
    table = network_table(disks, contacts)
    assert list(table["chains"]) == [2, 0] and list(table["chain_disks"]) == [5, 0]
    assert list(table["longest_chain"]) == [3, 0]
    assert "chains" not in network_table({k: v for k, v in disks.items() if k != "chain"}, contacts)


def test_a_frame_without_disks_gets_its_row_when_asked_for():
    disks, contacts = _frames(_square(3))
    table = network_table(disks, contacts, groups=[0, 1])
    assert list(table["frame"]) == [0, 1] and list(table["disks"]) == [9, 0]
    assert table["contacts"][1] == 0 and np.isnan(table["coordination"][1]) and np.isnan(table["stress_ratio"][1])
