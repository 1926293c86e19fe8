"""Contacts of a packing: disk-disk and disk-wall, from geometry (Part I 3.1.1, 3.1.8).

Two disks touch when the gap between their rims is within ``gap_rtol`` times the
sum of their radii (either sign): the seed's stick-and-slip tolerance of 3.3.2 is
0.2 %. A larger overlap is an error (the packing is not a set of touching
rigid-ish disks). A disk touches a wall when its rim is within ``gap_rtol`` times
its diameter of it.
"""

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from .._shared.errors import InputError

#: Wall codes used in the ``other`` array (negative, so disk ids stay >= 0).
WALL_CODES = {"bottom": -1, "right": -2, "top": -3, "left": -4}
WALL_NAMES = {code: name for name, code in WALL_CODES.items()}
#: Outward normal of a disk touching each wall.
WALL_NORMALS = {-1: (0.0, -1.0), -2: (1.0, 0.0), -3: (0.0, 1.0), -4: (-1.0, 0.0)}

DEFAULT_GAP_RTOL = 2e-3


class OverlapError(InputError):
    """Disks overlapping each other, or a wall, by more than the contact tolerance.

    Attributes
    ----------
    what : str
        Which disks, and by how much (the message without its advice).
    """

    def __init__(self, what, advice):
        super().__init__(f"packing: {what}; {advice}")
        self.what = what


class FloatingDisksError(InputError):
    """Disks that no load path holds: the lattice would be singular (Part I Fig. 3.15).

    Attributes
    ----------
    disks : list of int
        Their ids.
    """

    def __init__(self, message, disks):
        super().__init__(message)
        self.disks = list(disks)


@dataclass(frozen=True)
class Contacts:
    """Contacts, one row each (a disk-disk contact appears once, with ``disk < other``).

    Attributes
    ----------
    disk : (K,) int ndarray
        Index (row in the packing) of the first disk.
    other : (K,) int ndarray
        Index of the second disk, or a negative wall code (:data:`WALL_CODES`).
    point : (K, 2) ndarray
        Contact point, m: on the line of centres, dividing the gap in the ratio of the radii.
    normal : (K, 2) ndarray
        Unit normal pointing out of ``disk`` (towards ``other``).
    gap_m : (K,) ndarray
        Rim-to-rim gap (negative: overlap).
    """

    disk: np.ndarray
    other: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    gap_m: np.ndarray

    def __len__(self):
        return len(self.disk)

    @property
    def is_wall(self):
        return self.other < 0


def wall_lines(packing):
    """Each wall as (code, a point on it, unit normal of the force it puts on a disk, reversed).

    The side walls turn with ``packing.wall_slope`` about their bottom ends (Part I Fig. 3.9).
    They are frictionless rollers that restrain the disks horizontally (4.4), so their
    normal is horizontal even when they are turned.
    """
    left, right, bottom, top = packing.box
    return (
        (WALL_CODES["bottom"], np.array([left, bottom]), np.array(WALL_NORMALS[-1])),
        (WALL_CODES["right"], np.array([right, bottom]), np.array(WALL_NORMALS[-2])),
        (WALL_CODES["top"], np.array([left, top]), np.array(WALL_NORMALS[-3])),
        (WALL_CODES["left"], np.array([left, bottom]), np.array(WALL_NORMALS[-4])),
    )


def wall_clearance(packing, centres, code):
    """Centre-to-wall distance along the wall's normal (:func:`wall_lines`) and the foot point.

    Bottom and top: the perpendicular distance of 3.1.8. Side walls: the distance along
    the horizontal rollers, ``|x_wall(y) - x|`` with ``x_wall = left + slope (y - bottom)``.
    (Measured perpendicular to a turned wall, a row of touching disks would not fit between
    the walls, whose horizontal distance stays the box width.)
    """
    left, right, bottom, top = packing.box
    x, y = centres[:, 0], centres[:, 1]
    if code == WALL_CODES["bottom"]:
        return y - bottom, np.column_stack([x, np.full_like(y, bottom)])
    if code == WALL_CODES["top"]:
        return top - y, np.column_stack([x, np.full_like(y, top)])
    base = right if code == WALL_CODES["right"] else left
    x_wall = base + packing.wall_slope * (y - bottom)
    distance = (x_wall - x) if code == WALL_CODES["right"] else (x - x_wall)
    return distance, np.column_stack([x_wall, y])


