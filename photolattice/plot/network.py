"""Pictures of a packing's contact network: the rose of its contact directions, and its
coordination number and anisotropies through a sequence or a shear test.

The rose is the polar histogram of the force-bearing contacts' directions (both ends of each,
so it is symmetric), as a probability density over the circle, with Rothenburg and Bathurst's
fit ``(1 + a cos 2 (theta - theta_a)) / (2 pi)`` drawn over it; weighted by the normal forces it
shows where the load goes (:func:`photolattice.compare.contact_network` gives both).
"""

import numpy as np


def _polar(ax):
    """``ax`` itself if it is polar, else a polar axes put in its place."""
    import matplotlib.pyplot as plt

    if ax is None:
        return plt.figure(figsize=(5.5, 5.5)).add_subplot(projection="polar")
    if getattr(ax, "name", "") == "polar":
        return ax
    fig, spec = ax.figure, ax.get_subplotspec()
    ax.remove()
    return fig.add_subplot(spec, projection="polar")


def plot_contact_rose(directions_deg, *, weights=None, anisotropy=None, angle_deg=None, bins=None, y_down=False,
                      ax=None, title=None, label="contacts", outline=False, color=None):
    """The rose of contact directions.

    Parameters
    ----------
    directions_deg : (K,) array
        Each contact's direction (degrees; any range, taken modulo 180).
    weights : (K,) array, optional
        A weight per contact (its normal force: the force-weighted rose); default one each.
    anisotropy, angle_deg : float, optional
        The fitted anisotropy a and its direction: the curve ``(1 + a cos 2 (theta - angle)) / (2 pi)``.
    bins : int, optional
        Bins over 180 degrees (default 12 for fewer than 200 contacts, else 18).
    y_down : bool
        The angles are from an image's x axis towards its y axis (down): drawn clockwise, so the
        rose looks as the frame does.
    ax : Axes, optional
        A polar axes (any other is replaced by a polar one in its place).
    label : str
        The legend's name for the rose.
    outline, color : bool, str, optional
        The rose as a closed outline instead of bars (a second rose drawn over a first: measured
        and predicted on one axes), and its colour (with the fitted curve in it).

    Returns
    -------
    Axes (polar)
    """
    ax = _polar(ax)
    theta = np.radians(np.asarray(directions_deg, dtype=float) % 180.0)
    w = np.ones_like(theta) if weights is None else np.asarray(weights, dtype=float)
    good = np.isfinite(theta) & np.isfinite(w)
    theta, w = theta[good], w[good]
    if bins is None:
        bins = 12 if theta.size < 200 else 18
    width = np.pi / bins
    # Bins centred on 0, 180 / bins, ... degrees: a lattice's directions (0, 60, 120 degrees) fall
    # in the middle of theirs, not on an edge where a rounding puts each in either.
    counts, _ = np.histogram((theta + width / 2) % np.pi, bins=np.arange(bins + 1) * width, weights=w)
    total = float(np.sum(w))
    # A density over the whole circle: each contact once on either end, so half its weight per end.
    density = counts / (2.0 * total * width) if total > 0 else np.zeros(bins)
    centres = np.arange(bins) * width
    heights = np.concatenate([density, density])
    if outline:
        # Each bin's arc at its height, joined bin to bin round the circle.
        edges = np.concatenate([centres, centres + np.pi]) - width / 2
        angles = np.stack([edges, edges + width], axis=1).ravel()
        ax.plot(np.append(angles, angles[0]), np.append(np.repeat(heights, 2), heights[0]), color=color or "k",
                linewidth=1.6, label=label)
    else:
        ax.bar(np.concatenate([centres, centres + np.pi]), heights, width=width * 0.95,
               color=color or ("tab:blue" if weights is None else "tab:orange"), alpha=0.6, edgecolor="none",
               label=label)
    if anisotropy is not None and angle_deg is not None and np.isfinite(anisotropy) and np.isfinite(angle_deg):
        curve = np.linspace(0.0, 2 * np.pi, 361)
        ax.plot(curve, (1 + anisotropy * np.cos(2 * (curve - np.radians(angle_deg)))) / (2 * np.pi),
                color=color if outline and color else "k", linestyle="--" if outline else "-", linewidth=1.2,
                label=f"{label}: a = {anisotropy:.2f} at {angle_deg:.0f}$^\\circ$")
    if y_down:
        ax.set_theta_direction(-1)
    ax.set_yticklabels([])
    # Below the rose, clear of its angle labels.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), frameon=False, fontsize="small", ncol=2)
    if title:
        ax.set_title(title, fontsize="medium")
    return ax


