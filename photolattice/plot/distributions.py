"""Pictures of a packing's statistics: the contact force distribution, and G^2 against pressure.

The distribution of contact forces over their mean, P(f / <f>), is the figure granular
physics reads a packing by: strong forces fall off about exponentially (Liu et al., Science
269, 513 (1995); Majmudar and Behringer, Nature 435, 1079 (2005) from photoelastic disks).
G^2 against each disk's pressure is the calibration a lab makes to read loads from G^2 alone.
"""

import numpy as np

from .forces import _axes, _one_side


def force_magnitudes(contacts):
    """One magnitude per contact (a disk pair's on the lower id's row), N; contacts whose force
    was not measured (NaN) left out."""
    one = _one_side(contacts)
    f = np.hypot(np.asarray(contacts["fx_N"], dtype=float), np.asarray(contacts["fy_N"], dtype=float))[one]
    return f[np.isfinite(f)]


def _over_frame_means(contacts):
    """One magnitude per contact over the mean of its frame (``frame`` column; else all one frame),
    and the frames' means."""
    frames = np.asarray(contacts["frame"]) if "frame" in contacts else np.zeros(len(contacts["disk"]), dtype=int)
    scaled, means = [], []
    for f in np.unique(frames):
        rows = frames == f
        magnitudes = force_magnitudes({k: np.asarray(v)[rows] for k, v in contacts.items()})
        if magnitudes.size and np.mean(magnitudes) > 0:
            scaled.append(magnitudes / np.mean(magnitudes))
            means.append(float(np.mean(magnitudes)))
    return (np.concatenate(scaled) if scaled else np.zeros(0)), means


def _mean_label(means):
    """``<f> = ... N`` for one frame, the range of the frames' means for several."""
    if len(means) == 1:
        return f"<f> = {means[0]:.3g} N"
    return f"{len(means)} frames, <f> = {min(means):.3g}-{max(means):.3g} N"


