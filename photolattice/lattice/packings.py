"""Disk packings for the lattice type model: the seed's two, a deposited random one, or a table.

A :class:`Packing` is in metres, y up, inside a rectangular box whose walls are
the boundaries of Part I 4.4 (bottom hinged, sides rollers, top the platen).
PHYSICS.md section 5 gives the seed's geometry (Part I Fig. 3.12).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix, identity, vstack
from scipy.sparse.linalg import lsqr
from scipy.spatial import cKDTree

from .._shared.errors import InputError, NumericalError
from .._shared.validation import as_float_array, positive_number

#: The seed's disk diameter (Part I 4.1).
SEED_DIAMETER_M = 2.54e-3


@dataclass(frozen=True)
class Packing:
    """Disks in a box, SI units, y up.

    Attributes
    ----------
    x_m, y_m, r_m : (N,) ndarray
        Centres and radii.
    box : (left, right, bottom, top)
        Wall positions, m, at the bottom of the side walls. The top wall is the load platen.
    name : str
        What the packing is (for titles and summaries).
    disk_id : (N,) ndarray of int
        The id each disk carries in tables (its row in an input ``disks.csv``).
    wall_slope : float
        dx/dy of the side walls, which turn about their bottom ends in simple shear
        (Part I Fig. 3.9): the left wall is the line ``x = left + wall_slope (y - bottom)``
        and the right one ``x = right + wall_slope (y - bottom)``. 0 for an upright box.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    r_m: np.ndarray
    box: tuple
    name: str = "packing"
    disk_id: np.ndarray = field(default=None)
    wall_slope: float = 0.0

    def __post_init__(self):
        x = as_float_array(self.x_m, "x_m", ndim=1)
        y = as_float_array(self.y_m, "y_m", shape=x.shape)
        r = as_float_array(self.r_m, "r_m", shape=x.shape)
        if len(x) == 0:
            raise InputError("packing: has no disks")
        if np.any(r <= 0):
            k = int(np.flatnonzero(r <= 0)[0])
            raise InputError(f"r_m: disk {k} has radius {r[k]!r}; radii must be > 0")
        left, right, bottom, top = (float(v) for v in self.box)
        if not (left < right and bottom < top):
            raise InputError(f"box: expected left < right and bottom < top, got {self.box!r}")
        ids = np.arange(len(x)) if self.disk_id is None else np.asarray(self.disk_id, dtype=np.int64)
        if ids.shape != x.shape or len(np.unique(ids)) != len(ids):
            raise InputError("disk_id: need one distinct id per disk")
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "y_m", y)
        object.__setattr__(self, "r_m", r)
        object.__setattr__(self, "box", (left, right, bottom, top))
        object.__setattr__(self, "disk_id", ids)
        if not np.isfinite(self.wall_slope):
            raise InputError(f"wall_slope: must be finite, got {self.wall_slope!r}")
        object.__setattr__(self, "wall_slope", float(self.wall_slope))

    def __len__(self):
        return len(self.x_m)

    @property
    def width_m(self):
        return self.box[1] - self.box[0]

    @property
    def height_m(self):
        return self.box[3] - self.box[2]

    def void_ratio(self):
        """Void ratio e = (box area - solid area) / solid area (a sheared box keeps its
        width and height, so its area is still width x height)."""
        solid = float(np.sum(np.pi * self.r_m**2))
        return (self.width_m * self.height_m - solid) / solid

    def subset(self, keep):
        """The packing with only the disks where ``keep`` is true (ids kept)."""
        keep = np.asarray(keep, dtype=bool)
        return Packing(self.x_m[keep], self.y_m[keep], self.r_m[keep], self.box, self.name,
                       self.disk_id[keep], self.wall_slope)

    def moved(self, x_m, y_m, *, top=None, wall_slope=None):
        """The same disks at new centres (and optionally a new platen height and wall slope)."""
        left, right, bottom, old_top = self.box
        return Packing(x_m, y_m, self.r_m, (left, right, bottom, old_top if top is None else top),
                       self.name, self.disk_id, self.wall_slope if wall_slope is None else wall_slope)


