"""Contacts and ROI forces on the real PeGS2 frames (issue "Measure contact forces", item 8).

These frames have no force truth. What can be checked: contacts are found only between
disks that are neighbours by the reference circles. Touching disks show an apparent rim gap
of 3-7 px in these frames (in our fits and in the reference alike: the blurred dark seam
between two disks). The reference's own rim gaps run continuously from 1.2 px to 8.9-9.2 px
on the four frames and then jump to 10.7-11.8 px: a neighbour is a pair less than
NEIGHBOUR_GAP_PX apart by the reference (8 px until session 5, when the default gap
tolerance began to find the contacts in the 8-9 px end of that cluster, several of them
loaded with fringes on both sides); every
force row either has a finite force or says it could not read one. The truth-free error
bar (Newton's third law between the two sides of a contact) is measured and recorded in
bench/RESULTS.md, not asserted: the frames are dark field at orders mostly below 1.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from photolattice import io as plio
from photolattice.analysis import analyze_frame

PX_PER_M = 74 / 0.0077     # the large disks: r = 7.7 mm spans 74 px (data README)
#: The valley of the reference's rim-gap distribution (see the module docstring).
NEIGHBOUR_GAP_PX = 10.0


def _disk_pairs(disks, contacts):
    """The disk-disk contacts as pairs of row indices into ``disks`` (lower first)."""
    index = {d: i for i, d in enumerate(disks["disk"])}
    return {(min(index[a], index[int(b)]), max(index[a], index[int(b)]))
            for a, b in zip(contacts["disk"], contacts["other"]) if str(b).isdigit()}


def _reference_gap(reference, a, b):
    """Rim-to-rim gap of reference circles a and b, px."""
    return np.hypot(*(reference[a, :2] - reference[b, :2])) - reference[a, 2] - reference[b, 2]


def _analyse(real_data, k, gap_px=3.0):
    frame = plio.read_image(real_data / "pegs2" / f"Step09-000{k}.jpg")
    reference = np.loadtxt(real_data / "pegs2" / f"Step09-000{k}_centers.txt", delimiter=",")
    disks, contacts = analyze_frame(frame[..., 0], frame[..., 1], radius_range=(40, 85), pnd_N_per_m=25000.0,
                                    field="dark", px_per_m=PX_PER_M, gap_px=gap_px)
    return reference, disks, contacts


@pytest.mark.parametrize("gap_px, least_pairs", [(3.0, 10), (None, 40)])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_contacts_join_disks_that_touch_in_the_reference(real_data, k, gap_px, least_pairs):
    """With 3 px, and with the default, which reads the rim offset off the packing (measured
    2026-12-13: 4.1-4.6 +- 0.6 px, tolerance 6.0-6.5 px; 41-45 pairs against 13-19 at 3 px)."""
    reference, disks, contacts = _analyse(real_data, k, gap_px)
    centres = reference[:, :2] - 1.0          # 1-based reference (see test_real_disks)
    _, match = cKDTree(centres).query(np.column_stack([disks["x_px"], disks["y_px"]]))
    pairs = _disk_pairs(disks, contacts)
    assert len(pairs) >= least_pairs
    for i, j in pairs:
        a, b = match[i], match[j]
        gap = _reference_gap(np.column_stack([centres, reference[:, 2]]), a, b)
        assert abs(gap) < NEIGHBOUR_GAP_PX, f"disks {a} and {b} are {gap:.1f} px apart by the reference"


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_forces_are_read_or_declared_unreadable(real_data, k):
    _, _, contacts = _analyse(real_data, k)
    methods = contacts["method"].astype(str)
    force = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    assert np.all(np.isfinite(force[methods == "roi"]))
    assert np.all(np.isnan(force[methods == "roi-unreadable"]))
    assert np.all(contacts["normal_N"][methods == "roi"].astype(float) >= 0)


def test_large_frame_interior_disks_touch_as_a_jammed_packing_does(real_data):
    """The large PeGS2 frame (186 disks, r ~ 117-148 px) is seen obliquely: each detected circle
    takes in some of the disk's side wall, and touching disks' rims overlap by 7.9 +- 4.8 px.
    The default tolerance follows that overlap (contacts.OVERLAP_SCATTER_LIMIT). A jammed
    frictional packing has at least three contacts per disk on average (isostatic: z = 3), so
    the disks away from the packing's edge must reach it: measured 2026-12-23 mean 3.53, median
    4 over 102 interior disks (3.44 before disks left with one contact took their nearest
    neighbour; 1.68 and 2 before the overlap rule, with 26 of them given no contact at all).
    Every pair joins disks that touch by the reference circles too (their rims -18 to +7 px
    apart; the reference's own near-pair gaps run on to +35 px)."""
    from scipy.spatial import ConvexHull

    frame = plio.read_image(real_data / "pegs2" / "large_188disks.jpg")
    reference = np.loadtxt(real_data / "pegs2" / "large_188disks_centers.txt", delimiter=",")
    reference[:, :2] -= 1.0
    disks, contacts = analyze_frame(frame[..., 0], frame[..., 0], radius_range=(105, 160), pnd_N_per_m=25000.0,
                                    field="dark", px_per_m=124 / 0.0077)
    xy = np.column_stack([disks["x_px"], disks["y_px"]])
    _, match = cKDTree(reference[:, :2]).query(xy)
    z = np.zeros(len(xy), dtype=int)
    for i, j in _disk_pairs(disks, contacts):
        z[i] += 1
        z[j] += 1
        a, b = match[i], match[j]
        gap = _reference_gap(reference, a, b)
        assert -25 < gap < NEIGHBOUR_GAP_PX, f"disks {a} and {b} are {gap:.1f} px apart by the reference"
    hull = ConvexHull(xy)
    depth = np.min(-(xy @ hull.equations[:, :2].T + hull.equations[:, 2]), axis=1)
    interior = depth > 3 * np.median(disks["r_px"])
    assert interior.sum() >= 90
    assert np.mean(z[interior]) >= 3.0 and np.median(z[interior]) >= 3
