"""Contacts and ROI forces on the real PeGS2 frames (issue "Measure contact forces", item 8).

These frames have no force truth. What can be checked: contacts are found only between
disks that are neighbours by the reference circles. Touching disks show an apparent rim gap
of 3-7 px in these frames (in our fits and in the reference alike: the blurred dark seam
between two disks), and the reference scatters by up to ~4 px, so a neighbour is a pair
less than 8 px apart by the reference; every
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


def _analyse(real_data, k):
    frame = plio.read_image(real_data / "pegs2" / f"Step09-000{k}.jpg")
    reference = np.loadtxt(real_data / "pegs2" / f"Step09-000{k}_centers.txt", delimiter=",")
    disks, contacts = analyze_frame(frame[..., 0], frame[..., 1], radius_range=(40, 85), pnd_N_per_m=25000.0,
                                    field="dark", px_per_m=PX_PER_M, gap_px=3.0)
    return reference, disks, contacts


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_contacts_join_disks_that_touch_in_the_reference(real_data, k):
    reference, disks, contacts = _analyse(real_data, k)
    centres = reference[:, :2] - 1.0          # 1-based reference (see test_real_disks)
    _, match = cKDTree(centres).query(np.column_stack([disks["x_px"], disks["y_px"]]))
    index = {d: i for i, d in enumerate(disks["disk"])}
    pairs = {(min(index[a], index[int(b)]), max(index[a], index[int(b)]))
             for a, b in zip(contacts["disk"], contacts["other"]) if str(b).isdigit()}
    assert len(pairs) >= 10
    for i, j in pairs:
        a, b = match[i], match[j]
        gap = np.hypot(*(centres[a] - centres[b])) - reference[a, 2] - reference[b, 2]
        assert abs(gap) < 8.0, f"disks {a} and {b} are {gap:.1f} px apart by the reference"


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_forces_are_read_or_declared_unreadable(real_data, k):
    _, _, contacts = _analyse(real_data, k)
    methods = contacts["method"].astype(str)
    force = np.column_stack([contacts["fx_N"], contacts["fy_N"]]).astype(float)
    assert np.all(np.isfinite(force[methods == "roi"]))
    assert np.all(np.isnan(force[methods == "roi-unreadable"]))
    assert np.all(contacts["normal_N"][methods == "roi"].astype(float) >= 0)
