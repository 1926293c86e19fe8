"""Disks followed from frame to frame of a sequence: one ``particle`` id per physical disk.

Each frame's detection numbers its disks afresh (``disk`` is a row of that frame), so in a
loading sequence disk 7 of one frame is not disk 7 of the next. A lab that follows a disk's
contact forces through the sequence needs the same id for the same disk in every frame.

Linking is frame to frame, as trackpy's ``link`` does for particles that move little
between frames: the disks of a frame are assigned one to one to the particles seen last
(within ``memory`` frames) by the least total squared displacement (the Hungarian method,
:func:`scipy.optimize.linear_sum_assignment`), each link no longer than ``max_displacement_px``
and between disks whose radii differ by at most ``radius_rtol`` (a bidisperse packing's small
disk is never its large neighbour). A disk with no such particle starts a new one.
"""

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._shared.errors import InputError

#: Default longest link, in median radii: a packing under quasi-static load moves far less
#: between frames; a disk moving half a radius would already overlap its neighbour's place.
MAX_DISPLACEMENT_RADII = 0.5
#: Default largest relative radius difference of a link (detections of one disk differ by ~1 %).
RADIUS_RTOL = 0.1
#: A link longer than the limit costs this much (never taken where a real one exists).
_NO_LINK = 1e30


def link_disks(disks, *, max_displacement_px=None, radius_rtol=RADIUS_RTOL, memory=1):
    """A ``particle`` id for every row of a disks table with several frames.

    Parameters
    ----------
    disks : dict of (N,) arrays
        A disks table (``frame, disk, x_px, y_px, r_px``, e.g. ``photolattice analyze``'s
        ``disks.csv``), the rows of each frame together, frames in any order.
    max_displacement_px : float, optional
        Longest move of a disk between the frames it is linked across, px. Default
        MAX_DISPLACEMENT_RADII (0.5) of the median radius.
    radius_rtol : float
        Largest relative difference of the radii of a linked pair.
    memory : int
        A particle missing from up to this many of the table's frames (a disk not detected
        in one) is still linked to when it reappears near its last position. 0: only to the
        previous frame's disks. A frame absent from the table (one that failed) is no gap.

    Returns
    -------
    particle : (N,) int64 ndarray
        Ids 0, 1, ... in order of first appearance (frames ascending, then the frame's rows
        in order); the same id for the same disk in every frame it is linked in.
    report : list of dict
        Per frame (ascending): ``frame``, ``disks``, ``linked`` (to an earlier particle),
        ``new`` (particles started), ``median_displacement_px`` and ``max_displacement_px``
        of its links (NaN when none).

    Notes
    -----
    Positions are pixels (origin at the centre of pixel (0, 0), y down); the same camera
    view in every frame is assumed. The assignment minimises the total squared displacement
    over the links allowed, so two disks never take one particle, and a frame's result does
    not depend on the order of its rows.
    """
    for name in ("frame", "x_px", "y_px", "r_px"):
        if name not in disks:
            raise InputError(f"disks table: no {name!r} column; link a table that photolattice analyze wrote "
                             "(frame, disk, x_px, y_px, r_px)")
    frame = np.asarray(disks["frame"], dtype=np.int64)
    xy = np.column_stack([np.asarray(disks["x_px"], dtype=float), np.asarray(disks["y_px"], dtype=float)])
    radius = np.asarray(disks["r_px"], dtype=float)
    if not (isinstance(memory, (int, np.integer)) and memory >= 0):
        raise InputError(f"memory: must be a whole number of frames >= 0, got {memory!r}")
    if not radius_rtol >= 0:
        raise InputError(f"radius_rtol: must be >= 0, got {radius_rtol!r}")
    if max_displacement_px is None:
        max_displacement_px = MAX_DISPLACEMENT_RADII * float(np.median(radius)) if len(radius) else 0.0
    elif not max_displacement_px > 0:
        raise InputError(f"max_displacement_px: must be a distance > 0 px, got {max_displacement_px!r}")
    particle = np.full(len(frame), -1, dtype=np.int64)
    # The particles seen so far: last position, radius and the index of the frame last seen in.
    last_xy, last_r, last_seen = np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64)
    report = []
    for k, f in enumerate(np.unique(frame)):
        rows = np.flatnonzero(frame == f)
        alive = np.flatnonzero(last_seen >= k - 1 - memory)
        links = _assign(xy[rows], radius[rows], last_xy[alive], last_r[alive], max_displacement_px, radius_rtol)
        moved = []
        for i, j in links:
            particle[rows[i]] = alive[j]
            moved.append(float(np.hypot(*(xy[rows[i]] - last_xy[alive[j]]))))
        new = rows[particle[rows] < 0]
        particle[new] = len(last_r) + np.arange(len(new))
        last_xy = np.vstack([last_xy, np.zeros((len(new), 2))])
        last_r = np.concatenate([last_r, np.zeros(len(new))])
        last_seen = np.concatenate([last_seen, np.zeros(len(new), dtype=np.int64)])
        last_xy[particle[rows]] = xy[rows]
        last_r[particle[rows]] = radius[rows]
        last_seen[particle[rows]] = k
        report.append({"frame": int(f), "disks": int(len(rows)), "linked": len(links), "new": int(len(new)),
                       "median_displacement_px": float(np.median(moved)) if moved else float("nan"),
                       "max_displacement_px": float(np.max(moved)) if moved else float("nan")})
    return particle, report


def _assign(xy, radius, known_xy, known_r, max_displacement_px, radius_rtol):
    """Pairs (row, known) of the least total squared displacement, each within the limits."""
    if not len(xy) or not len(known_xy):
        return []
    d2 = ((xy[:, None, :] - known_xy[None, :, :]) ** 2).sum(axis=2)
    size = np.maximum(radius[:, None], known_r[None, :])
    allowed = (d2 <= max_displacement_px ** 2) & (np.abs(radius[:, None] - known_r[None, :]) <= radius_rtol * size)
    cost = np.where(allowed, d2, _NO_LINK)
    rows, cols = linear_sum_assignment(cost)
    keep = allowed[rows, cols]
    return list(zip(rows[keep].tolist(), cols[keep].tolist()))


def particle_columns(disks, contacts, particle):
    """The ``particle`` of each contact row's disk and of its other disk (a wall keeps its name).

    Parameters
    ----------
    disks : dict of (N,) arrays
        The disks table that ``particle`` (from :func:`link_disks`) numbers.
    contacts : dict of (M,) arrays
        A contacts table of the same frames (``frame, disk, other``).
    particle : (N,) int ndarray

    Returns
    -------
    particle_of_disk : (M,) int64 ndarray
    other_particle : (M,) object ndarray
        The other disk's particle id, or the wall's name (``top``, ``wall1``, ...).
    """
    key = {(int(f), int(d)): int(p) for f, d, p in zip(disks["frame"], disks["disk"], particle)}
    frames = np.asarray(contacts["frame"], dtype=np.int64)
    own = np.array([key[(int(f), int(d))] for f, d in zip(frames, contacts["disk"])], dtype=np.int64)
    other = np.empty(len(frames), dtype=object)
    for i, (f, o) in enumerate(zip(frames, contacts["other"])):
        text = str(o)
        other[i] = key[(int(f), int(text))] if text.lstrip("-").isdigit() else text
    return own, other
