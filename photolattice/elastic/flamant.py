"""Flamant's solution: a point force on the straight edge of a half-plane.

Used to calibrate the P/Nd constant (seed Part II 3.2.2, 4.1): the
isochromatics are circles of diameter d through the load point, on which
sigma_1 - sigma_2 = 2P / (pi t d).
"""

import numpy as np

from .._shared.validation import as_float_array, positive_number


def half_plane_stress(x, y, *, load_point, force, thickness):
    """Radial stress field of a point force on a half-plane boundary.

    Parameters
    ----------
    x, y : array_like
        Evaluation points inside the loaded half-plane.
    load_point : (2,) array_like
        Where the force acts on the boundary.
    force : (2,) array_like
        The force acting on the body, N; it must point into the half-plane.
    thickness : float
        Plate thickness.

    Returns
    -------
    sxx, syy, sxy : ndarray
        ``-(2 / (pi t)) (F . r) r (x) r / |r|^4`` with ``r = x - load_point``.
    """
    px, py = as_float_array(load_point, "load_point", shape=(2,))
    fx, fy = as_float_array(force, "force", shape=(2,))
    thickness = positive_number(thickness, "thickness")
    rx = np.asarray(x, dtype=np.float64) - px
    ry = np.asarray(y, dtype=np.float64) - py
    r2 = rx * rx + ry * ry
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(r2 > 0, -(2.0 / (np.pi * thickness)) * (fx * rx + fy * ry) / (r2 * r2), 0.0)
    return w * rx * rx, w * ry * ry, w * rx * ry
