"""The camera's blur from the disks' outer edges (analysis.blur) against closed forms and renders."""

import numpy as np
import pytest
from scipy.special import erf

from photolattice import InputError
from photolattice.analysis import analyze_frame
from photolattice.analysis.blur import estimate_blur_px
from photolattice.optics import load_material
from photolattice.render import render_scene, scene_from_dict, synthetic_scene


def _erf_disks(sigma, *, rim_px=3.0, disk_level=0.55, rim_level=0.05, background=0.95, noise=0.01, rng=0):
    """Three separate disks drawn in closed form: background, a dark rim of ``rim_px`` inside
    the edge and a flat face, each step blurred by a Gaussian of ``sigma`` (an erf profile:
    the step's convolution with the Gaussian, evaluated at each pixel's centre)."""
    shape = (260, 420)
    disks = [(80.0, 90.0, 55.0), (220.3, 130.6, 60.0), (345.8, 85.2, 50.0)]
    ys, xs = np.mgrid[:shape[0], :shape[1]].astype(float)
    image = np.full(shape, background)

    def step(d, edge):        # 1 inside the edge, 0 outside, blurred across it
        return 0.5 * (1.0 - erf((d - edge) / (np.sqrt(2.0) * sigma)))

    for cx, cy, r in disks:
        d = np.hypot(xs - cx, ys - cy)
        image += (rim_level - background) * step(d, r) + (disk_level - rim_level) * step(d, r - rim_px)
    image += np.random.default_rng(rng).normal(0.0, noise, shape)
    x, y, r = (np.array(v) for v in zip(*disks))
    return image, x, y, r


@pytest.mark.parametrize("sigma", [0.5, 0.8, 1.5, 2.5])
def test_an_erf_edge_gives_back_its_sigma(sigma):
    image, x, y, r = _erf_disks(sigma)
    info = {}
    assert estimate_blur_px(image, x, y, r, info=info) == pytest.approx(sigma, abs=0.03)
    assert info["blur_disks"] == 3 and info["blur_sectors"] >= 6


def test_bright_disks_on_a_dark_background_and_no_rim_give_the_same():
    # Step09's disk channel: the disks brighter than the background, no dark rim.
    image, x, y, r = _erf_disks(1.2, rim_px=0.0, disk_level=0.8, rim_level=0.8, background=0.1)
    assert estimate_blur_px(image, x, y, r) == pytest.approx(1.2, abs=0.03)


def test_a_centre_detected_off_by_two_pixels_does_not_read_as_blur():
    # Fitted as one ring, an offset of 2 px would smear the edge over +-2 px; each sector
    # has its own edge radius.
    image, x, y, r = _erf_disks(0.8)
    assert estimate_blur_px(image, x + 2.0, y - 1.0, r + 1.0) == pytest.approx(0.8, abs=0.05)


@pytest.mark.parametrize("sigma", [0.8, 1.2, 2.0])
def test_a_rendered_packing_gives_back_the_renders_blur(sigma):
    # The renderer draws the edge by area coverage over one pixel and blurs point samples with
    # ndimage's Gaussian (its own code): the edge's sigma is within 0.1 px of the render's.
    spec = synthetic_scene(20, 70.0, mean_force_N=60.0, rng=17)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=sigma, noise=0.02,
                         vignetting=0.3, rng=17)
    x, y, r = (np.array([d[k] for d in spec["disks"]]) for k in ("x_px", "y_px", "r_px"))
    assert estimate_blur_px(image, x, y, r) == pytest.approx(sigma, abs=0.1)


def test_disks_as_dark_as_the_background_say_to_give_the_blur():
    image, x, y, r = _erf_disks(0.8, disk_level=0.02, rim_level=0.02, background=0.02)
    with pytest.raises(InputError, match="--blur-px"):
        estimate_blur_px(image, x, y, r)


def test_no_disks_or_mismatched_columns_are_input_errors():
    image = np.full((60, 60), 0.5)
    with pytest.raises(InputError, match="no disks"):
        estimate_blur_px(image, [], [], [])
    with pytest.raises(InputError, match="one value per disk"):
        estimate_blur_px(image, [30.0], [30.0, 31.0], [20.0])


def test_auto_in_the_pipeline_records_the_blur_and_falls_back_with_a_warning():
    psm1 = load_material("psm1")
    spec = synthetic_scene(6, 70.0, mean_force_N=20.0, rng=3)
    options = dict(radius_range=(60, 105), pnd_N_per_m=psm1.pnd_N_per_m, px_per_m=spec["px_per_m"],
                   box_px="auto", method="fit", fringe_constant_N_per_m=psm1.fringe_constant_N_per_m,
                   thickness_m=psm1.thickness_m, leak=None, blur_px="auto")
    light = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=1.0, noise=0.01, rng=3)
    info = {}
    analyze_frame(light, light, info=info, **options)
    assert info["blur_px"] == pytest.approx(1.0, abs=0.1)
    assert "fringe channel" in info["blur_px_source"]
    # Dark field, a black background and black rims: the fringe channel shows no edge. A disk
    # channel that does (Step09's red) is measured instead; where neither does, the fits go on
    # with 0 and say so.
    dark = render_scene(scene_from_dict(spec), field="dark", bit_depth=16, rim_px=3.0, blur_px=1.0, noise=0.01, rng=3)
    info = {}
    analyze_frame(light, dark, info=info, **dict(options, field="dark"))
    assert info["blur_px"] == pytest.approx(1.0, abs=0.1)
    assert "disk channel" in info["blur_px_source"]
    # (A frame whose disk channel shows no edge has no disks detected either: the fallback is
    # called here with the scene's own disks.)
    from photolattice.analysis.pipeline import _frame_blur

    disks = {k: np.array([d[k] for d in spec["disks"]]) for k in ("x_px", "y_px", "r_px")}
    info = {}
    with pytest.warns(RuntimeWarning, match="no blur"):
        assert _frame_blur("auto", dark / 65535.0, dark, dark, disks, 0, info) == 0.0
    assert info["blur_px"] == 0.0 and "not measurable" in info["blur_px_source"]


def test_auto_blur_needs_the_fit():
    with pytest.raises(InputError, match="full-field fit"):
        analyze_frame(np.zeros((50, 50)), np.zeros((50, 50)), radius_range=(5, 10), pnd_N_per_m=1.0, px_per_m=1.0,
                      blur_px="auto")
    with pytest.raises(InputError, match="blur_px"):
        analyze_frame(np.zeros((50, 50)), np.zeros((50, 50)), radius_range=(5, 10), pnd_N_per_m=1.0, px_per_m=1.0,
                      blur_px="sharp")
