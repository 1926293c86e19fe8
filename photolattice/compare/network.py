"""The contact network of a packing, from any disks and contacts tables: how many contacts carry
force, which disks are rattlers, and how the contacts and the stress are oriented.

What granular physics reads off a photoelastic frame beside its forces (Majmudar and Behringer,
Nature 435, 1079 (2005); Majmudar et al., PRL 98, 058001 (2007)), and what the lattice type
model predicts for the same packing:

- the coordination number ``Z = (2 C + W) / N``: C force-bearing disk-disk contacts, W
  force-bearing wall contacts, N disks; and the same over the backbone, once the rattlers (disks
  with fewer than :data:`BACKBONE_CONTACTS` force-bearing contacts, removed again until none is
  left) are taken out;
- the fabric tensor ``R = <n (x) n>`` over the force-bearing disk-disk contacts, n the unit
  vector between the two centres (trace 1). Its anisotropy ``a = 2 (R1 - R2)`` is Rothenburg and
  Bathurst's (Geotechnique 39, 601 (1989)): a distribution of contact directions
  ``(1 + a cos 2 (theta - theta_a)) / (2 pi)`` gives exactly that a, and theta_a is R1's direction;
- the force-weighted fabric ``F = sum f_n n (x) n`` (f_n each contact's normal force) and its
  anisotropy ``2 (F1 - F2) / (F1 + F2)``, about a + a_n of Rothenburg and Bathurst;
- the stress over the disks' own area: ``sum of the disks' Hill moments / sum of their areas``
  (seed Part I eq. 4.7 for each disk), compression positive, per unit thickness (N/m: the
  two-dimensional stress), its pressure ``(s1 + s2) / 2``, shear stress ``(s1 - s2) / 2``, their
  ratio and the major compressive direction. With equal disks and normal forces only, the
  ratio is half the force-weighted fabric's anisotropy exactly (the stress-force-fabric relation).

A contact bears force when its force is at least :data:`FORCE_FLOOR` of the frame's mean contact
force: the threshold below which the full-field fit's targets count a contact as unloaded. A disk
cut by the image border (a ``cut_by_border`` column, as an analysis gives it) has contacts beyond
the frame: its neighbours' contacts with it count, but it is not counted in the coordination
numbers or the stress, nor ever taken for a rattler.
Angles are in degrees in [0, 180), from the table's x axis towards its y axis (image tables: y
down, so clockwise on screen; lattice tables: y up). Only each table's own columns are used, in
metres where both tables have them, else in pixels; the stresses are in N/m where the disks
table gives both ``r_px`` and ``r_m`` (an analysis's) or both tables are in metres, else NaN.
"""

import numpy as np

from .chains import _columns, disk_moments

#: A contact bears force when its force is at least this fraction of the frame's mean contact force.
FORCE_FLOOR = 0.05
#: Fewest force-bearing contacts (walls included) of a disk on the backbone; fewer: a rattler.
BACKBONE_CONTACTS = 2

#: The columns of :func:`network_table`, after the grouping column.
NETWORK_COLUMNS = ("disks", "border_disks", "rattlers", "contacts", "wall_contacts", "coordination",
                   "backbone_coordination", "geometric_coordination", "fabric_anisotropy", "fabric_angle_deg",
                   "force_anisotropy", "force_angle_deg", "pressure_N_per_m", "shear_stress_N_per_m", "stress_ratio",
                   "stress_angle_deg")


def _major(tensor):
    """Anisotropy ``(t1 - t2) / (t1 + t2)`` and the angle of t1's direction, degrees in [0, 180)."""
    values, vectors = np.linalg.eigh(tensor)
    total = values[1] + values[0]
    ratio = (values[1] - values[0]) / total if total > 0 else float("nan")
    angle = float(np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1])))
    return float(ratio), angle % 180.0


def closed_contacts(contacts):
    """The rows of closed contacts: a lattice's debonded ones (seed Part I 3.3.2) carry only what
    their weak bars do, so they are not contacts any more; tables without a ``state`` column (an
    analysis's) are returned whole."""
    if "state" not in contacts:
        return contacts
    closed = np.asarray(contacts["state"]).astype(str) != "debonded"
    return {k: np.asarray(v)[closed] for k, v in contacts.items()}


