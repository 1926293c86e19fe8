import logging

import numpy as np
import pytest
from scipy.spatial import cKDTree

from photolattice import InputError
from photolattice.analysis import detect_disks
from photolattice.render import render_scene, scene_from_dict, synthetic_scene


@pytest.fixture(scope="module")
def frame():
    # held-out style frame: bidisperse jammed packing, light field, dark rims, blur, noise, vignetting
    scene = scene_from_dict(synthetic_scene(16, 70.0, mean_force_N=60.0, rng=11))
    image = render_scene(scene, rim_px=3.0, blur_px=0.8, noise=0.02, vignetting=0.3, rng=2)
    return scene, image


def match(found, scene):
    truth = np.column_stack([scene.disks["x_px"], scene.disks["y_px"]])
    dist, idx = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(truth)
    return dist, idx


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
def test_finds_every_disk_to_sub_pixel_precision(frame, dtype):
    scene, image = frame
    if dtype in (np.uint8, np.uint16):
        image = np.rint(image * np.iinfo(dtype).max).astype(dtype)
    else:
        image = image.astype(dtype)
    found = detect_disks(image, (60, 105))
    dist, idx = match(found, scene)
    assert len(found["disk"]) == len(scene.disks["disk"])  # precision: nothing extra
    assert np.all(dist < 2) and len(set(idx)) == len(idx)  # recall: every disk, once
    assert np.median(dist) < 0.5
    radius_error = np.abs(found["r_px"][idx] - scene.disks["r_px"])
    assert np.median(radius_error) < 0.5
    assert set(found) == {"disk", "x_px", "y_px", "r_px", "edge_support", "edge_residual_px"}


def test_non_square_frame_and_coordinates_are_x_then_y(frame):
    scene, image = frame
    crop = image[:, : image.shape[1] - 150]  # cut disks at the right border away
    found = detect_disks(crop, (60, 105))
    keep = scene.disks["x_px"] + scene.disks["r_px"] < crop.shape[1] - 1
    truth = np.column_stack([scene.disks["x_px"][keep], scene.disks["y_px"][keep]])
    dist, _ = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(truth)
    assert np.all(dist < 1.0)


def test_blank_frame_gives_empty_table_and_a_warning(caplog):
    with caplog.at_level(logging.WARNING):
        found = detect_disks(np.full((200, 300), 0.5), (20, 40))
    assert all(len(col) == 0 for col in found.values()) and "no disks found" in caplog.text


def test_bad_radius_range_and_colour_image():
    with pytest.raises(InputError, match="radius_range"):
        detect_disks(np.zeros((50, 50)), (30, 10))
    with pytest.raises(InputError, match="radius_range"):
        detect_disks(np.zeros((50, 50)), (40, 60))
    with pytest.raises(InputError, match="channel"):
        detect_disks(np.zeros((50, 50, 3)), (5, 10))


def test_symmetric_3x3_solve_matches_numpy_and_reports_singular():
    from photolattice.analysis.disks import _solve_symmetric_3x3
    rng = np.random.default_rng(0)
    m = rng.normal(size=(3, 3))
    sym = m @ m.T + np.eye(3)
    rhs = rng.normal(size=3)
    x = _solve_symmetric_3x3(sym[0, 0], sym[0, 1], sym[0, 2], sym[1, 1], sym[1, 2], sym[2, 2], rhs)
    np.testing.assert_allclose(sym @ x, rhs, rtol=1e-12, atol=1e-12)
    assert _solve_symmetric_3x3(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, rhs) is None


def test_a_dim_disk_the_strict_first_hough_pass_misses_is_found_in_the_room_left():
    """The Hough stage runs at FIRST_PASS_FACTOR x the threshold, then at the threshold only
    where the disks found leave room: a dim disk among bright ones is still found."""
    from photolattice.analysis import disks as detection

    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:420, 0:560].astype(float)
    image = np.full(yy.shape, 0.2)
    centres = [(100, 100, 0.9), (250, 100, 0.9), (400, 100, 0.9), (100, 300, 0.9), (250, 300, 0.9),
               (420, 300, 0.29)]   # the last one dim
    for x, y, level in centres:
        inside = np.clip(70.0 - np.hypot(xx - x, yy - y) + 0.5, 0.0, 1.0)   # antialiased edge
        image = image + inside * (level - 0.2)
    image = image + rng.normal(0, 0.03, image.shape)
    img8 = detection._hough_image(image, 60)
    strict = detection._candidates(img8, 60, 80, detection.FIRST_PASS_FACTOR * 22)
    near_dim = np.hypot(strict[:, 0] - 420, strict[:, 1] - 300) < 10 if len(strict) else np.zeros(0, bool)
    assert not near_dim.any()   # the strict pass alone would miss it
    found = detect_disks(image, (60, 80))
    truth = np.array([[x, y] for x, y, _ in centres])
    dist, idx = cKDTree(np.column_stack([found["x_px"], found["y_px"]])).query(truth)
    assert len(found["disk"]) == len(centres) and np.all(dist < 1.0)


@pytest.mark.parametrize("rows", [1, 2, 179, 180])
def test_column_median_is_numpys(rows):
    from photolattice.analysis.disks import _column_median

    values = np.random.default_rng(rows).normal(size=(rows, 37))
    np.testing.assert_array_equal(_column_median(values), np.median(values, axis=0))


def test_the_ray_helpers_give_numpys_numbers():
    from photolattice.analysis.disks import _column_median, _ray_gradient

    rng = np.random.default_rng(21)
    for n in (1, 2, 3, 4, 179, 180):
        values = rng.random(n)
        assert _column_median(values) == np.median(values)
        columns = rng.random((n, 7))
        np.testing.assert_array_equal(_column_median(columns), np.median(columns, axis=0))
        if n >= 2:
            profiles = rng.random((6, n))
            np.testing.assert_array_equal(_ray_gradient(profiles, 0.25), np.gradient(profiles, 0.25, axis=1))


def test_a_disk_is_cut_by_the_border_once_it_reaches_past_the_outer_pixels_edge():
    from photolattice.analysis.disks import cut_by_border

    # A 100 x 200 image (height, width): pixel centres 0..199 across, edges at -0.5 and 199.5.
    x = np.array([10.0, 9.9, 100.0, 100.0, 189.0, 189.1, 100.0, 100.0])
    y = np.array([50.0, 50.0, 10.0, 9.9, 50.0, 50.0, 89.0, 89.1])
    cut = cut_by_border(x, y, np.full(8, 10.5), (100, 200))
    np.testing.assert_array_equal(cut, [False, True, False, True, False, True, False, True])
