"""The disk displacement field used for the lattice bar areas (Part I 3.1.6, A1)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photolattice.elastic import (
    diametral_expansion,
    diametral_shortening,
    disk_stress,
    hertz_half_width,
    project_to_equilibrium,
)
from photolattice.elastic.displacement import disk_displacement, hertz_core_radius, rim_displacements

E, NU, T, R = 50e9, 0.2, 2.54e-3, 1.27e-3


def _balanced_set(seed, k):
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    tangents = np.column_stack([-normals[:, 1], normals[:, 0]])
    forces = -rng.uniform(5, 20, k)[:, None] * normals + rng.uniform(-2, 2, k)[:, None] * tangents
    return R * normals, project_to_equilibrium((0, 0), R * normals, forces)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(2, 7))
def test_strains_of_the_displacement_field_obey_hooke_with_the_michell_stresses(seed, k):
    points, forces = _balanced_set(seed, k)
    rng = np.random.default_rng(seed + 1)
    rho = R * np.sqrt(rng.uniform(0, 0.6, 12))
    ang = rng.uniform(0, 2 * np.pi, 12)
    x, y = rho * np.cos(ang), rho * np.sin(ang)
    h = 1e-7 * R

    def u(xx, yy):
        return disk_displacement(xx, yy, center=(0, 0), contact_points=points, forces=forces,
                                 radius=R, youngs_modulus=E, poisson_ratio=NU, thickness=T)

    exx = (u(x + h, y)[0] - u(x - h, y)[0]) / (2 * h)
    eyy = (u(x, y + h)[1] - u(x, y - h)[1]) / (2 * h)
    gxy = (u(x, y + h)[0] - u(x, y - h)[0]) / (2 * h) + (u(x + h, y)[1] - u(x - h, y)[1]) / (2 * h)
    sxx, syy, sxy = disk_stress(x, y, center=(0, 0), radius=R, thickness=T, contact_points=points, forces=forces)
    scale = np.abs(forces).max() / (R * T) / E
    np.testing.assert_allclose(exx, (sxx - NU * syy) / E, atol=1e-6 * scale)
    np.testing.assert_allclose(eyy, (syy - NU * sxx) / E, atol=1e-6 * scale)
    np.testing.assert_allclose(gxy, 2 * (1 + NU) * sxy / E, atol=1e-6 * scale)


def _diametral(P, angle=0.0):
    n = np.array([np.cos(angle), np.sin(angle)])
    offsets = np.array([R * n, -R * n])
    forces = np.array([-P * n, P * n])
    return offsets, forces


@pytest.mark.parametrize("angle", [0.0, 0.7, np.pi / 2])
def test_diametral_pair_gives_the_hertz_shortening_and_the_exact_expansion(angle):
    P = 22.0
    offsets, forces = _diametral(P, angle)
    a = hertz_half_width(P, T, (R, R), (E, E), (NU, NU))
    core = np.full((1, 2), hertz_core_radius(a, NU))
    u = rim_displacements(offsets[None], forces[None], radius=R, youngs_modulus=E, poisson_ratio=NU,
                          thickness=T, core_radius=core)[0]
    axis = offsets[0] / R
    shortening = (u[1] - u[0]) @ axis
    assert shortening == pytest.approx(diametral_shortening(P, R, E, NU, T, a), rel=1e-12)
    # Transverse diameter, from the field at interior points close to the rim.
    side = np.array([-axis[1], axis[0]]) * R * (1 - 1e-9)
    ux, uy = disk_displacement(np.array([side[0], -side[0]]), np.array([side[1], -side[1]]),
                               center=(0, 0), contact_points=offsets, forces=forces, radius=R,
                               youngs_modulus=E, poisson_ratio=NU, thickness=T)
    expansion = (np.array([ux[0], uy[0]]) - np.array([ux[1], uy[1]])) @ (side / np.linalg.norm(side))
    assert expansion == pytest.approx(diametral_expansion(P, E, NU, T), rel=1e-6)


def test_rim_displacements_equal_the_field_with_the_own_force_at_the_core_distance():
    points, forces = _balanced_set(3, 5)
    rho = 1e-6 * R
    core = np.full((1, 5), rho)
    u = rim_displacements(points[None], forces[None], radius=R, youngs_modulus=E, poisson_ratio=NU,
                          thickness=T, core_radius=core)[0]
    kw = dict(radius=R, youngs_modulus=E, poisson_ratio=NU, thickness=T)
    # Point 0: the other forces' field just inside the rim, plus force 0's own field at rho
    # inside along the normal (the field is linear in the forces; each part balances its
    # isotropic share through the Michell term, so the parts add up).
    inside = points[0] * (1 - 1e-12)
    ux1, uy1 = disk_displacement(inside[0], inside[1], center=(0, 0), contact_points=points[1:],
                                 forces=forces[1:], **kw)
    own_at = points[0] * (1 - rho / R)
    ux0, uy0 = disk_displacement(own_at[0], own_at[1], center=(0, 0), contact_points=points[:1],
                                 forces=forces[:1], **kw)
    np.testing.assert_allclose(u[0], [ux1 + ux0, uy1 + uy0], rtol=1e-6, atol=1e-6 * np.abs(u).max())


def test_chord_changes_are_mirror_symmetric():
    points, forces = _balanced_set(5, 5)
    mirror = np.diag([-1.0, 1.0])
    core = np.full((1, 5), 1e-5)
    kw = dict(radius=R, youngs_modulus=E, poisson_ratio=NU, thickness=T, core_radius=core)
    u = rim_displacements(points[None], forces[None], **kw)[0]
    um = rim_displacements((points @ mirror)[None], (forces @ mirror)[None], **kw)[0]
    chords = lambda p, u: np.array([(u[j] - u[i]) @ (p[j] - p[i]) / np.linalg.norm(p[j] - p[i])
                                    for i in range(5) for j in range(i + 1, 5)])
    np.testing.assert_allclose(chords(points @ mirror, um), chords(points, u), rtol=1e-9)


def test_rigid_motions_do_not_matter_and_results_are_linear_in_force():
    points, forces = _balanced_set(11, 4)
    core = np.full((1, 4), 1e-6)
    kw = dict(radius=R, youngs_modulus=E, poisson_ratio=NU, thickness=T, core_radius=core)
    u1 = rim_displacements(points[None], forces[None], **kw)[0]
    u2 = rim_displacements(points[None], 2 * forces[None], **kw)[0]
    np.testing.assert_allclose(u2, 2 * u1, rtol=1e-12)
    # Rotating the whole problem rotates the chord changes with it.
    c, s = np.cos(0.9), np.sin(0.9)
    rot = np.array([[c, -s], [s, c]])
    u3 = rim_displacements((points @ rot.T)[None], (forces @ rot.T)[None], **kw)[0]
    chords = lambda p, u: [(u[j] - u[i]) @ (p[j] - p[i]) / np.linalg.norm(p[j] - p[i])
                           for i in range(4) for j in range(i + 1, 4)]
    np.testing.assert_allclose(chords(points @ rot.T, u3), chords(points, u1), rtol=1e-9)


def test_kept_rim_fields_serve_many_force_sets_with_the_numbers_of_a_fresh_superposition():
    # The lattice keeps one RimDisplacements per lattice through its area iterations: each
    # call must depend on its own forces and core radii only, not on the calls before it.
    from photolattice.elastic import RimDisplacements

    sets = [_balanced_set(seed, 5) for seed in (21, 22)]
    points = sets[0][0]
    other_forces = project_to_equilibrium((0, 0), points, sets[1][1])
    kw = dict(radius=R, youngs_modulus=E, poisson_ratio=NU, thickness=T)
    kept = RimDisplacements(np.stack([points, points]), **kw)
    forces = np.stack([sets[0][1], other_forces])
    cores = [np.full((2, 5), 1e-6), np.array([np.linspace(1e-6, 3e-6, 5), np.linspace(2e-6, 4e-6, 5)])]
    first = kept(forces, cores[0])
    second = kept(2 * forces[::-1], cores[1])
    assert np.array_equal(kept(forces, cores[0]), first)
    for k in range(2):
        fresh = rim_displacements(points[None], (2 * forces[::-1])[k][None], core_radius=cores[1][k][None], **kw)
        np.testing.assert_allclose(second[k], fresh[0], rtol=1e-13, atol=1e-13 * np.abs(fresh).max())
