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
