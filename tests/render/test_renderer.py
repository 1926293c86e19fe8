import numpy as np
import pytest
from scipy.signal import find_peaks

from photolattice import InputError
from photolattice.optics import load_material
from photolattice.render import render_packing

PSM1 = load_material("psm1")
D = 0.75 * 0.0254


def diametral_tables(P, cx, cy, r):
    disks = {"disk": np.array([0]), "x_px": np.array([cx]), "y_px": np.array([cy]), "r_px": np.array([r])}
    contacts = {"disk": np.array([0, 0]), "x_px": np.array([cx, cx]), "y_px": np.array([cy - r, cy + r]),
                "fx_N": np.array([0.0, 0.0]), "fy_N": np.array([P, -P])}
    return disks, contacts


def render_diametral(P, field="light", shape=(260, 300), **options):
    cx, cy, r = 150.0, 130.0, 120.0
    disks, contacts = diametral_tables(P, cx, cy, r)
    image = render_packing(shape, disks, contacts, px_per_m=r / (D / 2), thickness_m=PSM1.thickness_m,
                           fringe_constant_N_per_m=PSM1.fringe_constant_N_per_m, field=field, **options)
    return image, cx, cy, r


@pytest.mark.parametrize("P", [150.0, 380.0, 800.0])
def test_dark_fringes_along_horizontal_diameter_match_eq_3_1(P):
    # Loads chosen so the centre order is not within 0.2 of a half order, where a
    # fringe about to form would make a dark spot that is not yet a fringe.
    image, cx, cy, r = render_diametral(P)
    first = int(cx - r) + 2
    row = image[int(cy), first:int(cx + r) - 1]
    minima, _ = find_peaks(-row, prominence=0.3)
    dark = minima[row[minima] < 0.15]
    # Part II eq. 3.1 with the stress-optic law: N(x) = (8P/(pi f D)) (D^4 - 4D^2x^2)/(D^2 + 4x^2)^2;
    # light-field dark fringes at N = 0.5, 1.5, ...; each order below the centre value is crossed twice.
    n_centre = 8 * P / (np.pi * PSM1.fringe_constant_N_per_m * D)
    half_orders = np.arange(0.5, n_centre, 1.0)
    assert len(dark) == 2 * len(half_orders)
    # and where: solve eq. 3.1 for x at each half order, on both sides of the centre
    x_m = (np.arange(row.size) + first - cx) / r * (D / 2)
    order = n_centre * (D**4 - 4 * D**2 * x_m**2) / (D**2 + 4 * x_m**2) ** 2
    centre = int(np.argmax(order))
    left, right = np.arange(centre + 1), np.arange(centre, row.size)
    expected = [np.interp(h, order[left], left) for h in half_orders]
    expected += [np.interp(-h, -order[right], right) for h in half_orders]
    np.testing.assert_allclose(np.sort(dark), np.sort(expected), atol=1.0)


def test_dark_field_is_complement_of_light_field():
    light, *_ = render_diametral(300.0, "light", background=0.5)
    dark, *_ = render_diametral(300.0, "dark", background=0.5)
    inside = np.abs(light + dark - 1.0) < 1e-12
    assert inside.mean() > 0.5  # the disk interior
    assert np.all(light[0] == 0.5) and np.all(dark[0] == 0.5)


@pytest.mark.parametrize("bit_depth, dtype, full", [(8, np.uint8, 255), (16, np.uint16, 65535)])
def test_bit_depth_and_exact_shape(bit_depth, dtype, full):
    image, *_ = render_diametral(300.0, shape=(271, 303), bit_depth=bit_depth)
    assert image.shape == (271, 303) and image.dtype == dtype
    assert image.max() == full and image.min() == 0


