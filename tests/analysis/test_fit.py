"""Full-field fit: per disk against the renderer (shared physics, separate code), and a frame."""

import sys
from pathlib import Path

import numpy as np
import pytest

from photolattice.analysis import analyze_frame
from photolattice.analysis.fit import _levenberg_marquardt, fit_disk_forces, force_uncertainties
from photolattice.optics import load_material
from photolattice.render import render_packing, render_scene, scene_from_dict, synthetic_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from bench_fit import fit_frame, frame_errors, synthetic_frame  # noqa: E402  (the benchmark's frames and scoring)

PSM1 = load_material("psm1")
WALLS = ("top", "bottom", "left", "right")


@pytest.fixture(scope="module")
def frame():
    # Held out from the development seeds (3, 4, 11).
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=17)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=17)
    return spec, image


def test_each_disk_fit_recovers_its_forces_from_a_perturbed_start(frame):
    spec, image = frame
    image = image.astype(float) / 65535
    rng = np.random.default_rng(1)
    errors = []
    for d in spec["disks"][:8]:
        mine = [c for c in spec["contacts"] if c["disk"] == d["disk"]]
        if len(mine) < 2:
            continue
        points = np.array([[c["x_px"], c["y_px"]] for c in mine])
        forces = np.array([[c["fx_N"], c["fy_N"]] for c in mine])
        start = forces * (1 + 0.15 * rng.standard_normal((len(forces), 1)))
        out = fit_disk_forces(image, (d["x_px"], d["y_px"]), d["r_px"], points, start,
                              fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                              thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"])
        # Balanced by construction.
        arm = points / spec["px_per_m"] - np.array([d["x_px"], d["y_px"]]) / spec["px_per_m"]
        assert np.abs(out["forces_N"].sum(axis=0)).max() < 1e-9 * np.abs(forces).max()
        assert abs(np.sum(arm[:, 0] * out["forces_N"][:, 1] - arm[:, 1] * out["forces_N"][:, 0])) < 1e-9
        big = np.hypot(*forces.T) > 3.0
        errors += list(np.hypot(*(out["forces_N"][big] - forces[big]).T) / np.hypot(*forces[big].T))
    assert np.median(errors) < 0.02


def _frame_errors(frame):
    spec, image = frame
    height, width = spec["shape"]
    box = (12.0, width - 12.0, 12.0, height - 12.0)
    _, contacts = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                px_per_m=spec["px_per_m"], box_px=box, method="fit",
                                fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m)
    share, rel, angle = frame_errors(spec, contacts)
    return contacts, share, rel, angle


def test_frame_fit_reads_nearly_every_contact_with_a_small_median_error(frame):
    contacts, share, rel, angle = _frame_errors(frame)
    assert share >= 0.9
    assert np.median(rel) <= 0.02
    assert np.nanmedian(angle) <= 2.0
    assert {"fx_raw_N", "fy_raw_N", "uncertainty_N", "magnitude_uncertainty_N", "direction_uncertainty_deg"} <= set(contacts)
    fitted = contacts["method"].astype(str) == "fit"
    magnitude_sd = contacts["magnitude_uncertainty_N"][fitted].astype(float)
    vector_sd = contacts["uncertainty_N"][fitted].astype(float)
    # The magnitude's variance is part of the vector's (n^T C n <= trace C).
    assert np.all(np.isfinite(magnitude_sd)) and np.all(magnitude_sd <= vector_sd * (1 + 1e-12))
    assert np.all(np.isfinite(contacts["direction_uncertainty_deg"][fitted].astype(float)))
    # The packing-level step's error bars: where it gave the final force, the final force is
    # known at least as well as the disk's own fit says (it adds the other side and balance).
    final = contacts["final_magnitude_uncertainty_N"].astype(float)
    joint = np.isfinite(final)
    assert joint.sum() >= 0.9 * fitted.sum()
    assert np.all(final[joint & fitted] <= contacts["magnitude_uncertainty_N"][joint & fitted].astype(float) * (1 + 1e-6))
    assert np.all(np.isfinite(contacts["final_direction_uncertainty_deg"][joint].astype(float)))


def test_force_uncertainties_closed_forms():
    # Isotropic: sd(|F|) = sigma and sd(angle) = sigma / |F| whatever the direction.
    forces = np.array([[3.0, 4.0], [0.0, -2.0]])
    sigma = 0.1
    magnitude, direction = force_uncertainties(forces, sigma ** 2 * np.eye(4))
    np.testing.assert_allclose(magnitude, [sigma, sigma], rtol=1e-12)
    np.testing.assert_allclose(direction, np.degrees(sigma / np.array([5.0, 2.0])), rtol=1e-12)
    # Axes along and across the force: each part reads its own axis (F along x: var x is along).
    covariance = np.diag([0.04, 0.09, 0.09, 0.04])
    magnitude, direction = force_uncertainties(np.array([[10.0, 0.0], [0.0, 10.0]]), covariance)
    np.testing.assert_allclose(magnitude, [0.2, 0.2], rtol=1e-12)
    np.testing.assert_allclose(direction, np.degrees([0.3 / 10, 0.3 / 10]), rtol=1e-12)
    # The other contacts' entries and the cross-contact covariance do not enter.
    coupled = covariance.copy()
    coupled[0, 2] = coupled[2, 0] = 0.05
    np.testing.assert_array_equal(force_uncertainties(np.array([[10.0, 0.0], [0.0, 10.0]]), coupled)[0], magnitude)