def _said_empty(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()
    return ax


def _finish_distribution(ax, top, title):
    """``exp(-x)`` over 0..top, the log scale, the labels, the legend and the title."""
    grid = np.linspace(0.0, top, 200)
    ax.plot(grid, np.exp(-grid), "k--", lw=1, label="exp(-f / <f>)")
    ax.set_yscale("log")
    ax.set_xlabel("contact force / mean contact force")
    ax.set_ylabel("probability density")
    ax.legend(frameon=False, fontsize="small", loc="upper right")
    ax.set_title(title)
    return ax


def plot_force_distribution(contacts, *, ax=None, title=None, bins=20):
    """P(f / <f>) of the contacts' force magnitudes, log scale, with ``exp(-f / <f>)`` beside it.

    Parameters
    ----------
    contacts : dict of arrays
        ``disk, other, fx_N, fy_N`` (a contacts table). With a ``frame`` column each frame's
        forces are taken over that frame's own mean, then pooled: a loading sequence's frames
        differ in load, not in the shape of their distributions.
    bins : int
        Histogram bins over 0 to the largest f / <f>.

    Returns
    -------
    matplotlib Axes
        Its first container holds the histogram's bars (a probability density: their areas add
        to one).
    """
    ax = _axes(ax)
    x, means = _over_frame_means(contacts)
    if not means:
        return _said_empty(ax, "no contact forces measured")
    heights, edges = np.histogram(x, bins=bins, range=(0.0, float(x.max())), density=True)
    ax.bar(edges[:-1], np.where(heights > 0, heights, np.nan), width=np.diff(edges), align="edge",
           color="0.6", edgecolor="0.3", label=f"{x.size} contacts, {_mean_label(means)}")
    return _finish_distribution(ax, float(x.max()), title or "Contact force distribution")


def plot_force_distributions(tables, labels, *, ax=None, title=None, bins=20):
    """P(f / <f>) of several contacts tables on one axes, as step lines; each table's frames are
    taken over their own means, as in :func:`plot_force_distribution`.

    Parameters
    ----------
    tables : sequence of dict of arrays
        Contacts tables (``disk, other, fx_N, fy_N``), e.g. a measured and a predicted one.
    labels : sequence of str
        One per table.
    bins : int
        Histogram bins over 0 to the largest f / <f> of all the tables.

    Returns
    -------
    matplotlib Axes
        One line per table with forces (densities: each integrates to one), then ``exp(-x)``.
    """
    ax = _axes(ax)
    scaled = []
    for table, label in zip(tables, labels):
        x, means = _over_frame_means(table)
        if means:
            scaled.append((x, f"{label}: {x.size} contacts, {_mean_label(means)}"))
    if not scaled:
        return _said_empty(ax, "no contact forces")
    top = max(float(x.max()) for x, _ in scaled)
    edges = np.linspace(0.0, top, bins + 1)
    for x, label in scaled:
        heights, _ = np.histogram(x, bins=edges, density=True)
        ax.step(edges, np.append(heights, heights[-1]), where="post", label=label)
    return _finish_distribution(ax, top, title or "Contact force distributions")


def plot_g2_against_pressure(disks, *, ax=None, title=None):
    """Each disk's G^2 (``g2``) against its pressure from its forces (``pressure_Pa``).

    Returns
    -------
    matplotlib Axes
        Its first collection holds the disks' points (those with both values).
    """
    ax = _axes(ax)
    g2 = np.asarray(disks.get("g2", []), dtype=float)
    pressure = np.asarray(disks.get("pressure_Pa", []), dtype=float)
    use = np.isfinite(g2) & np.isfinite(pressure) if g2.size == pressure.size else np.zeros(0, dtype=bool)
    if use.sum() < 2:
        return _said_empty(ax, "no disk with both G^2 and a pressure")
    from scipy.stats import spearmanr

    ax.scatter(pressure[use] / 1e3, g2[use], s=14, color="tab:blue")
    rho = spearmanr(pressure[use], g2[use]).statistic
    ax.set_xlabel("disk pressure from its forces, kPa")
    ax.set_ylabel("G$^2$, px$^{-2}$")
    ax.set_title(title or f"G$^2$ against pressure: {int(use.sum())} disks, Spearman {rho:.2f}")
    return ax


def sequence_series(disks, contacts):
    """Per frame of a sequence: ``frame``, ``mean_force_N`` (one magnitude per contact),
    ``top_wall_N`` (the normal forces on the top wall, NaN without top contacts), ``mean_g2`` and
    ``mean_pressure_Pa`` (over the disks with each), as arrays in frame order."""
    frames = np.unique(np.asarray(disks["frame"], dtype=np.int64))
    c_frame = np.asarray(contacts["frame"], dtype=np.int64)
    d_frame = np.asarray(disks["frame"], dtype=np.int64)
    other = np.asarray(contacts["other"]).astype(str)
    out = {k: np.full(len(frames), np.nan) for k in ("mean_force_N", "top_wall_N", "mean_g2", "mean_pressure_Pa")}
    for i, f in enumerate(frames):
        rows = c_frame == f
        mine = {k: np.asarray(v)[rows] for k, v in contacts.items()}
        forces = force_magnitudes(mine) if rows.any() else np.zeros(0)
        if forces.size:
            out["mean_force_N"][i] = float(np.mean(forces))
        top = rows & (other == "top")
        normal = np.asarray(contacts.get("normal_N", np.full(len(c_frame), np.nan)), dtype=float)[top]
        if np.isfinite(normal).any():
            out["top_wall_N"][i] = float(np.nansum(normal))
        for key, column in (("mean_g2", "g2"), ("mean_pressure_Pa", "pressure_Pa")):
            values = np.asarray(disks.get(column, np.full(len(d_frame), np.nan)), dtype=float)[d_frame == f]
            if np.isfinite(values).any():
                out[key][i] = float(np.nanmean(values))
    return dict(frame=frames, **out)


def plot_sequence(disks, contacts, *, axes=None, title=None):
    """A sequence frame by frame: the mean contact force and the top wall's load (left), the
    disks' mean G^2 and mean pressure (right, two scales).

    Returns
    -------
    (Axes, Axes)
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    left, right = axes
    series = sequence_series(disks, contacts)
    frame = series["frame"]
    left.plot(frame, series["mean_force_N"], "o-", label="mean contact force")
    if np.isfinite(series["top_wall_N"]).any():
        left.plot(frame, series["top_wall_N"], "s-", label="top wall (sum of normal forces)")
    left.set_xlabel("frame")
    left.set_ylabel("force, N")
    left.legend(frameon=False)
    left.set_title(title or "Forces through the sequence")
    right.plot(frame, series["mean_g2"], "o-", color="tab:green", label="mean G$^2$")
    right.set_xlabel("frame")
    right.set_ylabel("mean G$^2$, px$^{-2}$", color="tab:green")
    twin = right.twinx()
    twin.plot(frame, series["mean_pressure_Pa"] / 1e3, "s--", color="tab:purple", label="mean pressure")
    twin.set_ylabel("mean disk pressure from the forces, kPa", color="tab:purple")
    right.set_title("G$^2$ and pressure through the sequence")
    from matplotlib.ticker import MaxNLocator

    for ax in (left, right):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return left, right
