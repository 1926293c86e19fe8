"""Contacts between detected disks: geometry first, then photoelastic evidence (seed Part II 4.2).

Two disks touch when the gap between their rims is within ``gap_px`` (either sign:
detection scatters radii by a fraction of a pixel), or a little more when both rims show
strong fringes at the contact (a radius misread must not hide a loaded contact). A
contact so loaded that its fringes are finer than the blur shows as a flat grey patch:
its shift from the rim's level marks it loaded too. A candidate is
*loaded* when the fringe pattern inside the rim at the contact is busier
than the disk's rim elsewhere: the mean squared intensity gradient in a small
patch at the contact, just inside the rim or deeper (where a strong contact's crowded
fringes open out), on either side, exceeds ``evidence_ratio`` times the median
of the same measure at rim points away from every contact, at the same depth. Touching but unloaded
neighbours are kept (with zero force); disks that do not touch never make a contact.
"""

import logging

import numpy as np
from scipy.spatial import cKDTree

from .._shared.errors import InputError
from .preprocess import gaussian_smooth

log = logging.getLogger(__name__)


#: Patch radius and depth below the rim, as fractions of the disk radius.
PATCH_RADIUS = 0.08
PATCH_DEPTH = 0.12
#: A second, deeper probe, for contacts whose energy grows inwards. Near a strongly loaded
#: contact on a small disk the fringes crowd closer than the blur (the Flamant order grows as
#: 1 / distance) and the shallow patch sees a flat grey, while the rim elsewhere, reached by
#: the disk's own fringe lobes, is busy: a 22 N contact of a 2.54 mm PSM-1 disk seen at 70 px a
#: radius showed 0.26 of the baseline at PATCH_DEPTH and was taken as unloaded (zero force, and
#: the fit, started from zero, settled at half the force). At DEEP_PATCH_DEPTH its fringes are
#: a few pixels apart: 4.2 x.
DEEP_PATCH_DEPTH = 0.3
#: How many times the shallow patch's energy the deep one's must be for the deep probe to
#: count: 12 at those crowded contacts, 1.1-2.8 where a weak contact's disk is fringed deeper
#: by its other contacts (PeGS Step09-0002), which the shallow probe judges as before.
CROWDED_FACTOR = 5.0
#: Shift of the mean level from the unloaded rim's, as a fraction of the frame's contrast,
#: that marks a contact whose fringes are too fine to resolve.
LEVEL_SHIFT = 0.25


def _gradient_energy(image, sigma):
    smooth = gaussian_smooth(image, sigma)
    gy, gx = np.gradient(smooth)
    gx *= gx                        # gx^2 + gy^2 in place: two frame-sized temporaries fewer
    gy *= gy
    gx += gy
    return gx


def _probe_evidence(energy, image, centres, r, disk_idx, nrm, point, depth, patch, floor):
    """Per contact row: the gradient energy in a patch ``depth`` r inside the rim at the
    contact over its disk's median at that depth on the rim elsewhere (36 points at least
    0.6 rad from each of its contacts), the energy itself, and ``(the image's mean there, per
    disk its median elsewhere)``."""
    n = len(r)
    probe = point - nrm * (depth * r[disk_idx])[:, None]
    at_contact = _patch_mean(energy, probe[:, 0], probe[:, 1], patch)
    level_at_contact = _patch_mean(image, probe[:, 0], probe[:, 1], patch)
    angles = np.arange(36) * np.pi / 18
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    baseline = np.zeros(n)
    level_baseline = np.zeros(n)
    for k in range(n):
        mine = nrm[disk_idx == k]
        away = ring if len(mine) == 0 else ring[np.min(np.arccos(np.clip(ring @ mine.T, -1, 1)), axis=1) > 0.6]
        if len(away) == 0:
            away = ring
        pts = centres[k] + (1 - depth) * r[k] * away
        baseline[k] = np.median(_patch_mean(energy, pts[:, 0], pts[:, 1], patch))
        level_baseline[k] = np.median(_patch_mean(image, pts[:, 0], pts[:, 1], patch))
    return at_contact / np.maximum(baseline[disk_idx], floor), at_contact, (level_at_contact, level_baseline)