def loose_packing(*, columns=12, rows=8, diameter_m=SEED_DIAMETER_M):
    """The seed's loosest packing: a square array in a box of exactly ``columns x rows`` diameters.

    Part I Fig. 3.12a (96 disks); void ratio 4/pi - 1 = 0.273.
    """
    d = positive_number(diameter_m, "diameter_m")
    i, j = np.meshgrid(np.arange(columns), np.arange(rows))
    x = (i.ravel() + 0.5) * d
    y = (j.ravel() + 0.5) * d
    return Packing(x, y, np.full(x.shape, d / 2), (0.0, columns * d, 0.0, rows * d),
                   f"loose {columns} x {rows} square packing")


def dense_packing(*, columns=12, rows=9, diameter_m=SEED_DIAMETER_M):
    """The seed's densest packing: hexagonal rows of ``columns`` and ``columns - 1`` disks.

    Part I Fig. 3.12b: 9 rows of 12, 11, 12, ... (104 disks) in a box ``columns``
    diameters wide and ``d (1 + (rows - 1) sqrt(3) / 2)`` high. The long rows
    touch both side walls; the short rows sit in their grooves.
    """
    d = positive_number(diameter_m, "diameter_m")
    xs, ys = [], []
    for row in range(rows):
        n = columns if row % 2 == 0 else columns - 1
        offset = 0.5 * d if row % 2 == 0 else d
        xs.append(offset + d * np.arange(n))
        ys.append(np.full(n, 0.5 * d + row * d * np.sqrt(3) / 2))
    x, y = np.concatenate(xs), np.concatenate(ys)
    height = d * (1 + (rows - 1) * np.sqrt(3) / 2)
    return Packing(x, y, np.full(x.shape, d / 2), (0.0, columns * d, 0.0, height),
                   f"dense {rows}-row hexagonal packing")


def deposited_packing(n_disks, *, width_m=None, radius_m=SEED_DIAMETER_M / 2, size_ratio=1.4,
                      large_fraction=0.5, rng=None):
    """A bidisperse packing built by sequential deposition under gravity.

    Each disk is dropped at a random abscissa, falls until it touches the floor or a
    deposited disk, then rolls (without friction) down over its support until it
    rests on two supports that straddle its centre, on the floor, or against a side
    wall (Visscher and Bolsterli 1972). Every disk therefore touches the structure
    below it at two points or more, so the packing is connected and stable under
    gravity-like vertical load. The top platen rests on the highest disk (only the
    disks within the contact tolerance of it touch it).

    Parameters
    ----------
    n_disks : int
        Number of disks.
    width_m : float, optional
        Box width; default about ``sqrt(n_disks)`` mean diameters.
    radius_m : float
        Radius of the small disks.
    size_ratio : float
        Large over small radius (1.4 is the common bidisperse choice).
    large_fraction : float
        Fraction of large disks.
    rng : None, int or numpy Generator
        Randomness, passed in.
    """
    rng = np.random.default_rng(rng)
    n_disks = int(n_disks)
    if n_disks < 1:
        raise InputError(f"n_disks: must be >= 1, got {n_disks}")
    r_small = positive_number(radius_m, "radius_m")
    r_large = r_small * positive_number(size_ratio, "size_ratio")
    radii = np.where(rng.random(n_disks) < large_fraction, r_large, r_small)
    mean_d = 2 * radii.mean()
    width = float(width_m) if width_m is not None else max(np.sqrt(n_disks), 3.0) * mean_d
    if width < 2 * r_large:
        raise InputError(f"width_m: {width:.4g} m is narrower than one large disk")
    placed = _Deposit(width, 2 * r_large, n_disks)
    for r in radii:
        placed.drop(float(r), rng.uniform(r, width - r))
    x, y, r = placed.arrays()
    centres = np.column_stack([x, y])
    pairs = cKDTree(centres).query_pairs(2 * r_large, output_type="ndarray")
    if len(pairs):
        overlap = r[pairs[:, 0]] + r[pairs[:, 1]] - np.hypot(*(centres[pairs[:, 0]] - centres[pairs[:, 1]]).T)
        if overlap.max() > 1e-9 * r_small:
            raise NumericalError(f"deposition placed overlapping disks (by {overlap.max():.3g} m); "
                                 "report this with the seed used")
    top = float(np.max(y + r))
    return Packing(x, y, r, (0.0, width, 0.0, top),
                   f"deposited bidisperse packing of {n_disks} disks (size ratio {size_ratio:g})")


