"""Pictures of a simple-shear test from its tables (Part I Figs. 4.7, 4.13, 4.15-4.16, 4.19-4.22).

``steps`` is the steps table (one row per step: ``shear_strain``, the ratios, the stresses,
``void_ratio``, ``volumetric_strain``, ``mechanism``); the other functions take one step's
disks and contacts tables. matplotlib is imported inside the functions.
"""

import numpy as np

from .forces import _axes, _draw_disks


def _strain_axis(ax, strain):
    """Shear strain in per cent, on a log axis when the test spans decades (Figs. 4.20a-b)."""
    positive = strain[strain > 0]
    if len(positive) and positive.max() / positive.min() > 100:
        ax.set_xscale("log")
    ax.set_xlabel("shear strain (%)")
    ax.grid(True, which="both", alpha=0.3)


def _finish(ax, title):
    if title:
        ax.set_title(title)
    return ax


def _mark_mechanism(ax, steps):
    mechanism = np.asarray(steps["mechanism"]) > 0
    if mechanism.any():
        first = 100 * float(np.asarray(steps["shear_strain"])[mechanism][0])
        ax.axvline(first, color="0.5", ls=":", lw=1)
        ax.text(first, ax.get_ylim()[1], f" first mechanism {first:.3g} %", va="top", ha="left",
                fontsize=8, color="0.3")


def plot_shear_ratios(steps, *, ax=None, title=None):
    """Shear stress ratios on vertical and horizontal planes, whole and core, and at the bottom
    (Figs. 4.20-4.21) against shear strain."""
    ax = _axes(ax)
    g = 100 * np.asarray(steps["shear_strain"], dtype=float)
    keep = g > 0
    for column, label, style in (("ratio_vertical", "vertical planes, whole", "-"),
                                 ("ratio_vertical_core", "vertical planes, core", "--"),
                                 ("ratio_horizontal", "horizontal planes, whole", "-"),
                                 ("ratio_horizontal_core", "horizontal planes, core", "--"),
                                 ("bottom_ratio", "bottom boundary", ":"),
                                 ("bottom_ratio_middle", "bottom, middle third", "-.")):
        if column in steps:
            ax.plot(g[keep], np.asarray(steps[column], dtype=float)[keep], style, lw=1.2, label=label)
    _strain_axis(ax, g)
    ax.set_ylabel("shear stress ratio")
    ax.legend(fontsize=8)
    _mark_mechanism(ax, steps)
    return _finish(ax, title)


def plot_volume_change(steps, *, ax=None, title=None):
    """Void ratio and volumetric strain (dilation positive) against shear strain (Figs. 4.20-4.21)."""
    ax = _axes(ax)
    g = 100 * np.asarray(steps["shear_strain"], dtype=float)
    ax.plot(g, steps["void_ratio"], color="C0", lw=1.4, label="void ratio")
    ax.set_ylabel("void ratio", color="C0")
    twin = ax.twinx()
    twin.plot(g, 100 * np.asarray(steps["volumetric_strain"], dtype=float), color="C3", lw=1.2)
    twin.set_ylabel("volumetric strain (%, dilation > 0)", color="C3")
    _strain_axis(ax, np.zeros(0))
    return _finish(ax, title)


def plot_stresses(steps, *, ax=None, title=None):
    """Hill average stresses (eq. 4.7), whole and core, against shear strain (Fig. 4.22)."""
    ax = _axes(ax)
    g = 100 * np.asarray(steps["shear_strain"], dtype=float)
    keep = g > 0
    for column, label, colour, style in (("sxx_Pa", "sigma_xx", "C0", "-"), ("syy_Pa", "sigma_yy", "C1", "-"),
                                         ("txy_Pa", "tau_xy", "C2", "-"),
                                         ("sxx_core_Pa", "sigma_xx core", "C0", "--"),
                                         ("syy_core_Pa", "sigma_yy core", "C1", "--"),
                                         ("txy_core_Pa", "tau_xy core", "C2", "--")):
        if column in steps:
            ax.plot(g[keep], np.asarray(steps[column], dtype=float)[keep] / 1e3, style, color=colour,
                    lw=1.2, label=label)
    _strain_axis(ax, g)
    ax.set_ylabel("stress (kPa, compression > 0)")
    ax.legend(fontsize=8, ncol=2)
    return _finish(ax, title)


