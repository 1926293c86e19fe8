"""Packings: the seed's geometry (PHYSICS.md section 5), deposition, tables with a scale."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.lattice import (
    SEED_DIAMETER_M,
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
