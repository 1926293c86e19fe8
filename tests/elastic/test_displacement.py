import numpy as np
import pytest
from scipy import integrate

from photolattice.elastic import (
    diametral_expansion,
    diametral_shortening,
    disk_stress,
    hertz_half_width,
    plane_strain_moduli,
)


@pytest.mark.parametrize("nu", [0.0, 0.2, 0.38])
def test_transverse_expansion_matches_integral_of_strain(nu):
    P, R, t, E = 200.0, 0.0127, 0.00635, 2.5e9
    points = [[0.0, -R], [0.0, R]]
    forces = [[0.0, P], [0.0, -P]]

    def eps_xx(x):
        sxx, syy, _ = disk_stress(x, 0.0, center=(0, 0), radius=R, thickness=t, contact_points=points, forces=forces)
        return (sxx - nu * syy) / E

    numeric, _ = integrate.quad(eps_xx, -R, R, epsabs=0, epsrel=1e-12)
    assert numeric == pytest.approx(diametral_expansion(P, E, nu, t), rel=1e-9)


@pytest.mark.parametrize("nu", [0.0, 0.38])
def test_axial_shortening_with_hertz_contacts_matches_integral_of_strain(nu):
    # A stiff disk (a/R ~ 0.01) where the closed form's neglected O(a/R) terms are small.
    P, R, t, E = 200.0, 0.01, 0.005, 1e11
    a = hertz_half_width(P, t, (R, np.inf), (E, E), (nu, nu))
    assert 0.003 < a / R < 0.02
    # Hertz pressure p(s) ~ sqrt(1 - s^2/a^2) over |s| < a at each pole, as many radial point forces
    m = 4000
    u = (np.arange(m) + 0.5) / m * np.pi
    s = -a * np.cos(u)
    w = np.sin(u) ** 2
    w *= P / w.sum()
    phi = s / R
    points, forces = [], []
    for pole in (1.0, -1.0):
        n = np.column_stack([np.sin(phi), pole * np.cos(phi)])
        points.append(R * n)
        forces.append(-w[:, None] * n)
    points, forces = np.concatenate(points), np.concatenate(forces)
    depth = np.concatenate([[0.0], np.geomspace(a * 1e-3, R, 20000)])
    y = -R + depth
    sxx, syy, _ = disk_stress(0 * y, y, center=(0, 0), radius=R, thickness=t, contact_points=points, forces=forces)
    shortening = -2 * np.trapezoid((syy - nu * sxx) / E, y)  # both halves, by symmetry
    assert shortening == pytest.approx(diametral_shortening(P, R, E, nu, t, a), rel=2e-3)


def test_hertz_half_width_closed_form():
    P, t, R, E, nu = 100.0, 0.01, 0.005, 1e9, 0.3
    e_star = 1 / (2 * (1 - nu**2) / E)
    r_star = 1 / (2 / R)
    expected = np.sqrt(4 * P * r_star / (np.pi * t * e_star))
    assert hertz_half_width(P, t, (R, R), (E, E), (nu, nu)) == pytest.approx(expected)
    assert hertz_half_width(0.0, t, (R, R), (E, E), (nu, nu)) == 0.0


def test_plane_strain_moduli():
    e, nu = plane_strain_moduli(2.0, 0.25)
    assert e == pytest.approx(2.0 / (1 - 0.0625)) and nu == pytest.approx(0.25 / 0.75)