def test_defaults_are_clean_and_options_change_the_image():
    base, *_ = render_diametral(300.0)
    again, *_ = render_diametral(300.0)
    np.testing.assert_array_equal(base, again)
    assert base.dtype == np.float64 and base.min() >= 0 and base.max() <= 1
    blurred, *_ = render_diametral(300.0, blur_px=2.0)
    assert np.abs(np.diff(blurred, axis=1)).max() < np.abs(np.diff(base, axis=1)).max()
    noisy_a, *_ = render_diametral(300.0, noise=0.05, rng=1)
    noisy_b, *_ = render_diametral(300.0, noise=0.05, rng=1)
    np.testing.assert_array_equal(noisy_a, noisy_b)
    assert 0.03 < np.std((noisy_a - base)[50:200, 50:250]) < 0.06
    rimmed, cx, cy, r = render_diametral(300.0, rim_px=4.0)
    # on the horizontal diameter the rim band is dark, the background bright
    assert rimmed[int(cy), int(cx + r - 2)] < 0.05 and rimmed[int(cy), int(cx + r + 3)] == 1.0
    assert base[int(cy), int(cx + r - 2)] > 0.9


def test_supersampling_averages_subpixels():
    base, *_ = render_diametral(600.0)
    smooth, *_ = render_diametral(600.0, supersample=3)
    assert np.abs(smooth - base).max() > 0.01
    assert np.abs(smooth - base)[100:160, 100:200].mean() < 0.05  # same pattern away from the loads


def test_unloaded_disk_and_disk_outside_the_image():
    disks = {"disk": np.array([0, 1]), "x_px": np.array([50.0, 500.0]), "y_px": np.array([50.0, 50.0]),
             "r_px": np.array([30.0, 30.0])}
    contacts = {"disk": np.array([], dtype=int), "x_px": np.array([]), "y_px": np.array([]),
                "fx_N": np.array([]), "fy_N": np.array([])}
    image = render_packing((100, 120), disks, contacts, px_per_m=1e4, thickness_m=0.005,
                           fringe_constant_N_per_m=1e4, field="dark", rim_px=3)
    assert image[50, 50] == 0.0 and image.shape == (100, 120)


def test_bad_options():
    with pytest.raises(InputError, match="bit_depth"):
        render_diametral(100.0, bit_depth=12)
    with pytest.raises(InputError, match="blur_px"):
        render_diametral(100.0, blur_px=-1)
    with pytest.raises(InputError, match="supersample"):
        render_diametral(100.0, supersample=0)


def test_vignetting_darkens_the_corners_only():
    base, *_ = render_diametral(300.0, background=0.8)
    vig, *_ = render_diametral(300.0, background=0.8, vignetting=0.3)
    h, w = base.shape
    assert vig[h // 2, w // 2] == pytest.approx(base[h // 2, w // 2], rel=1e-4)
    assert vig[0, 0] == pytest.approx(0.8 * 0.7, rel=1e-9)
    with pytest.raises(InputError, match="vignetting"):
        render_diametral(300.0, vignetting=1.0)


def test_black_level_lifts_the_image_and_keeps_the_noise_on_dark_pixels():
    clean, *_ = render_diametral(300.0, field="dark")
    lifted, *_ = render_diametral(300.0, field="dark", black_level=0.05)
    np.testing.assert_allclose(lifted, np.minimum(clean + 0.05, 1.0), atol=1e-15)
    # The dark background (outside the disk) with 2 % noise: without an offset the noise is cut
    # at 0: half the pixels 0, the others half-normal; mean sigma / sqrt(2 pi), spread
    # sigma sqrt(1/2 - 1/(2 pi)) = 0.58 sigma. On an offset it stays Gaussian about it.
    cut, *_ = render_diametral(300.0, field="dark", noise=0.02, rng=3)
    kept, *_ = render_diametral(300.0, field="dark", noise=0.02, rng=3, black_level=0.1)
    corner = (slice(0, 8), slice(0, 300))   # above the disk (r = 120 px at y = 130)
    assert np.mean(cut[corner]) == pytest.approx(0.02 / np.sqrt(2 * np.pi), rel=0.1)
    assert np.std(cut[corner]) < 0.7 * 0.02
    assert np.mean(kept[corner]) == pytest.approx(0.1, abs=1e-3)
    assert np.std(kept[corner]) == pytest.approx(0.02, rel=0.05)
    for bad in (-0.1, 1.0):
        with pytest.raises(InputError, match="black_level"):
            render_diametral(300.0, black_level=bad)
