"""Disks followed through the frames of a sequence (analysis.tracking)."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.analysis import link_disks, particle_columns


def _packing(rng, n=30):
    """A bidisperse set of disk centres on a jittered grid, px (r 50 and 70)."""
    side = int(np.ceil(np.sqrt(n)))
    i, j = np.divmod(np.arange(n), side)
    xy = np.column_stack([160.0 * j, 160.0 * i]) + rng.uniform(-5, 5, (n, 2))
    r = np.where(rng.random(n) < 0.5, 50.0, 70.0) + rng.normal(0, 0.3, n)
    return xy, r


def _table(frames):
    """A disks table of (xy, r) per frame, rows of each frame in the order given."""
    cols = {"frame": [], "disk": [], "x_px": [], "y_px": [], "r_px": []}
    for f, (xy, r) in enumerate(frames):
        cols["frame"] += [f] * len(r)
        cols["disk"] += list(range(len(r)))
        cols["x_px"] += list(xy[:, 0])
        cols["y_px"] += list(xy[:, 1])
        cols["r_px"] += list(r)
    return {k: np.asarray(v) for k, v in cols.items()}


def test_shuffled_and_moved_disks_keep_their_particle():
    rng = np.random.default_rng(3)
    xy, r = _packing(rng)
    frames, truth = [(xy, r)], [np.arange(len(r))]
    for _ in range(3):
        order = rng.permutation(len(r))
        # A loading step: every disk moves by up to 8 px (0.16 of the small radius).
        xy = xy + rng.uniform(-8, 8, xy.shape)
        frames.append((xy[order], r[order] + rng.normal(0, 0.2, len(r))))
        truth.append(order)
    particle, report = link_disks(_table(frames))
    per_frame = np.split(particle, 4)
    for ids, order in zip(per_frame, truth):
        np.testing.assert_array_equal(ids, order)   # frame 0's particles are its rows
    assert [r["linked"] for r in report] == [0, 30, 30, 30] and [r["new"] for r in report] == [30, 0, 0, 0]
    assert all(0 < r["max_displacement_px"] <= 8 * np.sqrt(2) for r in report[1:])


def test_a_disk_that_leaves_or_comes_in_or_jumps_is_no_earlier_particle():
    rng = np.random.default_rng(4)
    xy, r = _packing(rng, 12)
    second_xy, second_r = xy[1:].copy(), r[1:].copy()          # disk 0 leaves the view
    second_xy[0] += (40.0, 0.0)                                 # disk 1 jumps by 40 px (> 0.5 R)
    second_xy = np.vstack([second_xy, [[900.0, 900.0]]])        # a disk comes in
    second_r = np.append(second_r, 60.0)
    particle, report = link_disks(_table([(xy, r), (second_xy, second_r)]))
    later = particle[12:]
    np.testing.assert_array_equal(later[1:11], np.arange(2, 12))
    assert later[0] >= 12 and later[11] >= 12 and later[0] != later[11]
    assert report[1] == {"frame": 1, "disks": 12, "linked": 10, "new": 2,
                         "median_displacement_px": 0.0, "max_displacement_px": 0.0}
    # A longer limit links the jump.
    particle, _ = link_disks(_table([(xy, r), (second_xy, second_r)]), max_displacement_px=45.0)
    assert particle[12] == 1


def test_a_small_disk_is_never_its_large_neighbours_particle():
    # The small disk at the origin leaves; a large one (70 against 50 px) appears 10 px from its
    # place. Nearer than any other, but a different disk: a new particle.
    xy = np.array([[0.0, 0.0], [300.0, 0.0]])
    r = np.array([50.0, 70.0])
    particle, _ = link_disks(_table([(xy, r), (np.array([[10.0, 0.0], [300.0, 0.0]]), np.array([70.0, 70.0]))]))
    assert particle.tolist() == [0, 1, 2, 1]
    particle, _ = link_disks(_table([(xy, r), (np.array([[10.0, 0.0], [300.0, 0.0]]), np.array([70.0, 70.0]))]),
                             radius_rtol=0.5)
    assert particle.tolist() == [0, 1, 0, 1]


def test_the_least_total_move_decides_between_two_candidates():
    # Two disks 30 px apart both move 20 px right: nearest-first would give the left one the right
    # one's place (10 px), leaving the right one a 50 px link; the assignment keeps both at 20 px.
    xy = np.array([[0.0, 0.0], [30.0, 0.0]])
    r = np.array([50.0, 50.0])
    moved = xy + (20.0, 0.0)
    particle, report = link_disks(_table([(xy, r), (moved[::-1], r)]), max_displacement_px=60.0)
    assert particle.tolist() == [0, 1, 1, 0]
    assert report[1]["max_displacement_px"] == pytest.approx(20.0)


def test_memory_links_a_disk_missed_in_one_frame():
    rng = np.random.default_rng(5)
    xy, r = _packing(rng, 9)
    frames = [(xy, r), (xy[1:], r[1:]), (xy, r)]                # disk 0 not detected in frame 1
    particle, _ = link_disks(_table(frames), memory=1)
    np.testing.assert_array_equal(particle[-9:], np.arange(9))
    particle, report = link_disks(_table(frames), memory=0)
    assert particle[-9] == 9 and report[2]["new"] == 1


def test_the_result_does_not_depend_on_the_order_of_a_frames_rows():
    rng = np.random.default_rng(6)
    xy, r = _packing(rng)
    later = xy + rng.uniform(-3, 3, xy.shape)
    particle, _ = link_disks(_table([(xy, r), (later, r)]))
    order = rng.permutation(len(r))
    shuffled, _ = link_disks(_table([(xy, r), (later[order], r[order])]))
    np.testing.assert_array_equal(shuffled[len(r):], particle[len(r):][order])


def test_contact_rows_get_both_sides_particles_and_walls_keep_their_names():
    disks = {"frame": np.array([0, 0, 1, 1]), "disk": np.array([0, 1, 0, 1]),
             "x_px": np.array([0.0, 100.0, 100.5, 0.5]), "y_px": np.zeros(4), "r_px": np.full(4, 50.0)}
    particle, _ = link_disks(disks)
    assert particle.tolist() == [0, 1, 1, 0]
    contacts = {"frame": np.array([1, 1, 1]), "disk": np.array([0, 1, 1]),
                "other": np.array(["1", "0", "bottom"], dtype=object)}
    own, other = particle_columns(disks, contacts, particle)
    assert own.tolist() == [1, 0, 0] and other.tolist() == [0, 1, "bottom"]


def test_bad_tables_and_options_say_what_to_give():
    with pytest.raises(InputError, match="no 'r_px' column"):
        link_disks({"frame": np.zeros(1), "x_px": np.zeros(1), "y_px": np.zeros(1)})
    table = _table([(np.zeros((1, 2)), np.ones(1))])
    with pytest.raises(InputError, match="memory"):
        link_disks(table, memory=-1)
    with pytest.raises(InputError, match="max_displacement_px"):
        link_disks(table, max_displacement_px=0.0)
    empty = {k: np.array([]) for k in ("frame", "x_px", "y_px", "r_px")}
    particle, report = link_disks(empty)
    assert particle.size == 0 and report == []