def _units_per_metre(disks, contacts):
    """The tables' length unit per metre: 1 in metres, the scale where the disks give both pixels
    and metres (an analysis's tables, whose contacts are in pixels); None without a scale."""
    if all(f"{c}_m" in disks for c in "xyr") and all(f"{c}_m" in contacts for c in "xy"):
        return 1.0
    if "r_px" in disks and "r_m" in disks:
        px, m = np.asarray(disks["r_px"], dtype=float), np.asarray(disks["r_m"], dtype=float)
        good = np.isfinite(px) & np.isfinite(m) & (m > 0)
        if good.any():
            return float(np.median(px[good] / m[good]))
    return None


def contact_network(disks, contacts, *, force_floor=FORCE_FLOOR):
    """The contact network of one frame or step.

    Parameters
    ----------
    disks : dict of (N,) arrays
        ``disk`` and ``x_m, y_m, r_m`` (or ``x_px, y_px, r_px``); ``cut_by_border`` if some may
        reach past the image border.
    contacts : dict of (M,) arrays
        ``disk, other, fx_N, fy_N`` and ``x_m, y_m`` (or ``x_px, y_px``): the force on ``disk`` at
        each contact, one row per disk side (a disk-disk contact has two; ``other`` a disk id or a
        wall name). A row without a force (NaN) leaves its contact out of the force-bearing ones.
    force_floor : float
        Fraction of the mean contact force below which a contact bears no force.

    Returns
    -------
    dict
        :data:`NETWORK_COLUMNS` (floats; counts as ints); ``backbone``, an (N,) bool array (the
        disks that are not rattlers); ``directions_deg`` and ``normal_N``, the direction of each
        force-bearing disk-disk contact (its centres' line, degrees in [0, 180)) and its normal force;
        ``pairs``, their disk ids (K, 2).
    """
    if not force_floor >= 0:
        raise ValueError(f"force_floor: must be >= 0, got {force_floor!r}")
    ids = np.asarray(disks["disk"]).astype(np.int64)
    n = len(ids)
    row_of = {int(d): k for k, d in enumerate(ids)}
    (x, y, r), _ = _columns(disks, contacts)
    others = np.asarray(contacts["other"]).astype(str)
    owner = np.array([row_of.get(int(d), -1) for d in np.asarray(contacts["disk"]).astype(np.int64)],
                     dtype=np.int64)
    numeric = np.char.isdigit(np.char.lstrip(others, "-")) if len(others) else np.zeros(0, dtype=bool)
    partner = np.full(len(others), -1, dtype=np.int64)
    partner[numeric] = [row_of.get(int(o), -1) for o in others[numeric]]
    fx, fy = np.asarray(contacts["fx_N"], dtype=float), np.asarray(contacts["fy_N"], dtype=float)
    magnitude = np.hypot(fx, fy)

    # One entry per contact: a disk pair (its two sides' rows) or a disk and a wall (its row).
    pair_row = (owner >= 0) & (partner >= 0) & (partner != owner)
    wall_row = (owner >= 0) & ~numeric
    low, high = np.minimum(owner, partner)[pair_row], np.maximum(owner, partner)[pair_row]
    pair_keys, pair_of_row = np.unique(low * max(n, 1) + high, return_inverse=True)
    pair_a, pair_b = pair_keys // max(n, 1), pair_keys % max(n, 1)
    wall_keys, wall_of_row = np.unique(np.char.add(owner[wall_row].astype(str), np.char.add("|", others[wall_row])),
                                       return_inverse=True)
    wall_disk = np.array([int(k.split("|")[0]) for k in wall_keys], dtype=np.int64)

    def contact_force(group, count, values):
        # The mean of a contact's rows that have a force (NaN where none has).
        finite = np.isfinite(values)
        total = np.bincount(group[finite], values[finite], minlength=count)
        rows = np.bincount(group[finite], minlength=count)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(rows > 0, total / rows, np.nan)

    pair_force = contact_force(pair_of_row, len(pair_keys), magnitude[pair_row])
    wall_force = contact_force(wall_of_row, len(wall_keys), magnitude[wall_row])
    every = np.concatenate([pair_force, wall_force])
    every = every[np.isfinite(every)]
    mean_force = float(np.mean(every)) if every.size else float("nan")
    floor = force_floor * mean_force if np.isfinite(mean_force) and mean_force > 0 else np.inf
    pair_bears = np.isfinite(pair_force) & (pair_force >= floor)
    wall_bears = np.isfinite(wall_force) & (wall_force >= floor)

    # Disks cut by the image border have contacts beyond the frame: their neighbours keep their
    # contacts with them, but they are neither rattlers nor in the averages.
    cut = (np.asarray(disks["cut_by_border"]).astype(bool) if "cut_by_border" in disks
           else np.zeros(n, dtype=bool))
    whole = ~cut

    def per_disk(pairs_mask, walls_mask):
        return (np.bincount(pair_a[pairs_mask], minlength=n) + np.bincount(pair_b[pairs_mask], minlength=n)
                + np.bincount(wall_disk[walls_mask], minlength=n))

    # Rattlers: too few force-bearing contacts to be held; taking one out can leave a neighbour
    # with too few, so they are taken out until none is left.
    backbone = np.ones(n, dtype=bool)
    while True:
        live_pairs = pair_bears & backbone[pair_a] & backbone[pair_b]
        live_walls = wall_bears & backbone[wall_disk]
        out = backbone & whole & (per_disk(live_pairs, live_walls) < BACKBONE_CONTACTS)
        if not out.any():
            break
        backbone &= ~out
    result = {"disks": n, "border_disks": int(cut.sum()), "rattlers": int(n - backbone.sum()),
              "contacts": int(pair_bears.sum()), "wall_contacts": int(wall_bears.sum()), "backbone": backbone}
    nan = float("nan")

    def mean_count(disk_mask, pairs_mask, walls_mask):
        # The mean contacts per disk over the whole disks of ``disk_mask``.
        counted = disk_mask & whole
        total = per_disk(pairs_mask, walls_mask)[counted].sum()
        return float(total) / counted.sum() if counted.any() else nan

    every = np.ones(n, dtype=bool)
    result["coordination"] = mean_count(every, pair_bears, wall_bears)
    result["geometric_coordination"] = mean_count(every, np.ones(len(pair_keys), bool), np.ones(len(wall_keys), bool))
    result["backbone_coordination"] = mean_count(backbone, live_pairs, live_walls)

    # Fabric and force-weighted fabric over the force-bearing disk-disk contacts; n from the
    # centres, and each side's normal force (its force pushes its disk away from the other).
    branch = np.column_stack([x[pair_b] - x[pair_a], y[pair_b] - y[pair_a]])
    length = np.hypot(branch[:, 0], branch[:, 1])
    use = pair_bears & (length > 0)
    unit = branch / np.where(length > 0, length, 1.0)[:, None]
    row_unit = unit[pair_of_row]
    side = np.where(owner[pair_row] == pair_b[pair_of_row], 1.0, -1.0)
    side_normal = side * (fx[pair_row] * row_unit[:, 0] + fy[pair_row] * row_unit[:, 1])
    normal = np.maximum(contact_force(pair_of_row, len(pair_keys), side_normal), 0.0)
    dyads = unit[:, :, None] * unit[:, None, :]
    for key in ("fabric_anisotropy", "fabric_angle_deg", "force_anisotropy", "force_angle_deg"):
        result[key] = nan
    if use.any():
        ratio, result["fabric_angle_deg"] = _major(dyads[use].mean(axis=0))
        result["fabric_anisotropy"] = 2.0 * ratio
        weighted = np.einsum("k,kij->ij", np.nan_to_num(normal[use]), dyads[use])
        ratio, result["force_angle_deg"] = _major(weighted)
        result["force_anisotropy"] = 2.0 * ratio
    result["directions_deg"] = np.degrees(np.arctan2(unit[use, 1], unit[use, 0])) % 180.0
    result["normal_N"] = normal[use]
    result["pairs"] = np.column_stack([ids[pair_a[pair_bears]], ids[pair_b[pair_bears]]]).astype(np.int64)

    # The stress over the disks' own area, from the disks whose every contact row has a force.
    moment, counted = disk_moments(disks, contacts)      # whole disks only
    per_metre = _units_per_metre(disks, contacts)
    for key in ("pressure_N_per_m", "shear_stress_N_per_m", "stress_ratio", "stress_angle_deg"):
        result[key] = nan
    if counted.any():
        total = moment[counted].sum(axis=0)
        stress = -0.5 * (total + total.T) / (np.pi * float(np.sum(r[counted] ** 2)))
        values = np.linalg.eigvalsh(stress)
        ratio, angle = _major(stress)
        result["stress_ratio"], result["stress_angle_deg"] = ratio, angle
        if per_metre is not None:
            # The moment over an area in the table's units is N per unit length.
            result["pressure_N_per_m"] = float(0.5 * (values[1] + values[0])) * per_metre
            result["shear_stress_N_per_m"] = float(0.5 * (values[1] - values[0])) * per_metre
    return result