def plot_paths(paths, *, axes=None, title=None):
    """Several paths of one test (:func:`photolattice.lattice.shear_paths`) against shear strain:
    the vertical-plane shear stress ratio, the void ratio and the largest contact force.

    ``paths`` is a sequence of ``(label, steps table)``; the first is drawn over the others, in
    black. ``axes`` are three axes (a new row of three by default).
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    panels = (("ratio_vertical", "shear stress ratio, vertical planes"), ("void_ratio", "void ratio"),
              ("max_contact_N", "largest contact force (N)"))
    for ax, (column, label) in zip(axes, panels):
        every = []
        for k, (name, steps) in reversed(list(enumerate(paths))):
            g = 100 * np.asarray(steps["shear_strain"], dtype=float)
            keep = g > 0
            every.append(g)
            ax.plot(g[keep], np.asarray(steps[column], dtype=float)[keep], lw=1.6 if k == 0 else 0.9,
                    color="k" if k == 0 else f"C{k % 10}", alpha=1.0 if k == 0 else 0.8, label=name, zorder=3 - (k > 0))
        _strain_axis(ax, np.concatenate(every) if every else np.zeros(0))
        ax.set_ylabel(label)
    # Past a path's collapse its largest force runs to hundreds of N: a log axis keeps the
    # elastic phase's tens readable beside them.
    forces = np.concatenate([np.asarray(steps["max_contact_N"], dtype=float) for _, steps in paths] or [np.zeros(0)])
    forces = forces[np.isfinite(forces) & (forces > 0)]
    if forces.size and forces.max() > 10 * forces.min():
        axes[2].set_yscale("log")
    axes[0].legend(fontsize=8)
    if title:
        axes[1].set_title(title)
    return axes


def plot_framework(disks, links, *, ax=None, box=None, title=None):
    """A mechanism framework (Figs. 4.7, 4.13): bars between centroids, stiff ones thick.

    ``links`` has ``xa_m, ya_m, xb_m, yb_m, stiff`` (1 for the non-sliding contacts).
    """
    from matplotlib.collections import LineCollection

    ax = _axes(ax)
    _draw_disks(ax, disks, box=None)
    segments = np.stack([np.column_stack([links["xa_m"], links["ya_m"]]),
                         np.column_stack([links["xb_m"], links["yb_m"]])], axis=1)
    stiff = np.asarray(links["stiff"]) > 0
    ax.add_collection(LineCollection(segments[~stiff], colors="tab:blue", linewidths=0.6, linestyles=":"))
    ax.add_collection(LineCollection(segments[stiff], colors="k", linewidths=2.0))
    ax.plot(disks["x_m"], disks["y_m"], "o", ms=2, color="k")
    if box is not None:
        _draw_sheared_box(ax, box)
    ax.set_title(title or f"Mechanism framework: {int(stiff.sum())} stiff bars (black), "
                 f"{int((~stiff).sum())} weak (dotted)")
    return ax


def _draw_sheared_box(ax, box):
    """Walls of a sheared box: (left, right, bottom, top, wall_slope)."""
    left, right, bottom, top, slope = box
    dx = slope * (top - bottom)
    ax.plot([left, right, right + dx, left + dx, left], [bottom, bottom, top, top, bottom], color="0.3", lw=1)


def plot_boundary_forces(contacts, *, ax=None, title=None):
    """Normal and shear forces along the bottom, top and side walls (Figs. 4.15-4.16).

    ``contacts`` is one step's contact table; forward shear is positive for the shear forces.
    """
    ax = _axes(ax)
    other = np.asarray(contacts["other"]).astype(str)
    x = np.asarray(contacts["x_m"], dtype=float)
    y = np.asarray(contacts["y_m"], dtype=float)
    fx = np.asarray(contacts["fx_N"], dtype=float)
    fy = np.asarray(contacts["fy_N"], dtype=float)
    for wall, colour in (("bottom", "C0"), ("top", "C1")):
        rows = other == wall
        order = np.argsort(x[rows])
        ax.plot(1e3 * x[rows][order], np.abs(fy[rows][order]), "o-", color=colour, ms=3, lw=1,
                label=f"{wall} normal")
        shear = -fx[rows] if wall == "bottom" else fx[rows]
        ax.plot(1e3 * x[rows][order], shear[order], "s--", color=colour, ms=3, lw=1, label=f"{wall} shear")
    ax.set_xlabel("position along the wall: x (mm) for top and bottom, y (mm) for the sides")
    ax.set_ylabel("force (N)")
    for wall, colour in (("left", "C2"), ("right", "C3")):
        rows = other == wall
        order = np.argsort(y[rows])
        ax.plot(1e3 * y[rows][order], np.abs(fx[rows][order]), "^-", color=colour, ms=3, lw=1,
                label=f"{wall} normal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _finish(ax, title)


def plot_displacements(disks, *, ax=None, box=None, title=None):
    """Disk displacements since the start of the test, as arrows (Fig. 4.19).

    ``disks`` has ``x_m, y_m, r_m, ux_m, uy_m``.
    """
    ax = _axes(ax)
    _draw_disks(ax, disks, box=None)
    if box is not None:
        _draw_sheared_box(ax, box)
    ux, uy = np.asarray(disks["ux_m"], dtype=float), np.asarray(disks["uy_m"], dtype=float)
    ax.quiver(np.asarray(disks["x_m"]) - ux, np.asarray(disks["y_m"]) - uy, ux, uy, angles="xy",
              scale_units="xy", scale=1.0, color="tab:red", width=0.003)
    ax.set_title(title or "Disk displacements since the start (true scale)")
    return ax