def test_force_uncertainties_match_sampled_forces():
    # A correlated covariance, small against the force: the first-order sd's against 200,000 draws.
    rng = np.random.default_rng(5)
    force = np.array([[6.0, -2.5]])
    root = np.array([[0.30, 0.0], [-0.20, 0.12]])
    covariance = root @ root.T
    magnitude, direction = force_uncertainties(force, covariance)
    draws = force + rng.standard_normal((200_000, 2)) @ root.T
    np.testing.assert_allclose(magnitude[0], np.std(np.hypot(*draws.T)), rtol=0.01)
    angles = np.degrees(np.arctan2(draws[:, 1], draws[:, 0]))
    np.testing.assert_allclose(direction[0], np.std(angles), rtol=0.01)


def test_force_uncertainties_of_a_zero_or_unknown_force():
    magnitude, direction = force_uncertainties(np.zeros((2, 2)), np.diag([0.09, 0.16, np.nan, np.nan]))
    assert magnitude[0] == pytest.approx(0.5) and np.isnan(direction[0])
    assert np.isnan(magnitude[1]) and np.isnan(direction[1])
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        force_uncertainties(np.zeros((2, 2)), np.eye(3))


def test_frame_fit_90th_percentile_error_is_within_5_percent(frame):
    _, _, rel, _ = _frame_errors(frame)
    assert np.percentile(rel, 90) <= 0.05


def test_parallel_fits_give_the_same_result_as_one_process():
    spec = synthetic_scene(8, 70.0, mean_force_N=60.0, rng=23)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02, rng=23)
    height, width = spec["shape"]
    kwargs = dict(radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=spec["px_per_m"],
                  box_px=(12.0, width - 12.0, 12.0, height - 12.0), method="fit",
                  fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m)
    _, one = analyze_frame(image, image, jobs=1, **kwargs)
    _, two = analyze_frame(image, image, jobs=2, **kwargs)
    np.testing.assert_array_equal(one["fx_raw_N"].astype(float), two["fx_raw_N"].astype(float))
    np.testing.assert_array_equal(one["fx_N"].astype(float), two["fx_N"].astype(float))


