"""Force chains (Peters et al. 2005) from disks and contacts tables (compare.chains)."""

import numpy as np
import pytest

from photolattice.compare import chain_overlap, force_chains, major_principal_stresses


def _pressed_pair(disks, contacts, a, b, force):
    """Disks a and b pressed together by ``force`` N along the line of their centres."""
    xa, ya, xb, yb = disks["x_m"][a], disks["y_m"][a], disks["x_m"][b], disks["y_m"][b]
    n = np.array([xb - xa, yb - ya]) / np.hypot(xb - xa, yb - ya)
    ra = disks["r_m"][a]
    point = np.array([xa, ya]) + ra * n
    for d, o, f in ((a, b, -force * n), (b, a, force * n)):
        contacts["disk"].append(d)
        contacts["other"].append(str(o))
        contacts["x_m"].append(point[0])
        contacts["y_m"].append(point[1])
        contacts["fx_N"].append(f[0])
        contacts["fy_N"].append(f[1])


def _wall(contacts, d, x, y, fx, fy, name):
    for key, value in (("disk", d), ("other", name), ("x_m", x), ("y_m", y), ("fx_N", fx), ("fy_N", fy)):
        contacts[key].append(value)


def _column_and_side_disks():
    # A column of four disks (0-3, r = 1) pressed by 10 N between the floor and the platen, and
    # two disks (4, 5) beside it, touching it lightly (0.5 N) and the side walls.
    disks = {"disk": np.arange(6), "x_m": np.array([0.0, 0.0, 0.0, 0.0, 2.0, -2.0]),
             "y_m": np.array([1.0, 3.0, 5.0, 7.0, 3.0, 5.0]), "r_m": np.ones(6)}
    contacts = {k: [] for k in ("disk", "other", "x_m", "y_m", "fx_N", "fy_N")}
    _wall(contacts, 0, 0.0, 0.0, 0.0, 10.0, "bottom")
    _wall(contacts, 3, 0.0, 8.0, 0.0, -10.0, "top")
    for a in range(3):
        _pressed_pair(disks, contacts, a, a + 1, 10.0)
    _pressed_pair(disks, contacts, 1, 4, 0.5)
    _pressed_pair(disks, contacts, 2, 5, 0.5)
    _wall(contacts, 4, 3.0, 3.0, -0.5, 0.0, "right")
    _wall(contacts, 5, -3.0, 5.0, 0.5, 0.0, "left")
    return disks, {k: np.asarray(v, dtype=object if k == "other" else float) for k, v in contacts.items()}


def test_a_disk_in_diametral_compression_has_its_major_stress_along_the_load():
    disks = {"disk": np.array([7]), "x_m": np.zeros(1), "y_m": np.zeros(1), "r_m": np.array([0.5])}
    contacts = {"disk": np.array([7, 7]), "other": np.array(["top", "bottom"], dtype=object),
                "x_m": np.zeros(2), "y_m": np.array([0.5, -0.5]), "fx_N": np.zeros(2), "fy_N": np.array([-3.0, 3.0])}
    sigma1, direction = major_principal_stresses(disks, contacts)
    # sum x (x) F = -2 P R y y; over R^2, compression positive: 2 P / R (the 1 / (pi t) left out).
    np.testing.assert_allclose(sigma1, [2 * 3.0 / 0.5])
    np.testing.assert_allclose(np.abs(direction[0]), [0.0, 1.0], atol=1e-12)


