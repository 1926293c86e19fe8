"""Disk detection on the real frames of ../shared/data (issue "Measure contact forces", item 8).

The PeGS2 reference centres come from a MATLAB tool and are 1-based: pixel
(1, 1) there is our pixel (0, 0). We convert them before comparing (the
measured mean offset of our fit from the raw reference is (-1.2..-1.5,
-0.7..-1.0) px on all four frames, i.e. the 1-px origin shift plus noise).
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from photolattice import io as plio
from photolattice.analysis import detect_disks

from .conftest import SHARED_REAL

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from real_detect import at_least_as_good, genuine_circles  # noqa: E402  (the benchmark's judge, so both count alike)


def pegs2(real_data, k):
    frame = plio.read_image(real_data / "pegs2" / f"Step09-000{k}.jpg")
    reference = np.loadtxt(real_data / "pegs2" / f"Step09-000{k}_centers.txt", delimiter=",")
    found = detect_disks(frame[..., 0], (40, 85))  # particles in the red channel
    dist, _ = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(reference[:, :2] - 1.0)
    return found, dist


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_every_disk_found_once_within_5_px(real_data, k):
    found, dist = pegs2(real_data, k)
    assert len(found["disk"]) == 29
    assert np.all(dist < 5)
    assert np.median(dist) < 1.5


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_where_we_differ_from_the_reference_we_fit_the_image_as_well(real_data, k):
    """The reference is another tool's detection, ~1 px median and up to ~4 px from an edge
    fit (../shared/data/README.md): no 2 px truth. Where our centre is 2 px or more from it,
    the red channel decides: our circle's edge contrast must be at least the reference's
    (within two standard errors). Measured 2026-12-13 (session 5): 1 / 3 / 1 / 2 such disks on
    the four frames, 2.1-3.7 px off; ours has the higher contrast on every one (30.9 against
    29.2 at the frame-1 top-wall disk the reference used to win)."""
    found, dist = pegs2(real_data, k)
    frame = plio.read_image(real_data / "pegs2" / f"Step09-000{k}.jpg")
    reference = np.loadtxt(real_data / "pegs2" / f"Step09-000{k}_centers.txt", delimiter=",")
    xy = np.column_stack([found["x_px"], found["y_px"]])
    _, idx = cKDTree(xy).query(reference[:, :2] - 1.0)
    differ = np.flatnonzero(dist >= 2)
    for j in differ:
        ok, values = at_least_as_good(frame[..., 0], xy[idx[j]], found["r_px"][idx[j]],
                                      reference[j, :2] - 1.0, reference[j, 2])
        assert ok, (j, dist[j], values)


def pepe_frame(real_data, k):
    image = plio.read_image(real_data / "pepe_circles" / f"test_circles_{k}.bmp")
    reference = np.load(real_data / "pepe_circles" / f"test_circles_{k}_centers.npy")[:, ::-1]  # [y, x] -> [x, y]
    found = detect_disks(image, (40, 60))
    xy = np.column_stack([found["x_px"], found["y_px"]])
    dist, idx = cKDTree(xy).query(reference)
    # Cut by the border: the reference circle (r ~ 50 px) leaves the 500 x 500 frame.
    r = float(np.median(found["r_px"]))
    cut = (reference.min(axis=1) < r) | (reference.max(axis=1) > np.array(image.shape[1::-1]).min() - 1 - r)
    return image, found, xy[idx], dist, cut


@pytest.mark.parametrize("k", [1, 2, 3])
def test_pepe_all_circles_found_interior_ones_within_1_px(real_data, k):
    """The shipped centres are that project's own detections: within ~0.3 px of the integer
    centres the circles were drawn at for interior circles (../shared/data/README.md), so they
    are a 1 px reference there. Measured: interior circles 0.04-0.34 px off on all frames."""
    _, found, _, dist, cut = pepe_frame(real_data, k)
    assert len(found["disk"]) == 5
    assert (~cut).sum() >= 2
    assert np.all(dist[~cut] < 1)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_pepe_border_cut_circles_fit_the_image_as_well_as_the_reference(real_data, k):
    """For border-cut circles the reference is off by up to ~3 px (README), so it is no truth
    there: the image is. Our circle's edge contrast (inside minus outside the rim) must not be
    below the reference centre's by more than twice its standard error. Measured: frame 1,
    ours 126.3 / 127.2 against the reference's 111.8 / 124.5 (ours 3.7 and 2.0 px away from
    it); frame 3, 123.6 against 114.2 (2.8 px); the others agree within 0.7 px."""
    image, _, ours, dist, cut = pepe_frame(real_data, k)
    reference = np.load(real_data / "pepe_circles" / f"test_circles_{k}_centers.npy")[:, ::-1]
    assert cut.any()
    for xy, reference_xy, d in zip(ours[cut], reference[cut], dist[cut]):
        assert d < 5
        ok, values = at_least_as_good(image, xy, 50.0, reference_xy, 50.0)
        assert ok, (xy, values)


@pytest.fixture(scope="module")
def large_frame():
    # Module scope (the detection takes ~9 s), so the function-scoped real_data cannot be used.
    if not SHARED_REAL.is_dir():
        pytest.skip(f"no real frames at {SHARED_REAL} (a fresh clone without ../shared)")
    frame = plio.read_image(SHARED_REAL / "pegs2" / "large_188disks.jpg")
    reference = np.loadtxt(SHARED_REAL / "pegs2" / "large_188disks_centers.txt", delimiter=",")
    reference[:, :2] -= 1.0
    genuine = genuine_circles(reference)
    found = detect_disks(frame[..., 0], (105, 160))   # r 117-148 px by the reference
    xy = np.column_stack([found["x_px"], found["y_px"]])
    dist, idx = cKDTree(xy).query(reference[:, :2])
    return frame[..., 0], found, reference[genuine], dist[genuine], idx[genuine]


def test_large_frame_detection_floor(large_frame):
    """The 5616 x 3744 PeGS2 frame: 186 genuine reference disks, r ~ 117-148 px, seen obliquely,
    so each disk's side wall shows as a bright band on one side. Measured 2026-12-13 (session 5):
    186 disks found, 159 of the 186 within 5 px of one of ours (median 2.1 px), all within 30 px.
    Session 10 (two-pass Hough): 186 found, 162 within 5 px. This floor guards that level; the
    target is the strict xfail below."""
    _, found, _, dist, _ = large_frame
    assert len(found["disk"]) >= 184
    assert np.sum(dist < 5) >= 155
    assert np.sum(dist < 30) >= 184


@pytest.mark.xfail(strict=True, reason=(
    "short (2026-12-17, session 10): all 186 genuine reference disks are found, but 4 are "
    "5.8-8.4 px off where the reference circle has the clearly higher edge contrast (ours "
    "-7.9..16.7 against 15.5..21.8; session 5: 6 disks, 5.8-14.9 px): the fit took the face "
    "circle inside the side-wall band"))
def test_large_frame_every_reference_disk_found_and_as_good_as_the_reference(large_frame):
    """Where ours is 5 px or more from the reference, the image decides as on the PeGS2 frames:
    our circle's edge contrast must be at least the reference's (within two standard errors)."""
    red, found, reference, dist, idx = large_frame
    assert np.all(dist < 30)
    xy = np.column_stack([found["x_px"], found["y_px"]])
    for j in np.flatnonzero(dist >= 5):
        ok, values = at_least_as_good(red, xy[idx[j]], found["r_px"][idx[j]], reference[j, :2], reference[j, 2])
        assert ok, (reference[j], dist[j], values)
