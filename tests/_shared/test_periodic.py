"""The fast periodic functions against NumPy's float64 cosine and sine and their closed forms."""

import numpy as np

from photolattice._shared.periodic import cos_2pi, sin_2pi


def test_against_float64_over_many_periods():
    x = np.random.default_rng(3).uniform(-1000.0, 1000.0, 100_000)
    assert np.max(np.abs(cos_2pi(x) - np.cos(2 * np.pi * x))) < 1e-6
    assert np.max(np.abs(sin_2pi(x) - np.sin(2 * np.pi * x))) < 1e-6


def test_closed_form_values_and_period():
    x = np.array([0.0, 0.25, 0.5, 0.75, 1.0, -0.25, 12.5])
    np.testing.assert_allclose(cos_2pi(x), [1, 0, -1, 0, 1, 0, -1], atol=1e-6)
    np.testing.assert_allclose(sin_2pi(x), [0, 1, 0, -1, 0, -1, 0], atol=1e-6)
    y = np.linspace(0.0, 1.0, 1001)
    np.testing.assert_allclose(cos_2pi(y + 7.0), cos_2pi(y), atol=1e-6)
    np.testing.assert_allclose(cos_2pi(y) ** 2 + sin_2pi(y) ** 2, 1.0, atol=2e-6)


def test_shape_and_dtype_kept():
    x = np.zeros((3, 4))
    assert cos_2pi(x).shape == (3, 4) and cos_2pi(x).dtype == np.float64
    assert sin_2pi(0.25).shape == ()