def network_table(disks, contacts, *, by="frame", force_floor=FORCE_FLOOR, track=None, rattler_rows=False,
                  groups=None):
    """:func:`contact_network` of every frame (or step) of the tables: one row each, in order.

    Parameters
    ----------
    by : str
        The column that groups the rows of both tables (``frame``, ``step``).
    track : str, optional
        A disks column that names each disk alike in every group (``particle`` of a tracked
        sequence; ``disk`` of a simulation): the table then counts the force-bearing disk-disk
        contacts each group made and broke since the one before (``contacts_made``,
        ``contacts_broken``; NaN in the first).

        Where the disks table has a ``chain`` column (:func:`.chains.force_chains`), also each
        group's ``chains``, the disks in them (``chain_disks``) and the ``longest_chain``'s disks.
    rattler_rows : bool
        Also return which rows of ``disks`` are rattlers.
    groups : array, optional
        The frames (steps) to give a row, in order; default those of the disks table. A frame
        with no disk (an analysed frame where none was found) gets its row of zeros and NaN.

    Returns
    -------
    dict of arrays
        ``by`` and :data:`NETWORK_COLUMNS` (and ``contacts_made, contacts_broken`` with ``track``;
        ``chains, chain_disks, longest_chain`` with a ``chain`` column);
        with ``rattler_rows``, the table and an (N,) bool array over the disks' rows.
    """
    if by not in disks or by not in contacts:
        raise ValueError(f"network_table: both tables need a {by!r} column")
    if track is not None and track not in disks:
        raise ValueError(f"network_table: the disks table has no {track!r} column to track the disks by")
    # Each table sorted by its group once, so that a group is a slice (a shear test has a
    # thousand steps: a mask per step over every row would be quadratic).
    sorted_tables, orders = [], []
    for t in (disks, contacts):
        group = np.asarray(t[by])
        order = np.argsort(group, kind="stable")
        orders.append(order)
        sorted_tables.append(({k: np.asarray(v)[order] for k, v in t.items()}, group[order]))
    groups = np.unique(sorted_tables[0][1]) if groups is None else np.asarray(groups)
    rows, rattler = [], np.zeros(len(orders[0]), dtype=bool)
    made, broken = np.full(len(groups), np.nan), np.full(len(groups), np.nan)
    before = None
    for i, g in enumerate(groups):
        parts, spans = [], []
        for t, group in sorted_tables:
            lo, hi = np.searchsorted(group, g, side="left"), np.searchsorted(group, g, side="right")
            parts.append({k: v[lo:hi] for k, v in t.items()})
            spans.append((lo, hi))
        net = contact_network(*parts, force_floor=force_floor)
        rows.append(net)
        rattler[orders[0][spans[0][0]:spans[0][1]]] = ~net["backbone"]
        if track is not None:
            name = {int(d): int(n) for d, n in zip(parts[0]["disk"], parts[0][track])}
            now = {tuple(sorted((name[int(a)], name[int(b)]))) for a, b in net["pairs"]}
            if before is not None:
                made[i], broken[i] = len(now - before), len(before - now)
            before = now
    table = {by: groups}
    for key in NETWORK_COLUMNS:
        kind = np.int64 if key in ("disks", "border_disks", "rattlers", "contacts", "wall_contacts") else float
        table[key] = np.array([row[key] for row in rows], dtype=kind)
    if track is not None:
        table["contacts_made"], table["contacts_broken"] = made, broken
    if "chain" in disks:
        # The force chains the disks table numbers (chains.force_chains: 0 the longest, -1 none).
        sorted_disks, group = sorted_tables[0]
        table["chains"], table["chain_disks"], table["longest_chain"] = (np.zeros(len(groups), dtype=np.int64)
                                                                         for _ in range(3))
        for i, g in enumerate(groups):
            lo, hi = np.searchsorted(group, g, side="left"), np.searchsorted(group, g, side="right")
            chain = np.asarray(sorted_disks["chain"][lo:hi]).astype(np.int64)
            chain = chain[chain >= 0]
            if chain.size:
                counts = np.bincount(chain)
                table["chains"][i], table["chain_disks"][i], table["longest_chain"][i] = (
                    int(np.sum(counts > 0)), int(chain.size), int(counts.max()))
    return (table, rattler) if rattler_rows else table