def test_a_disk_read_as_unloaded_is_recovered_by_the_rescan(frame):
    """A strong disk whose contacts all start at zero (the ROI saw flat grey patches) and whose
    first fits stay poor: every contact is scanned from the frame's typical force, then fitted."""
    from photolattice.analysis import pipeline

    spec, image = frame
    image = image.astype(float) / 65535
    strongest = max(spec["disks"], key=lambda d: max([np.hypot(c["fx_N"], c["fy_N"]) for c in spec["contacts"]
                                                      if c["disk"] == d["disk"]], default=0.0))
    mine = [c for c in spec["contacts"] if c["disk"] == strongest["disk"]]
    points = np.array([[c["x_px"], c["y_px"]] for c in mine])
    forces = np.array([[c["fx_N"], c["fy_N"]] for c in mine])
    assert np.hypot(*forces.T).max() > 150      # orders ~10 at r = 70 px
    pipeline._init_worker(image, dict(field="light", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                                      thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"]))
    centre = np.array([strongest["x_px"], strongest["y_px"]])
    one_fringe = pipeline.one_fringe_force(strongest["r_px"] / spec["px_per_m"], PSM1.fringe_constant_N_per_m)
    out = pipeline._fit_one((centre, strongest["r_px"], points, np.zeros_like(forces),
                             np.zeros(len(points), dtype=bool), 40.0, one_fringe))
    big = np.hypot(*forces.T) > 0.05 * np.hypot(*forces.T).max()
    error = np.hypot(*(out["forces_N"][big] - forces[big]).T) / np.hypot(*forces[big].T)
    assert out["residual"] < 0.1
    assert error.max() < 0.05


def test_a_fit_with_no_fringes_left_reports_the_misfit_against_the_image_scatter(frame):
    """All-zero forces make a flat model whose scale is undetermined: the residual is then
    the image's scatter over itself (~1), not a spurious 0."""
    spec, image = frame
    image = image.astype(float) / 65535
    d = max(spec["disks"], key=lambda d: d["r_px"])
    mine = [c for c in spec["contacts"] if c["disk"] == d["disk"]]
    points = np.array([[c["x_px"], c["y_px"]] for c in mine])
    out = fit_disk_forces(image, (d["x_px"], d["y_px"]), d["r_px"], points, np.zeros((len(points), 2)),
                          fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                          px_per_m=spec["px_per_m"], restarts=(1.0,))
    assert np.hypot(*out["forces_N"].T).max() < 1e-6
    assert out["residual"] > 0.5


def _fitted_disks(frame, count=8):
    """The first ``count`` disks of the frame with three or more contacts, each fitted from its
    true forces: the image, the fit's options, the pipeline's tasks (centre, radius, points,
    start, doubtful, typical force), the fits and the true forces."""
    spec, image = frame
    image = image.astype(float) / 65535
    options = dict(field="light", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                   thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"])
    tasks, results, truth = [], [], []
    for d in spec["disks"]:
        mine = [c for c in spec["contacts"] if c["disk"] == d["disk"]]
        if len(mine) < 3:
            continue
        points = np.array([[c["x_px"], c["y_px"]] for c in mine])
        forces = np.array([[c["fx_N"], c["fy_N"]] for c in mine])
        tasks.append((np.array([d["x_px"], d["y_px"]]), d["r_px"], points, forces, np.zeros(len(mine), bool),
                      float(np.median(np.hypot(*forces.T)))))
        results.append(fit_disk_forces(image, tasks[-1][0], d["r_px"], points, forces, **options))
        truth.append(forces)
        if len(tasks) == count:
            break
    return image, options, tasks, results, truth


def test_a_disk_whose_scale_collapsed_is_refitted_with_the_frames_scale(frame):
    """A disk fit that let its intensity scale collapse (b at 1/5 of the frame's, forces too
    large behind it: what unidentified low-fringe disks do on real frames) is refitted with
    the frame's scale and recovers its forces; disks with a consistent scale are left alone."""
    from photolattice.analysis import pipeline

    image, options, tasks, results, truth = _fitted_disks(frame)
    good = [r["residual"] < 0.15 and r["max_order"] >= 0.5 for r in results]
    assert sum(good) >= 5
    # The faintest well-fitted disk: near order 0.5, b F^2 is nearly all the image fixes, so a
    # fifth of the scale with sqrt(5) x the forces still fits (at orders ~10 it would not).
    j = min((k for k in range(len(tasks)) if good[k]), key=lambda k: results[k]["max_order"])
    collapsed = fit_disk_forces(image, tasks[j][0], tasks[j][1], tasks[j][2], np.sqrt(5) * truth[j],
                                fixed_scale=0.2 * results[j]["scale"], **options)
    before = list(results)
    before[j] = collapsed
    big_j = np.hypot(*truth[j].T) > 0.05 * np.hypot(*truth[j].T).max()
    assert np.median(np.hypot(*(collapsed["forces_N"][big_j] - truth[j][big_j]).T) / np.hypot(*truth[j][big_j].T)) > 0.2
    after = pipeline._check_scales(tasks, before, image, options)
    assert all(after[k] is before[k] for k in range(len(tasks)) if k != j)
    big = np.hypot(*truth[j].T) > 0.05 * np.hypot(*truth[j].T).max()
    error = np.hypot(*(after[j]["forces_N"][big] - truth[j][big]).T) / np.hypot(*truth[j][big].T)
    assert after[j] is not collapsed and np.median(error) < 0.05


def test_a_disk_fitted_flat_is_refitted_from_a_push_along_its_normals(frame):
    """Zero forces are a stationary point of the misfit (the fringes are quadratic in the forces
    there): a disk whose fit ended flat stays flat when refitted from them. The scale check
    refits it with the frame's scale from a small push along its normals, and the forces come
    back; the misfit is lower than the flat fit's."""
    from photolattice.analysis import pipeline

    image, options, tasks, results, truth = _fitted_disks(frame)
    j = min(range(len(tasks)), key=lambda k: results[k]["residual"])     # the best-fitted disk
    flat = fit_disk_forces(image, tasks[j][0], tasks[j][1], tasks[j][2], np.zeros_like(truth[j]), **options)
    assert not np.any(flat["forces_N"]) and flat["residual"] > 0.5
    # From its own zero forces the frame's scale alone does not move it.
    stuck = fit_disk_forces(image, tasks[j][0], tasks[j][1], tasks[j][2], flat["forces_N"],
                            fixed_scale=results[j]["scale"], **options)
    assert not np.any(stuck["forces_N"])
    before = list(results)
    before[j] = flat
    after = pipeline._check_scales(tasks, before, image, options)
    big = np.hypot(*truth[j].T) > 0.05 * np.hypot(*truth[j].T).max()
    error = np.hypot(*(after[j]["forces_N"][big] - truth[j][big]).T) / np.hypot(*truth[j][big].T)
    assert np.median(error) < 0.05
    assert after[j]["residual"] * after[j]["scale"] < 0.5 * flat["residual"] * flat["scale"]


def test_a_disk_without_fringes_whose_scale_ran_off_with_large_forces_is_refitted_near_zero(frame):
    """An unloaded disk fitted from a start of large forces lets its scale run off to almost
    nothing with hundreds of newtons behind it (PeGS Step09: 156 and 195 N on two disks
    with no fringes). A refit from those forces with the frame's scale stays in their basin;
    the scale check's push along the normals finds the flat pattern the image shows."""
    from photolattice.analysis import pipeline

    image, options, tasks, results, truth = _fitted_disks(frame)
    j = 0
    centre, radius, points = tasks[j][:3]
    yy, xx = np.mgrid[0:image.shape[0], 0:image.shape[1]]
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= (radius - 2) ** 2
    unloaded = image.copy()
    unloaded[inside] = results[j]["offset"] + 0.02 * np.random.default_rng(5).standard_normal(int(inside.sum()))
    ran_off = fit_disk_forces(unloaded, centre, radius, points, 3 * truth[j], **options)
    typical = tasks[j][5]
    assert np.hypot(*ran_off["forces_N"].T).max() > 2 * typical
    assert abs(ran_off["scale"]) < 0.1 * results[j]["scale"]
    before = list(results)
    before[j] = ran_off
    after = pipeline._check_scales(tasks, before, unloaded, options)
    assert all(after[k] is before[k] for k in range(len(tasks)) if k != j)
    assert np.hypot(*after[j]["forces_N"].T).max() < 0.05 * typical
    assert after[j]["residual"] * abs(after[j]["scale"]) <= ran_off["residual"] * abs(ran_off["scale"]) + 1e-4


def test_light_field_scales_follow_the_frames_contrast_and_each_disks_unloaded_level():
    """In light field the check compares contrasts b / (a + b): the frame's is the median of the
    trusted disks near the highest (a collapsed b reads a low contrast), each well-fitted disk's
    b is that times its own unloaded level (vignetting scales both), and a disk whose fit
    misses its image gets the good disks' median level, with the looser SCALE_FACTOR."""
    from photolattice.analysis import pipeline

    contrasts = [0.43, 0.958, 0.972, 0.663, 0.389, 1.30, 0.5]
    levels = [0.9, 0.95, 0.8, 0.7, 0.85, 0.9, 0.6]
    residuals = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.9]
    results = [dict(scale=c * lv, unloaded_level=lv, residual=r) for c, lv, r in zip(contrasts, levels, residuals)]
    scale = np.array([r["scale"] for r in results])
    trusted = np.array([True, True, True, True, True, True, False])      # 1.30 is above CONTRAST_MAX
    target, factor = pipeline._light_field_scales(results, scale, np.array(residuals), trusted,
                                                  np.ones(len(results), bool))
    frame_contrast = np.median([0.958, 0.972])
    assert target[:6] == pytest.approx(frame_contrast * np.array(levels[:6]))
    assert target[6] == pytest.approx(frame_contrast * np.median(levels[:6]))
    assert list(factor) == [pipeline.CONTRAST_FACTOR] * 6 + [pipeline.SCALE_FACTOR]


def test_a_weak_light_field_frame_keeps_its_disks_scales_to_the_frames_contrast():
    """Held-out seed 21 at a mean force of 5 N (orders below about 0.3 away from the contacts):
    five disks reach order 0.5, three of them because their b collapsed (contrast 0.39-0.66
    beside 0.96-0.97), and the median b of the five (0.60 where the disks' true b is 0.8-1.0)
    pulled the rest down: a median error of 27 %. With the frame's contrast 8.6 %; the truth's
    b given to every disk gives 6.8 % (the noise limit of 2 % noise on such weak fringes)."""
    spec, image = synthetic_frame(21, mean_force_N=5.0)
    _, contacts = fit_frame(spec, image)
    share, rel, _ = frame_errors(spec, contacts)
    assert share == 1.0
    assert np.median(rel) < 0.12


def _disk_grid(radius, stride):
    yy, xx = np.mgrid[-radius:radius + 1:stride, -radius:radius + 1:stride].astype(float)
    inside = xx**2 + yy**2 <= radius**2
    return xx[inside], yy[inside], inside


@pytest.mark.parametrize("blur", [0.0, 2.0, 3.0])
def test_the_residual_correlation_area_is_the_integral_of_the_autocorrelation(blur):
    # White noise: 1 pixel. Noise blurred by a Gaussian of sigma s (grid pixels): its
    # autocorrelation is a Gaussian of sigma s sqrt(2), whose integral is 4 pi s^2.
    from scipy.ndimage import gaussian_filter

    from photolattice.analysis.fit import residual_correlation_area

    stride = 2
    xs, ys, inside = _disk_grid(140, stride)
    areas = []
    for seed in range(5):
        field = np.random.default_rng(seed).standard_normal(inside.shape)
        if blur:
            field = gaussian_filter(field, blur)
        areas.append(residual_correlation_area(xs, ys, field[inside], stride))
    expected = 1.0 if blur == 0 else 4 * np.pi * blur**2
    assert np.median(areas) == pytest.approx(expected, rel=0.3)


def test_the_stated_uncertainty_follows_the_misfit_not_the_pixel_count():
    # Disks fitted on every pixel and on every second one: the misfit is smooth (blur, the
    # model near the rim), so the stated uncertainty must not shrink as 1 / sqrt(pixels),
    # which would give 1/2 here (four times the pixels). Correlated over many pixels: ~1.
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=21)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=21).astype(float) / 65535
    common = dict(field=spec["field"], fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                  thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"])
    ratios = []
    for disk in spec["disks"][:4]:
        mine = [c for c in spec["contacts"] if c["disk"] == disk["disk"]]   # forces on this disk
        points = [(c["x_px"], c["y_px"]) for c in mine]
        truth = [(c["fx_N"], c["fy_N"]) for c in mine]
        fine, coarse = (fit_disk_forces(image, (disk["x_px"], disk["y_px"]), disk["r_px"], points, truth,
                                        stride=stride, **common) for stride in (1, 2))
        ratios.append(np.median(fine["uncertainty_N"] / coarse["uncertainty_N"]))
    assert 0.75 < np.median(ratios) < 1.5


def test_levenberg_marquardt_reaches_the_least_squares_solution():
    # Linear: the normal equations' solution, to the tolerance's order.
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(300, 5)), rng.normal(size=300)
    out = _levenberg_marquardt(lambda p: a @ p - b, lambda p: a, np.zeros(5), tol=1e-10, max_nfev=100)
    exact = np.linalg.lstsq(a, b, rcond=None)[0]
    assert out.success
    np.testing.assert_allclose(out.x, exact, rtol=1e-8, atol=1e-10)
    assert out.cost == pytest.approx(0.5 * np.sum((a @ exact - b) ** 2), rel=1e-12)
    np.testing.assert_allclose(out.fun, a @ out.x - b)
    # Rosenbrock's valley as residuals: the minimum (1, 1) with zero cost, from the classic start.
    out = _levenberg_marquardt(lambda p: np.array([10 * (p[1] - p[0] ** 2), 1 - p[0]]),
                               lambda p: np.array([[-20 * p[0], 10.0], [-1.0, 0.0]]),
                               np.array([-1.2, 1.0]), tol=1e-12, max_nfev=200)
    np.testing.assert_allclose(out.x, [1.0, 1.0], atol=1e-8)
    assert out.cost < 1e-16


