"""The polariscope's first-order leak against Jones calculus (optics.intensity's ``leak``)."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.optics import intensity, leak_coefficients


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _retarder(retardation, axis):
    """Jones matrix of a retarder whose component along ``axis`` leads by ``retardation``."""
    return _rotation(axis) @ np.diag([np.exp(-0.5j * retardation), np.exp(0.5j * retardation)]) @ _rotation(-axis)


def _polariser(axis):
    return _rotation(axis) @ np.diag([1.0, 0.0]) @ _rotation(-axis)


def _jones_intensity(retardation, theta, *, field, analyser_error=0.0, plate_error=0.0):
    """Circular polariscope, polariser along x, quarter-wave plates at +-45 deg, the model's
    principal direction at theta; the analyser crossed (dark) or parallel (light) but off by
    ``analyser_error``, the second plate's retardation off pi/2 by ``plate_error``."""
    analyser = (np.pi / 2 if field == "dark" else 0.0) + analyser_error
    chain = (_polariser(analyser) @ _retarder(np.pi / 2 + plate_error, -np.pi / 4) @ _retarder(retardation, theta)
             @ _retarder(np.pi / 2, np.pi / 4))
    out = chain @ np.array([1.0, 0.0], dtype=complex)
    return float(np.real(np.vdot(out, out)))


@pytest.mark.parametrize("field", ["dark", "light"])
@pytest.mark.parametrize("error", ["analyser", "plate"])
def test_leak_is_the_first_order_term_of_an_imperfect_polariscope(field, error):
    rng = np.random.default_rng(3)
    orders = rng.uniform(0.0, 3.0, 300)
    theta = rng.uniform(0.0, np.pi, 300)
    size = 0.01
    kwargs = {"analyser_error": size} if error == "analyser" else {"plate_error": size}
    exact = np.array([_jones_intensity(2 * np.pi * n, t, field=field, **kwargs) for n, t in zip(orders, theta)])
    # Dark field: k1 = -beta, k2 = -e/2; light field the opposite signs (the docstring).
    sign = -1.0 if field == "dark" else 1.0
    leak = (sign * size, 0.0) if error == "analyser" else (0.0, sign * size / 2)
    model = intensity(orders, field, leak=leak, cos_2theta=np.cos(2 * theta), sin_2theta=np.sin(2 * theta))
    ideal = intensity(orders, field)
    # The leak term is of the order of the error; what is left is of its square.
    assert np.max(np.abs(exact - ideal)) > 0.4 * leak_size(leak)
    assert np.max(np.abs(exact - model)) < 3 * size ** 2


def leak_size(leak):
    return float(np.hypot(*leak))


def test_ideal_polariscope_has_no_leak_term():
    orders = np.linspace(0, 2, 9)
    theta = np.linspace(0, np.pi, 9)
    exact = [_jones_intensity(2 * np.pi * n, t, field="dark") for n, t in zip(orders, theta)]
    np.testing.assert_allclose(intensity(orders, "dark"), exact, atol=1e-14)
    np.testing.assert_allclose(
        intensity(orders, "dark", leak=(0.0, 0.0), cos_2theta=np.cos(2 * theta), sin_2theta=np.sin(2 * theta)),
        exact, atol=1e-14)


def test_leak_input_is_checked():
    assert leak_coefficients([0.1, -0.2]) == (0.1, -0.2)
    for bad in (0.1, (0.1, 0.2, 0.3), ("a", 1), (np.nan, 0.0), (1.5, 0.0)):
        with pytest.raises(InputError, match="leak"):
            leak_coefficients(bad)
    with pytest.raises(InputError, match="isoclinic"):
        intensity([0.5], "dark", leak=(0.1, 0.0))