class _Deposit:
    """Disks deposited so far, binned by abscissa so a drop only looks at its neighbours."""

    def __init__(self, width, bin_width, capacity):
        self.width = width
        self.bin_width = bin_width
        self.bins = [[] for _ in range(int(np.ceil(width / bin_width)) + 1)]
        self.x = np.zeros(capacity)
        self.y = np.zeros(capacity)
        self.r = np.zeros(capacity)
        self.count = 0

    def arrays(self):
        n = self.count
        return self.x[:n].copy(), self.y[:n].copy(), self.r[:n].copy()

    def _near(self, x_lo, x_hi):
        lo = max(int(x_lo // self.bin_width), 0)
        hi = min(int(x_hi // self.bin_width), len(self.bins) - 1)
        idx = [k for b in range(lo, hi + 1) for k in self.bins[b]]
        return np.array(idx, dtype=np.int64)

    def _add(self, x, y, r):
        k = self.count
        self.bins[min(int(x // self.bin_width), len(self.bins) - 1)].append(k)
        self.x[k], self.y[k], self.r[k] = x, y, r
        self.count += 1

    def drop(self, r, x):
        # Disks that a vertical fall at abscissa x could hit (the bin width is the largest
        # diameter, so one bin either side covers every |dx| < r + r_other).
        y = self._fall(r, x, np.inf)
        for _ in range(10_000):
            support = self._support
            if support is None:          # on the floor
                break
            x, y, settled = self._roll(r, x, y, support)
            if settled:
                break
        self._add(x, y, r)

    def _fall(self, r, x, y_from):
        """Lowest reachable centre height falling from ``y_from``; sets the support it lands on."""
        cand = self._near(x - r - self.bin_width, x + r + self.bin_width)
        self._support = None
        best = r
        if len(cand):
            cx = self.x[cand]
            cy = self.y[cand]
            cr = self.r[cand]
            reach = r + cr
            dx = x - cx
            hit = (np.abs(dx) < reach) & (cy < y_from)
            if np.any(hit):
                h = cy[hit] + np.sqrt(reach[hit] ** 2 - dx[hit] ** 2)
                h = np.minimum(h, y_from)
                k = int(np.argmax(h))
                if h[k] > best:
                    best = float(h[k])
                    self._support = int(cand[hit][k])
        return best

    def _roll(self, r, x, y, j):
        """Roll about support ``j`` downhill; returns the new centre and whether it rests."""
        xj, yj, rj = self.x[j], self.y[j], self.r[j]
        dist = r + rj
        side = 1.0 if x >= xj else -1.0
        if x == xj:
            side = 1.0 if (self.count % 2) else -1.0   # balanced on top: tip either way
        a0 = np.arctan2(y - yj, x - xj)                 # current angle on the support circle
        a_end = 0.0 if side > 0 else np.pi              # horizontal: leaves the support
        cand = self._near(xj - dist - self.bin_width, xj + dist + self.bin_width)
        cand = cand[cand != j]
        stops = []                                      # (angle travelled, kind, index)
        travel_max = abs(a_end - a0)
        if len(cand):
            cx = self.x[cand] - xj
            cy = self.y[cand] - yj
            cr = self.r[cand] + r
            d2 = cx**2 + cy**2
            dd = np.sqrt(d2)
            ok = (dd < dist + cr) & (dd > np.abs(dist - cr)) & (dd > 0)
            for cxk, cyk, crk, ddk, k in zip(cx[ok], cy[ok], cr[ok], dd[ok], cand[ok]):
                # Circle-circle intersection: centre positions touching both j and k.
                base = np.arctan2(cyk, cxk)
                half = np.arccos(np.clip((dist**2 + ddk**2 - crk**2) / (2 * dist * ddk), -1, 1))
                for ang in (base + half, base - half):
                    travel = (a0 - ang) * side          # clockwise for side > 0
                    travel = np.mod(travel, 2 * np.pi)
                    if travel > 2 * np.pi - 1e-9:
                        travel = 0.0                    # touching k already
                    if travel <= 1e-9:
                        # Touching k at the start: a stop only if rolling on would move into k.
                        step = a0 - side * 1e-6
                        gap = np.hypot(dist * np.cos(step) - cxk, dist * np.sin(step) - cyk) - crk
                        if gap < 0:
                            stops.append((0.0, "disk", int(k)))
                    elif travel <= travel_max:
                        stops.append((travel, "disk", int(k)))
        # Side walls and floor along the arc x = xj + dist cos(a), y = yj + dist sin(a).
        for wall_x in (r, self.width - r):
            c = (wall_x - xj) / dist
            if abs(c) <= 1:
                for ang in (np.arccos(c), -np.arccos(c)):
                    travel = np.mod((a0 - ang) * side, 2 * np.pi)
                    if 1e-12 < travel <= travel_max:
                        stops.append((travel, "wall", -1))
        s = (r - yj) / dist
        if abs(s) <= 1:
            for ang in (np.arcsin(s), np.pi - np.arcsin(s)):
                travel = np.mod((a0 - ang) * side, 2 * np.pi)
                if 1e-12 < travel <= travel_max:
                    stops.append((travel, "floor", -1))
        if not stops:
            # Rolls off the side of its support, then falls again from there.
            xn, yn = xj + side * dist, yj
            yn = self._fall(r, xn, yn)
            return xn, yn, self._support is None
        travel, kind, k = min(stops)
        ang = a0 - side * travel
        xn, yn = xj + dist * np.cos(ang), yj + dist * np.sin(ang)
        if kind in ("wall", "floor"):
            return xn, yn, True
        if (self.x[k] - xn) * (xj - xn) < 0:            # supports on both sides: rests
            return xn, yn, True
        self._support = k                               # keeps rolling, now over k
        return xn, yn, False


def packing_from_table(table, *, px_per_m=None, disk_diameter_m=None, name="packing from disks table", frame=None):
    """A packing from a disks table (as ``photolattice analyze`` writes, or hand-made).

    Parameters
    ----------
    table : dict of 1-D arrays
        Either ``x_m, y_m, r_m`` (y up), or ``x_px, y_px, r_px`` (image, y down)
        with a scale from ``px_per_m`` or ``disk_diameter_m``. A table with both (as
        ``photolattice analyze`` writes: its metres are the pixels over the scale, in the
        image's axes, y down) is read from its pixels, at the scale its columns imply
        unless one is given. Optional ``disk`` column: the ids to report.
    px_per_m : float, optional
        Pixel scale.
    disk_diameter_m : float, optional
        Physical diameter of the median disk (seed Part II 4.2.1), giving the scale.
    frame : int, optional
        The frame to take from a table of several (an analysis of a sequence writes one
        ``disks.csv`` for all its frames, with a ``frame`` column); needed when there are several.

    Notes
    -----
    The box is the bounding box of the disks: each wall touches the outermost disks.
    """
    table = _one_frame(table, frame)
    ids = np.asarray(table["disk"], dtype=np.int64) if "disk" in table else None
    pixels = all(k in table for k in ("x_px", "y_px", "r_px"))
    metres = all(k in table for k in ("x_m", "y_m", "r_m"))
    if metres and pixels and px_per_m is None and disk_diameter_m is None:
        r_px = as_float_array(table["r_px"], "r_px", ndim=1)
        r_m = as_float_array(table["r_m"], "r_m", ndim=1)
        if len(r_m) and np.all(r_m > 0):
            px_per_m = float(np.median(r_px / r_m))
    if metres and px_per_m is None and disk_diameter_m is None:
        x = as_float_array(table["x_m"], "x_m", ndim=1)
        y = as_float_array(table["y_m"], "y_m", ndim=1)
        r = as_float_array(table["r_m"], "r_m", ndim=1)
    elif pixels:
        x_px = as_float_array(table["x_px"], "x_px", ndim=1)
        y_px = as_float_array(table["y_px"], "y_px", ndim=1)
        r_px = as_float_array(table["r_px"], "r_px", ndim=1)
        if px_per_m is None and disk_diameter_m is None:
            raise InputError(
                "disks table: has pixel columns but no physical scale; pass --px-per-m or "
                "--disk-diameter (or give x_m, y_m, r_m columns)"
            )
        if px_per_m is not None and disk_diameter_m is not None:
            raise InputError("give either px_per_m or disk_diameter_m, not both")
        if px_per_m is None:
            px_per_m = 2 * float(np.median(r_px)) / positive_number(disk_diameter_m, "disk_diameter_m")
        scale = positive_number(px_per_m, "px_per_m")
        x, y, r = x_px / scale, -y_px / scale, r_px / scale
        y = y - np.min(y - r)
    else:
        raise InputError(
            "disks table: needs columns x_m, y_m, r_m or x_px, y_px, r_px; got "
            + ", ".join(sorted(table))
        )
    if len(x) == 0:
        raise InputError("disks table: has no rows")
    box = (float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)), float(np.max(y + r)))
    return Packing(x, y, r, box, name, ids)


def _one_frame(table, frame):
    """The rows of one frame of a disks table (all of it when it has no ``frame`` column)."""
    if "frame" not in table:
        if frame is not None:
            raise InputError(f"frame {frame}: the disks table has no frame column")
        return table
    frames = np.asarray(table["frame"])
    present = sorted(set(frames.tolist()))
    if frame is None:
        if len(present) > 1:
            shown = ", ".join(str(f) for f in present[:10]) + (", ..." if len(present) > 10 else "")
            raise InputError(f"the disks table holds {len(present)} frames ({shown}); choose one (--frame N)")
        return table
    rows = frames.astype(str) == str(frame)
    if not np.any(rows):
        raise InputError(f"frame {frame}: not in the disks table (it has {', '.join(str(f) for f in present[:10])})")
    return {k: np.asarray(v)[rows] for k, v in table.items()}


def close_touching_gaps(packing, pairs):
    """The packing with each radius changed so that the given disk pairs touch.

    A packing detected in a frame has its radii at the detected rims, which on real frames
    lie inside the physical ones (dark rims): touching disks show gaps of a few pixels
    (4.1-4.6 +- 0.6 px at r = 50-74 px on PeGS Step09), where the lattice needs contacts
    (Part I 3.5). ``pairs`` holds ``(disk id, other)`` (an analysis's contacts; walls and
    unknown ids are passed over). Each disk's change d_i solves, in least squares,
    ``d_i + d_j = gap_ij`` over the pairs, pulled weakly (weight 0.1) towards half the pairs'
    median gap, which is also what a disk in no pair gets. The box stays the bounding box.
    """
    rows = {int(i): k for k, i in enumerate(packing.disk_id)}
    seen, ij = set(), []
    for a, b in pairs:
        try:
            i, j = rows.get(int(a)), rows.get(int(b))
        except (TypeError, ValueError):
            continue            # a wall
        if i is None or j is None or i == j or (min(i, j), max(i, j)) in seen:
            continue
        seen.add((min(i, j), max(i, j)))
        ij.append((i, j))
    if not ij:
        return packing
    ij = np.asarray(ij)
    x, y, r = packing.x_m, packing.y_m, packing.r_m
    gap = np.hypot(x[ij[:, 1]] - x[ij[:, 0]], y[ij[:, 1]] - y[ij[:, 0]]) - r[ij[:, 0]] - r[ij[:, 1]]
    n, m = len(packing), len(ij)
    pair_rows = coo_matrix((np.ones(2 * m), (np.repeat(np.arange(m), 2), ij.ravel())), shape=(m, n))
    prior = 0.5 * float(np.median(gap))
    weight = 0.1
    system = vstack([pair_rows, weight * identity(n)]).tocsr()
    rhs = np.concatenate([gap, np.full(n, weight * prior)])
    change = lsqr(system, rhs, atol=1e-14, btol=1e-14, iter_lim=100 * n)[0]
    radius = r + change
    if np.any(radius <= 0):
        raise InputError("the touching pairs' gaps ask for a radius <= 0; check the contacts table")
    box = (float(np.min(x - radius)), float(np.max(x + radius)), float(np.min(y - radius)), float(np.max(y + radius)))
    return Packing(x, y, radius, box, packing.name, packing.disk_id, packing.wall_slope)
