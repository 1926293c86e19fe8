import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial.legendre import leggauss

from photolattice import InputError, UnbalancedForcesError
from photolattice.elastic import (
    check_equilibrium,
    disk_stress,
    equilibrium_residual,
    isochromatic_unit_fields,
    mean_disk_stress,
    normal_tangential,
    principal_stress_difference,
    project_to_equilibrium,
)


def diametral(P, R):
    """Two opposite forces P pressing on the poles of the y axis."""
    points = np.array([[0.0, -R], [0.0, R]])
    forces = np.array([[0.0, P], [0.0, -P]])
    return points, forces


@pytest.mark.parametrize("P, R, t", [(100.0, 0.01, 0.005), (2.5, 1.0, 1.0), (1e4, 0.0127, 0.00635)])
def test_centre_stress_of_diametral_compression(P, R, t):
    points, forces = diametral(P, R)
    sxx, syy, sxy = disk_stress(0.0, 0.0, center=(0, 0), radius=R, thickness=t,
                                contact_points=points, forces=forces)
    D = 2 * R
    assert sxx == pytest.approx(2 * P / (np.pi * D * t), rel=1e-12)
    assert syy == pytest.approx(-6 * P / (np.pi * D * t), rel=1e-12)
    assert abs(sxy) < 1e-12 * P / (D * t)


def test_horizontal_diameter_matches_part2_eq_3_1():
    P, R, t = 300.0, 0.009525, 0.00635
    D = 2 * R
    points, forces = diametral(P, R)
    x = np.linspace(-R, R, 101)
    diff = principal_stress_difference(*disk_stress(x, 0 * x, center=(0, 0), radius=R, thickness=t,
                                                    contact_points=points, forces=forces))
    eq31 = 8 * P / (np.pi * t * D) * (D**4 - 4 * D**2 * x**2) / (D**2 + 4 * x**2) ** 2
    np.testing.assert_allclose(diff, np.abs(eq31), atol=1e-9 * eq31.max())


def random_balanced(seed, k):
    rng = np.random.default_rng(seed)
    R = rng.uniform(0.5, 2.0)
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    # compressive normal parts with random tangential parts, then balanced
    forces = -normals * rng.uniform(0.5, 2.0, (k, 1)) + rng.normal(0, 0.4, (k, 2))
    center = rng.normal(0, 1, 2)
    points = center + R * normals
    return center, R, points, project_to_equilibrium(center, points, forces), angles


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(2, 7))
def test_rim_is_traction_free_for_random_balanced_sets(seed, k):
    center, R, points, forces, angles = random_balanced(seed, k)
    theta = np.linspace(0, 2 * np.pi, 721)
    gap = np.min(np.abs(np.angle(np.exp(1j * (theta[:, None] - angles[None, :])))), axis=1)
    theta = theta[gap > 0.05]
    n = np.column_stack([np.cos(theta), np.sin(theta)])
    x = center + R * n
    t = 0.3
    sxx, syy, sxy = disk_stress(x[:, 0], x[:, 1], center=center, radius=R, thickness=t,
                                contact_points=points, forces=forces)
    traction = np.column_stack([sxx * n[:, 0] + sxy * n[:, 1], sxy * n[:, 0] + syy * n[:, 1]])
    scale = np.abs(forces).max() / (R * t)
    assert np.abs(traction).max() <= 1e-9 * scale


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 7))
def test_projection_balances_and_is_idempotent(seed, k):
    rng = np.random.default_rng(seed)
    center = rng.normal(size=2)
    angles = rng.uniform(0, 2 * np.pi, k)
    points = center + 1.3 * np.column_stack([np.cos(angles), np.sin(angles)])
    forces = rng.normal(size=(k, 2))
    projected = project_to_equilibrium(center, points, forces)
    force, torque = equilibrium_residual(center, points, projected)
    assert np.abs(force).max() < 1e-12 and abs(torque) < 1e-12
    np.testing.assert_allclose(project_to_equilibrium(center, points, projected), projected, atol=1e-12)
    # the nearest balanced set: the correction is orthogonal to every balanced set
    balanced = project_to_equilibrium(center, points, rng.normal(size=(k, 2)))
    assert abs(np.sum((forces - projected) * balanced)) < 1e-10


