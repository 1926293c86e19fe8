"""The force pictures: what the overlay draws."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photolattice.plot import plot_overlay  # noqa: E402


def test_the_overlay_draws_each_wall_with_its_contacts_name():
    image = np.zeros((100, 120))
    contacts = {"x_px": np.array([30.0, 60.0]), "y_px": np.array([40.0, 50.0]), "fx_N": np.array([1.0, np.nan]),
                "fy_N": np.array([0.0, np.nan])}
    fig, ax = plt.subplots()
    walls = [(0.0, 0.0, 0.0, 99.0), (10.0, 90.0, 110.0, 60.0)]
    plot_overlay(image, contacts, ax=ax, walls_px=walls, wall_names=["left", "wall1"])
    assert len(ax.lines) == 2
    assert [t.get_text() for t in ax.texts] == ["left", "wall1"]
    np.testing.assert_allclose(ax.lines[1].get_xydata(), [[10.0, 90.0], [110.0, 60.0]])
    # The walls do not widen the axes beyond the frame.
    assert ax.get_xlim() == (-0.5, 119.5)
    # Without names, straight walls are named as their contacts are.
    fig2, ax2 = plt.subplots()
    plot_overlay(image, contacts, ax=ax2, walls_px=walls)
    assert [t.get_text() for t in ax2.texts] == ["wall1", "wall2"]
    plt.close(fig)
    plt.close(fig2)


def test_block_mean_averages_each_block_and_keeps_an_integer_frame_integer():
    from photolattice.plot import block_mean

    image = np.arange(5 * 7, dtype=np.uint16).reshape(5, 7) * 10
    small = block_mean(image, 2)
    assert small.shape == (3, 4) and small.dtype == np.uint16
    assert small[0, 0] == np.rint(np.mean(image[:2, :2]))
    # The last, partial blocks take the edge's values for what is missing.
    assert small[2, 3] == image[4, 6]
    rgb = np.random.default_rng(1).random((6, 6, 3))
    np.testing.assert_allclose(block_mean(rgb, 3)[1, 0], rgb[3:, :3].mean(axis=(0, 1)))
    assert block_mean(image, 1) is image


def test_a_large_frame_is_drawn_block_averaged_in_its_own_pixel_coordinates():
    # 4,000 px wide: drawn at a quarter of its size (display_step 3), the forces and the axes in
    # the frame's pixels as for a small frame.
    from photolattice.plot import display_step

    image = np.zeros((2000, 4000))
    image[:, 2000:] = 1.0
    assert display_step(image.shape) == 3
    contacts = {"x_px": np.array([3000.0]), "y_px": np.array([1000.0]), "fx_N": np.array([2.0]),
                "fy_N": np.array([0.0])}
    fig, ax = plt.subplots()
    plot_overlay(image, contacts, ax=ax)
    shown = ax.images[0]
    assert shown.get_array().shape == (667, 1334)
    assert ax.get_xlim() == (-0.5, 3999.5) and ax.get_ylim() == (1999.5, -0.5)
    left, right, bottom, top = shown.get_extent()
    assert (left, top) == (-0.5, -0.5) and right == 1334 * 3 - 0.5 and bottom == 667 * 3 - 0.5
    segment = ax.collections[0].get_segments()[0]
    assert segment[0][0] == 3000.0 and segment[1][0] > 3000.0
    plt.close(fig)


def test_the_overlay_outlines_the_detected_disks_where_there_are_no_forces():
    image = np.zeros((100, 120))
    contacts = {"x_px": np.array([]), "y_px": np.array([]), "fx_N": np.array([]), "fy_N": np.array([])}
    disks = {"x_px": np.array([30.0, 80.0]), "y_px": np.array([50.0, 50.0]), "r_px": np.array([20.0, 25.0])}
    fig, ax = plt.subplots()
    plot_overlay(image, contacts, ax=ax, disks=disks)
    outlines = [c for c in ax.collections if len(c.get_paths()) == 2]
    assert len(outlines) == 1
    assert ax.get_title().endswith("2 disks, 0 forces")
    plt.close(fig)