def find_contacts(packing, *, gap_rtol=DEFAULT_GAP_RTOL, wall_gap_m=None, keep=None, keep_rtol=0.02):
    """All disk-disk and disk-wall contacts of ``packing``.

    Parameters
    ----------
    gap_rtol : float
        Two disks touch when their rim gap is within ``gap_rtol`` of the sum of their radii.
    wall_gap_m : float, optional
        A disk touches a wall when the perpendicular distance from its centre to the wall
        line is less than its radius plus this (Part I 3.1.8, step 4; the seed's 0.0001 mm in
        simple shear; :func:`wall_clearance`). Default: ``gap_rtol`` times the disk's diameter.
    keep : set of (int, int), optional
        Contacts that existed before, by disk id: ``(id_a, id_b)`` with ``id_a < id_b``, or
        ``(id, wall code)``; they stay until their gap exceeds ``keep_rtol`` of the sum of the
        radii (3.3.2: split beyond 2 %), or, at a wall, of the disk's diameter.

    Raises
    ------
    OverlapError
        Disks overlapping each other or a wall by more than the tolerance (an InputError).
    """
    x, y, r = packing.x_m, packing.y_m, packing.r_m
    ids = packing.disk_id
    keep = set() if keep is None else keep
    reach_rtol = max(gap_rtol, keep_rtol) if keep else gap_rtol
    centres = np.column_stack([x, y])
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2 * r.max() * (1 + reach_rtol), output_type="ndarray")
    if len(pairs) == 0:
        pairs = np.zeros((0, 2), dtype=np.int64)
    a, b = pairs[:, 0], pairs[:, 1]
    delta = centres[b] - centres[a]
    dist = np.hypot(delta[:, 0], delta[:, 1])
    reach = r[a] + r[b]
    gap = dist - reach
    too_deep = gap < -gap_rtol * reach
    if np.any(too_deep):
        k = int(np.argmin(gap / reach))
        raise OverlapError(
            f"disks {ids[a[k]]} and {ids[b[k]]} overlap by {-gap[k]:.3g} m "
            f"({-gap[k] / reach[k]:.2%} of the sum of their radii, more than the contact tolerance "
            f"{gap_rtol:.2%})", "fix the disks table or raise the contact tolerance"
        )
    touch = np.abs(gap) <= gap_rtol * reach
    if keep:
        kept = np.array([(min(ids[i], ids[j]), max(ids[i], ids[j])) in keep for i, j in zip(a, b)],
                        dtype=bool)
        touch |= kept & (gap <= keep_rtol * reach)
    a, b, delta, dist, gap = a[touch], b[touch], delta[touch], dist[touch], gap[touch]
    normal = delta / dist[:, None]
    # Divide the gap (or overlap) in proportion to the radii.
    point = centres[a] + normal * (r[a] * dist / (r[a] + r[b]))[:, None]

    wall_rows = []
    wall_tol = gap_rtol * 2 * r if wall_gap_m is None else np.full(len(r), float(wall_gap_m))
    for code, _, n in wall_lines(packing):
        # Distance from each centre to the wall line (3.1.8, steps 1-3; wall_clearance).
        distance, foot = wall_clearance(packing, centres, code)
        wall_gap = distance - r
        deep = wall_gap < -gap_rtol * 2 * r
        if np.any(deep):
            k = int(np.argmin(wall_gap / r))
            raise OverlapError(f"disk {ids[k]} crosses the {WALL_NAMES[code]} wall by {-wall_gap[k]:.3g} m",
                               "fix the box or the disks table")
        # A disk pressed into a wall touches it (a larger overlap was refused above).
        near = wall_gap <= wall_tol
        if keep:
            near |= np.array([(int(i), code) in keep for i in ids], dtype=bool) & (wall_gap <= 2 * r * keep_rtol)
        for k in np.flatnonzero(near):
            wall_rows.append((k, code, foot[k], n, wall_gap[k]))
    if wall_rows:
        wa = np.array([w[0] for w in wall_rows], dtype=np.int64)
        wb = np.array([w[1] for w in wall_rows], dtype=np.int64)
        wp = np.array([w[2] for w in wall_rows])
        wn = np.array([w[3] for w in wall_rows])
        wg = np.array([w[4] for w in wall_rows])
    else:
        wa = wb = np.zeros(0, dtype=np.int64)
        wp = wn = np.zeros((0, 2))
        wg = np.zeros(0)
    return Contacts(
        disk=np.concatenate([a, wa]).astype(np.int64),
        other=np.concatenate([b, wb]).astype(np.int64),
        point=np.concatenate([point, wp]),
        normal=np.concatenate([normal, wn]),
        gap_m=np.concatenate([gap, wg]),
    )