def test_mean_stress_equals_hill_formula():
    center, R, points, forces, _ = random_balanced(7, 5)
    t = 0.1
    # polar quadrature about the centre; the load-point singularities are
    # integrable, and 200 x 4000 nodes give ~1e-3 relative accuracy
    ug, wg = leggauss(200)
    u, wu = (ug + 1) / 2, wg / 2
    r, wr = R * (1 - u**3), 3 * R * u**2 * wu
    nt = 4000
    th = (np.arange(nt) + 0.5) / nt * 2 * np.pi
    rr, tt = np.meshgrid(r, th, indexing="ij")
    sxx, syy, sxy = disk_stress(center[0] + rr * np.cos(tt), center[1] + rr * np.sin(tt), center=center,
                                radius=R, thickness=t, contact_points=points, forces=forces)
    w = wr[:, None] * rr * (2 * np.pi / nt)
    area = np.pi * R**2
    mean = np.array([[np.sum(sxx * w), np.sum(sxy * w)], [np.sum(sxy * w), np.sum(syy * w)]]) / area
    hill = (points - center).T @ forces / (area * t)  # (1/V) sum x_i F_j (seed Part I eq. 4.7)
    np.testing.assert_allclose(hill, hill.T, atol=1e-12 * np.abs(hill).max())
    assert np.abs(mean - hill).max() < 2e-3 * np.abs(hill).max()
    np.testing.assert_allclose(mean_disk_stress(center, R, t, points, forces), hill, atol=1e-12 * np.abs(hill).max())


def test_mean_disk_stress_of_diametral_compression():
    # Two forces P pressing along y: sigma_yy = -2 P R / (pi R^2 t), nothing else; the mean of
    # the centre's -6 P / (pi D t) and the rim's 0, as the quadrature above checks in general.
    P, R, t = 40.0, 0.01, 0.003
    stress = mean_disk_stress((0.0, 0.0), R, t, [(0.0, R), (0.0, -R)], [(0.0, -P), (0.0, P)])
    np.testing.assert_allclose(stress, [[0.0, 0.0], [0.0, -2 * P / (np.pi * R * t)]], atol=1e-9)


def test_stress_is_symmetric_under_mirror_of_the_loads():
    center, R, points, forces, _ = random_balanced(3, 4)
    rng = np.random.default_rng(0)
    x = center + rng.uniform(-0.6, 0.6, (50, 2)) * R
    mirror = np.array([1.0, -1.0])
    a = disk_stress(x[:, 0], x[:, 1], center=center, radius=R, thickness=1.0, contact_points=points, forces=forces)
    c_m = center * mirror
    xm = x * mirror
    b = disk_stress(xm[:, 0], xm[:, 1], center=c_m, radius=R, thickness=1.0,
                    contact_points=points * mirror, forces=forces * mirror)
    np.testing.assert_allclose(b[0], a[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b[1], a[1], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b[2], -a[2], rtol=1e-10, atol=1e-12)


def test_unbalanced_set_is_rejected_with_residuals():
    points, forces = diametral(100.0, 1.0)
    forces = forces + [[5.0, 0.0], [0.0, 0.0]]
    with pytest.raises(UnbalancedForcesError) as info:
        disk_stress(0.0, 0.0, center=(0, 0), radius=1.0, thickness=1.0, contact_points=points, forces=forces)
    message = str(info.value)
    assert "residual force (5, 0) N" in message
    assert "residual torque" in message and "project_to_equilibrium" in message
    np.testing.assert_allclose(info.value.residual_force, [5.0, 0.0])
    assert info.value.residual_torque == pytest.approx(5.0)  # arm (0,-1) x (5,0) = +5


def test_pure_torque_is_rejected():
    points = np.array([[1.0, 0.0], [-1.0, 0.0]])
    forces = np.array([[0.0, 1.0], [0.0, -1.0]])  # a couple: zero resultant, torque 2
    with pytest.raises(UnbalancedForcesError) as info:
        check_equilibrium((0, 0), 1.0, points, forces)
    assert info.value.residual_torque == pytest.approx(2.0)


def test_contact_point_off_the_rim_is_rejected():
    with pytest.raises(InputError, match="contact_points"):
        disk_stress(0, 0, center=(0, 0), radius=1.0, thickness=1.0,
                    contact_points=[[0, 0.5], [0, -1]], forces=[[0, -1], [0, 1]])


def test_stress_is_finite_at_the_load_point():
    points, forces = diametral(10.0, 1.0)
    s = disk_stress(points[:, 0], points[:, 1], center=(0, 0), radius=1.0, thickness=1.0,
                    contact_points=points, forces=forces)
    assert all(np.all(np.isfinite(c)) for c in s)


def test_normal_and_tangential_components():
    center = np.array([2.0, 3.0])
    points = center + [[1.0, 0.0]]
    normal, tangential = normal_tangential(center, points, [[-4.0, 1.5]])
    # n = (1, 0), t = (0, 1): normal = -F.n = 4 (compression), tangential = F.t = 1.5
    assert normal[0] == pytest.approx(4.0) and tangential[0] == pytest.approx(1.5)


@pytest.mark.parametrize("P, R, t", [(100.0, 0.01, 0.005), (2.5, 1.0, 1.0)])
def test_unit_fields_give_the_diametral_centre_difference(P, R, t):
    # Centre of diametral compression: sxx - syy = 8P/(pi D t), sxy = 0 (PHYSICS.md section 2).
    points, forces = diametral(P, R)
    difference, shear = isochromatic_unit_fields(0.0, 0.0, center=(0, 0), radius=R, thickness=t,
                                                 contact_points=points)
    f = forces.ravel()
    assert f @ difference == pytest.approx(8 * P / (np.pi * 2 * R * t), rel=1e-12)
    assert abs(f @ shear) < 1e-12 * P / (R * t)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(2, 7))
