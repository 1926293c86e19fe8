"""Tables of a solved lattice (ARCHITECTURE.md: lattice contacts) and assembly measures."""

import numpy as np

from .._shared.tables import LATTICE_CONTACT_COLUMNS
from ..elastic import mean_disk_stresses
from .contacts import WALL_CODES, WALL_NAMES
from .model import OPEN_RTOL

#: A contact whose ratio is within this fraction of mu is sliding.
SLIDING_RTOL = 1e-3


def _sides(state):
    """Rows (contact, side) for every contact side that belongs to a disk."""
    contacts = state.lattice.contacts
    rows = [(k, 0) for k in range(len(contacts))]
    rows += [(k, 1) for k in np.flatnonzero(contacts.other >= 0)]
    rows.sort()
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def contact_states(state):
    """``bonded``, ``sliding`` or ``debonded`` for each contact (side of ``contacts.disk``)."""
    normal = state.normal_N[:, 0]
    shear = state.shear_N[:, 0]
    mu = state.material.friction_coefficient
    scale = float(np.max(np.abs(normal))) if len(normal) else 0.0
    open_ = normal <= state.report.get("open_rtol", OPEN_RTOL) * scale
    if state.held is not None:
        open_ |= ~state.held
    sliding = ~open_ & (np.abs(shear) >= mu * (1 - SLIDING_RTOL) * normal)
    return np.where(open_, "debonded", np.where(sliding, "sliding", "bonded"))


def constraint_ratio(state):
    """CR = C (2 - S) / (3 N) (Cundall and Strack 1983; Part I eq. 3.21).

    C counts the closed contacts once each, walls included; S is the fraction of
    them that slide; N is the number of disks. A contact with a frictionless side wall
    (Part I 4.4) counts as sliding: like a sliding contact it imposes one constraint (the
    normal one), not two, which is what the (2 - S) of eq. 3.21 counts.
    """
    states = contact_states(state)
    closed = states != "debonded"
    c = int(closed.sum())
    if c == 0:
        return 0.0
    side = np.isin(state.lattice.contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))
    s = float(np.sum((states == "sliding") | (closed & side))) / c
    return c * (2.0 - s) / (3.0 * len(state.packing))


def lattice_contact_table(state, *, step=0, shear_strain=0.0):
    """One row per contact per disk side: the lattice columns plus the force components.

    Columns: ``step, shear_strain, disk, other, x_m, y_m, normal_N, shear_N,
    shear_ratio, state`` (ARCHITECTURE.md) and ``fx_N, fy_N``, the force on ``disk``.
    ``other`` is a disk id or a wall name.
    """
    contacts = state.lattice.contacts
    ids = state.packing.disk_id
    rows = _sides(state)
    k, side = rows[:, 0], rows[:, 1]
    disk = np.where(side == 0, contacts.disk[k], contacts.other[k])
    other_idx = np.where(side == 0, contacts.other[k], contacts.disk[k])
    other = np.array([WALL_NAMES[o] if o < 0 else str(ids[o]) for o in other_idx], dtype=object)
    normal = state.normal_N[k, side]
    shear = state.shear_N[k, side]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(normal > 0, np.abs(shear) / normal, np.nan)
    # Force on the disk from N and S: F = -N n + S t with n out of this disk.
    n = np.where(side[:, None] == 0, contacts.normal[k], -contacts.normal[k])
    t = np.column_stack([-n[:, 1], n[:, 0]])
    force = -normal[:, None] * n + shear[:, None] * t
    table = {
        "step": np.full(len(k), step, dtype=np.int64),
        "shear_strain": np.full(len(k), float(shear_strain)),
        "disk": ids[disk],
        "other": other,
        "x_m": contacts.point[k, 0],
        "y_m": contacts.point[k, 1],
        "normal_N": normal,
        "shear_N": shear,
        "shear_ratio": ratio,
        "state": contact_states(state)[k],
        "fx_N": force[:, 0],
        "fy_N": force[:, 1],
    }
    assert tuple(table)[: len(LATTICE_CONTACT_COLUMNS)] == LATTICE_CONTACT_COLUMNS
    return table


def lattice_disk_table(state):
    """``disk, x_m, y_m, r_m, contacts, sliding`` (closed and sliding contacts of each disk) and
    each disk's mean stress from its contact forces, ``sxx_Pa, syy_Pa, sxy_Pa`` (tension
    positive, y up) and ``pressure_Pa`` (compression positive): Hill's mean for one disk
    (:func:`..elastic.mean_disk_stress`), the per-particle stress the analysis also reports."""
    contacts = state.lattice.contacts
    packing = state.packing
    states = contact_states(state)
    closed = states != "debonded"
    pair = contacts.other >= 0
    count = np.bincount(contacts.disk[closed], minlength=len(packing))
    count += np.bincount(contacts.other[closed & pair], minlength=len(packing))
    sliding = states == "sliding"
    slide = np.bincount(contacts.disk[sliding], minlength=len(packing))
    slide += np.bincount(contacts.other[sliding & pair], minlength=len(packing))
    table = {"disk": packing.disk_id, "x_m": packing.x_m, "y_m": packing.y_m, "r_m": packing.r_m,
             "contacts": count, "sliding": slide}
    table.update(_disk_stresses(state))
    return table


def _disk_stresses(state):
    rows = lattice_contact_table(state)
    packing = state.packing
    row_of = {int(d): k for k, d in enumerate(packing.disk_id)}
    owner = np.array([row_of[int(d)] for d in rows["disk"]], dtype=np.int64)
    stress = mean_disk_stresses(np.column_stack([packing.x_m, packing.y_m]), packing.r_m, state.material.thickness_m,
                                owner, np.column_stack([rows["x_m"], rows["y_m"]]),
                                np.column_stack([rows["fx_N"], rows["fy_N"]]))
    return {"sxx_Pa": stress[:, 0, 0], "syy_Pa": stress[:, 1, 1], "sxy_Pa": stress[:, 0, 1],
            "pressure_Pa": -0.5 * (stress[:, 0, 0] + stress[:, 1, 1])}


def lattice_bar_table(state):
    """``bar, disk, node_a, node_b, xa_m, ya_m, xb_m, yb_m, area_m2, axial_N, weak`` (compression > 0).

    ``disk`` is -1 for the bars of the platen truss.
    """
    lat = state.lattice
    a, b = lat.bar_nodes[:, 0], lat.bar_nodes[:, 1]
    disk = np.where(lat.bar_disk >= 0, state.packing.disk_id[np.maximum(lat.bar_disk, 0)], -1)
    return {"bar": np.arange(lat.n_bars), "disk": disk, "node_a": a, "node_b": b,
            "xa_m": lat.node_xy[a, 0], "ya_m": lat.node_xy[a, 1],
            "xb_m": lat.node_xy[b, 0], "yb_m": lat.node_xy[b, 1],
            "area_m2": state.areas, "axial_N": state.bar_forces, "weak": state.weak.astype(np.int64)}


def wall_force_sums(state):
    """Total normal force on each wall, N (bottom, top, left, right)."""
    contacts = state.lattice.contacts
    return {WALL_NAMES[code]: float(np.sum(state.normal_N[contacts.other == code, 0]))
            for code in sorted(WALL_NAMES)}