def floating_disks(n_disks, contacts):
    """Indices of disks no load path can hold, so the lattice would be singular.

    A disk is floating if, after repeatedly discarding disks with fewer than two
    contacts (a disk hinged at one point turns freely), it is not connected through
    contacts to a supporting wall (bottom, left or right; the platen is free to move
    vertically and supports nothing). This is the situation of Part I Fig. 3.15.
    """
    alive = np.ones(n_disks, dtype=bool)
    disk, other = contacts.disk, contacts.other
    pair = other >= 0
    while True:
        use_pair = pair & alive[disk] & alive[np.where(pair, other, 0)]
        count = np.bincount(disk[use_pair], minlength=n_disks) + np.bincount(other[use_pair], minlength=n_disks)
        count += np.bincount(disk[~pair], minlength=n_disks)
        dropping = alive & (count < 2)
        if not dropping.any():
            break
        alive &= ~dropping
    use_pair = pair & alive[disk] & alive[np.where(pair, other, 0)]
    graph = sparse.coo_matrix(
        (np.ones(int(use_pair.sum())), (disk[use_pair], other[use_pair])), shape=(n_disks, n_disks))
    _, label = csgraph.connected_components(graph, directed=False)
    supported_disks = disk[(~pair) & (other != WALL_CODES["top"])]
    held = np.isin(label, label[supported_disks[alive[supported_disks]]]) & alive
    return np.flatnonzero(~held)


def require_held(packing, contacts, *, advice="remove them (rattlers) or raise the contact tolerance"):
    """Raise :class:`FloatingDisksError` naming the disks no load path holds (with ``advice``:
    what the caller can do about them), if there are any."""
    floating = floating_disks(len(packing), contacts)
    if len(floating):
        ids = packing.disk_id[floating]
        shown = ", ".join(str(i) for i in ids[:20]) + (" ..." if len(ids) > 20 else "")
        raise FloatingDisksError(
            f"packing: {len(ids)} disk(s) are not held by any load path (fewer than two contacts, or "
            f"not connected to the bottom or side walls): {shown}; {advice}",
            ids.tolist(),
        )


def remove_floating(packing, *, gap_rtol=DEFAULT_GAP_RTOL, contacts_of=None):
    """The packing without the disks no load path holds, and their ids.

    Removing a disk can leave a neighbour with too few contacts, so this repeats
    :func:`floating_disks` until none is left. ``contacts_of(packing)`` replaces
    :func:`find_contacts` where the contacts come from elsewhere.
    """
    dropped = []
    while True:
        contacts = find_contacts(packing, gap_rtol=gap_rtol) if contacts_of is None else contacts_of(packing)
        floating = floating_disks(len(packing), contacts)
        if not len(floating):
            return packing, dropped
        dropped.extend(packing.disk_id[floating].tolist())
        keep = np.ones(len(packing), dtype=bool)
        keep[floating] = False
        if not keep.any():
            raise InputError("packing: every disk is floating; no load path reaches the walls")
        packing = packing.subset(keep)


def contacts_from_pairs(packing, pairs):
    """Contacts between the given disk pairs and walls, whatever their gap (e.g. from an image).

    ``pairs`` holds ``(disk id, other)`` with ``other`` a disk id or a wall name (``top``,
    ``bottom``, ``left``, ``right``); the contact point lies on the line of centres
    dividing the gap in the ratio of the radii (at a wall: the foot of the centre). This
    is how a packing detected in a frame keeps the contacts its fringes confirmed
    (Part I 3.5; detected radii leave gaps of a few pixels between touching disks).
    """
    rows = {int(i): k for k, i in enumerate(packing.disk_id)}
    centres = np.column_stack([packing.x_m, packing.y_m])
    seen = set()
    disk, other, point, normal, gap = [], [], [], [], []
    for a, b in pairs:
        a = int(a)
        if a not in rows:
            continue
        i = rows[a]
        if str(b) in WALL_CODES:
            code = WALL_CODES[str(b)]
            key = (i, code)
            if key in seen:
                continue
            seen.add(key)
            distance, foot = wall_clearance(packing, centres[i][None], code)
            disk.append(i)
            other.append(code)
            point.append(foot[0])
            normal.append(WALL_NORMALS[code])
            gap.append(float(distance[0] - packing.r_m[i]))
            continue
        if int(b) not in rows or int(b) == a:
            continue
        j = rows[int(b)]
        i, j = min(i, j), max(i, j)
        if (i, j) in seen:
            continue
        seen.add((i, j))
        d = centres[j] - centres[i]
        dist = float(np.hypot(*d))
        n = d / dist
        disk.append(i)
        other.append(j)
        point.append(centres[i] + n * packing.r_m[i] * dist / (packing.r_m[i] + packing.r_m[j]))
        normal.append(n)
        gap.append(dist - packing.r_m[i] - packing.r_m[j])
    return Contacts(np.asarray(disk, dtype=np.int64), np.asarray(other, dtype=np.int64),
                    np.asarray(point, dtype=float).reshape(-1, 2), np.asarray(normal, dtype=float).reshape(-1, 2),
                    np.asarray(gap, dtype=float))