def test_unit_fields_superpose_to_disk_stress(seed, k):
    center, R, points, forces, _ = random_balanced(seed, k)
    rng = np.random.default_rng(seed)
    radius, angle = R * np.sqrt(rng.uniform(0, 0.9, 200)), rng.uniform(0, 2 * np.pi, 200)
    x, y = center[0] + radius * np.cos(angle), center[1] + radius * np.sin(angle)
    sxx, syy, sxy = disk_stress(x, y, center=center, radius=R, thickness=0.3, contact_points=points, forces=forces)
    difference, shear = isochromatic_unit_fields(x, y, center=center, radius=R, thickness=0.3,
                                                 contact_points=points)
    scale = np.max(np.abs(sxx - syy)) + np.max(np.abs(2 * sxy))
    np.testing.assert_allclose(forces.ravel() @ difference, sxx - syy, atol=1e-10 * scale)
    np.testing.assert_allclose(forces.ravel() @ shear, 2 * sxy, atol=1e-10 * scale)
    assert difference.shape == shear.shape == (2 * k, 200)


def _three_contact_disk(seed):
    """50 random points inside a disk of radius 1 cm with three contacts, and the unit fields'
    keyword arguments for it."""
    rng = np.random.default_rng(seed)
    R, center = 0.01, (0.001, -0.002)
    points = np.array([[center[0] + R, center[1]], [center[0], center[1] + R],
                       [center[0] - 0.6 * R, center[1] - 0.8 * R]])
    x = center[0] + rng.uniform(-0.7, 0.7, 50) * R
    y = center[1] + rng.uniform(-0.7, 0.7, 50) * R
    return x, y, dict(center=center, radius=R, thickness=0.006, contact_points=points)


def test_the_isochromatic_gradients_are_the_fields_own_derivatives():
    # The closed form (complex Flamant, d/dx and d/dy of -(2/(pi t)) (F.r) / conj(z)^2) against
    # central differences of isochromatic_unit_fields, on a disk with three contacts.
    from photolattice.elastic import isochromatic_unit_gradients

    x, y, options = _three_contact_disk(seed=1)
    h = 1e-7
    plus_x, minus_x = isochromatic_unit_fields(x + h, y, **options), isochromatic_unit_fields(x - h, y, **options)
    plus_y, minus_y = isochromatic_unit_fields(x, y + h, **options), isochromatic_unit_fields(x, y - h, **options)
    numeric = [(plus_x[0] - minus_x[0]) / (2 * h), (plus_y[0] - minus_y[0]) / (2 * h),
               (plus_x[1] - minus_x[1]) / (2 * h), (plus_y[1] - minus_y[1]) / (2 * h)]
    for closed, difference in zip(isochromatic_unit_gradients(x, y, **options), numeric):
        assert closed.shape == (6, 50)
        np.testing.assert_allclose(closed, difference, rtol=0, atol=1e-6 * np.abs(difference).max())


def test_the_isochromatic_hessians_are_the_gradients_own_derivatives():
    # The closed form (the second derivatives of -(2/(pi t)) (F.r) / conj(z)^2) against central
    # differences of the closed-form gradients, on the same disk; d/dy of d/dx and d/dx of d/dy
    # both give the mixed derivative.
    from photolattice.elastic import isochromatic_unit_gradients, isochromatic_unit_hessians

    x, y, options = _three_contact_disk(seed=2)
    h = 1e-7
    px, mx = isochromatic_unit_gradients(x + h, y, **options), isochromatic_unit_gradients(x - h, y, **options)
    py, my = isochromatic_unit_gradients(x, y + h, **options), isochromatic_unit_gradients(x, y - h, **options)
    closed = isochromatic_unit_hessians(x, y, **options)
    for part, (dx_of, dy_of) in enumerate(((0, 1), (2, 3))):     # D's gradients, then T's
        xx = (px[dx_of] - mx[dx_of]) / (2 * h)
        xy_from_x = (py[dx_of] - my[dx_of]) / (2 * h)
        xy_from_y = (px[dy_of] - mx[dy_of]) / (2 * h)
        yy = (py[dy_of] - my[dy_of]) / (2 * h)
        for got, numeric in zip(closed[3 * part:3 * part + 3], (xx, xy_from_x, yy)):
            assert got.shape == (6, 50)
            np.testing.assert_allclose(got, numeric, rtol=0, atol=1e-6 * np.abs(numeric).max())
        np.testing.assert_allclose(closed[3 * part + 1], xy_from_y, rtol=0, atol=1e-6 * np.abs(xy_from_y).max())
