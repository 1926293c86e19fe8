"""Pictures of contact forces from the disks and contacts tables (Part I Figs. 4.8, 4.9, 4.11, 4.14).

The functions take tables (column dicts) with ``x_m, y_m, r_m`` for disks and
``disk, other, x_m, y_m, fx_N, fy_N`` plus a value column for contacts, so they
draw predicted and measured forces alike. matplotlib is imported inside them.
"""

import numpy as np


#: Frames larger than this (px, either side) are drawn block-averaged to about this size: a
#: figure shows about 1,000 px, and drawing a 21-megapixel frame at full size cost seconds and
#: a gigabyte of memory for the same picture (the large PeGS2 frame).
DISPLAY_MAX_PX = 1600


def display_step(shape):
    """The block size at which a frame of ``shape`` is drawn (1: as it is)."""
    return max(1, int(np.ceil(max(shape[:2]) / DISPLAY_MAX_PX)))


def on_display_grid(image, tables, step):
    """A frame's every ``step``-th pixel in each direction, from the middle of the first block,
    and copies of ``tables`` (dicts with ``x_px, y_px`` and, if there, ``r_px``) in that grid's
    pixel coordinates: what a picture of a large frame renders a model on, so that each model
    pixel is one of the frame's (the same as given for a step of 1)."""
    first = step // 2
    coarse = np.asarray(image)[first::step, first::step]
    moved = []
    for table in tables:
        table = dict(table, x_px=(np.asarray(table["x_px"], float) - first) / step,
                     y_px=(np.asarray(table["y_px"], float) - first) / step)
        if "r_px" in table:
            table["r_px"] = np.asarray(table["r_px"], float) / step
        moved.append(table)
    return coarse, moved


def block_mean(image, step):
    """``image`` averaged over ``step`` x ``step`` blocks (the last row and column of blocks over
    what is left, the edge repeated); float64, or the image's integer type rounded; the image
    itself for a step of 1."""
    image = np.asarray(image)
    if step <= 1:
        return image
    height, width = image.shape[:2]
    rows, cols = -(-height // step), -(-width // step)
    pad = [(0, rows * step - height), (0, cols * step - width)] + [(0, 0)] * (image.ndim - 2)
    padded = np.pad(image.astype(np.float64), pad, mode="edge")
    mean = padded.reshape(rows, step, cols, step, *image.shape[2:]).mean(axis=(1, 3))
    # An integer frame stays one (matplotlib reads a float RGB frame as 0-1).
    return np.rint(mean).astype(image.dtype) if np.issubdtype(image.dtype, np.integer) else mean


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 6))
    return ax


