"""The picture of several paths of one shear test (plot.shear.plot_paths)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photolattice.plot import plot_paths  # noqa: E402


def _steps(strains, ratio, void, force):
    return {"shear_strain": np.asarray(strains), "ratio_vertical": np.asarray(ratio),
            "void_ratio": np.asarray(void), "max_contact_N": np.asarray(force)}


def test_each_path_is_one_line_per_panel_in_per_cent_with_the_first_on_top():
    a = _steps([0.0, 1e-5, 1e-3, 0.1], [0, 0.2, 1.1, 1.0], [0.165, 0.165, 0.17, 0.21], [24, 24.5, 50, 53])
    b = _steps([0.0, 1e-5, 2e-3], [0, 0.21, 1.2], [0.165, 0.165, 0.18], [24, 24.4, 40])
    fig, axes = plt.subplots(1, 3)
    plot_paths([("path 0", a), ("path 1", b)], axes=axes, title="two paths")
    for ax, column in zip(axes, ("ratio_vertical", "void_ratio", "max_contact_N")):
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert set(lines) == {"path 0", "path 1"}
        # Strain 0 left out (a log axis over decades), the rest in per cent.
        np.testing.assert_allclose(lines["path 0"].get_xdata(), [1e-3, 0.1, 10.0])
        np.testing.assert_allclose(lines["path 0"].get_ydata(), a[column][1:])
        assert lines["path 0"].get_zorder() > lines["path 1"].get_zorder()
        assert ax.get_xscale() == "log"
    assert axes[1].get_title() == "two paths"
    plt.close(fig)


def test_the_force_panel_turns_log_when_the_forces_span_a_decade():
    calm = _steps([0.0, 1e-3, 0.1], [0, 1, 1], [0.165, 0.17, 0.2], [24, 30, 50])
    wild = _steps([0.0, 1e-3, 0.4], [0, 1, -2], [0.165, 0.17, 0.25], [24, 30, 750])
    for paths, scale in (([("calm", calm)], "linear"), ([("calm", calm), ("wild", wild)], "log")):
        fig, axes = plt.subplots(1, 3)
        plot_paths(paths, axes=axes)
        assert axes[2].get_yscale() == scale
        assert axes[0].get_yscale() == axes[1].get_yscale() == "linear"
        plt.close(fig)
