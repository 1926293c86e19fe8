"""Force chains as granular physics defines them, from any disks and contacts tables.

Peters, Muthuswamy, Wibowo and Tordesillas, Phys. Rev. E 72, 041307 (2005): a disk is in a
force chain when its major principal stress (compressive) is above the mean over the packing,
and two such disks in contact belong to one chain when each one's major principal direction
points at the other (within 45 degrees of the line between their centres); a chain has at
least three disks. As there, each disk links only to its best-aligned such neighbour on either
end of its major direction, both ways, so a chain is a line of disks, never a branching network.

A disk's stress is its Hill mean stress, ``sum x (x) F / (pi R^2 t)`` over its contacts; the
thickness is common to every disk and leaves both tests unchanged, so it is not needed. The
tables may be measured (pixels) or predicted (metres): only each table's own columns are used.
"""

import numpy as np

#: Largest angle between a chain disk's major principal direction and the line to its chain
#: neighbour (Peters et al. 2005).
CHAIN_ANGLE_DEG = 45.0
#: Fewest disks in a chain (Peters et al. 2005).
CHAIN_MIN_DISKS = 3


def _columns(disks, contacts):
    """``(x, y, r)`` of the disks and ``(x, y)`` of the contacts, in metres if both tables have
    them, else in pixels."""
    unit = "_m" if all(f"{c}_m" in disks for c in "xyr") and all(f"{c}_m" in contacts for c in "xy") else "_px"
    return ([np.asarray(disks[f"{c}{unit}"], dtype=float) for c in "xyr"],
            [np.asarray(contacts[f"{c}{unit}"], dtype=float) for c in "xy"])


def disk_moments(disks, contacts):
    """Each disk's moment of its contact forces, ``sum (x_c - X) (x) F_c`` over its rows: ``moment
    (N, 2, 2)``, and ``counted (N,)``, the disks with contact rows that all carry a force (NaN
    rows leave a disk uncounted; its moment is then that of the rows with one), not cut by the
    image border (a true ``cut_by_border``, where the table has it)."""
    (x, y, r), (cx, cy) = _columns(disks, contacts)
    ids = np.asarray(disks["disk"]).astype(np.int64)
    row_of = {int(d): k for k, d in enumerate(ids)}
    owner = np.array([row_of.get(int(d), -1) for d in np.asarray(contacts["disk"]).astype(np.int64)], dtype=np.int64)
    fx, fy = np.asarray(contacts["fx_N"], dtype=float), np.asarray(contacts["fy_N"], dtype=float)
    n = len(ids)
    mine = owner >= 0
    measured = mine & np.isfinite(fx) & np.isfinite(fy)
    counted = ((np.bincount(owner[mine], minlength=n) > 0)
               & (np.bincount(owner[mine], ~measured[mine], minlength=n) == 0))
    if "cut_by_border" in disks:
        # Cut by the image border: contacts beyond the frame, whose forces are unknown.
        counted &= ~np.asarray(disks["cut_by_border"]).astype(bool)
    o = owner[measured]
    arm = np.column_stack([cx[measured] - x[o], cy[measured] - y[o]])
    force = np.column_stack([fx[measured], fy[measured]])
    moment = np.empty((n, 2, 2))
    for i in range(2):
        for j in range(2):
            moment[:, i, j] = np.bincount(o, arm[:, i] * force[:, j], minlength=n)
    return moment, counted


def major_principal_stresses(disks, contacts):
    """Each disk's major principal (compressive) stress, per unit thickness and over pi, and its
    direction: ``sigma1 (N,)`` (NaN for a disk with no contact row, or a row without a force) and
    ``direction (N, 2)`` (unit vectors, sign arbitrary)."""
    (_, _, r), _ = _columns(disks, contacts)
    moment, counted = disk_moments(disks, contacts)
    # Compression positive: a force pushing into the disk at its rim gives +P R n n.
    compressive = -0.5 * (moment + moment.transpose(0, 2, 1)) / (r * r)[:, None, None]
    values, vectors = np.linalg.eigh(compressive)
    sigma1 = np.where(counted, values[:, 1], np.nan)
    direction = np.where(counted[:, None], vectors[:, :, 1], np.nan)
    return sigma1, direction


