"""The contact network's pictures: the rose of contact directions and the series."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from photolattice.plot import plot_contact_rose, plot_network_series  # noqa: E402


def _heights(ax):
    bars = ax.containers[0]
    return np.array([b.get_height() for b in bars]), np.array([b.get_x() + b.get_width() / 2 for b in bars])


def test_the_rose_is_a_symmetric_density_over_the_circle():
    rng = np.random.default_rng(3)
    directions = rng.uniform(-180, 180, 500)
    fig, ax = plt.subplots()
    polar = plot_contact_rose(directions, ax=ax, bins=12)
    assert polar.name == "polar"
    heights, _ = _heights(polar)
    width = np.pi / 12
    assert np.sum(heights) * width == pytest.approx(1.0)
    np.testing.assert_allclose(heights[:12], heights[12:])
    plt.close(fig)


def test_lattice_directions_fall_in_the_middle_of_their_bins():
    # Directions at 60 degrees a hair either side of the exact value land in one bin.
    fig, ax = plt.subplots()
    polar = plot_contact_rose([60 - 1e-9, 60 + 1e-9, 0.0, 120.0], ax=ax, bins=12)
    heights, centres = _heights(polar)
    loaded = np.degrees(centres[:12][heights[:12] > 0])
    np.testing.assert_allclose(loaded, [0.0, 60.0, 120.0], atol=1e-9)
    plt.close(fig)


def test_the_weighted_rose_follows_the_weights_and_the_fit_is_drawn():
    fig, ax = plt.subplots()
    polar = plot_contact_rose([0.0, 90.0], weights=[3.0, 1.0], anisotropy=1.0, angle_deg=0.0, ax=ax, bins=4)
    heights, _ = _heights(polar)
    assert heights[0] == pytest.approx(3 * heights[2])
    curve = polar.get_lines()[0].get_ydata()
    assert curve.max() == pytest.approx(2 / (2 * np.pi)) and curve.min() == pytest.approx(0.0, abs=1e-12)
    plt.close(fig)


def test_the_series_draws_every_measure_along_x():
    table = {"shear_strain": np.array([0.0, 0.01, 0.02]), "coordination": np.array([4.0, 3.9, 3.8]),
             "backbone_coordination": np.array([4.0, 4.0, 3.9]), "fabric_anisotropy": np.array([0.0, 0.1, 0.2]),
             "force_anisotropy": np.array([0.5, 0.6, 0.7]), "stress_ratio": np.array([0.3, 0.35, 0.4])}
    ax, twin = plot_network_series(table, "shear_strain", x_scale=100.0)
    assert len(ax.get_lines()) == 2 and len(twin.get_lines()) == 3
    np.testing.assert_allclose(ax.get_lines()[0].get_xdata(), [0.0, 1.0, 2.0])
    plt.close(ax.figure)


def test_an_outline_rose_drawn_over_bars_has_their_heights():
    rng = np.random.default_rng(8)
    directions = rng.uniform(0, 180, 300)
    fig, ax = plt.subplots()
    polar = plot_contact_rose(directions, ax=ax, bins=12)
    polar = plot_contact_rose(directions, ax=polar, bins=12, outline=True, color="tab:red", label="predicted")
    heights, _ = _heights(polar)
    outline = polar.get_lines()[0]
    assert outline.get_color() == "tab:red"
    # Each bin's arc at its bar's height, both ends of it, closed round the circle.
    np.testing.assert_allclose(outline.get_ydata()[:-1], np.repeat(heights, 2))
    assert outline.get_ydata()[-1] == outline.get_ydata()[0]
    plt.close(fig)
