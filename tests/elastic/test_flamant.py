import numpy as np
import pytest

from photolattice.elastic import half_plane_stress, principal_stress_difference


@pytest.mark.parametrize("inclination_deg", [0.0, 25.0, -40.0])
@pytest.mark.parametrize("d", [0.002, 0.01])
def test_isochromatics_are_circles_through_the_load_point(inclination_deg, d):
    P, t = 250.0, 0.00635
    # half-plane y > 0 (y down into the body), load at the origin
    a = np.radians(inclination_deg)
    direction = np.array([np.sin(a), np.cos(a)])
    force = P * direction
    center = direction * d / 2  # the circle of diameter d centred on the force line
    phi = np.linspace(0.05, 2 * np.pi - 0.05, 200)
    # walk the circle from the load point (phi = 0), leaving out its neighbourhood
    x = center[0] - d / 2 * (np.cos(phi) * direction[0] - np.sin(phi) * direction[1])
    y = center[1] - d / 2 * (np.sin(phi) * direction[0] + np.cos(phi) * direction[1])
    assert np.hypot(x, y).min() > 0.02 * d
    diff = principal_stress_difference(*half_plane_stress(x, y, load_point=(0, 0), force=force, thickness=t))
    np.testing.assert_allclose(diff, 2 * P / (np.pi * t * d), rtol=1e-10)


def test_radial_stress_is_compressive_along_the_force():
    sxx, syy, sxy = half_plane_stress(0.0, 0.01, load_point=(0, 0), force=(0, 100.0), thickness=0.01)
    assert syy == pytest.approx(-2 * 100.0 / (np.pi * 0.01 * 0.01))
    assert sxx == pytest.approx(0.0) and sxy == pytest.approx(0.0)