def test_levenberg_marquardt_says_when_its_budget_runs_out():
    out = _levenberg_marquardt(lambda p: np.array([10 * (p[1] - p[0] ** 2), 1 - p[0]]),
                               lambda p: np.array([[-20 * p[0], 10.0], [-1.0, 0.0]]),
                               np.array([-1.2, 1.0]), tol=1e-12, max_nfev=3)
    assert not out.success and "budget" in out.message


@pytest.mark.parametrize("field, fixed_scale, leak, blur", [("light", None, None, 0.0), ("dark", None, None, 0.0),
                                                            ("light", 0.8, None, 0.0), ("dark", None, (-0.2, 0.15), 0.0),
                                                            ("light", 0.8, (0.1, -0.3), 0.0), ("light", None, None, 0.8),
                                                            ("dark", 0.8, (-0.2, 0.15), 1.5)])
def test_the_fits_jacobian_is_the_derivative_of_its_residual(frame, monkeypatch, field, fixed_scale, leak, blur):
    """The variable-projection Jacobian handed to the solver, against central differences of
    the residual it is handed with, extrapolated from the steps h and h / 2 (Richardson:
    (4 D(h / 2) - D(h)) / 3 takes out the h^2 term, which the blur's curvature terms make 4e-3
    of the derivative at 1.5 px and a step of 1e-3). h = 2e-4 of the unknowns: the float32
    cosines put ~1e-7 of noise on the residual, which steps below 1e-4 amplify past 1e-3."""
    from photolattice.analysis import fit as fit_module

    spec, image = frame
    image = image.astype(float) / 65535
    if field == "dark":
        image = 1.0 - image
    captured = []

    def capture(residual, jacobian, x0, **options):
        captured.append((residual, jacobian, np.array(x0)))
        return _levenberg_marquardt(residual, jacobian, x0, **options)

    monkeypatch.setattr(fit_module, "_levenberg_marquardt", capture)
    d = max(spec["disks"], key=lambda d: sum(c["disk"] == d["disk"] for c in spec["contacts"]))
    mine = [c for c in spec["contacts"] if c["disk"] == d["disk"]]
    points = np.array([[c["x_px"], c["y_px"]] for c in mine])
    forces = np.array([[c["fx_N"], c["fy_N"]] for c in mine])
    fit_disk_forces(image, (d["x_px"], d["y_px"]), d["r_px"], points, 1.1 * forces, field=field,
                    fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                    px_per_m=spec["px_per_m"], fixed_scale=fixed_scale, leak=leak, blur_px=blur)
    residual, jacobian, x = captured[0]
    assert len(x) >= 3
    analytic = jacobian(x).copy()
    h = 2e-4 * np.linalg.norm(x)

    def central(step):
        return np.column_stack([(residual(x + step * e) - residual(x - step * e)) / (2 * step) for e in np.eye(len(x))])

    numeric = (4.0 * central(h / 2) - central(h)) / 3.0
    assert np.linalg.norm(analytic - numeric) <= 1e-3 * np.linalg.norm(numeric)


