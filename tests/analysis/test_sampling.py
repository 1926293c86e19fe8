"""Bilinear sampling and Gaussian smoothing (analysis.preprocess) against scipy.ndimage."""

import numpy as np
import pytest
from scipy import ndimage

from photolattice.analysis import preprocess
from photolattice.analysis.preprocess import sample_bilinear


def _reference(image, ys, xs):
    return ndimage.map_coordinates(image, [np.ravel(ys), np.ravel(xs)], order=1, mode="nearest").reshape(np.shape(ys))


@pytest.mark.parametrize("y_range", [(-40.0, -5.0), (-5.0, 125.0), (30.0, 60.0), (118.0, 160.0)])
def test_matches_map_coordinates_inside_and_beyond_every_edge(y_range):
    rng = np.random.default_rng(7)
    image = rng.random((120, 150))
    ys = rng.uniform(*y_range, size=(40, 50))
    xs = rng.uniform(-10.0, 160.0, size=(40, 50))
    sampled = sample_bilinear(image, ys, xs)
    assert sampled.shape == ys.shape
    # float32 interpolation: the coordinates' rounding (~1e-5 px) times the steepest gradient (~1).
    np.testing.assert_allclose(sampled, _reference(image, ys, xs), atol=5e-5)


def test_sub_pixel_positions_are_not_rounded():
    # OpenCV 4's remap rounds coordinates to 1/32 px; a ramp shows whether that happens here.
    ramp = np.tile(np.linspace(0.0, 1.0, 50), (30, 1))
    xs = np.linspace(0.0, 49.0, 4001)
    np.testing.assert_allclose(sample_bilinear(ramp, np.full_like(xs, 12.3), xs), xs / 49.0, atol=1e-6)


def test_long_point_lists_fold_into_rows():
    rng = np.random.default_rng(8)
    image = rng.random((60, 70))
    ys, xs = rng.uniform(0, 59, 70_001), rng.uniform(0, 69, 70_001)
    np.testing.assert_allclose(sample_bilinear(image, ys, xs), _reference(image, ys, xs), atol=5e-5)


def test_scalars_and_empty():
    image = np.arange(12.0).reshape(3, 4)
    assert float(sample_bilinear(image, 1.5, 2.25)) == pytest.approx(8.25, abs=1e-5)
    assert sample_bilinear(image, np.array([]), np.array([])).shape == (0,)


def test_falls_back_where_remap_rounds(monkeypatch):
    monkeypatch.setattr(preprocess, "_remap_is_exact", lambda: False)
    rng = np.random.default_rng(9)
    image = rng.random((40, 50))
    ys, xs = rng.uniform(-3, 43, 500), rng.uniform(-3, 53, 500)
    np.testing.assert_array_equal(sample_bilinear(image, ys, xs), _reference(image, ys, xs))


@pytest.mark.parametrize("sigma", [0.7, 1.0, 2.3, 3.0])
def test_gaussian_smooth_is_scipys(sigma):
    image = np.random.default_rng(10).random((83, 97))
    np.testing.assert_allclose(preprocess.gaussian_smooth(image, sigma), ndimage.gaussian_filter(image, sigma),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_frame_percentiles_of_an_integer_frame_are_numpys_to_the_bit(dtype):
    rng = np.random.default_rng(11)
    top = np.iinfo(dtype).max
    percents = [0.0, 0.5, 1.0, 37.3, 50.0, 99.0, 99.5, 100.0]
    for shape, high in (((31, 47), top), ((64, 64), top // 7), ((1, 5), 3), ((50, 3), top)):
        frame = rng.integers(0, high, size=shape, endpoint=True).astype(dtype)
        expected = np.percentile(preprocess.to_float_image(frame), percents)
        np.testing.assert_array_equal(preprocess.frame_percentiles(frame, percents), expected)


def test_frame_percentiles_of_a_float_frame_are_numpys():
    frame = np.random.default_rng(12).random((40, 30))
    np.testing.assert_array_equal(preprocess.frame_percentiles(frame, [2, 98]), np.percentile(frame, [2, 98]))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float64])
def test_frame_noise_is_the_scaled_median_neighbour_difference(dtype):
    rng = np.random.default_rng(13)
    frame = rng.normal(0.5, 0.05, size=(80, 90)).clip(0, 1)
    if dtype is not np.float64:
        frame = np.rint(frame * np.iinfo(dtype).max).astype(dtype)
    as_float = preprocess.to_float_image(frame)
    expected = 1.4826 * np.median(np.abs(np.diff(as_float, axis=1))) / np.sqrt(2)
    assert preprocess.frame_noise(frame, as_float) == pytest.approx(expected, rel=1e-13)
