"""The ROI method against rendered disks (the renderer uses the Michell solution, the ROI method
Flamant's half-plane circles: shared physics, separate code paths)."""

import numpy as np
import pytest

from photolattice.analysis import roi_force
from photolattice.optics import load_material
from photolattice.render import render_scene, scene_from_dict

PSM1 = load_material("psm1")
R = 150.0
PX_PER_M = 2 * R / 0.01905


def _diametral(P, angle_deg, field="light", tangential=0.0):
    """A disk under two opposite rim forces along a chord through the centre, rotated by angle."""
    a = np.deg2rad(angle_deg)
    c = np.array([210.0, 205.0])
    p1 = c + R * np.array([np.sin(a), -np.cos(a)])
    p2 = 2 * c - p1
    inward = (c - p1) / R
    f1 = P * inward
    scene = {"shape": [420, 430], "px_per_m": PX_PER_M, "material": "psm1", "field": field,
             "disks": [{"disk": 0, "x_px": c[0], "y_px": c[1], "r_px": R}],
             "contacts": [{"disk": 0, "other": "top", "x_px": p1[0], "y_px": p1[1], "fx_N": f1[0], "fy_N": f1[1]},
                          {"disk": 0, "other": "bottom", "x_px": p2[0], "y_px": p2[1], "fx_N": -f1[0], "fy_N": -f1[1]}]}
    return render_scene(scene_from_dict(scene), bit_depth=None), c, p1, f1


@pytest.mark.parametrize("P", [60.0, 120.0])
@pytest.mark.parametrize("angle", [0.0, 35.0])
@pytest.mark.parametrize("field", ["light", "dark"])
def test_diametral_force_magnitude_and_direction(P, angle, field):
    image, centre, point, force = _diametral(P, angle, field)
    out = roi_force(image, centre, R, point, field=field, pnd_N_per_m=PSM1.theoretical_pnd_N_per_m,
                    px_per_m=PX_PER_M)
    assert out["method"] == "roi"
    assert out["magnitude_N"] == pytest.approx(P, rel=0.08)
    est = np.array([out["fx_N"], out["fy_N"]])
    angle_error = np.degrees(np.arccos(est @ force / (np.hypot(*est) * P)))
    assert angle_error < 1.0
    # The reported ROI is in the validity window and sits on a fringe.
    assert 0.07 * 2 * R <= out["roi_d_px"] <= 0.14 * 2 * R
    offset = 0.5 if field == "light" else 0.0
    assert abs((out["fringe_order"] - offset) - round(out["fringe_order"] - offset)) < 0.1


def test_half_plane_constant_overestimates_a_diametral_disk_by_a_few_percent():
    # Along the load line sigma_1 - sigma_2 exceeds Flamant by d/(D - d) (about 11 % at 0.1 D);
    # the circle means the method fits sit between: a small positive bias, stated in the docs.
    image, centre, point, _ = _diametral(100.0, 0.0)
    out = roi_force(image, centre, R, point, pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=PX_PER_M)
    assert 1.0 < out["magnitude_N"] / 100.0 < 1.08


def test_a_contact_too_weak_to_read_is_reported_unreadable_with_no_force():
    image, centre, point, _ = _diametral(4.0, 0.0)
    out = roi_force(image, centre, R, point, pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=PX_PER_M)
    assert out["method"] == "roi-unreadable"
    assert np.isnan(out["fx_N"]) and np.isnan(out["magnitude_N"])


@pytest.mark.parametrize("field", ["light", "dark"])
def test_counting_fringes_along_a_climbing_path_recovers_the_order(field):
    from photolattice.analysis.fringes import count_fringe_order
    from photolattice.optics import intensity

    order = np.linspace(0.1, 3.3, 300)
    rng = np.random.default_rng(0)
    values = 0.1 + 0.8 * intensity(order, field) + 0.01 * rng.standard_normal(order.size)
    counted, ambiguous = count_fringe_order(values, field=field)
    assert not ambiguous
    assert np.max(np.abs(counted - order)[5:-5]) < 0.06
    # From a known start order on a later branch.
    later = np.linspace(1.2, 2.9, 200)
    counted, _ = count_fringe_order(0.1 + 0.8 * intensity(later, field), field=field,
                                    start_branch=int(np.floor(2 * later[0])))
    assert np.max(np.abs(counted - later)[5:-5]) < 0.06


def test_a_path_with_almost_no_contrast_is_ambiguous():
    from photolattice.analysis.fringes import count_fringe_order

    values = 0.5 + 0.01 * np.sin(np.linspace(0, 1, 100))
    _, ambiguous = count_fringe_order(values, full_range=0.8)
    assert ambiguous


def test_the_counted_order_agrees_with_the_fit_on_a_clean_diametral_disk():
    # Counted on the load line, where the other contact adds ~5-10 % to the circle's order.
    image, centre, point, _ = _diametral(100.0, 0.0)
    out = roi_force(image, centre, R, point, pnd_N_per_m=PSM1.theoretical_pnd_N_per_m, px_per_m=PX_PER_M)
    assert not out["ambiguous"]
    assert out["order_counted"] == pytest.approx(out["fringe_order"], abs=0.2)