def test_a_poor_fit_and_a_failed_one_are_flagged_with_their_reasons(monkeypatch):
    """Planted: one disk's fit misses its image (relative residual 1.5, worse than a flat disk's
    1) and another's runs out of evaluations. The first keeps its forces as ``fit-poor``, the
    second is ``fit-failed``; ``fit_note`` says why for both, and is empty for the others."""
    from photolattice.analysis import pipeline

    spec = synthetic_scene(6, 70.0, mean_force_N=60.0, rng=29)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02, rng=29)
    height, width = spec["shape"]
    real_fit_one = pipeline._fit_one
    fitted = []

    def planted(task):
        result = real_fit_one(task)
        fitted.append(tuple(np.round(task[0], 6)))
        if len(fitted) == 1:
            return dict(result, residual=1.5)
        if len(fitted) == 2:
            return dict(result, success=False, message="the evaluation budget ran out")
        return result

    monkeypatch.setattr(pipeline, "_fit_one", planted)
    disks, contacts = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"], box_px=(12.0, width - 12.0, 12.0, height - 12.0),
                                    method="fit", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                                    thickness_m=PSM1.thickness_m)
    method = np.asarray(contacts["method"]).astype(str)
    note = np.asarray(contacts["fit_note"]).astype(str)
    centre_of = {d: (round(float(x), 6), round(float(y), 6))
                 for d, x, y in zip(disks["disk"], disks["x_px"], disks["y_px"])}
    row_centre = [centre_of[d] for d in contacts["disk"]]
    poor = np.array([c == fitted[0] for c in row_centre])
    failed = np.array([c == fitted[1] for c in row_centre])
    assert poor.any() and failed.any()
    assert set(method[poor]) == {"fit-poor"} and all("relative residual 1.5" in n for n in note[poor])
    assert np.all(np.isfinite(np.asarray(contacts["fx_raw_N"], float)[poor]))
    assert set(method[failed]) == {"fit-failed"} and set(note[failed]) == {"the evaluation budget ran out"}
    rest = ~poor & ~failed
    assert set(method[rest]) == {"fit"} and set(note[rest]) == {""}


