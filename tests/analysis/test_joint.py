"""The packing-level step (analysis.joint): Newton's third law across the disks' fits."""

import sys
from pathlib import Path

import numpy as np
import pytest

from photolattice.analysis.joint import contact_unknowns, joint_forces
from photolattice.analysis.pipeline import BAR_COLUMNS, BAR_MIN_PAIRS, _calibrate_bars
from photolattice.elastic import equilibrium_matrix

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from bench_fit import dark_field_frame, fit_frame, frame_errors, synthetic_frame  # noqa: E402  (the benchmark's frames and scoring)


def _spd(rng, size, scale):
    a = rng.normal(size=(size, size))
    return scale * (a @ a.T + size * np.eye(size))


def test_the_two_sides_of_a_contact_combine_as_gauss_markov_says():
    # One contact seen from two sides, no balance held: x = (C1^-1 + C2^-1)^-1 (C1^-1 y1 - C2^-1 y2),
    # the second side's force being minus the first's.
    rng = np.random.default_rng(3)
    c1, c2 = _spd(rng, 2, 0.5), _spd(rng, 2, 2.0)
    y1, y2 = np.array([3.0, -1.0]), np.array([-2.6, 1.3])
    blocks = [([0], y1[None, :], c1, (0.0, 0.0), [[1.0, 0.0]], False),
              ([1], y2[None, :], c2, (2.0, 0.0), [[1.0, 0.0]], False)]
    forces = joint_forces(["a", "b"], ["b", "a"], blocks)
    w1, w2 = np.linalg.inv(c1), np.linalg.inv(c2)
    expected = np.linalg.solve(w1 + w2, w1 @ y1 - w2 @ y2)
    np.testing.assert_allclose(forces[0], expected, rtol=1e-9)
    np.testing.assert_allclose(forces[1], -expected, rtol=1e-9)


def test_the_combined_force_has_the_gauss_markov_covariance():
    # The same contact: the estimate's covariance is (C1^-1 + C2^-1)^-1 on both rows (a row's
    # force is the unknown times +-1); a contact no fit informs has none.
    rng = np.random.default_rng(4)
    c1, c2 = _spd(rng, 2, 0.5), _spd(rng, 2, 2.0)
    blocks = [([0], np.array([[3.0, -1.0]]), c1, (0.0, 0.0), [[1.0, 0.0]], False),
              ([1], np.array([[-2.6, 1.3]]), c2, (2.0, 0.0), [[1.0, 0.0]], False)]
    forces, covariance = joint_forces(["a", "b", "a"], ["b", "a", "left"], blocks, with_covariance=True)
    expected = np.linalg.inv(np.linalg.inv(c1) + np.linalg.inv(c2))
    np.testing.assert_allclose(covariance[0], expected, rtol=1e-9)
    np.testing.assert_allclose(covariance[1], expected, rtol=1e-9)
    assert np.all(np.isnan(covariance[2])) and np.all(np.isnan(forces[2]))
    np.testing.assert_array_equal(forces, joint_forces(["a", "b", "a"], ["b", "a", "left"], blocks))


def test_the_covariance_of_balanced_disks_matches_the_scatter_of_their_joint_forces():
    # Two disks on a floor between two walls, touching each other, each held to balance and
    # fitted 2,000 times with noise of its stated covariance (balanced sets only, as a disk's fit
    # gives): the joint forces' scatter is the covariance the step states, to the sampling error
    # of 2,000 draws (a variance's: 3 %).
    rng = np.random.default_rng(11)
    centres = [np.array([0.0, 0.0]), np.array([2.0, 0.0])]
    disk = [0, 0, 0, 1, 1, 1]
    other = ["left", "bottom", "1", "0", "right", "bottom"]
    points = [[[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]], [[1.0, 0.0], [3.0, 0.0], [2.0, -1.0]]]
    truth = [np.array([[4.0, 0.5], [0.0, 9.0], [-4.0, -0.5]]), np.array([[4.0, 0.5], [-4.0, 0.5], [0.0, 8.0]])]
    roots, covariances, balanced_truth = [], [], []
    for j in range(2):
        null = np.linalg.svd(equilibrium_matrix(centres[j], points[j]))[2][3:].T     # 6 x 3
        root = null @ rng.normal(size=(3, 3)) * (0.3 + 0.4 * j)
        roots.append(root)
        covariances.append(root @ root.T)
        balanced_truth.append(null @ (null.T @ truth[j].reshape(-1)))
    stated, draws = None, []
    for _ in range(2000):
        blocks = [([3 * j, 3 * j + 1, 3 * j + 2], (balanced_truth[j] + roots[j] @ rng.normal(size=3)).reshape(-1, 2),
                   covariances[j], centres[j], points[j], True) for j in range(2)]
        forces, covariance = joint_forces(disk, other, blocks, with_covariance=True)
        stated = covariance if stated is None else stated
        draws.append(forces)
    draws = np.array(draws)
    for row in range(len(disk)):
        scatter = np.cov(draws[:, row].T)
        np.testing.assert_allclose(np.diag(scatter), np.diag(stated[row]), rtol=0.1)
    # The shared contact is better known than either disk alone says.
    assert np.trace(stated[2]) < np.trace(covariances[0][4:6, 4:6])


