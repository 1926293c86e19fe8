"""Packings: the seed's geometry (PHYSICS.md section 5), deposition, tables with a scale."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.lattice import (
    SEED_DIAMETER_M,
    Packing,
    close_touching_gaps,
    dense_packing,
    deposited_packing,
    find_contacts,
    floating_disks,
    loose_packing,
    packing_from_table,
)

D = SEED_DIAMETER_M


def test_loose_packing_is_the_seeds_12_by_8_square_array():
    p = loose_packing()
    assert len(p) == 96
    assert p.box == pytest.approx((0, 12 * D, 0, 8 * D))
    assert p.void_ratio() == pytest.approx(4 / np.pi - 1, rel=1e-12)


def test_dense_packing_is_the_seeds_hexagonal_array():
    p = dense_packing()
    assert len(p) == 104
    rows = np.unique(np.round(p.y_m / D, 6))
    assert len(rows) == 9
    counts = [int(np.sum(np.isclose(p.y_m / D, y))) for y in rows]
    assert counts == [12, 11, 12, 11, 12, 11, 12, 11, 12]
    assert p.height_m == pytest.approx(D * (1 + 4 * np.sqrt(3)))
    assert p.void_ratio() == pytest.approx(0.165, abs=5e-4)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_deposited_packing_rests_every_disk_on_two_contacts_without_overlap(seed):
    p = deposited_packing(300, rng=seed)
    assert len(p) == 300
    assert set(np.round(p.r_m / p.r_m.min(), 6)) <= {1.0, 1.4}
    contacts = find_contacts(p, gap_rtol=1e-9)
    assert np.all(contacts.gap_m > -1e-12 * D)
    # Every disk came to rest touching at least two things (disks, floor or a wall).
    count = np.bincount(contacts.disk, minlength=len(p)) + np.bincount(
        contacts.other[contacts.other >= 0], minlength=len(p))
    assert count.min() >= 2
    # The deposit is supported from below: each disk has a contact below its centre.
    centres = np.column_stack([p.x_m, p.y_m])
    below = np.zeros(len(p), dtype=bool)
    for side, mate in ((contacts.disk, contacts.other), (contacts.other, contacts.disk)):
        ok = side >= 0
        lower = contacts.point[ok, 1] < centres[side[ok], 1] - 1e-12
        below[side[ok][lower]] = True
    assert below.all()
    assert len(floating_disks(len(p), contacts)) == 0


def test_deposited_packing_is_reproducible_from_its_seed():
    a, b = deposited_packing(50, rng=7), deposited_packing(50, rng=7)
    np.testing.assert_array_equal(a.x_m, b.x_m)
    assert not np.array_equal(a.x_m, deposited_packing(50, rng=8).x_m)


def test_packing_from_pixel_table_flips_y_and_scales():
    table = {"disk": np.array([5, 9]), "x_px": np.array([10.0, 30.0]), "y_px": np.array([50.0, 50.0]),
             "r_px": np.array([10.0, 10.0])}
    p = packing_from_table(table, disk_diameter_m=0.01)
    assert p.r_m == pytest.approx([0.005, 0.005])
    assert p.x_m == pytest.approx([0.005, 0.015])
    assert p.y_m == pytest.approx([0.005, 0.005])
    assert list(p.disk_id) == [5, 9]
    q = packing_from_table(table, px_per_m=2000.0)
    assert q.r_m == pytest.approx([0.005, 0.005])


def test_packing_from_pixel_table_without_scale_says_which_option_to_pass():
    table = {"x_px": np.array([10.0]), "y_px": np.array([10.0]), "r_px": np.array([10.0])}
    with pytest.raises(InputError, match="--px-per-m or --disk-diameter"):
        packing_from_table(table)


def test_packing_rejects_non_positive_radius():
    with pytest.raises(InputError, match="radius"):
        packing_from_table({"x_m": np.array([0.0]), "y_m": np.array([0.0]), "r_m": np.array([0.0])})


def test_an_analysis_disks_table_is_read_from_its_pixels_so_the_image_bottom_is_the_packing_bottom():
    # What photolattice analyze writes: pixels (y down) and metres that are those pixels over the
    # scale, in the image's axes. Disk 1 is lower in the image, so lower in the packing (y up).
    px_per_m = 4000.0
    x_px, y_px, r_px = np.array([20.0, 20.0]), np.array([20.0, 60.0]), np.array([20.0, 20.0])
    table = {"frame": np.zeros(2, int), "disk": np.array([0, 1]), "x_px": x_px, "y_px": y_px, "r_px": r_px,
             "x_m": x_px / px_per_m, "y_m": y_px / px_per_m, "r_m": r_px / px_per_m}
    p = packing_from_table(table)
    assert p.y_m[1] < p.y_m[0]
    assert p.y_m == pytest.approx([0.015, 0.005])
    assert p.r_m == pytest.approx([0.005, 0.005])
    # Metres alone are read as given (y up).
    q = packing_from_table({k: table[k] for k in ("x_m", "y_m", "r_m")})
    assert q.y_m[1] > q.y_m[0]


def test_a_disks_table_of_several_frames_needs_one_chosen():
    table = {"frame": np.array([0, 0, 3]), "x_m": np.array([0.01, 0.03, 0.01]), "y_m": np.array([0.01, 0.01, 0.01]),
             "r_m": np.full(3, 0.01)}
    with pytest.raises(InputError, match=r"2 frames \(0, 3\).*--frame"):
        packing_from_table(table)
    assert len(packing_from_table(table, frame=0)) == 2 and len(packing_from_table(table, frame=3)) == 1
    with pytest.raises(InputError, match="frame 7: not in the disks table"):
        packing_from_table(table, frame=7)


def test_radii_grown_so_that_the_touching_pairs_touch_recover_a_planted_rim_offset():
    # The dense packing's disks touch; each radius read 1-3 % short (a detected rim inside the
    # physical one) leaves gaps between every touching pair. The pairs' gaps fix each disk's
    # shortfall: the grown radii come back to the true ones within 1 % of the shortfall.
    true = dense_packing()
    contacts = find_contacts(true)
    pairs = [(int(a), int(b)) for a, b in zip(contacts.disk, contacts.other) if b >= 0]
    short = np.random.default_rng(4).uniform(0.01, 0.03, len(true)) * true.r_m
    read = Packing(true.x_m, true.y_m, true.r_m - short, true.box, "read short")
    grown = close_touching_gaps(read, pairs + [(0, "bottom")])
    assert np.max(np.abs(grown.r_m - true.r_m)) < 0.01 * np.max(short)
    assert close_touching_gaps(read, []) is read
