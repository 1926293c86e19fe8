"""The density of the fringes: its model against the image operator, and a start for heavy disks."""

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from photolattice.analysis.fit import fit_disk_forces
from photolattice.analysis.fringe_density import density_forces, gradient_energy_response
from photolattice.analysis.gradient import squared_gradient
from photolattice.analysis.preprocess import to_float_image
from photolattice.elastic import equilibrium_matrix
from photolattice.optics import load_material

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from bench_fit import fit_frame, frame_errors, synthetic_frame  # noqa: E402  (the benchmark's frames and scoring)

PSM1 = load_material("psm1")


def _plane_fringes(order_x, order_y, amplitude=0.6, size=240, blur_px=0.0):
    """``0.5 + (b / 2) cos(2 pi N)``, N = order_x x + order_y y (fringes per pixel), optionally
    through scipy's Gaussian filter; the central part (clear of the edges and the blur's reach)."""
    yy, xx = np.mgrid[:size, :size].astype(float)
    image = 0.5 + 0.5 * amplitude * np.cos(2 * np.pi * (order_x * xx + order_y * yy))
    if blur_px > 0:
        image = ndimage.gaussian_filter(image, blur_px, mode="nearest")
    return image[20:-20, 20:-20]


def test_the_response_is_the_four_grid_directions_formula():
    rng = np.random.default_rng(3)
    nx, ny = rng.uniform(-0.6, 0.6, size=(2, 1000))
    s2 = lambda u: np.sin(2 * np.pi * u) ** 2    # noqa: E731
    formula = ((s2(nx) + s2(ny)) / 2 + (s2(nx + ny) + s2(nx - ny)) / 4) / 4
    np.testing.assert_allclose(gradient_energy_response(nx, ny), formula, rtol=0, atol=1e-13)
    np.testing.assert_allclose(gradient_energy_response(nx, ny, fast=True), formula, rtol=0, atol=1e-5)


@pytest.mark.parametrize("order_x, order_y", [(0.02, 0.0), (0.05, 0.03), (0.0, 0.12), (0.15, -0.1), (0.21, 0.07),
                                              (0.3, 0.0), (0.28, 0.25)])
def test_the_response_is_the_mean_squared_gradient_of_plane_fringes(order_x, order_y):
    # The image operator (squared_gradient, central differences in four directions) of straight
    # fringes, averaged over many of them, against the model's b^2 / 2 x response: the fine
    # fringes' central differences fall short of the gradient (sin 2 pi f against 2 pi f), as modelled.
    amplitude = 0.6
    measured = float(np.mean(squared_gradient(_plane_fringes(order_x, order_y, amplitude))[1:-1, 1:-1]))
    expected = amplitude ** 2 / 2 * float(gradient_energy_response(np.array(order_x), np.array(order_y)))
    assert measured == pytest.approx(expected, rel=0.02)


def test_wide_fringes_give_pi_squared_times_the_squared_order_gradient():
    order = np.array([1e-3, 5e-3, 0.01])
    np.testing.assert_allclose(gradient_energy_response(order, 0.5 * order), np.pi ** 2 * 1.25 * order ** 2, rtol=2e-3)


@pytest.mark.parametrize("order_x, order_y", [(0.05, 0.03), (0.12, 0.1), (0.2, 0.0), (0.25, 0.1)])
def test_the_response_through_a_blur_is_that_of_gaussian_filtered_fringes(order_x, order_y):
    amplitude, blur = 0.6, 0.8
    measured = float(np.mean(squared_gradient(_plane_fringes(order_x, order_y, amplitude, blur_px=blur))[1:-1, 1:-1]))
    expected = amplitude ** 2 / 2 * float(gradient_energy_response(np.array(order_x), np.array(order_y), blur))
    assert measured == pytest.approx(expected, rel=0.03)


@pytest.fixture(scope="module")
def heavy_frame():
    # Held-out seed 18 at 8 x its load: disks 7, 9, 16 and 18 form a chain along the right wall
    # with contacts of about 2,000 N (centre orders of tens of fringes); the frame's typical
    # force is 165 N, and the ROI method reads none of the chain.
    return synthetic_frame(18, mean_force_N=480.0)


def _disk(spec, disk):
    geometry = [d for d in spec["disks"] if d["disk"] == disk][0]
    mine = [c for c in spec["contacts"] if c["disk"] == disk]
    points = np.array([[c["x_px"], c["y_px"]] for c in mine])
    forces = np.array([[c["fx_N"], c["fy_N"]] for c in mine])
    return np.array([geometry["x_px"], geometry["y_px"]]), geometry["r_px"], points, forces