def _patch_mean(energy, x, y, radius):
    """Mean of ``energy`` in discs of ``radius`` px around (x, y) (vectorised over points)."""
    offsets = np.arange(-np.ceil(radius), np.ceil(radius) + 1)
    ox, oy = np.meshgrid(offsets, offsets)
    keep = ox**2 + oy**2 <= radius**2
    ox, oy = ox[keep], oy[keep]
    px = np.clip(np.rint(x[:, None] + ox[None]), 0, energy.shape[1] - 1).astype(int)
    py = np.clip(np.rint(y[:, None] + oy[None]), 0, energy.shape[0] - 1).astype(int)
    return energy[py, px].mean(axis=1)


#: Apparent overlaps up to this fraction of the smaller radius are touching pairs.
OVERLAP_FRACTION = 0.03
#: The automatic gap tolerance follows a systematic rim offset (see rim_offset) only while
#: the offset and its scatter stay below these fractions of the median radius; beyond, the
#: disks do not touch as a packing (a dilute frame) and the default tolerance stands.
RIM_OFFSET_LIMIT = 0.1
RIM_SCATTER_LIMIT = 0.02
#: Where touching disks' detected rims overlap (a negative offset: an oblique view, whose disks'
#: side walls widen each detected circle, as on the large PeGS2 frame: -7.9 +- 4.8 px at
#: r = 124 px), overlaps up to that offset plus three times its scatter touch, while the scatter
#: stays below this fraction of the median radius. Disks cannot interpenetrate, so an apparent
#: overlap is a misread rim, never a dilute frame: the scatter may be wider than for a gap.
OVERLAP_SCATTER_LIMIT = 0.05


def rim_offset(x, y, r):
    """The packing's systematic rim-to-rim gap and its scatter, px: the median over disks of
    each disk's smallest gap to a neighbour, and 1.4826 x the median absolute deviation.

    Every disk of a jammed packing touches a neighbour, so its smallest gap would be 0 if the
    detected rims were the physical ones. On real frames they are not: on PeGS2 Step09 the
    detected edge lies inside the physical rim and touching disks show gaps of 3.3-7 px
    (offset 4.1-4.6 px, scatter ~0.6 px), on clean synthetic frames ~-0.35 px.
    """
    if len(x) < 3:
        return 0.0, 0.0
    centres = np.column_stack([x, y])
    dist, idx = cKDTree(centres).query(centres, k=min(len(x), 7))
    gaps = dist[:, 1:] - r[:, None] - r[idx[:, 1:]]
    smallest = gaps.min(axis=1)
    offset = float(np.median(smallest))
    return offset, float(1.4826 * np.median(np.abs(smallest - offset)))


def _complete_lonely_disks(keep, disk_idx, pair_rows, row_gap, n, gap_limit):
    """``keep`` with one more contact for each disk left with fewer than two.

    A disk with one contact (or none) cannot balance its load, and a rattler carries none
    (its fit then finds no forces). Where the view spreads the readings of touching pairs
    (detected rims that overlap where disks touch, by a scatter of several pixels: an
    oblique view), a touching pair can read as a gap of a few pixels. Such a disk takes the
    candidate neighbour with the smallest gap within ``gap_limit``, the touching pairs' own
    largest reading; disks in index order, each pair's two rows together (``pair_rows``:
    pair -> its row indices; ``row_gap``: each row's rim gap, px).
    """
    keep = keep.copy()
    count = np.bincount(disk_idx[keep], minlength=n)
    for k in np.flatnonzero(count < 2):
        if count[k] >= 2:     # completed already as an earlier disk's neighbour
            continue
        nearest = None
        for pair, members in pair_rows.items():
            gap = row_gap[members[0]]
            if k in pair and not keep[members[0]] and gap <= gap_limit:
                if nearest is None or gap < row_gap[nearest[1][0]]:
                    nearest = (pair, members)
        if nearest is not None:
            keep[nearest[1]] = True
            count[list(nearest[0])] += 1
    return keep


