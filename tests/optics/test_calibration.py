"""Calibration arithmetic against closed forms (seed Part II eqs. 3.1-3.4, 3.2.2)."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.optics import fsigma_from_series, pnd_from_half_plane, theoretical_pnd


def test_fsigma_from_exact_centre_orders():
    f_sigma, diameter = 16112.0, 0.01905
    loads = np.array([40.0, 80.0, 120.0, 200.0])
    orders = 8 * loads / (np.pi * diameter * f_sigma)
    result = fsigma_from_series(loads, orders, diameter)
    assert result["f_sigma_N_per_m"] == pytest.approx(f_sigma, rel=1e-12)
    assert result["theoretical_pnd_N_per_m"] == pytest.approx(np.pi * f_sigma / 2, rel=1e-12)
    assert result["intercept_N"] == pytest.approx(0.0, abs=1e-9)
    assert result["r2"] == pytest.approx(1.0)


def test_fsigma_needs_two_points_and_positive_orders():
    with pytest.raises(InputError, match="at least two"):
        fsigma_from_series([10.0], [0.5], 0.02)
    with pytest.raises(InputError, match="centre_orders"):
        fsigma_from_series([10.0, 20.0], [0.0, 1.0], 0.02)


def test_pnd_from_half_plane_is_load_over_order_times_diameter():
    # A circle of diameter d with order N: P / (N d) = C; A = N d.
    assert pnd_from_half_plane(100.0, 2.0 * 0.002) == pytest.approx(100.0 / 0.004)
    assert theoretical_pnd(16112.0) == pytest.approx(25308.7, rel=1e-4)
