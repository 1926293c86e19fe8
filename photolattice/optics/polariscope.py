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


def quadratic_blur(gradient, hessian, blur_variance):
    """A Gaussian blur's effect on fringes ``exp(2 pi i N)`` where the order is locally quadratic.

    With N = N0 + g . x + x^T G x / 2 about a point (g the order's gradient, G its Hessian, in
    fringes per length unit and per length unit squared) and phi = 2 pi N, k = 2 pi g,
    H = 2 pi G, the average of exp(i phi) over a Gaussian of variance s^2 (``blur_variance``,
    the same length unit squared) is exactly
    ``exp(i phi0) det(A)^(-1/2) exp(-s^2 k^T A^-1 k / 2)``, A = I - i s^2 H (a Gaussian integral).
    Its modulus m is the fringes' contrast and its argument psi their phase shift: the blurred
    fringes are ``m cos(2 pi (N0 + psi / 2 pi))``. In tau = s^2 tr H, delta = s^4 det H,
    P = |k|^2 and W = k^T adj(H) k, with u = 1 - delta and D = u^2 + tau^2:

        log m = -log D / 4 - s^2 (P u + s^2 W tau) / (2 D)
        psi   = atan2(tau, u) / 2 - s^2 (P tau - s^2 W u) / (2 D)

    (det(A)^(-1/2) as the product over H's eigenvalues of (1 - i s^2 lambda)^(-1/2), each on its
    principal branch: atan2 takes the sum of their arguments. It never meets its cut: u < 0
    needs both eigenvalues of one sign and large, and then tau is far from 0). With G = 0 it
    is :func:`blur_attenuation` and no shift; to first order in G, psi = pi s^2 lap N.

    Parameters
    ----------
    gradient : (gx, gy) of array_like
    hessian : (gxx, gxy, gyy) of array_like
    blur_variance : float
        s^2 >= 0.

    Returns
    -------
    dict
        ``contrast`` (m), ``shift`` (psi / 2 pi, fringes), and what derivatives of them need:
        ``k1, k2, hxx, hxy, hyy`` (the phase's gradient and Hessian), ``p, tau, w, u, d`` and
        ``a = P u + s^2 W tau``, ``b = P tau - s^2 W u``.
    """
    s2 = float(blur_variance)
    if not np.isfinite(s2) or s2 < 0:
        raise InputError(f"blur_variance: expected a number >= 0, got {blur_variance!r}")
    k1, k2 = (2.0 * np.pi * np.asarray(v, dtype=np.float64) for v in gradient)
    hxx, hxy, hyy = (2.0 * np.pi * np.asarray(v, dtype=np.float64) for v in hessian)
    p = k1 * k1 + k2 * k2
    tau = s2 * (hxx + hyy)
    delta = s2 * s2 * (hxx * hyy - hxy * hxy)
    w = k1 * k1 * hyy + k2 * k2 * hxx - 2.0 * k1 * k2 * hxy
    u = 1.0 - delta
    d = u * u + tau * tau
    a = p * u + s2 * w * tau
    b = p * tau - s2 * w * u
    log_m = -0.25 * np.log(d) - 0.5 * s2 * a / d
    psi = 0.5 * np.arctan2(tau, u) - 0.5 * s2 * b / d
    return dict(contrast=np.exp(log_m), shift=psi / (2.0 * np.pi), k1=k1, k2=k2, hxx=hxx, hxy=hxy, hyy=hyy,
                p=p, tau=tau, w=w, u=u, d=d, a=a, b=b)