def test_contact_unknowns_pair_the_two_rows_of_a_contact_and_leave_walls_alone():
    unknown, sign, count = contact_unknowns([1, 1, 2, 2], ["2", "left", "1", "bottom"])
    assert count == 3
    assert unknown[0] == unknown[2] and sign[0] == 1 and sign[2] == -1
    assert len({unknown[1], unknown[3], unknown[0]}) == 3


def test_a_contact_no_fit_informs_is_left_unknown():
    c = np.eye(2)
    blocks = [([0], np.array([[1.0, 0.0]]), c, (0.0, 0.0), [[1.0, 0.0]], False)]
    forces = joint_forces([1, 3], ["2", "4"], blocks)
    np.testing.assert_allclose(forces[0], [1.0, 0.0])
    assert np.all(np.isnan(forces[1]))


def test_balanced_disks_stay_balanced_and_newtons_third_law_holds():
    """Three disks in a row between two walls, each fitted with noise around a balanced truth and
    a covariance of rank 2K - 3 (balanced sets only, as a disk's fit gives): the joint forces
    balance every disk to rounding and are opposite on the two sides of each contact, also where
    the force balances repeat one another (three disks touching one another, no wall: their
    three force balances add up to zero)."""
    rng = np.random.default_rng(7)
    centres = [np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([4.0, 0.0])]
    disk = [0, 0, 1, 1, 2, 2]
    other = ["left", "1", "0", "2", "1", "right"]
    points = [[[-1.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [3.0, 0.0]], [[3.0, 0.0], [5.0, 0.0]]]
    truth = np.array([[10.0, 0.0], [-10.0, 0.0]])        # pushes in from the left, out at the right
    blocks = []
    for j in range(3):
        a = equilibrium_matrix(centres[j], points[j])
        null = np.linalg.svd(a)[2][3:].T                    # the balanced sets (4 x 1)
        cov = null @ null.T * (0.5 + j)
        y = truth.reshape(-1) + null @ rng.normal(size=null.shape[1])
        blocks.append(([2 * j, 2 * j + 1], y.reshape(-1, 2), cov, centres[j], points[j], True))
    forces = joint_forces(disk, other, blocks)
    for rows, _, _, centre, pts, _ in blocks:
        residual = equilibrium_matrix(centre, pts) @ forces[rows].reshape(-1)
        assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(forces[rows]))
    np.testing.assert_allclose(forces[1], -forces[2], atol=1e-12)
    np.testing.assert_allclose(forces[3], -forces[4], atol=1e-12)
    # A triangle of touching disks with no wall: the fits' noise around no load at all.
    centres = [np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([1.0, np.sqrt(3.0)])]
    pairs = [(0, 1), (0, 2), (1, 2)]
    disk, other, points = [], [], [[] for _ in centres]
    for a, b in pairs:
        for d, e in ((a, b), (b, a)):
            disk.append(d)
            other.append(str(e))
            points[d].append(0.5 * (centres[d] + centres[e]))
    blocks = []
    for j in range(3):
        rows = [k for k, d in enumerate(disk) if d == j]
        a = equilibrium_matrix(centres[j], points[j])
        null = np.linalg.svd(a)[2][3:].T
        y = null @ rng.normal(size=null.shape[1])
        blocks.append((rows, y.reshape(-1, 2), null @ null.T, centres[j], points[j], True))
    forces = joint_forces(disk, other, blocks)
    assert forces is not None and np.all(np.isfinite(forces))
    for rows, _, _, centre, pts, _ in blocks:
        residual = equilibrium_matrix(centre, pts) @ forces[rows].reshape(-1)
        assert np.max(np.abs(residual)) < 1e-6 * max(np.max(np.abs(forces[rows])), 1.0)
    for k, (d, e) in enumerate(zip(disk, other)):
        mate = next(m for m in range(len(disk)) if disk[m] == int(e) and other[m] == str(d))
        np.testing.assert_allclose(forces[k], -forces[mate], atol=1e-12)


