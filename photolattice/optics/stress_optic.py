"""The stress-optic law and the constants derived from it."""

import numpy as np

from .._shared.validation import positive_number
from ..elastic import principal_stress_difference


def fringe_order(stress_difference, thickness, fringe_constant):
    """Fringe order N = t (sigma_1 - sigma_2) / f_sigma (seed Part II eq. 2.1).

    Parameters
    ----------
    stress_difference : array_like
        sigma_1 - sigma_2, Pa.
    thickness : float
        Specimen thickness t, m.
    fringe_constant : float
        Material fringe constant f_sigma, N/m per fringe.
    """
    thickness = positive_number(thickness, "thickness")
    fringe_constant = positive_number(fringe_constant, "fringe_constant")
    return np.asarray(stress_difference, dtype=np.float64) * thickness / fringe_constant


def stress_difference_from_order(order, thickness, fringe_constant):
    """sigma_1 - sigma_2 = N f_sigma / t, Pa (inverse of :func:`fringe_order`)."""
    thickness = positive_number(thickness, "thickness")
    fringe_constant = positive_number(fringe_constant, "fringe_constant")
    return np.asarray(order, dtype=np.float64) * fringe_constant / thickness


def fringe_order_field(sxx, syy, sxy, thickness, fringe_constant):
    """Fringe order of a stress field given by its components."""
    return fringe_order(principal_stress_difference(sxx, syy, sxy), thickness, fringe_constant)


def theoretical_pnd(fringe_constant):
    """P/Nd constant predicted from f_sigma: pi f_sigma / 2, N/m (PHYSICS.md section 3).

    Flamant's isochromatics of a point force on a half-plane are circles of
    diameter d with sigma_1 - sigma_2 = 2P/(pi t d); with the stress-optic law
    this gives P/(N d) = pi f_sigma / 2, independent of thickness.
    """
    return np.pi * positive_number(fringe_constant, "fringe_constant") / 2.0