def test_a_disk_cut_by_the_image_border_is_skipped_and_its_pairs_take_the_other_side():
    """The frame cut 40 px into the packing's left wall: the disks there are cut by the border.
    They are not fitted (``fit-skipped``, with the reason), and each of their contacts with a
    disk inside the frame takes that disk's fitted force."""
    spec = synthetic_scene(6, 70.0, mean_force_N=60.0, rng=29)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02, rng=29)
    height, width = spec["shape"]
    cut = image[:, 40:]
    disks, contacts = analyze_frame(cut, cut, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"], box_px=(12.0 - 40, width - 52.0, 12.0, height - 12.0),
                                    method="fit", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                                    thickness_m=PSM1.thickness_m)
    outside = {d for d, x, r in zip(disks["disk"], disks["x_px"], disks["r_px"]) if x - r < -0.5}
    assert outside
    # The disks table says which they are.
    assert {int(d) for d, c in zip(disks["disk"], disks["cut_by_border"]) if c} == outside
    method = np.asarray(contacts["method"]).astype(str)
    note = np.asarray(contacts["fit_note"]).astype(str)
    skipped = np.isin(contacts["disk"], list(outside))
    assert set(method[skipped]) == {"fit-skipped"} and all("image border" in n for n in note[skipped])
    assert np.all(np.isnan(np.asarray(contacts["fx_raw_N"], float)[skipped]))
    assert "fit" in set(method[~skipped])
    # Each pair of a skipped disk and a fitted one: the final force is the fitted side's, as the
    # packing-level step left it (opposite to it exactly, and within its uncertainty of that
    # side's own fit: the step balances the fitted disk with its other neighbours).
    other = np.asarray(contacts["other"]).astype(str)
    row = {(str(d), o): k for k, (d, o) in enumerate(zip(contacts["disk"], other))}
    pairs = 0
    for k in np.flatnonzero(skipped):
        mate = row.get((other[k], str(contacts["disk"][k])))
        if mate is not None and method[mate] == "fit":
            pairs += 1
            final = np.array([contacts["fx_N"][k], contacts["fy_N"][k]], dtype=float)
            np.testing.assert_allclose(final, -np.array([contacts["fx_N"][mate], contacts["fy_N"][mate]], float))
            raw = np.array([contacts["fx_raw_N"][mate], contacts["fy_raw_N"][mate]], dtype=float)
            assert np.hypot(*(final + raw)) <= 2.0 * float(contacts["uncertainty_N"][mate])
    assert pairs >= 1


def test_a_packing_against_inclined_walls_is_fitted_as_well_as_one_in_a_box():
    """A held-out scene turned by 25 deg: its box's walls become four inclined segments
    (``walls_px``); every wall contact of the scene is found on them and the synthetic targets hold."""
    from photolattice.render import rotated_scene

    spec, walls = rotated_scene(synthetic_scene(20, 70.0, mean_force_N=60.0, rng=27), 25.0)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=27)
    _, contacts = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                px_per_m=spec["px_per_m"], walls_px=walls, method="fit",
                                fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m)
    share, rel, angle = frame_errors(spec, contacts)
    assert share >= 0.9
    assert np.median(rel) <= 0.02 and np.percentile(rel, 90) <= 0.05
    assert np.median(angle) <= 2.0
    other = contacts["other"].astype(str)
    on_wall = np.char.startswith(other, "wall")
    assert not np.isin(other, WALLS).any()
    found = np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)[on_wall]
    truth = [c for c in spec["contacts"] if c["other"] in WALLS]
    assert len(truth) >= 4
    for c in truth:
        assert np.min(np.hypot(*(found - [c["x_px"], c["y_px"]]).T)) < 1.0


def test_a_frame_seen_askew_is_measured_with_walls_found_from_its_disks():
    """A held-out scene turned by 1 deg (a camera askew of the box), its walls found from the
    disks (box_px='auto'): the box comes back turned by the same angle (rotated_scene turns
    anticlockwise on screen, box_tilt measures clockwise), and the forces meet the issue's
    targets as with the scene's own walls given. The box left square to the image lost the
    outer disks' wall contacts (a share of 0.85 on this frame)."""
    spec, image = synthetic_frame(17, rotate_deg=1.0)
    info = {}
    _, contacts = fit_frame(spec, image, info=info, box_auto=True)
    assert info["box_tilt_deg"] == pytest.approx(-1.0, abs=0.02)
    share, rel, angle = frame_errors(spec, contacts)
    assert share >= 0.9
    assert np.median(rel) <= 0.02 and np.percentile(rel, 90) <= 0.05 and np.nanmedian(angle) <= 2.0


