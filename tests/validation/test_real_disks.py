"""Disk detection on the real frames of ../shared/data (issue "Measure contact forces", item 8).

The PeGS2 reference centres come from a MATLAB tool and are 1-based: pixel
(1, 1) there is our pixel (0, 0). We convert them before comparing (the
measured mean offset of our fit from the raw reference is (-1.2..-1.5,
-0.7..-1.0) px on all four frames, i.e. the 1-px origin shift plus noise).
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from photolattice import io as plio
from photolattice.analysis import detect_disks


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


@pytest.mark.xfail(strict=True, reason="short: 26-28 of 29 disks within 2 px of the (integer-radius) reference "
                                      "on the four frames; the reference itself scatters ~1 px")
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_pegs2_target_all_within_2_px(real_data, k):
    _, dist = pegs2(real_data, k)
    assert np.all(dist < 2)


PEPE_SHORT = pytest.mark.xfail(strict=True, reason="short: all 5 pepe circles found, but 1 of 5 (frame 1: "
                                                   "3.7 px off; frame 3: 2.8 px off) misses the 1 px target")


@pytest.mark.parametrize("k", [pytest.param(1, marks=PEPE_SHORT), 2, pytest.param(3, marks=PEPE_SHORT)])
def test_pepe_circles_within_1_px(real_data, k):
    image = plio.read_image(real_data / "pepe_circles" / f"test_circles_{k}.bmp")
    truth = np.load(real_data / "pepe_circles" / f"test_circles_{k}_centers.npy")[:, ::-1]  # [y, x] -> [x, y]
    found = detect_disks(image, (40, 60))
    assert len(found["disk"]) == 5
    dist, _ = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(truth)
    assert np.all(dist < 1)