@pytest.mark.parametrize("disk", [7, 18])
def test_the_density_brings_a_heavily_loaded_disk_into_its_fits_basin(heavy_frame, disk):
    spec, image = heavy_frame
    image = to_float_image(image)
    centre, radius, points, truth = _disk(spec, disk)
    constants = dict(fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                     px_per_m=spec["px_per_m"], blur_px=0.8)
    start = density_forces(image, centre, radius, points, 165.0, **constants)
    # Balanced by construction, and pushing.
    balance = equilibrium_matrix(centre / spec["px_per_m"], points / spec["px_per_m"]) @ start["forces_N"].ravel()
    assert np.abs(balance[:2]).max() < 1e-9 * np.abs(start["forces_N"]).max()
    inward = (centre - points) / np.hypot(*(centre - points).T)[:, None]
    assert np.sum(start["forces_N"] * inward) > 0
    # The large contacts within a few per cent: not an answer, a start.
    large = np.hypot(*truth.T) > 1000
    np.testing.assert_allclose(np.hypot(*start["forces_N"][large].T), np.hypot(*truth[large].T), rtol=0.08)
    fitted = fit_disk_forces(image, centre, radius, points, start["forces_N"], field="light", **constants)
    # In the right basin: about 0.05 on these point-sampled frames (0.03 where the pixels
    # integrate), where the other minima lie at 0.2 and above.
    assert fitted["residual"] < 0.1
    np.testing.assert_allclose(fitted["forces_N"], truth, atol=0.01 * np.abs(truth).max())


@pytest.mark.parametrize("seed", [18, 20])
def test_a_frame_at_eight_times_its_load_is_fitted_with_the_blur_given(heavy_frame, seed):
    # Before the density's start the chains' disks ended in other minima, and the frames'
    # 90th-percentile errors were 99.96 and 99.9 % (session 38). On seed 20 two ~1,600 N disks
    # end their own searches flat: their images are busy (DENSITY_BUSY), so they get the start too.
    spec, image = heavy_frame if seed == 18 else synthetic_frame(seed, mean_force_N=480.0)
    _, contacts = fit_frame(spec, image, blur_px=0.8)
    share, relative, angle = frame_errors(spec, contacts)
    assert share >= 0.9
    assert np.percentile(relative, 90) < 0.05
    assert np.median(angle) < 2.0


def test_an_unloaded_disk_shows_three_quarters_of_the_noise_variance():
    # White noise of variance s^2 through squared_gradient: (s^2/2 + s^2/2 + s^2/4 + s^2/4) / 2.
    from photolattice.analysis.fringe_density import mean_gradient_energy
    noise = 0.02
    image = 0.5 + np.random.default_rng(5).normal(0.0, noise, size=(400, 400))
    # Smoothing averages neighbouring squared differences, which correlate but keep their mean.
    energy = mean_gradient_energy(image, (200.0, 200.0), 150.0, np.array([[200.0, 50.0], [200.0, 350.0]]))
    assert energy == pytest.approx(0.75 * noise ** 2, rel=0.05)


def test_a_disk_with_too_little_room_clear_of_its_rim_and_contacts_gets_no_density_start():
    image = np.full((60, 60), 0.5)
    points = np.array([[30.0, 20.0], [30.0, 40.0], [20.0, 30.0], [40.0, 30.0]])
    assert density_forces(image, (30.0, 30.0), 10.0, points, 10.0, fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                          thickness_m=PSM1.thickness_m, px_per_m=1e4) is None


@pytest.mark.parametrize("blur", [0.0, 0.8])
def test_the_density_misfits_jacobian_is_its_derivative(heavy_frame, blur):
    from photolattice.analysis.fringe_density import _density_map
    spec, image = heavy_frame
    centre, radius, points, truth = _disk(spec, 9)
    problem = _density_map(to_float_image(image), centre, radius, points, fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                           thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"], blur_px=blur)
    p = problem.basis.T @ (0.9 * truth.ravel())
    analytic = problem.jacobian(p)
    step = 1e-5 * np.abs(p).max()
    numeric = np.column_stack([(problem.misfit(p + step * e) - problem.misfit(p - step * e)) / (2 * step)
                               for e in np.eye(len(p))])
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-4 * np.abs(numeric).max())