#: The largest turn of the packing's box that :func:`box_tilt` looks for, degrees: a camera a
#: little askew of the box (PeGS2 Step09: -0.33 to -0.41 deg), not a packing on a slope.
BOX_MAX_TILT_DEG = 3.0
#: The step of its search, degrees (a 0.01 deg turn moves a rim 0.1 px over 600 px).
BOX_TILT_STEP_DEG = 0.01
#: The outermost disks on each side that the tilt brings onto their wall, and the gap (as a
#: fraction of the median radius) up to which a disk's gap counts: a disk farther in is not
#: against that wall, and must not pull the tilt towards itself.
BOX_TILT_DISKS = 3
BOX_TILT_GAP_CAP = 0.1
#: Fewer disks than this fix no turn: two disks side by side would line up at whatever angle
#: their rims' scatter puts between them.
BOX_TILT_MIN_DISKS = 4 * BOX_TILT_DISKS


def _box_axes(x, y, centre, tilt_rad):
    """Centres in the axes of a box turned by ``tilt_rad`` about ``centre``: the image's
    coordinates turned back by the tilt, about the same point."""
    c, s = np.cos(tilt_rad), np.sin(tilt_rad)
    dx, dy = x - centre[0], y - centre[1]
    return centre[0] + c * dx + s * dy, centre[1] - s * dx + c * dy


def box_tilt(disks):
    """The turn of the box that holds the packing, degrees (from the image's x axis towards its
    y axis: on screen, with y down, clockwise), from the detected disks alone.

    Every disk against a wall touches it, so in the box's own axes the outermost disks on each
    side line up: the tilt is the one, within BOX_MAX_TILT_DEG, that brings the BOX_TILT_DISKS
    outermost disks of every side closest to the line through the outermost rim (the sum of
    their gaps, each capped at BOX_TILT_GAP_CAP x the median radius). On PeGS2 Step09 it
    brings the three outermost disks of each side within 2 px of their wall, where the
    image's own axes leave them up to 5 px off (and a loaded floor contact out). Of equal
    fits, the smallest turn; fewer than BOX_TILT_MIN_DISKS disks give 0.
    """
    x, y, r = (np.asarray(disks[k], dtype=np.float64) for k in ("x_px", "y_px", "r_px"))
    if len(x) < BOX_TILT_MIN_DISKS:
        return 0.0
    steps = np.arange(1, int(round(BOX_MAX_TILT_DEG / BOX_TILT_STEP_DEG)) + 1) * BOX_TILT_STEP_DEG
    # 0, +d, -d, +2d, ...: argmin's first minimum is then the smallest turn.
    angles = np.concatenate([[0.0], np.column_stack([steps, -steps]).ravel()])
    u, v = _box_axes(x[None], y[None], (float(np.mean(x)), float(np.mean(y))), np.radians(angles)[:, None])
    cap = BOX_TILT_GAP_CAP * float(np.median(r))
    k = BOX_TILT_DISKS
    cost = np.zeros(len(angles))
    for outward in (u - r, -(u + r), v - r, -(v + r)):      # left, right, top, bottom
        gap = np.minimum(outward - outward.min(axis=1, keepdims=True), cap)
        cost += np.sum(np.partition(gap, k - 1, axis=1)[:, :k], axis=1)
    return round(float(angles[int(np.argmin(cost))]), 6)     # the grid's own digits: -0.35, not -0.35000000000000003


