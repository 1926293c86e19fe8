"""G^2, the squared fringe gradient over each disk (analysis.gradient)."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from photolattice import InputError
from photolattice.analysis import disk_gradient_squared, g2_pressure_rank_correlation, squared_gradient
from photolattice.elastic import mean_disk_stress
from photolattice.optics import load_material
from photolattice.render import render_packing, render_scene, scene_from_dict, synthetic_scene


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 45.0, 100.0])
def test_a_linear_intensity_gives_its_gradient_squared_in_any_direction(angle_deg):
    yy, xx = np.mgrid[0:40, 0:50].astype(float)
    a, b = 0.01 * np.cos(np.radians(angle_deg)), 0.01 * np.sin(np.radians(angle_deg))
    g2 = squared_gradient(0.3 + a * xx + b * yy)
    np.testing.assert_allclose(g2[1:-1, 1:-1], a * a + b * b, rtol=1e-10)
    assert np.all(g2[0] == 0) and np.all(g2[:, -1] == 0)


def test_a_cosine_gives_the_central_differences_closed_form():
    # I = cos(k x): the four directions' differences give sin^2(k x) sin^2(k) at each pixel
    # (k^2 sin^2(k x) as k -> 0, the continuum's |grad I|^2).
    k = 0.4
    yy, xx = np.mgrid[0:20, 0:60].astype(float)
    g2 = squared_gradient(np.cos(k * xx))
    np.testing.assert_allclose(g2[1:-1, 1:-1], (np.sin(k * xx) * np.sin(k))[1:-1, 1:-1] ** 2, atol=1e-15)


def test_each_disk_averages_inside_its_rim_and_leaves_the_rim_out():
    yy, xx = np.mgrid[0:200, 0:300].astype(float)
    ramp = 0.002 * xx - 0.001 * yy
    g2 = disk_gradient_squared(ramp, [60.0, 290.0, 900.0], [60.0, 100.0, 100.0], [40.0, 40.0, 40.0])
    np.testing.assert_allclose(g2[:2], 0.002 ** 2 + 0.001 ** 2, rtol=1e-10)   # the second cut by the border
    assert np.isnan(g2[2])                                                     # outside the frame
    # A bright disk on a dark background: its own edge at the rim is no load.
    flat = ((xx - 150) ** 2 + (yy - 100) ** 2 <= 50.0 ** 2).astype(float)
    assert disk_gradient_squared(flat, [150.0], [100.0], [50.0])[0] == 0.0
    assert disk_gradient_squared(flat, [150.0], [100.0], [50.0], inner=1.0)[0] > 0.0
    with pytest.raises(InputError, match="inner"):
        disk_gradient_squared(flat, [150.0], [100.0], [50.0], inner=0.0)


def test_g2_ranks_rendered_disks_as_their_pressures_do():
    # A held-out jammed packing (light field, noise and blur as a camera gives): the disks' G^2
    # against their true pressures (the mean stress of the scene's forces on each).
    spec = synthetic_scene(14, 70.0, mean_force_N=20.0, rng=41)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=41)
    disks = spec["disks"]
    g2 = disk_gradient_squared(image / 65535.0, [d["x_px"] for d in disks], [d["y_px"] for d in disks],
                               [d["r_px"] for d in disks])
    pressure = []
    for d in disks:
        # The scene lists each contact once per side, the force acting on its disk.
        on = np.array([(c["x_px"], c["y_px"], c["fx_N"], c["fy_N"])
                       for c in spec["contacts"] if c["disk"] == d["disk"]])
        stress = mean_disk_stress((d["x_px"], d["y_px"]), d["r_px"], 1.0, on[:, :2], on[:, 2:])
        pressure.append(-0.5 * np.trace(stress))
    assert spearmanr(g2, pressure).statistic > 0.85


def test_the_rank_correlation_needs_three_disks_with_a_pressure():
    disks = {"g2": np.array([1.0, 4.0, 2.0, 3.0]), "pressure_Pa": np.array([1.0, 9.0, 2.0, np.nan])}
    # Disk 3 has no pressure (a contact without a force): left out; the other three rank alike.
    assert g2_pressure_rank_correlation(disks) == pytest.approx(1.0)
    disks["pressure_Pa"][0] = np.nan
    assert g2_pressure_rank_correlation(disks) is None


def test_g2_grows_as_the_fourth_power_of_a_small_load_and_keeps_growing():
    # Below a fringe, I = sin^2(pi N) ~ (pi N)^2 with N proportional to the load P: |grad I|^2
    # ~ 4 pi^4 N^2 |grad N|^2 grows as P^4, so doubling a small load multiplies G^2 by 16. A disk
    # in diametral compression, dark field, noise-free (the Michell field through the renderer).
    material = load_material("psm1")
    r = 80.0
    disks = {"disk": np.array([0]), "x_px": np.array([100.0]), "y_px": np.array([100.0]), "r_px": np.array([r])}

    def g2_at(load):
        contacts = {"disk": np.array([0, 0]), "x_px": np.array([100.0, 100.0]), "y_px": np.array([20.0, 180.0]),
                    "fx_N": np.zeros(2), "fy_N": np.array([load, -load])}
        image = render_packing((200, 200), disks, contacts, px_per_m=8000.0, thickness_m=material.thickness_m,
                               fringe_constant_N_per_m=material.fringe_constant_N_per_m, field="dark")
        return disk_gradient_squared(image, [100.0], [100.0], [r])[0]

    assert g2_at(0.5) / g2_at(0.25) == pytest.approx(16.0, rel=0.02)
    values = [g2_at(load) for load in (1.0, 4.0, 16.0, 64.0)]
    assert all(b > a for a, b in zip(values, values[1:]))