def _disk_with_a_pulling_contact():
    """One disk pressed top and bottom (60 N) and pulled at its right (15 N, outward), balanced:
    the two pressing forces lean to take the pull, and their torques cancel."""
    r, c, pull, press = 70.0, 150.0, 15.0, 60.0
    spec = {"shape": [300, 300], "px_per_m": 5000.0, "material": "psm1", "field": "light",
            "disks": [{"disk": 0, "x_px": c, "y_px": c, "r_px": r}],
            "contacts": [{"disk": 0, "other": "bottom", "x_px": c, "y_px": c + r, "fx_N": -pull / 2, "fy_N": -press},
                         {"disk": 0, "other": "top", "x_px": c, "y_px": c - r, "fx_N": -pull / 2, "fy_N": press},
                         {"disk": 0, "other": "right", "x_px": c + r, "y_px": c, "fx_N": pull, "fy_N": 0.0}]}
    image = render_scene(scene_from_dict(spec), bit_depth=16, blur_px=0.8, noise=0.01, rng=3).astype(float) / 65535
    points = np.array([[k["x_px"], k["y_px"]] for k in spec["contacts"]])
    forces = np.array([[k["fx_N"], k["fy_N"]] for k in spec["contacts"]])
    return spec, image, points, forces


def test_push_only_holds_every_contact_to_pushing_where_the_image_shows_a_pull():
    """The fringes do not see a force's sign: a disk whose image is that of a pulling contact is
    fitted with the pull (15 N out of the disk), and with ``push_only`` without it: every
    normal force pushes (to 1e-3 of the largest), at a larger misfit of the same image."""
    spec, image, points, forces = _disk_with_a_pulling_contact()
    options = dict(fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                   px_per_m=spec["px_per_m"])
    centre, radius = (150.0, 150.0), 70.0
    inward = (np.array(centre) - points) / radius
    free = fit_disk_forces(image, centre, radius, points, forces, **options)
    assert np.sum(free["forces_N"] * inward, axis=1)[2] == pytest.approx(-15.0, rel=0.05)
    held = fit_disk_forces(image, centre, radius, points, forces, push_only=True, **options)
    normal = np.sum(held["forces_N"] * inward, axis=1)
    assert np.all(normal >= -1e-3 * np.max(np.hypot(*held["forces_N"].T)))
    assert held["residual"] > 2 * free["residual"]
    # Balanced by construction either way.
    assert np.allclose(held["forces_N"].sum(axis=0), 0.0, atol=1e-9 * np.abs(held["forces_N"]).max())


