"""Contacts from geometry, and the floating-disk check of Part I Fig. 3.15."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.lattice import (
    WALL_CODES,
    FloatingDisksError,
    DiskMaterial,
    OverlapError,
    Packing,
    find_contacts,
    floating_disks,
    loose_packing,
    solve_vertical_load,
)

QUARTZ = DiskMaterial(50e9, 0.2, 0.5, 2.54e-3)


def test_loose_packing_has_every_neighbour_and_wall_contact():
    c = find_contacts(loose_packing())
    pair = c.other >= 0
    assert pair.sum() == 12 * 7 + 11 * 8
    for name, count in (("bottom", 12), ("top", 12), ("left", 8), ("right", 8)):
        assert np.sum(c.other == WALL_CODES[name]) == count
    # Contact points halfway between centres; normals out of the first disk.
    p = loose_packing()
    centres = np.column_stack([p.x_m, p.y_m])
    mid = 0.5 * (centres[c.disk[pair]] + centres[c.other[pair]])
    np.testing.assert_allclose(c.point[pair], mid, atol=1e-15)
    np.testing.assert_allclose((c.point - centres[c.disk]) / p.r_m[c.disk, None], c.normal, atol=1e-12)


def test_overlapping_disks_are_named_in_the_error():
    p = Packing(np.array([1.0, 1.9]), np.array([1.0, 1.0]), np.array([0.5, 0.5]), (0.5, 2.4, 0.5, 1.5))
    with pytest.raises(InputError, match="disks 0 and 1 overlap") as info:
        find_contacts(p)
    # An OverlapError, whose ``what`` leaves out the advice (the shear test words its own).
    assert isinstance(info.value, OverlapError)
    assert info.value.what.startswith("disks 0 and 1 overlap by 0.1 m (10.00% of the sum of their radii")
    assert "fix" not in info.value.what and "fix the disks table" in str(info.value)


def test_a_disk_through_a_wall_is_an_overlap_error_too():
    p = Packing(np.array([0.9]), np.array([1.0]), np.array([0.5]), (0.5, 2.4, 0.5, 1.5))
    with pytest.raises(OverlapError, match="disk 0 crosses the left wall") as info:
        find_contacts(p)
    assert info.value.what == "disk 0 crosses the left wall by 0.1 m"


def test_near_contacts_within_tolerance_count_and_gaps_beyond_do_not():
    r = 0.5
    for gap, expected in ((0.001, 1), (0.01, 0)):
        p = Packing(np.array([1.0, 2.0 + gap]), np.array([1.0, 1.0]), np.array([r, r]), (0.5, 2.5 + gap, 0.5, 1.5))
        c = find_contacts(p, gap_rtol=2e-3)
        assert np.sum(c.other >= 0) == expected


def _column_with_a_loose_disk():
    # Two stacked disks between floor and platen, and one disk off to the side on the floor only.
    x = np.array([1.0, 1.0, 3.0])
    y = np.array([1.0, 2.0, 1.0])
    r = np.array([0.5, 0.5, 0.5])
    return Packing(x, y, r, (0.5, 4.0, 0.5, 2.5))


def test_floating_disks_finds_a_disk_with_a_single_contact():
    p = _column_with_a_loose_disk()
    assert list(floating_disks(len(p), find_contacts(p))) == [2]


def test_solving_a_packing_with_a_floating_disk_names_it():
    with pytest.raises(FloatingDisksError, match=r"not held by any load path.*: 2;") as info:
        solve_vertical_load(_column_with_a_loose_disk(), QUARTZ, 10.0)
    assert info.value.disks == [2]


def test_contacts_under_shear_split_beyond_two_percent_and_form_within_the_tolerance():
    # 3.3.2 and beyond the seed (its recommendation 1 of 5.1): a contact that existed stays until
    # its gap passes 2 % of the sum of the radii; a pair that never touched becomes a contact once
    # its gap is within the contact tolerance. Two disks of radius 0.5 (sum 1), the walls far away.
    def pair_at(gap):
        return Packing(np.array([1.0, 2.0 + gap]), np.array([1.0, 1.0]), np.array([0.5, 0.5]), (0.0, 3.2, 0.0, 2.0))

    def touching(gap, keep=None):
        c = find_contacts(pair_at(gap), gap_rtol=2e-3, keep=keep)
        return bool(np.any(c.other >= 0))

    kept = {(0, 1)}
    # Never in contact: only within the tolerance (0.2 % of the sum of the radii).
    assert touching(0.0015) and not touching(0.0025)
    # Once in contact: kept through gaps the tolerance would not take, split beyond 2 %.
    assert touching(0.0025, kept) and touching(0.019, kept)
    assert not touching(0.021, kept)