def force_chains(disks, contacts, *, max_angle_deg=CHAIN_ANGLE_DEG, min_disks=CHAIN_MIN_DISKS):
    """The force chains of one frame or step.

    Parameters
    ----------
    disks : dict of (N,) arrays
        ``disk`` and ``x_m, y_m, r_m`` (or ``x_px, y_px, r_px``).
    contacts : dict of (M,) arrays
        ``disk, other, fx_N, fy_N`` and ``x_m, y_m`` (or ``x_px, y_px``): the force on ``disk``
        at each contact (walls included; ``other`` a disk id or a wall name).
    max_angle_deg : float
        Largest angle between a disk's major principal direction and the line to a chain neighbour.
    min_disks : int
        Fewest disks in a chain.

    Returns
    -------
    chain : (N,) int64 ndarray
        The chain of each disk: 0 for the largest chain, 1 for the next, ... (ties by their lowest
        disk id); -1 for a disk in none.
    """
    ids = np.asarray(disks["disk"]).astype(np.int64)
    chain = np.full(len(ids), -1, dtype=np.int64)
    if len(ids) == 0:
        return chain
    sigma1, direction = major_principal_stresses(disks, contacts)
    known = np.isfinite(sigma1)
    if not known.any():
        return chain
    strong = known & (sigma1 > np.mean(sigma1[known]))
    (x, y, _), _ = _columns(disks, contacts)
    row_of = {int(d): k for k, d in enumerate(ids)}
    cos_limit = np.cos(np.radians(max_angle_deg))
    parent = np.arange(len(ids))

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    # Each strong disk's best-aligned strong neighbour on either end of its major direction (the
    # sign of d . b tells the ends apart); a link stands where each disk is the other's best on
    # that end: every disk has at most two chain neighbours, and the chains stay lines.
    best = {}
    for d, o in zip(np.asarray(contacts["disk"]).astype(np.int64), np.asarray(contacts["other"]).astype(str)):
        if not o.lstrip("-").isdigit() or int(o) not in row_of or int(d) not in row_of:
            continue
        a, b = row_of[int(d)], row_of[int(o)]
        if a >= b or not (strong[a] and strong[b]):
            continue
        branch = np.array([x[b] - x[a], y[b] - y[a]])
        branch /= np.hypot(*branch)
        along_a, along_b = direction[a] @ branch, direction[b] @ branch
        if abs(along_a) < cos_limit or abs(along_b) < cos_limit:
            continue
        for here, there, along in ((a, b, along_a), (b, a, -along_b)):
            end = (here, along > 0)
            if end not in best or abs(along) > best[end][1]:
                best[end] = (there, abs(along))
    linked = np.zeros(len(ids), dtype=bool)
    for (here, forward), (there, _) in best.items():
        if here < there and any(best.get((there, side), (None,))[0] == here for side in (True, False)):
            parent[root(here)] = root(there)
            linked[here] = linked[there] = True
    groups = {}
    for k in np.flatnonzero(linked):
        groups.setdefault(root(k), []).append(k)
    kept = sorted((g for g in groups.values() if len(g) >= min_disks), key=lambda g: (-len(g), int(ids[g].min())))
    for number, members in enumerate(kept):
        chain[members] = number
    return chain


def chain_overlap(measured_chain, predicted_chain, disk_pairs, measured_ids, predicted_ids):
    """Jaccard overlap of the chain disks of two matched packings: the matched disks in a chain
    in both, over those in a chain in either (NaN where neither has any)."""
    m_in = {int(d) for d, c in zip(measured_ids, measured_chain) if c >= 0}
    p_in = {int(d) for d, c in zip(predicted_ids, predicted_chain) if c >= 0}
    both = either = 0
    for m, p in disk_pairs.items():
        a, b = int(m) in m_in, int(p) in p_in
        both += a and b
        either += a or b
    return both / either if either else float("nan")