def _draw_disks(ax, disks, box=None):
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    circles = [Circle((x, y), r) for x, y, r in zip(disks["x_m"], disks["y_m"], disks["r_m"])]
    ax.add_collection(PatchCollection(circles, facecolor="none", edgecolor="0.6", linewidth=0.6))
    if box is not None:
        left, right, bottom, top = box
        ax.plot([left, right, right, left, left], [bottom, bottom, top, top, bottom], color="0.3", lw=1)
    pad = float(np.max(disks["r_m"])) * 0.5
    ax.set_xlim(np.min(disks["x_m"] - disks["r_m"]) - pad, np.max(disks["x_m"] + disks["r_m"]) + pad)
    ax.set_ylim(np.min(disks["y_m"] - disks["r_m"]) - pad, np.max(disks["y_m"] + disks["r_m"]) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_force_vectors(disks, contacts, *, ax=None, box=None, title=None, max_width=6.0):
    """Contact force vectors, line width proportional to magnitude (Part I Figs. 4.9, 4.14).

    Each contact force is drawn as a segment through its contact point along the
    force, one radius long each way, on the side of the lower-numbered disk only.
    """
    from matplotlib.collections import LineCollection

    ax = _axes(ax)
    _draw_disks(ax, disks, box)
    fx, fy = np.asarray(contacts["fx_N"], float), np.asarray(contacts["fy_N"], float)
    mag = np.hypot(fx, fy)
    keep = _one_side(contacts) & (mag > 0)
    if np.any(keep):
        r = float(np.median(disks["r_m"]))
        ux, uy = fx[keep] / mag[keep], fy[keep] / mag[keep]
        x, y = np.asarray(contacts["x_m"], float)[keep], np.asarray(contacts["y_m"], float)[keep]
        segments = np.stack([np.column_stack([x - r * ux, y - r * uy]),
                             np.column_stack([x + r * ux, y + r * uy])], axis=1)
        widths = max_width * mag[keep] / mag[keep].max()
        ax.add_collection(LineCollection(segments, linewidths=widths, colors="k", capstyle="butt"))
        ax.set_title((title + "\n" if title else "") + f"maximum contact force {mag.max():.3f} N")
    elif title:
        ax.set_title(title)
    return ax


def plot_contact_values(disks, contacts, column, *, ax=None, box=None, title=None, label=None,
                        cmap="viridis", vmin=None, vmax=None):
    """A contact quantity (normal force, shear ratio, ...) as coloured marks at the contacts.

    Part I Figs. 4.8 and 4.12 (normal forces) and 4.11 (shear stress ratios).
    """
    ax = _axes(ax)
    _draw_disks(ax, disks, box)
    keep = _one_side(contacts)
    values = np.asarray(contacts[column], float)[keep]
    x, y = np.asarray(contacts["x_m"], float)[keep], np.asarray(contacts["y_m"], float)[keep]
    finite = np.isfinite(values)
    mark = ax.scatter(x[finite], y[finite], c=values[finite], cmap=cmap, vmin=vmin, vmax=vmax,
                      s=18, edgecolors="k", linewidths=0.3, zorder=3)
    ax.figure.colorbar(mark, ax=ax, label=label or column, shrink=0.8)
    if title:
        ax.set_title(title)
    return ax


def _one_side(contacts):
    """True for one row of each contact (walls always; disk pairs on the lower id's row)."""
    other = np.asarray(contacts["other"]).astype(str)
    disk = np.asarray(contacts["disk"]).astype(np.int64)
    is_disk = np.char.isdigit(other)
    other_id = np.where(is_disk, np.where(is_disk, other, "0"), "0").astype(np.int64)
    return ~is_disk | (disk < other_id)


def plot_overlay(image, contacts, *, ax=None, title=None, max_width=5.0, length_px=None, walls_px=None,
                 wall_names=None, disks=None):
    """The frame with a force vector from each contact, width proportional to magnitude (Part II Fig. 5.12a).

    ``contacts`` in image coordinates: ``x_px, y_px, fx_N, fy_N`` (and ``method``; rows
    without a force are marked with a small open circle). ``walls_px``: walls ``(x1, y1, x2,
    y2)`` to draw, labelled with ``wall_names`` (default ``wall1``, ``wall2``, ..., as the
    contacts name straight walls). ``disks`` (``x_px, y_px, r_px``), if given: the detected
    disks, outlined thinly, so the picture shows what was found even where no force was.
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    ax = _axes(ax)
    image = np.asarray(image)
    height, width = image.shape[:2]
    step = display_step(image.shape)
    # Drawn in the frame's own pixel coordinates whatever the block size, so the forces and
    # walls (in those coordinates) sit where they belong.
    ax.imshow(block_mean(image, step), cmap="gray" if image.ndim == 2 else None, interpolation="nearest",
              extent=(-0.5, -(-width // step) * step - 0.5, -(-height // step) * step - 0.5, -0.5))
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    if disks is not None and len(disks["x_px"]):
        outlines = [Circle((float(cx), float(cy)), float(r))
                    for cx, cy, r in zip(disks["x_px"], disks["y_px"], disks["r_px"])]
        ax.add_collection(PatchCollection(outlines, facecolor="none", edgecolor="tab:olive", linewidth=0.7,
                                          alpha=0.8))
    x = np.asarray(contacts["x_px"], float)
    y = np.asarray(contacts["y_px"], float)
    fx = np.asarray(contacts["fx_N"], float)
    fy = np.asarray(contacts["fy_N"], float)
    mag = np.hypot(fx, fy)
    ok = np.isfinite(mag) & (mag > 0)
    if np.any(ok):
        length = length_px if length_px is not None else 0.04 * max(image.shape[:2])
        ux, uy = fx[ok] / mag[ok], fy[ok] / mag[ok]
        segments = np.stack([np.column_stack([x[ok], y[ok]]),
                             np.column_stack([x[ok] + length * ux, y[ok] + length * uy])], axis=1)
        ax.add_collection(LineCollection(segments, linewidths=max_width * mag[ok] / mag[ok].max(),
                                         colors="tab:red", capstyle="round"))
    missing = ~np.isfinite(mag)
    if np.any(missing):
        ax.scatter(x[missing], y[missing], s=20, facecolors="none", edgecolors="tab:orange", linewidths=1.0)
    walls_px = [] if walls_px is None else list(walls_px)
    names = wall_names if wall_names is not None else [f"wall{k + 1}" for k in range(len(walls_px))]
    for name, (x1, y1, x2, y2) in zip(names, walls_px):
        ax.plot([x1, x2], [y1, y2], color="tab:cyan", linewidth=1.2, scalex=False, scaley=False)
        ax.annotate(name, (0.5 * (x1 + x2), 0.5 * (y1 + y2)), color="tab:cyan", fontsize=7,
                    ha="center", va="center")
    ax.set_axis_off()
    label = (f"{len(disks['x_px'])} disks, " if disks is not None else "") + f"{int(ok.sum())} forces" \
        + (f", largest {mag[ok].max():.3g} N" if np.any(ok) else "")
    ax.set_title((title + "\n" if title else "") + label)
    return ax


def plot_force_chains(disks, chain, *, ax=None, box=None, title=None):
    """The disks of each force chain filled in its own colour, the others outlined.

    Parameters
    ----------
    disks : dict of arrays
        ``x_m, y_m, r_m``.
    chain : (N,) int array
        Each disk's chain (:func:`photolattice.compare.force_chains`; -1 for none).

    Returns
    -------
    matplotlib Axes
        Its second collection (after the outlines) holds the chain disks, in chain order.
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    ax = _axes(ax)
    _draw_disks(ax, disks, box)
    chain = np.asarray(chain)
    members = np.flatnonzero(chain >= 0)
    members = members[np.argsort(chain[members], kind="stable")]
    circles = [Circle((disks["x_m"][k], disks["y_m"][k]), disks["r_m"][k]) for k in members]
    colours = [f"C{int(chain[k]) % 10}" for k in members]
    ax.add_collection(PatchCollection(circles, facecolor=colours, edgecolor="0.2", linewidth=0.6, alpha=0.75))
    count = int(chain.max(initial=-1) + 1)
    ax.set_title(title or f"Force chains: {count}, {len(members)} disks")
    return ax