@pytest.mark.parametrize("spacing_px, sigma_px", [(4.0, 0.8), (2.5, 0.8), (6.0, 1.5)])
def test_blur_attenuation_is_the_contrast_a_gaussian_blur_leaves_on_straight_fringes(spacing_px, sigma_px):
    # Fringes of a linear order N = x / spacing, blurred by a Gaussian: their contrast away
    # from the ends is the attenuation's exp(-2 pi^2 sigma^2 |grad N|^2). Sampled 16 times a
    # pixel, so the sampled kernel is the continuous blur of an optical system (at one sample
    # a pixel its spectrum aliases: 0.143 where the lens gives 0.132 at 2.5 px).
    from scipy import ndimage

    from photolattice.optics import blur_attenuation

    fine = 16
    x = np.arange(400 * fine, dtype=float) / fine
    blurred = ndimage.gaussian_filter1d(np.cos(2 * np.pi * x / spacing_px), sigma_px * fine, truncate=8.0)
    middle = slice(100 * fine, 300 * fine)
    phase = 2 * np.pi * x[middle] / spacing_px
    basis = np.column_stack([np.cos(phase), np.sin(phase)])
    contrast = float(np.hypot(*np.linalg.lstsq(basis, blurred[middle], rcond=None)[0]))
    expected = blur_attenuation(1.0 / spacing_px ** 2, sigma_px)
    assert contrast == pytest.approx(float(expected), rel=1e-3)
    assert blur_attenuation(0.3, 0.0) == 1.0


def test_blur_attenuation_rejects_a_negative_blur():
    from photolattice.optics import blur_attenuation

    with pytest.raises(InputError, match="blur_px"):
        blur_attenuation(0.1, -1.0)


@pytest.mark.parametrize("gradient, hessian, sigma", [
    ((0.3, -0.2), (0.0, 0.0, 0.0), 1.2),           # a plane wave: blur_attenuation, no shift
    ((0.3, -0.2), (0.05, 0.02, -0.03), 1.2),       # gently curved fringes
    ((0.1, 0.25), (0.4, -0.1, 0.3), 1.0),          # curved over the blur's width (tau ~ 4)
    ((0.0, 0.1), (0.9, 0.0, -0.8), 1.5),           # a saddle with det(s^2 H) < -1
    ((0.2, 0.0), (1.2, 0.3, 1.1), 1.1),            # delta > 1: u < 0, the branch atan2 keeps
])
def test_quadratic_blur_is_the_gaussian_average_of_the_fringes(gradient, hessian, sigma):
    # The closed form against the Gaussian average itself: the Gaussian-weighted exp(2 pi i N)
    # summed on a grid over +-8 sigma, 801 points a side (the trapezoid rule, which converges
    # fast on this smooth, decaying integrand; Gauss-Hermite nodes do not, once the fringes
    # curve within the blur's width).
    from photolattice.optics import blur_attenuation, quadratic_blur

    t = np.linspace(-8.0, 8.0, 801) * sigma
    x, y = np.meshgrid(t, t, indexing="ij")
    w = np.exp(-(x * x + y * y) / (2 * sigma ** 2)) / (2 * np.pi * sigma ** 2) * (t[1] - t[0]) ** 2
    (gx, gy), (gxx, gxy, gyy) = gradient, hessian
    n0 = 0.37
    order = n0 + gx * x + gy * y + 0.5 * (gxx * x * x + 2 * gxy * x * y + gyy * y * y)
    average = np.sum(w * np.exp(2j * np.pi * order))
    terms = quadratic_blur(gradient, hessian, sigma * sigma)
    closed = terms["contrast"] * np.exp(2j * np.pi * (n0 + terms["shift"]))
    assert abs(closed - average) < 1e-10 * max(abs(average), 1e-3)
    if not any(hessian):
        assert terms["shift"] == 0.0
        np.testing.assert_allclose(terms["contrast"], blur_attenuation(gx * gx + gy * gy, sigma), rtol=1e-12)


def test_quadratic_blur_rejects_a_negative_variance():
    from photolattice import InputError
    from photolattice.optics import quadratic_blur

    with pytest.raises(InputError, match="blur_variance"):
        quadratic_blur((0.1, 0.1), (0.0, 0.0, 0.0), -1.0)
