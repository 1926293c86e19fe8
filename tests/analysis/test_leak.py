"""The polariscope's leak in the full-field fit: its Jacobian, a render-then-fit round trip
(the renderer's leak through optics.intensity from its own Michell stresses, the fit's through
its own shapes), and the frame-level estimate of the pipeline."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.analysis import analyze_frame
from photolattice.analysis import fit as fit_module
from photolattice.analysis.fit import _levenberg_marquardt, fit_disk_forces
from photolattice.optics import load_material
from photolattice.render import render_packing, render_scene, scene_from_dict, synthetic_scene

PSM1 = load_material("psm1")
PX_PER_M = 70 / 0.0075
LEAK = (-0.2, 0.15)


def _disk(leak, *, field="dark", force=15.0, noise=0.01, seed=5):
    """One disk (r = 70 px) under three balanced contact forces, fringe orders up to ~1 (a low-fringe disk)."""
    centre, radius = np.array([100.0, 100.0]), 70.0
    angles = np.radians([90.0, 215.0, 335.0])
    points = centre + radius * np.column_stack([np.cos(angles), -np.sin(angles)])
    inward = (centre - points) / radius
    # Balanced: the three inward pushes with magnitudes that cancel (a triangle of forces).
    basis = np.vstack([inward[:, 0], inward[:, 1]])
    weights = np.linalg.svd(basis)[2][-1]
    weights *= np.sign(weights.sum())
    forces = force * weights[:, None] / np.max(np.abs(weights)) * inward
    disks = {"disk": np.array([0]), "x_px": centre[:1], "y_px": centre[1:], "r_px": np.array([radius])}
    contacts = {"disk": np.zeros(3, int), "x_px": points[:, 0], "y_px": points[:, 1], "fx_N": forces[:, 0],
                "fy_N": forces[:, 1]}
    image = render_packing((200, 200), disks, contacts, px_per_m=PX_PER_M, thickness_m=PSM1.thickness_m,
                           fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, field=field, peak=0.6,
                           background=0.1, blur_px=0.7, noise=noise, rng=seed, leak=leak)
    return image, centre, radius, points, forces


def _fit(image, centre, radius, points, start, **options):
    return fit_disk_forces(image, centre, radius, points, start, field=options.pop("field", "dark"),
                           fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, thickness_m=PSM1.thickness_m,
                           px_per_m=PX_PER_M, **options)


def _error(fitted, forces):
    return float(np.max(np.hypot(*(fitted - forces).T)) / np.max(np.hypot(*forces.T)))


@pytest.mark.parametrize("field", ["dark", "light"])
def test_a_disk_rendered_through_a_leaky_polariscope_is_fitted_with_its_leak(field):
    image, centre, radius, points, forces = _disk(LEAK, field=field)
    start = 1.2 * forces
    with_leak = _fit(image, centre, radius, points, start, leak=LEAK, field=field)
    ideal = _fit(image, centre, radius, points, start, field=field)
    assert _error(with_leak["forces_N"], forces) < 0.02
    # The leak is first order in the order where the fringes are second: left out, it costs.
    assert _error(ideal["forces_N"], forces) > 3 * _error(with_leak["forces_N"], forces)
    assert with_leak["residual"] < ideal["residual"]


def test_the_leak_jacobian_is_the_derivative_of_the_residual_in_the_leak(monkeypatch):
    image, centre, radius, points, forces = _disk(LEAK)
    captured = []

    def capture(residual, jacobian, x0, **options):
        captured.append(residual)
        return _levenberg_marquardt(residual, jacobian, x0, **options)

    monkeypatch.setattr(fit_module, "_levenberg_marquardt", capture)
    out = _fit(image, centre, radius, points, forces, leak=LEAK, with_leak_jacobian=True)
    x = out["coordinates"]
    np.testing.assert_allclose(captured[0](x), out["fun"], rtol=0, atol=1e-12)
    h = 1e-4
    numeric = []
    for e in np.eye(2):
        captured.clear()
        _fit(image, centre, radius, points, forces, leak=tuple(np.add(LEAK, h * e)))
        plus = captured[0](x)
        captured.clear()
        _fit(image, centre, radius, points, forces, leak=tuple(np.subtract(LEAK, h * e)))
        numeric.append((plus - captured[0](x)) / (2 * h))
    numeric = np.column_stack(numeric)
    assert np.linalg.norm(out["leak_jacobian"] - numeric) <= 1e-4 * np.linalg.norm(numeric)


@pytest.fixture(scope="module")
def leaky_frame():
    # The held-out scene of the fit's tests (seed 17), through a leaky polariscope.
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=17)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=17, leak=LEAK)
    return spec, image


def _analyze(spec, image, **options):
    height, width = spec["shape"]
    info = {}
    disks, contacts = analyze_frame(image, image, radius_range=(60, 105), pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                                    px_per_m=spec["px_per_m"], method="fit",
                                    fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m,
                                    thickness_m=PSM1.thickness_m, box_px=(12.0, width - 12.0, 12.0, height - 12.0),
                                    info=info, **options)
    return contacts, info


def _median_error(spec, contacts):
    from scipy.spatial import cKDTree

    xy = np.array([[c["x_px"], c["y_px"]] for c in spec["contacts"]])
    true = np.array([[c["fx_N"], c["fy_N"]] for c in spec["contacts"]])
    loaded = np.hypot(*true.T) >= 0.05 * np.hypot(*true.T).mean()
    _, index = cKDTree(np.column_stack([contacts["x_px"], contacts["y_px"]]).astype(float)).query(xy[loaded])
    est = np.column_stack([contacts["fx_N"][index], contacts["fy_N"][index]]).astype(float)
    return float(np.nanmedian(np.abs(np.hypot(*est.T) / np.hypot(*true[loaded].T) - 1)))


def test_the_pipeline_estimates_a_frames_leak_and_fits_with_it(leaky_frame):
    spec, image = leaky_frame
    contacts, info = _analyze(spec, image)
    assert info["polariscope_leak_source"].endswith("applied")
    assert info["polariscope_leak_disks"] >= 10
    np.testing.assert_allclose(info["polariscope_leak"], LEAK, atol=0.01)
    estimated = _median_error(spec, contacts)
    assert estimated < 0.02
    # The same frame taken as an ideal polariscope's: several times the error.
    ideal_contacts, ideal_info = _analyze(spec, image, leak=None)
    assert ideal_info["polariscope_leak"] is None
    assert _median_error(spec, ideal_contacts) > 3 * estimated
    # Given instead of estimated: the same forces within the estimate's own error.
    given_contacts, given_info = _analyze(spec, image, leak=LEAK)
    assert given_info["polariscope_leak_source"] == "given"
    assert _median_error(spec, given_contacts) < 0.02


def test_an_ideal_polariscopes_estimate_is_small_and_not_applied():
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=18)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.02,
                         vignetting=0.3, rng=18)
    contacts, info = _analyze(spec, image)
    assert np.hypot(*info["polariscope_leak"]) < 0.01
    assert "not applied" in info["polariscope_leak_source"]
    untouched, _ = _analyze(spec, image, leak=None)
    np.testing.assert_array_equal(contacts["fx_N"].astype(float), untouched["fx_N"].astype(float))


def test_a_bad_leak_is_refused_with_what_was_expected():
    spec = synthetic_scene(6, 70.0, mean_force_N=60.0, rng=3)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rng=3)
    for bad in ("sometimes", (0.1,), (2.0, 0.0)):
        with pytest.raises(InputError, match="leak"):
            _analyze(spec, image, leak=bad)


def test_a_frame_without_fringed_disks_says_why_no_leak_was_estimated():
    # Forces too small for any disk to reach order 0.8: nothing fixes the leak.
    spec = synthetic_scene(8, 70.0, mean_force_N=2.0, rng=5)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=5)
    _, info = _analyze(spec, image)
    assert info["polariscope_leak"] is None
    assert info["polariscope_leak_source"].startswith("not estimated") and "needed" in info["polariscope_leak_source"]


def test_the_leak_stage_gives_the_same_result_in_a_pool(leaky_frame):
    spec, image = leaky_frame
    one, info_one = _analyze(spec, image)
    two, info_two = _analyze(spec, image, jobs=2)
    assert info_one == info_two
    for column in ("fx_raw_N", "fy_raw_N", "fx_N", "fy_N", "residual"):
        np.testing.assert_array_equal(one[column].astype(float), two[column].astype(float))


def test_a_weak_frame_cannot_estimate_its_leak_and_needs_it_given():
    """Below order 0.8 everywhere no disk fixes the leak, yet there it is first order in N where
    the fringes are second: given (from a well-loaded frame of the same set-up), it cuts the
    error by several times (measured: median 0.51 taken as ideal, 0.18 given; 0.74 taken as ideal
    before the light-field scale check compared contrasts, which took some of the gap)."""
    spec = synthetic_scene(12, 70.0, mean_force_N=5.0, rng=6)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=6, leak=LEAK)
    auto, info = _analyze(spec, image)
    assert info["polariscope_leak"] is None
    given, _ = _analyze(spec, image, leak=LEAK)
    assert _median_error(spec, given) < 0.3
    assert _median_error(spec, auto) > 2.5 * _median_error(spec, given)
