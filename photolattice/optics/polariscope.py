"""Intensity behind a circular polariscope in monochromatic light."""

import numpy as np

from .._shared.errors import InputError
from .._shared.validation import choice

FIELDS = ("light", "dark")


def intensity(order, field="light", *, peak=1.0, leak=None, cos_2theta=None, sin_2theta=None):
    """Isochromatic intensity for fringe order N.

    Dark field: ``I = I0 sin^2(pi N)``; light field: ``I = I0 cos^2(pi N)``
    (PHYSICS.md section 3). In light field the dark fringes sit at half orders
    0.5, 1.5, ...; in dark field at the integers 0, 1, 2, ...

    A real polariscope is not ideal: an analyser a small angle beta off its position, or a
    second quarter-wave plate whose retardation is off pi/2 by e (or whose axis is off by
    e'), adds to first order in the error a term ``I0 sin(2 pi N) (k1 cos 2 theta + k2 sin
    2 theta)``, theta the isoclinic angle (the first principal stress's direction from x):
    k1 = -beta, k2 = -e/2 (k1 = +e' for the axis) in dark field with the polariser along x and
    the model's component along theta leading, the opposite signs in light field (Jones
    calculus, ``tests/optics/test_polariscope.py``; a material whose other principal direction
    leads flips them too, which an estimate of (k1, k2) takes in); a constant leak (order e^2)
    adds to the background. Below one fringe that term is first order in N where the ideal image is
    second order (``sin^2(pi N) ~ pi^2 N^2``), so it matters most in low-fringe frames.

    Parameters
    ----------
    order : array_like
        Fringe order N (>= 0).
    field : {'light', 'dark'}
    peak : float
        I0, the intensity of a bright fringe.
    leak : (float, float), optional
        ``(k1, k2)``; None for an ideal polariscope.
    cos_2theta, sin_2theta : array_like, optional
        The isoclinic angle's ``cos 2 theta = (sxx - syy) / S`` and ``sin 2 theta = 2 sxy / S``
        (S the principal stress difference); needed with ``leak``.
    """
    choice(field, "field", FIELDS)
    phase = np.pi * np.asarray(order, dtype=np.float64)
    ideal = np.cos(phase) ** 2 if field == "light" else np.sin(phase) ** 2
    if leak is None:
        return peak * ideal
    k1, k2 = leak_coefficients(leak)
    if cos_2theta is None or sin_2theta is None:
        raise InputError("intensity: a leak needs the isoclinic angle (cos_2theta and sin_2theta)")
    return peak * (ideal + np.sin(2.0 * phase) * (k1 * np.asarray(cos_2theta, dtype=np.float64)
                                                  + k2 * np.asarray(sin_2theta, dtype=np.float64)))


def leak_coefficients(leak):
    """``(k1, k2)`` of a polariscope leak (see :func:`intensity`) as two finite floats, or an
    InputError that says what was expected."""
    try:
        values = np.asarray(leak, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        values = np.array([])
    if values.shape != (2,) or not np.all(np.isfinite(values)):
        raise InputError(f"leak: expected two finite numbers (k1, k2), got {leak!r}")
    if np.max(np.abs(values)) >= 1:
        raise InputError(f"leak: |k1| and |k2| must be below 1 (a first-order correction), got {leak!r}")
    return float(values[0]), float(values[1])


def blur_attenuation(order_gradient_squared, blur_px):
    """The factor by which a Gaussian blur of ``blur_px`` (standard deviation, px) lowers the
    contrast of fringes whose order changes by ``sqrt(order_gradient_squared)`` per pixel.

    Where the order is locally linear, N = N0 + g . x, the fringes ``cos(2 pi N)`` are a plane
    wave of frequency |g| (cycles per pixel), and a Gaussian of standard deviation sigma passes
    that wave times its Fourier transform there: ``exp(-2 pi^2 sigma^2 |g|^2)``. The blurred
    image is ``a + b (1/2 +- 1/2 cos(2 pi N) m)``: fringes finer than a few sigma fade to the
    mean grey near a strong contact, as a camera sees them.
    """
    sigma = float(blur_px)
    if not np.isfinite(sigma) or sigma < 0:
        raise InputError(f"blur_px: expected a number >= 0 (px), got {blur_px!r}")
    return np.exp(-2.0 * np.pi ** 2 * sigma * sigma * np.asarray(order_gradient_squared, dtype=np.float64))