def test_on_a_frame_every_well_fitted_disk_balances_after_the_packing_step():
    spec, image = synthetic_frame(22, mean_force_N=20.0)
    disks, contacts = fit_frame(spec, image)
    method = contacts["method"].astype(str)
    forces = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    checked = 0
    for d, x, y in zip(disks["disk"], disks["x_px"], disks["y_px"]):
        rows = np.flatnonzero(contacts["disk"] == d)
        if len(rows) < 2 or not np.all(method[rows] == "fit"):
            continue
        points = np.column_stack([contacts["x_px"][rows], contacts["y_px"][rows]]).astype(float)
        residual = equilibrium_matrix((x, y), points) @ forces[rows].reshape(-1)
        scale = np.max(np.hypot(*forces[rows].T))
        assert np.max(np.abs(residual[:2])) < 1e-6 * scale
        assert abs(residual[2]) < 1e-6 * scale * 100.0          # torque in N px, arms of ~70-100 px
        checked += 1
    assert checked >= 10


def test_the_joint_step_beats_the_weighted_sides_on_a_weak_frame():
    """Held-out seed 22 at a mean force of 20 N (orders up to about one): the sides weighted by
    their residuals gave a median error of 1.88 %; the joint estimate, which weighs each side
    by its covariance and balances every well-fitted disk, 0.95 %."""
    spec, image = synthetic_frame(22, mean_force_N=20.0)
    _, contacts = fit_frame(spec, image)
    share, rel, _ = frame_errors(spec, contacts)
    assert share == 1.0
    assert np.median(rel) < 0.014


def test_a_weak_dark_field_frame_is_measured_within_two_percent():
    """Held-out seed 17 at a mean force of 10 N in dark field (the disks found on a light-field
    render of the scene, as a two-colour set-up's red channel shows them): median error 2.61 %
    with the weighted sides, 0.80 % with the joint step."""
    spec, disk_image, fringes = dark_field_frame(17, mean_force_N=10.0)
    _, contacts = fit_frame(spec, fringes, disk_image=disk_image)
    share, rel, _ = frame_errors(spec, contacts)
    assert share >= 0.95
    assert np.median(rel) < 0.02


def _pairs_table(n_pairs, disagreement, bar):
    """n_pairs disk pairs (each seen from both sides) and a wall row each: raw sides that differ
    by ``disagreement`` N (|F_a + F_b|), each side's vector bar ``bar`` N."""
    disk, other, fx, fy = [], [], [], []
    for p in range(n_pairs):
        a, b = 2 * p, 2 * p + 1
        disk += [a, b, a]
        other += [str(b), str(a), "left"]
        fx += [10.0, -10.0 + disagreement, 5.0]
        fy += [0.0, 0.0, 0.0]
    n = len(disk)
    table = {"disk": np.array(disk), "other": np.array(other, dtype=object), "fx_raw_N": np.array(fx),
             "fy_raw_N": np.array(fy), "method": np.array(["fit"] * n, dtype=object)}
    for column in BAR_COLUMNS:
        table[column] = np.full(n, bar)
    return table


def test_a_frames_bars_are_widened_to_what_its_two_sided_pairs_say():
    # Sides 1 N apart with bars of 0.5 N: |F_a + F_b| / sqrt(u_a^2 + u_b^2) = 1.414, so every
    # bar of the frame grows by 1.414 / sqrt(ln 2); bars already wide enough stay; too few pairs
    # say nothing.
    table, info = _pairs_table(10, 1.0, 0.5), {}
    _calibrate_bars(table, info)
    factor = np.sqrt(2.0) / np.sqrt(np.log(2.0))
    assert info == {"uncertainty_scale": pytest.approx(factor), "uncertainty_scale_pairs": 10}
    for column in BAR_COLUMNS:
        np.testing.assert_allclose(table[column], 0.5 * factor)
    wide, info = _pairs_table(10, 0.1, 0.5), {}
    _calibrate_bars(wide, info)
    assert info["uncertainty_scale"] == 1.0 and np.all(wide["uncertainty_N"] == 0.5)
    few, info = _pairs_table(BAR_MIN_PAIRS - 1, 1.0, 0.5), {}
    _calibrate_bars(few, info)
    assert info == {"uncertainty_scale": 1.0, "uncertainty_scale_pairs": BAR_MIN_PAIRS - 1}
    # A side not fitted (method fit-poor) leaves its pair out.
    table = _pairs_table(10, 1.0, 0.5)
    table["method"][0] = "fit-poor"
    info = {}
    _calibrate_bars(table, info)
    assert info["uncertainty_scale_pairs"] == 9