def packing_box(disks, tilt_deg=0.0):
    """Walls along the detected disks' bounding box: ``(left, right, top, bottom)``, px.

    For a packing in a box, the outermost disk on each side touches that wall, so the box
    through their rims stands in for walls the image does not show (``box_px="auto"`` of
    :func:`.pipeline.analyze_frame`). Detected rims lie a little inside the physical ones on
    real frames; :func:`find_contacts` allows for that in its wall tolerance. With
    ``tilt_deg`` (:func:`box_tilt`) the box is the bounding box in axes turned by it: the
    rectangle ``(left, right, top, bottom)`` turned by ``tilt_deg`` about its own centre
    (:func:`find_contacts`'s ``box_tilt_deg``).
    """
    x, y, r = (np.asarray(disks[k], dtype=np.float64) for k in ("x_px", "y_px", "r_px"))
    if len(x) == 0:
        raise InputError("box_px='auto': no disks to put walls around")
    if tilt_deg == 0:
        return float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)), float(np.max(y + r))
    tilt = np.radians(float(tilt_deg))
    g = (float(np.mean(x)), float(np.mean(y)))
    u, v = _box_axes(x, y, g, tilt)
    half_w, half_h = 0.5 * (np.max(u + r) - np.min(u - r)), 0.5 * (np.max(v + r) - np.min(v - r))
    # The box's centre, found in the turned axes about g, back in the image's.
    mid_u, mid_v = 0.5 * (np.max(u + r) + np.min(u - r)), 0.5 * (np.max(v + r) + np.min(v - r))
    mx, my = (float(v) for v in _box_axes(mid_u, mid_v, g, -tilt))
    return mx - half_w, mx + half_w, my - half_h, my + half_h


def box_corners(box_px, tilt_deg=0.0):
    """The four corners of a box ``(left, right, top, bottom)`` turned by ``tilt_deg`` about its
    centre, px: top-left, top-right, bottom-right, bottom-left (to draw it)."""
    left, right, top, bottom = (float(v) for v in box_px)
    centre = (0.5 * (left + right), 0.5 * (top + bottom))
    u = np.array([left, right, right, left])
    v = np.array([top, top, bottom, bottom])
    cx, cy = _box_axes(u, v, centre, -np.radians(float(tilt_deg)))
    return np.column_stack([cx, cy])


def wall_segments(walls_px):
    """Straight walls as a (k, 4) array of segments ``x1, y1, x2, y2``, px, checked.

    Each is named ``wall1``, ``wall2``, ... in the order given (the contacts' ``other``).
    """
    if walls_px is None:
        return np.zeros((0, 4))
    try:
        walls = np.asarray(walls_px, dtype=np.float64).reshape(-1, 4)
    except (TypeError, ValueError):
        raise InputError(f"walls_px: expected segments (x1, y1, x2, y2) in px, got {walls_px!r}") from None
    if not np.all(np.isfinite(walls)):
        raise InputError("walls_px: every wall end must be a finite position, px")
    short = np.hypot(walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1]) < 1.0
    if np.any(short):
        k = int(np.flatnonzero(short)[0])
        raise InputError(f"walls_px: wall{k + 1} ({', '.join(f'{v:g}' for v in walls[k])}) is shorter than a pixel; "
                         "give its two ends, x1 y1 x2 y2")
    return walls


def _touches_wall(clearance, r, tolerance, overlap_tolerance):
    """Whether a rim ``clearance`` px from a wall (negative: overlapping it) touches it: a gap up
    to ``tolerance``, an overlap up to ``overlap_tolerance``, either at least 1 % of ``r``."""
    floor = 0.01 * r
    return (clearance <= np.maximum(tolerance, floor)) & (clearance >= -np.maximum(overlap_tolerance, floor))


