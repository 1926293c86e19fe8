"""Calibration readings from images: rendered diametral disks and a Flamant half-plane frame."""

import numpy as np
import pytest
from click.testing import CliRunner

from photolattice import io as plio
from photolattice.analysis.calibration import centre_order, half_plane_amount
from photolattice.elastic import half_plane_stress, principal_stress_difference
from photolattice.optics import fringe_order, intensity, load_material, pnd_from_half_plane
from photolattice.render import render_scene, scene_from_dict
from photolattice_cli import main

PSM1 = load_material("psm1")
R, D_M = 150.0, 0.01905
PX_PER_M = 2 * R / D_M


def _diametral_frame(P, field="light"):
    scene = {"shape": [400, 400], "px_per_m": PX_PER_M, "material": "psm1", "field": field,
             "disks": [{"disk": 0, "x_px": 200, "y_px": 200, "r_px": R}],
             "contacts": [{"disk": 0, "other": "top", "x_px": 200, "y_px": 50, "fx_N": 0, "fy_N": P},
                          {"disk": 0, "other": "bottom", "x_px": 200, "y_px": 350, "fx_N": 0, "fy_N": -P}]}
    return render_scene(scene_from_dict(scene), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=2)


@pytest.mark.parametrize("P", [30.0, 110.0, 260.0])
@pytest.mark.parametrize("field", ["light", "dark"])
def test_centre_order_matches_eq_3_1(P, field):
    order, r2 = centre_order(_diametral_frame(P, field), (200.0, 200.0), R, field=field)
    assert order == pytest.approx(8 * P / (np.pi * D_M * PSM1.fringe_constant_N_per_m), abs=0.02)
    assert r2 > 0.95


def _half_plane_frame(P, angle_deg, ppm=20000.0):
    h, w = 300, 400
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    load = np.array([200.0, 20.0])
    a = np.deg2rad(angle_deg)
    force = P * np.array([-np.sin(a), np.cos(a)])
    sxx, syy, sxy = half_plane_stress(xx / ppm, yy / ppm, load_point=load / ppm, force=force,
                                      thickness=PSM1.thickness_m)
    order = fringe_order(principal_stress_difference(sxx, syy, sxy), PSM1.thickness_m, PSM1.fringe_constant_N_per_m)
    image = intensity(order, "light")
    image[yy < 20] = 1.0
    image = np.clip(image + 0.01 * np.random.default_rng(0).standard_normal(image.shape), 0, 1)
    return (image * 65535).astype(np.uint16), load, ppm


@pytest.mark.parametrize("angle", [0.0, 20.0])
def test_half_plane_gives_the_theoretical_pnd_and_the_load_direction(angle):
    image, load, ppm = _half_plane_frame(80.0, angle)
    found = half_plane_amount(image, load, window_px=(25, 90))
    assert pnd_from_half_plane(80.0, found["amount_px"] / ppm) == pytest.approx(PSM1.theoretical_pnd_N_per_m, rel=0.01)
    assert found["angle_deg"] == pytest.approx(angle, abs=0.5)


def test_calibrate_commands_write_their_files_and_print_the_theory(tmp_path):
    paths = []
    for k, P in enumerate((60.0, 140.0, 220.0)):
        path = tmp_path / f"disk{k}.png"
        plio.write_image(path, _diametral_frame(P))
        paths.append(str(path))
    out = tmp_path / "fs"
    args = ["calibrate", "fsigma", *paths, "--load", "60", "--load", "140", "--load", "220",
            "--disk-diameter", str(D_M), "--radius-range", "130", "170", "--out", str(out)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "theoretical P/Nd" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["calibration.json", "fit.png", "points.csv"]
    f_sigma = float(result.output.split("f_sigma = ")[1].split()[0])
    assert f_sigma == pytest.approx(PSM1.fringe_constant_N_per_m, rel=0.02)

    image, load, ppm = _half_plane_frame(80.0, 0.0)
    plio.write_image(tmp_path / "half.png", image)
    out = tmp_path / "pnd"
    result = CliRunner().invoke(main, ["calibrate", "pnd", str(tmp_path / "half.png"), "--load", "80",
                                       "--load-point", "200", "20", "--px-per-m", str(ppm), "--window", "25", "90",
                                       "--material", "psm1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "theoretical pi f_sigma / 2" in result.output


def test_calibrate_fsigma_with_mismatched_loads_exits_2(tmp_path):
    result = CliRunner().invoke(main, ["calibrate", "fsigma", "--load", "1", "--order", "0.5", "--order", "1",
                                       "--disk-diameter", "0.02", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "--load" in result.output
    assert not (tmp_path / "o").exists()


def _rimless_frame(P):
    # A light-field disk with no dark rim against a white background: where its fringes are
    # bright its edge cannot be seen, so the disk is found off its place.
    scene = {"shape": [400, 400], "px_per_m": PX_PER_M, "material": "psm1", "field": "light",
             "disks": [{"disk": 0, "x_px": 200, "y_px": 200, "r_px": R}],
             "contacts": [{"disk": 0, "other": "top", "x_px": 200, "y_px": 50, "fx_N": 0, "fy_N": P},
                          {"disk": 0, "other": "bottom", "x_px": 200, "y_px": 350, "fx_N": 0, "fy_N": -P}]}
    return render_scene(scene_from_dict(scene), bit_depth=8, rim_px=0.0, blur_px=0.8, noise=0.01, rng=2)


def test_calibrate_fsigma_warns_where_the_fringe_profile_does_not_fit(tmp_path):
    paths = []
    for k, P in enumerate((500.0, 250.0)):
        frame = _rimless_frame(P)
        path = tmp_path / f"rimless{k}.png"
        plio.write_image(path, frame)
        paths.append(str(path))
    args = ["calibrate", "fsigma", *paths, "--load", "500", "--load", "250", "--disk-diameter", str(D_M),
            "--radius-range", "120", "180", "--out", str(tmp_path / "fs")]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    points = plio.read_table(tmp_path / "fs" / "points.csv")
    poor = np.asarray(points["profile_fit_r2"], float) < 0.9
    assert poor.any()           # the frame this test is about: a disk found off its place
    for path, bad in zip(paths, poor):
        assert (f"warning: {path}: the fringe profile" in result.output) == bad
    summary = plio.read_json(tmp_path / "fs" / "calibration.json")
    assert len(summary["results"]["warnings"]) >= poor.sum()