def test_the_loaded_column_is_the_one_chain_and_the_side_disks_are_not_in_it():
    disks, contacts = _column_and_side_disks()
    chain = force_chains(disks, contacts)
    assert chain.tolist() == [0, 0, 0, 0, -1, -1]
    # Turned by any angle and in pixels, the same chain.
    angle = np.radians(37.0)
    turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    xy = np.column_stack([disks["x_m"], disks["y_m"]]) @ turn.T * 50
    cxy = np.column_stack([contacts["x_m"], contacts["y_m"]]) @ turn.T * 50
    f = np.column_stack([contacts["fx_N"], contacts["fy_N"]]) @ turn.T
    px_disks = {"disk": disks["disk"], "x_px": xy[:, 0], "y_px": xy[:, 1], "r_px": disks["r_m"] * 50}
    px_contacts = {"disk": contacts["disk"], "other": contacts["other"], "x_px": cxy[:, 0], "y_px": cxy[:, 1],
                   "fx_N": f[:, 0], "fy_N": f[:, 1]}
    assert force_chains(px_disks, px_contacts).tolist() == [0, 0, 0, 0, -1, -1]


def test_a_short_or_misaligned_group_is_no_chain():
    disks, contacts = _column_and_side_disks()
    assert force_chains(disks, contacts, min_disks=5).tolist() == [-1] * 6
    # The top disk also squeezed sideways by 25 N from both walls: its major direction turns
    # horizontal, away from disk 2, and the chain is the three disks below it.
    squeezed = {k: list(v) for k, v in contacts.items()}
    _wall(squeezed, 3, -1.0, 7.0, 25.0, 0.0, "left")
    _wall(squeezed, 3, 1.0, 7.0, -25.0, 0.0, "right")
    squeezed = {k: np.asarray(v, dtype=object if k == "other" else float) for k, v in squeezed.items()}
    sigma1, direction = major_principal_stresses(disks, squeezed)
    assert abs(direction[3, 0]) == pytest.approx(1.0)
    assert force_chains(disks, squeezed).tolist() == [0, 0, 0, -1, -1, -1]


def test_the_overlap_counts_matched_chain_disks():
    # Measured 0-3 in chains (ids 10-13), predicted 20, 21, 24 (ids); pairs 10->20 ... 14->24.
    pairs = {10: 20, 11: 21, 12: 22, 13: 23, 14: 24}
    m_ids, p_ids = np.arange(10, 15), np.arange(20, 25)
    assert chain_overlap(np.array([0, 0, 0, 0, -1]), np.array([0, 0, -1, -1, 1]), pairs, m_ids, p_ids) == \
        pytest.approx(2 / 5)
    assert np.isnan(chain_overlap(np.full(5, -1), np.full(5, -1), pairs, m_ids, p_ids))


def test_the_dense_packings_chains_are_lines_not_one_network():
    # Under the vertical load every hexagonal neighbour above and below lies 30 deg off the
    # vertical major direction, so all of them pass the 45 deg test; each disk keeps only its
    # best-aligned neighbour on either end, and the chains are lines of at most one disk per row
    # (9 rows), not one network of most of the packing.
    from photolattice.lattice import DiskMaterial, dense_packing, lattice_contact_table, lattice_disk_table
    from photolattice.lattice import solve_vertical_load

    state = solve_vertical_load(dense_packing(), DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz"), 268.0)
    disks, contacts = lattice_disk_table(state), lattice_contact_table(state)
    chain = force_chains(disks, contacts)
    sizes = np.bincount(chain[chain >= 0])
    assert len(sizes) >= 5 and sizes.max() <= 9
    for k in range(len(sizes)):
        rows = np.round(disks["y_m"][chain == k] / disks["r_m"][0]).astype(int)
        assert len(set(rows.tolist())) == sizes[k]        # one disk per row: a line up the packing


def test_a_disk_cut_by_the_border_has_no_stress_and_no_chain():
    # The column's second disk cut by the image border: its stress is unknown, so the column
    # breaks into pieces shorter than a chain.
    disks, contacts = _column_and_side_disks()
    disks["cut_by_border"] = (disks["disk"] == 1).astype(int)
    sigma1, _ = major_principal_stresses(disks, contacts)
    assert np.isnan(sigma1[1]) and np.isfinite(sigma1[[0, 2, 3]]).all()
    assert force_chains(disks, contacts).tolist() == [-1] * 6
