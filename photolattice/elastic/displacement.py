"""Disk displacements for the lattice bar areas (seed Part I 3.1.6, Appendix A1).

Plane stress throughout; for plane strain pass the moduli from
:func:`plane_strain_moduli`. PHYSICS.md section 4.

The shortening along the load axis of a disk under point loads is
logarithmically infinite. We regularise it with Hertzian contacts of half-width
``a`` at the two poles (:func:`diametral_shortening`), not with the seed's
yield-point extrapolation of A1.8-A1.10; this one function holds that choice.
"""

import numpy as np

from .._shared.validation import positive_number


def plane_strain_moduli(youngs_modulus, poisson_ratio):
    """(E', nu') = (E / (1 - nu^2), nu / (1 - nu)) for plane-strain use of plane-stress formulas."""
    return youngs_modulus / (1.0 - poisson_ratio**2), poisson_ratio / (1.0 - poisson_ratio)


def hertz_half_width(force, thickness, radii, youngs_moduli, poisson_ratios):
    """Half-width a of the Hertzian contact strip between two cylinders (or a cylinder and a wall).

    ``a = sqrt(4 P R* / (pi t E*))`` with ``1/R* = sum 1/R_i`` and
    ``1/E* = sum (1 - nu_i^2) / E_i``. A flat wall has radius ``numpy.inf``.

    Parameters
    ----------
    force : float
        Contact force P, N (>= 0).
    thickness : float
        Contact length t, m.
    radii, youngs_moduli, poisson_ratios : sequence of 2 floats
        Of the two bodies.
    """
    force = positive_number(force, "force", allow_zero=True)
    thickness = positive_number(thickness, "thickness")
    inv_radius = sum(0.0 if np.isinf(r) else 1.0 / positive_number(r, "radius") for r in radii)
    if inv_radius == 0:
        raise ValueError("radii: at least one body must be curved")
    inv_modulus = sum((1.0 - nu**2) / positive_number(e, "youngs_modulus")
                      for e, nu in zip(youngs_moduli, poisson_ratios))
    return float(np.sqrt(4.0 * force / inv_radius / (np.pi * thickness / inv_modulus)))


def diametral_expansion(force, youngs_modulus, poisson_ratio, thickness):
    """Increase of the diameter perpendicular to two diametral point loads P.

    ``dD = (P / (pi E t)) (4 - pi + pi nu)``: the integral of eps_xx along the
    diameter across the load axis; exact for point loads.
    """
    return force / (np.pi * youngs_modulus * thickness) * (4.0 - np.pi + np.pi * poisson_ratio)


def diametral_shortening(force, radius, youngs_modulus, poisson_ratio, thickness, half_width):
    """Shortening of the loaded diameter under two Hertzian contacts of half-width ``a``.

    ``dD = (2P / (pi E t)) (2 ln(4R/a) - 1)`` (plane stress). ``poisson_ratio``
    is accepted for a uniform signature; to this order the result does not depend on it.
    """
    del poisson_ratio
    half_width = positive_number(half_width, "half_width")
    return 2.0 * force / (np.pi * youngs_modulus * thickness) * (2.0 * np.log(4.0 * radius / half_width) - 1.0)