def test_the_pipeline_refits_a_disk_with_a_pulling_side_held_to_pushing():
    from photolattice.analysis import pipeline

    spec, image, points, forces = _disk_with_a_pulling_contact()
    options = dict(field="light", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                   thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"])
    task = (np.array([150.0, 150.0]), 70.0, points, forces, np.zeros(3, bool), 60.0)
    free = fit_disk_forces(image, task[0], task[1], points, forces, **options)
    assert pipeline._pulls(task, free)
    pipeline._init_worker(image, options)
    out = pipeline._pushing([task], [free], image, dict(options, leak=None), lambda f, items: [f(i) for i in items])
    assert out[0] is not free and not pipeline._pulls(task, out[0])
    # A disk whose sides all push is left as it is.
    kept = pipeline._pushing([task], out, image, dict(options, leak=None), lambda f, items: [f(i) for i in items])
    assert kept[0] is out[0]


def test_a_pulling_side_refitted_from_its_release_where_the_hold_alone_runs_off():
    """A disk pressed at three sides (8 N, dark field, order about 1) and unloaded at a fourth,
    given free forces that pull 16 N there (a weak side's sign and direction are loosely fixed
    on real frames): held to pushing from those forces, the fit can only turn the pull along the
    rim and ends in another basin, at 4 x the image's misfit. The pipeline's second start, the
    same forces with the pulling side set to zero, finds the three-sided pattern."""
    from photolattice.analysis import pipeline

    r, c, press = 70.0, 150.0, 8.0
    angles = np.radians([90.0, 210.0, 330.0, 60.0])
    points = np.column_stack([c + r * np.cos(angles), c - r * np.sin(angles)])
    inward = (np.array([c, c]) - points) / r
    true = inward * np.array([press, press, press, 0.0])[:, None]
    spec = {"shape": [300, 300], "px_per_m": 5000.0, "material": "psm1", "field": "dark",
            "disks": [{"disk": 0, "x_px": c, "y_px": c, "r_px": r}],
            "contacts": [{"disk": 0, "other": wall, "x_px": p[0], "y_px": p[1], "fx_N": f[0], "fy_N": f[1]}
                         for wall, p, f in zip(("top", "bottom", "left", "right"), points, true)]}
    image = render_scene(scene_from_dict(spec), bit_depth=16, blur_px=0.8, noise=0.01, rng=3).astype(float) / 65535
    options = dict(field="dark", fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                   thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"])
    pulled = true.copy()
    pulled[3] = -2 * press * inward[3]
    pulled[0] += 2 * press * inward[3]
    fitted = fit_disk_forces(image, (c, c), r, points, true, **options)
    free = dict(fitted, forces_N=pulled)
    task = (np.array([c, c]), r, points, true, np.zeros(4, bool), press)
    assert pipeline._pulls(task, free)

    def rms(result):
        return result["residual"] * abs(result["scale"])

    from_own = fit_disk_forces(image, (c, c), r, points, pulled, push_only=True, **options)
    assert rms(from_own) > 2 * rms(fitted)
    pipeline._init_worker(image, options)
    out = pipeline._pushing([task], [free], image, dict(options, leak=None), lambda f, items: [f(i) for i in items])[0]
    assert rms(out) <= 1.01 * rms(fitted)
    magnitudes = np.hypot(*out["forces_N"].T)
    assert magnitudes[:3] == pytest.approx(press, rel=0.05)
    assert magnitudes[3] < 0.05 * press
    assert not pipeline._pulls(task, out)


def test_a_frame_whose_every_disk_is_cut_by_the_border_reports_them_all_skipped():
    # A strip 140 px tall through a packing of r = 70-98 px disks: each disk found is cut by an
    # edge, so none is fitted. Reported disk by disk, not a crash (pepe's noisy test circles,
    # cut by their images' borders, met this with --method fit).
    spec = synthetic_scene(6, 70.0, mean_force_N=60.0, rng=29)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02, rng=29)
    strip = image[180:320]
    disks, contacts = analyze_frame(strip, strip, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"], box_px="auto", method="fit",
                                    fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m)
    assert len(disks["disk"]) >= 1
    assert set(np.asarray(contacts["method"]).astype(str)) == {"fit-skipped"}
    assert np.all(np.isnan(np.asarray(contacts["fx_N"], float)))


@pytest.mark.parametrize("factors", [(1.0, 0.973, 0.974, 1.025), (1.0, 0.97, 0.97, 0.97), (1.0, 0.95, 0.95, 0.95)])
def test_a_start_a_few_per_cent_off_at_tens_of_fringes_finds_its_basin(factors, monkeypatch):
    # Seed 20 of the benchmark's frames at 8 x the load (the blur given): a disk pressed by 1,656,
    # 1,558 and 706 N, tens of fringes, where a basin is a few per cent wide in the overall scale.
    # The first start is what the fringe density gave it (session 40). The scan's trials 12 %
    # apart missed the basin from each start (3-16 % off at residual 0.14-0.44, some at a
    # negative intensity scale); the scan again 1 % apart finds it.
    import photolattice.analysis.fit as fit_module

    spec, image = synthetic_frame(20, mean_force_N=480.0)
    disk = min(spec["disks"], key=lambda d: np.hypot(d["x_px"] - 720.0, d["y_px"] - 389.0))
    rows = [c for c in spec["contacts"] if c["disk"] == disk["disk"]]
    points = np.array([[c["x_px"], c["y_px"]] for c in rows])
    truth = np.array([[c["fx_N"], c["fy_N"]] for c in rows])
    assert np.round(np.hypot(*truth.T)).tolist() == [0.0, 1656.0, 1558.0, 706.0]

    def fit(start):
        return fit_disk_forces(image.astype(float) / 65535, (disk["x_px"], disk["y_px"]), disk["r_px"], points,
                               start, fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                               thickness_m=PSM1.thickness_m, px_per_m=spec["px_per_m"], blur_px=0.8)

    start = truth * np.asarray(factors)[:, None]
    result = fit(start)
    np.testing.assert_allclose(result["forces_N"], truth, atol=0.002 * 1656.0)
    assert result["residual"] < 0.07 and result["scale"] > 0
    monkeypatch.setattr(fit_module, "FINE_SCAN_MIN_ORDER", np.inf)
    coarse_only = fit(start)
    assert np.abs(coarse_only["forces_N"] - truth).max() > 0.02 * 1656.0


def test_the_blur_model_takes_out_what_a_camera_blur_does_to_the_forces():
    # One disk pressed at its poles (80 N) and held at its sides (1.25 N), as in a column of the
    # demo's loose packing, rendered through a Gaussian blur of 0.8 px with a 2 px dark rim (the
    # renderer blurs the image; the fit models the blur as a Gaussian's average over the locally
    # quadratic order field, and leaves out 3 sigma more of the rim). Fitted as sharp pixels,
    # the blurred fringes read as weaker forces: -0.38 % at the poles and -9.8 % at the sides.
    # With the blur modelled, -0.0025 % and -0.06 % (the plane-wave model of sessions 31-45,
    # exp(-2 pi^2 sigma^2 |grad N|^2) alone, left -0.07 % and -1.0 %: bench/RESULTS.md,
    # session 46).
    radius, centre = 70.0, 100.0
    px_per_m = 2 * radius / (0.75 * 0.0254)
    points = np.array([[centre, centre - radius], [centre, centre + radius], [centre + radius, centre],
                       [centre - radius, centre]])
    forces = np.array([[0.0, 80.0], [0.0, -80.0], [-1.25, 0.0], [1.25, 0.0]])
    disks = {"disk": np.array([0]), "x_px": np.array([centre]), "y_px": np.array([centre]),
             "r_px": np.array([radius])}
    contacts = {"disk": np.zeros(4, dtype=int), "x_px": points[:, 0], "y_px": points[:, 1],
                "fx_N": forces[:, 0], "fy_N": forces[:, 1]}
    image = render_packing((201, 201), disks, contacts, px_per_m=px_per_m, thickness_m=PSM1.thickness_m,
                           fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, field="light", blur_px=0.8,
                           rim_px=2.0)
    errors = {}
    for blur in (0.0, 0.8):
        fitted = fit_disk_forces(image, (centre, centre), radius, points, forces * 1.02, field="light",
                                 fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                                 px_per_m=px_per_m, blur_px=blur)["forces_N"]
        magnitude = np.hypot(*fitted.T) / np.hypot(*forces.T) - 1
        errors[blur] = (magnitude[:2].mean(), magnitude[2:].mean())
    (poles_sharp, sides_sharp), (poles_blur, sides_blur) = errors[0.0], errors[0.8]
    assert poles_sharp < -0.002 and sides_sharp < -0.05        # the blur's bias, unmodelled
    assert abs(poles_blur) < 2e-4 and abs(sides_blur) < 5e-3
