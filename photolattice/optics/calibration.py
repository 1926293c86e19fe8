"""Calibration arithmetic: f_sigma from a diametral series, P/Nd from a half-plane (seed Part II 3.2)."""

import numpy as np

from .._shared.errors import InputError
from .._shared.validation import as_float_array, positive_number
from .stress_optic import theoretical_pnd


def fsigma_from_series(loads_N, centre_orders, diameter_m):
    """Material fringe constant from disks in diametral compression (Part II eqs. 3.1-3.4).

    At the centre of a disk of diameter D under a diametral load P,
    ``sigma_1 - sigma_2 = 8P / (pi t D)``, so ``N = 8P / (pi D f_sigma)``: P is linear in
    N with slope ``pi D f_sigma / 8``. The slope is fitted through the origin (least
    squares); the fit with an intercept is reported beside it as a check.

    Returns
    -------
    dict
        ``f_sigma_N_per_m``, ``slope_N_per_fringe``, ``intercept_N`` and
        ``slope_with_intercept`` (the two-parameter fit), ``r2``, ``residuals_N``,
        ``theoretical_pnd_N_per_m`` (pi f_sigma / 2).
    """
    loads = as_float_array(loads_N, "loads_N", ndim=1)
    orders = as_float_array(centre_orders, "centre_orders", shape=loads.shape)
    diameter = positive_number(diameter_m, "diameter_m")
    if len(loads) < 2:
        raise InputError("calibration: need at least two loads with their centre fringe orders")
    if np.any(orders <= 0):
        raise InputError("centre_orders: must be > 0 (a loaded disk shows fringes at its centre)")
    slope = float(np.dot(orders, loads) / np.dot(orders, orders))
    residuals = loads - slope * orders
    slope2, intercept = np.polyfit(orders, loads, 1)
    total = float(np.sum((loads - loads.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residuals**2)) / total if total > 0 else 1.0
    f_sigma = 8.0 * slope / (np.pi * diameter)
    return dict(f_sigma_N_per_m=f_sigma, slope_N_per_fringe=slope, intercept_N=float(intercept),
                slope_with_intercept=float(slope2), r2=r2, residuals_N=residuals,
                theoretical_pnd_N_per_m=theoretical_pnd(f_sigma))


def pnd_from_half_plane(load_N, amount_m):
    """P/Nd constant from a known point load on a half-plane (Part II 3.2.2, Fig. 3.7).

    Flamant's isochromatics are circles through the load point with ``N d = A``
    constant, so ``C = P / (N d) = P / A``.
    """
    return positive_number(load_N, "load_N") / positive_number(amount_m, "amount_m")