def _segment_contacts(x, y, r, walls, tolerance, overlap_tolerance):
    """(disk index, wall name, outward normal) of every disk that touches a wall segment
    (:func:`_touches_wall`).

    The contact is at the segment's point nearest the centre, so a disk beyond a segment's
    end touches its corner (an obstacle's edge), along the line from its centre to that corner.
    """
    rows = []
    centres = np.column_stack([x, y])
    for w, (x1, y1, x2, y2) in enumerate(walls):
        start, along = np.array([x1, y1]), np.array([x2 - x1, y2 - y1])
        t = np.clip((centres - start) @ along / (along @ along), 0.0, 1.0)
        nearest = start + t[:, None] * along
        reach = nearest - centres
        dist = np.hypot(reach[:, 0], reach[:, 1])
        touching = _touches_wall(dist - r, r, tolerance, overlap_tolerance) & (dist > 0)
        for k in np.flatnonzero(touching):
            rows.append((int(k), f"wall{w + 1}", reach[k] / dist[k]))
    return rows


def find_contacts(disks, image, *, gap_px=None, box_px=None, box_tilt_deg=0.0, walls_px=None, evidence_ratio=3.0):
    """Contacts of detected disks, with a flag for photoelastic evidence of load.

    Parameters
    ----------
    disks : dict of arrays
        ``disk, x_px, y_px, r_px`` (as :func:`detect_disks` returns).
    image : (M, N) float ndarray
        The fringe channel, [0, 1].
    gap_px : float, optional
        Largest rim-to-rim gap (or overlap) counted as touching; default
        ``max(0.5, 0.002 * (r_i + r_j))`` px, twice that for an overlap (detection scatters
        radii by ~0.2 px on clean frames), or, where the packing shows a systematic rim
        offset (:func:`rim_offset`: detected rims inside the physical ones, as on real
        frames), that offset plus three times its scatter (at least the default); where the
        touching disks' detected rims overlap instead (an oblique view), overlaps up to that
        overlap plus three times its scatter, and a disk left with fewer than two contacts
        takes its nearest candidate neighbour whose gap is within that spread on the other
        side (:func:`_complete_lonely_disks`). Pairs up to three times farther apart count only
        when both sides show strong fringes.
    box_px : (left, right, top, bottom), optional
        Wall positions in image coordinates; disks within ``gap_px`` of a wall touch it.
    box_tilt_deg : float
        The box turned by this angle about its centre (from the image's x axis towards its y
        axis, degrees; :func:`box_tilt`): a camera askew of the box.
    walls_px : sequence of (x1, y1, x2, y2), optional
        Straight walls at any angle (an inclined plane, a hopper, an obstacle's faces), each
        a segment between two points, px; named ``wall1``, ``wall2``, ... (:func:`wall_segments`).
        A disk touches a wall when its rim is within the wall tolerance of the segment.
    evidence_ratio : float
        Patch energy over the rim baseline above which a contact counts as loaded.

    Returns
    -------
    dict of arrays
        One row per contact per disk side: ``disk, other`` (disk id or wall name),
        ``x_px, y_px`` (contact point on this disk's rim), ``nx, ny`` (outward
        normal of this disk), ``evidence`` (patch energy over baseline, the larger
        of the two sides for a disk pair) and ``loaded`` (bool).
    """
    ids = np.asarray(disks["disk"])
    x = np.asarray(disks["x_px"], dtype=np.float64)
    y = np.asarray(disks["y_px"], dtype=np.float64)
    r = np.asarray(disks["r_px"], dtype=np.float64)
    n = len(x)
    empty = {k: np.array([]) for k in ("disk", "other", "x_px", "y_px", "nx", "ny", "evidence", "loaded")}
    if n == 0:
        return empty
    centres = np.column_stack([x, y])
    pairs = cKDTree(centres).query_pairs(2 * r.max() + (gap_px or 0.06 * r.max()) + 2, output_type="ndarray")
    if len(pairs) == 0:
        pairs = np.zeros((0, 2), dtype=np.int64)
    a, b = pairs[:, 0], pairs[:, 1]
    delta = centres[b] - centres[a]
    dist = np.hypot(delta[:, 0], delta[:, 1])
    systematic_tolerance = overlap_tolerance = 0.0
    # Where detected rims overlap wherever disks touch, the largest gap a touching pair still
    # reads (its offset plus three times its scatter), for disks left with fewer than two
    # contacts (_complete_lonely_disks); None elsewhere.
    touching_gap_limit = None
    if gap_px is None:
        default = np.maximum(0.5, 0.002 * (r[a] + r[b]))
        offset, scatter = rim_offset(x, y, r)
        median_r = float(np.median(r))
        if 0 < offset <= RIM_OFFSET_LIMIT * median_r and scatter <= RIM_SCATTER_LIMIT * median_r:
            systematic_tolerance = offset + max(3 * scatter, 0.5, 0.004 * median_r)
            log.info("contacts: rims %.2f +- %.2f px apart where disks touch; gap tolerance %.2f px",
                     offset, scatter, systematic_tolerance)
        elif -RIM_OFFSET_LIMIT * median_r <= offset < 0 and scatter <= OVERLAP_SCATTER_LIMIT * median_r:
            overlap_tolerance = -offset + max(3 * scatter, 0.5, 0.004 * median_r)
            touching_gap_limit = offset + 3 * scatter
            log.info("contacts: rims overlap by %.2f +- %.2f px where disks touch; overlap tolerance %.2f px",
                     -offset, scatter, overlap_tolerance)
        tolerance = np.maximum(default, systematic_tolerance)
    else:
        tolerance = np.full(len(a), float(gap_px))
    gap = dist - r[a] - r[b]
    # An apparent overlap can only be a touching pair (disks do not interpenetrate), so
    # overlaps are given twice the tolerance gaps get; the blur of a strongly loaded contact
    # can wash out the fringes the evidence test looks for, so geometry must carry it.
    # A radius read half a pixel large on both disks of a low-fringe pair (dark rims, blur)
    # shows as about 1 px of overlap, so an overlap counts up to OVERLAP_FRACTION of the
    # smaller radius as well; and where detected rims overlap wherever disks touch
    # (OVERLAP_SCATTER_LIMIT), as deep as the packing's own touch (gaps keep their tolerance).
    overlap_limit = np.maximum.reduce([2 * tolerance, OVERLAP_FRACTION * np.minimum(r[a], r[b]),
                                       np.full(len(a), overlap_tolerance)])
    tolerance = np.where(gap < 0, overlap_limit, tolerance)
    # Pairs a little farther apart stay candidates: a radius misread by a few pixels must not
    # hide a loaded contact, which its fringes on both sides then confirm (below).
    near = np.abs(gap) <= np.maximum(3 * tolerance, 4.0)
    a, b, delta, dist, gap, tolerance = a[near], b[near], delta[near], dist[near], gap[near], tolerance[near]
    normal = delta / dist[:, None]

    rows = []   # (disk index, other index or wall name, normal)
    geometric = []
    for i, j, nrm, g, tol in zip(a, b, normal, gap, tolerance):
        rows.append((i, int(j), nrm))
        rows.append((int(j), int(i), -nrm))
        geometric.extend([abs(g) <= tol] * 2)
    # The disk pairs' rows come first, two per pair: row 2 p and 2 p + 1 have pair p's gap.
    row_gap = np.repeat(gap, 2)
    # A disk and a wall: one rim, so half a pair's systematic offset (or overlap).
    wall_tolerance = max(2.0, 0.5 * systematic_tolerance) if gap_px is None else float(gap_px)
    wall_overlap = max(wall_tolerance, 0.5 * overlap_tolerance)
    for k, name, nrm in _segment_contacts(x, y, r, wall_segments(walls_px), wall_tolerance, wall_overlap):
        rows.append((k, name, nrm))
        geometric.append(True)
    if box_px is not None:
        left, right, top, bottom = (float(v) for v in box_px)
        tilt = np.radians(float(box_tilt_deg))
        # Gaps in the box's own axes; the outward normals turned back into the image's.
        xb, yb = _box_axes(x, y, (0.5 * (left + right), 0.5 * (top + bottom)), tilt) if tilt else (x, y)
        c, s = np.cos(tilt), np.sin(tilt)
        for k in range(n):
            for name, gap, (nx, ny) in (("left", xb[k] - r[k] - left, (-1.0, 0.0)),
                                        ("right", right - xb[k] - r[k], (1.0, 0.0)),
                                        ("top", yb[k] - r[k] - top, (0.0, -1.0)),
                                        ("bottom", bottom - yb[k] - r[k], (0.0, 1.0))):
                if _touches_wall(gap, r[k], wall_tolerance, wall_overlap):
                    rows.append((k, name, np.array([c * nx - s * ny, s * nx + c * ny])))
                    geometric.append(True)
    if not rows:
        return empty
    disk_idx = np.array([row[0] for row in rows])
    nrm = np.array([row[2] for row in rows])
    point = centres[disk_idx] + r[disk_idx, None] * nrm

    # Evidence: gradient energy just inside the rim at the contact against the same depth of the
    # rim elsewhere. A point load's fringes thin out away from it, so its energy falls inwards;
    # where it is many times higher deeper in (CROWDED_FACTOR), the fringes nearest the contact
    # are too fine to resolve, and the deeper probe (DEEP_PATCH_DEPTH, against the rim
    # elsewhere at its depth) speaks for it.
    energy = _gradient_energy(image, max(1.0, 0.01 * float(np.median(r))))
    patch = max(2.0, PATCH_RADIUS * float(np.median(r)))
    floor = 1e-12 + 1e-6 * float(np.max(energy))
    evidence, shallow, (level_at_contact, level_baseline) = _probe_evidence(
        energy, image, centres, r, disk_idx, nrm, point, PATCH_DEPTH, patch, floor)
    deep_evidence, deep, _ = _probe_evidence(energy, image, centres, r, disk_idx, nrm, point, DEEP_PATCH_DEPTH,
                                             patch, floor)
    crowded = deep > CROWDED_FACTOR * shallow
    evidence = np.where(crowded, np.maximum(evidence, deep_evidence), evidence)
    # Fringes finer than the optical blur wash out into a flat grey: no gradient left, but
    # the level is far from that of the unloaded rim. Such a contact counts as loaded too.
    low, high = np.percentile(image, [1, 99])     # one partition of the frame for both
    contrast = float(high - low) + 1e-12
    washed = np.abs(level_at_contact - level_baseline[disk_idx]) > LEVEL_SHIFT * contrast
    # A disk pair is one contact: both sides share the larger evidence; a pair beyond the gap
    # tolerance is kept only when both sides show strong fringes (twice the loaded threshold).
    geometric = np.array(geometric)
    keep = geometric.copy()
    key = {}
    for row_index, (i, j, _) in enumerate(rows):
        if not isinstance(j, str):
            key.setdefault((min(i, j), max(i, j)), []).append(row_index)
    for members in key.values():
        if not geometric[members[0]] and np.min(evidence[members]) > 2 * evidence_ratio:
            keep[members] = True
        evidence[members] = np.max(evidence[members])
        washed[members] = np.any(washed[members])
    if touching_gap_limit is not None and touching_gap_limit > 0:
        keep = _complete_lonely_disks(keep, disk_idx, key, row_gap, n, touching_gap_limit)
    other = np.array([row[1] if isinstance(row[1], str) else ids[row[1]] for row in rows], dtype=object)
    return {
        "disk": ids[disk_idx][keep],
        "other": other[keep],
        "x_px": point[keep, 0],
        "y_px": point[keep, 1],
        "nx": nrm[keep, 0],
        "ny": nrm[keep, 1],
        "evidence": evidence[keep],
        "loaded": (evidence[keep] > evidence_ratio) | washed[keep],
    }