def plot_network_series(table, x="frame", *, ax=None, title=None, xlabel=None, x_scale=1.0):
    """The coordination numbers (left scale) and the anisotropies (right scale) along ``x``.

    ``table`` is :func:`photolattice.compare.network_table`'s (with ``x`` among its columns, such
    as ``frame`` or ``shear_strain``); ``x_scale`` multiplies x (100 for a strain in %).

    Returns
    -------
    (Axes, Axes)
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5))
    along = np.asarray(table[x], dtype=float) * x_scale
    marker = "o-" if len(along) <= 50 else "-"
    ax.plot(along, table["backbone_coordination"], marker, color="k", label="Z, backbone (rattlers out)")
    ax.plot(along, table["coordination"], marker, color="0.55", label="Z, every disk")
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel("coordination number Z")
    twin = ax.twinx()
    for key, color, text in (("fabric_anisotropy", "tab:blue", "fabric anisotropy a"),
                             ("force_anisotropy", "tab:orange", "force-weighted fabric anisotropy"),
                             ("stress_ratio", "tab:purple", "stress ratio $\\tau$ / P")):
        twin.plot(along, table[key], marker.replace("o", "s"), color=color, label=text, linewidth=1)
    twin.set_ylabel("anisotropy")
    lines = ax.get_lines() + twin.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], frameon=False, fontsize="small", loc="upper center",
              bbox_to_anchor=(0.5, -0.14), ncol=2)
    ax.set_title(title or "The contact network")
    if x == "frame":
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return ax, twin


def plot_sequence_comparison(table, *, axes=None, title=None):
    """A measured sequence against its prediction, frame by frame along the shear strain (%):
    the mean force of the matched contacts, the backbone coordination number, the fabric and
    force anisotropies and the stress ratio, measured as points, predicted as a line.

    ``table`` is :func:`photolattice.compare.compare_sequence`'s. Returns the four axes.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 4, figsize=(16, 4.2))
    compared = np.isfinite(np.asarray(table["step_shear_strain"], dtype=float))
    strain = 100.0 * np.asarray(table["shear_strain"], dtype=float)[compared]
    panels = (("mean_force_N", "mean force of the matched contacts (N)", None),
              ("backbone_coordination", "Z, backbone (rattlers out)", None),
              ("fabric_anisotropy", "anisotropy", "fabric a"),
              ("stress_ratio", "stress ratio $\\tau$ / P", None))
    for ax, (name, ylabel, label) in zip(axes, panels):
        pairs = [(name, label)] + ([("force_anisotropy", "force-weighted")] if name == "fabric_anisotropy" else [])
        for (key, text), color in zip(pairs, ("tab:blue", "tab:orange")):
            measured = np.asarray(table[f"measured_{key}"], dtype=float)[compared]
            predicted = np.asarray(table[f"predicted_{key}"], dtype=float)[compared]
            prefix = f"{text}: " if text else ""
            ax.plot(strain, predicted, "-", color=color, label=prefix + "predicted")
            ax.plot(strain, measured, "o", color=color, ms=4, label=prefix + "measured")
        ax.set_xlabel("shear strain (%)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(frameon=False, fontsize="small")
    axes[0].set_title(title or "Measured (points) and predicted (lines)", loc="left")
    return axes
