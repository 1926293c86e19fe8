"""The scene: a packing in pixels with the contact forces on each disk.

A scene is given as a JSON-style dict (README, "The scene file"). SI units,
image coordinates (x right, y down, origin at the centre of pixel (0, 0)).

Keys: ``shape`` [H, W] px; ``px_per_m``; ``thickness_m``;
``fringe_constant_N_per_m``; ``field`` ('light' or 'dark'); ``disks``: list of
{``disk``, ``x_px``, ``y_px``, ``r_px``}; ``contacts``: list of {``disk``,
``other`` (disk id or wall name), ``x_px``, ``y_px``, ``fx_N``, ``fy_N``}: the
force acting on ``disk`` at that rim point. ``material`` (optional) names a
preset that supplies thickness and fringe constant where those keys are absent.

A disk-disk contact may be listed from one side only: the other side is then
added by Newton's third law (same point, opposite force). Listed from both
sides, the two forces must be opposite.
"""

import dataclasses
import numbers

import numpy as np

from .._shared.errors import InputError, UnbalancedForcesError
from .._shared.tables import WALLS
from .._shared.validation import choice, positive_number
from ..elastic import BALANCE_RTOL, check_equilibrium, normal_tangential
from ..optics import FIELDS, load_material

#: A contact point may lie at most this far (px) off its disk's rim.
RIM_TOLERANCE_PX = 1.0


@dataclasses.dataclass(frozen=True)
class Scene:
    """A validated scene. ``disks`` and ``contacts`` are column-dict tables.

    ``contacts`` holds one row per contact per disk side (Newton's third law
    already applied), with columns ``disk, other, x_px, y_px, fx_N, fy_N``;
    ``other`` is a string (a disk id in decimal, or a wall name).
    """

    shape: tuple
    px_per_m: float
    thickness_m: float
    fringe_constant_N_per_m: float
    field: str
    disks: dict
    contacts: dict
    material: str | None = None


def _require(mapping, key, where, what):
    if key not in mapping:
        raise InputError(f"{where}: missing key '{key}' ({what})")
    return mapping[key]


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _integer(value, where):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{where}: expected an integer, got {value!r}")
    return int(value)


def _parse_disks(items, shape):
    if not isinstance(items, list):
        raise InputError("scene.disks: expected a list of {disk, x_px, y_px, r_px}")
    ids, xs, ys, rs = [], [], [], []
    for i, item in enumerate(items):
        where = f"scene.disks[{i}]"
        if not isinstance(item, dict):
            raise InputError(f"{where}: expected an object {{disk, x_px, y_px, r_px}}")
        disk = _integer(_require(item, "disk", where, "the disk id"), f"{where}.disk")
        if disk in ids:
            raise InputError(f"{where}.disk: id {disk} is used twice; give every disk its own id")
        x = _number(_require(item, "x_px", where, "centre x in px"), f"{where}.x_px")
        y = _number(_require(item, "y_px", where, "centre y in px"), f"{where}.y_px")
        r = _number(_require(item, "r_px", where, "radius in px"), f"{where}.r_px")
        if r <= 0:
            raise InputError(f"{where}.r_px: the radius must be > 0 px, got {r:g}")
        ids.append(disk)
        xs.append(x)
        ys.append(y)
        rs.append(r)
    return {
        "disk": np.array(ids, dtype=np.int64),
        "x_px": np.array(xs, dtype=np.float64),
        "y_px": np.array(ys, dtype=np.float64),
        "r_px": np.array(rs, dtype=np.float64),
    }


def _parse_other(value, where, disk, disk_ids):
    if isinstance(value, str):
        if value in WALLS:
            return value
        try:
            value = int(value)
        except ValueError:
            raise InputError(f"{where}: expected a disk id or one of {', '.join(WALLS)}, got {value!r}") from None
    value = _integer(value, where)
    if value not in disk_ids:
        raise InputError(f"{where}: no disk with id {value}; name a listed disk or a wall ({', '.join(WALLS)})")
    if value == disk:
        raise InputError(f"{where}: a disk cannot touch itself (disk {disk})")
    return str(value)


def _check_on_rim(where, x, y, cx, cy, r):
    off = np.hypot(x - cx, y - cy) - r
    if abs(off) > RIM_TOLERANCE_PX:
        raise InputError(
            f"{where}: the point ({x:g}, {y:g}) px lies {off:+.2f} px off the rim of its disk "
            f"(tolerance {RIM_TOLERANCE_PX:g} px); put the contact point on the rim"
        )


def _parse_contacts(items, disks):
    if not isinstance(items, list):
        raise InputError("scene.contacts: expected a list of {disk, other, x_px, y_px, fx_N, fy_N}")
    index = {int(d): k for k, d in enumerate(disks["disk"])}
    rows = []
    seen = {}
    for i, item in enumerate(items):
        where = f"scene.contacts[{i}]"
        if not isinstance(item, dict):
            raise InputError(f"{where}: expected an object {{disk, other, x_px, y_px, fx_N, fy_N}}")
        disk = _integer(_require(item, "disk", where, "the disk the force acts on"), f"{where}.disk")
        if disk not in index:
            raise InputError(f"{where}.disk: no disk with id {disk}; list it under scene.disks")
        other = _parse_other(_require(item, "other", where, "disk id or wall name"), f"{where}.other",
                             disk, index)
        x = _number(_require(item, "x_px", where, "contact point x in px"), f"{where}.x_px")
        y = _number(_require(item, "y_px", where, "contact point y in px"), f"{where}.y_px")
        fx = _number(_require(item, "fx_N", where, "force x in N"), f"{where}.fx_N")
        fy = _number(_require(item, "fy_N", where, "force y in N"), f"{where}.fy_N")
        k = index[disk]
        _check_on_rim(where, x, y, disks["x_px"][k], disks["y_px"][k], disks["r_px"][k])
        key = (disk, other)
        if key in seen and other not in WALLS:
            raise InputError(f"{where}: contact of disk {disk} with disk {other} is listed twice "
                             f"(also scene.contacts[{seen[key]}]); list each contact once per side")
        seen[key] = i
        rows.append((disk, other, x, y, fx, fy, where))

    # Newton's third law: complete or check the other side of every disk-disk contact.
    completed = list(rows)
    for disk, other, x, y, fx, fy, where in rows:
        if other in WALLS:
            continue
        partner = seen.get((int(other), str(disk)))
        if partner is None:
            k = index[int(other)]
            _check_on_rim(f"{where} (the side of disk {other}, added by Newton's third law)",
                          x, y, disks["x_px"][k], disks["y_px"][k], disks["r_px"][k])
            completed.append((int(other), str(disk), x, y, -fx, -fy, where))
        else:
            _, _, _, _, gx, gy, pwhere = rows[partner]
            scale = max(np.hypot(fx, fy), np.hypot(gx, gy))
            if np.hypot(fx + gx, fy + gy) > BALANCE_RTOL * scale:
                raise InputError(
                    f"{where} and {pwhere}: the two sides of the contact of disks {disk} and {other} "
                    f"are not opposite ({fx:g}, {fy:g}) N vs ({gx:g}, {gy:g}) N; Newton's third law needs "
                    "equal and opposite forces (or list the contact from one side only)"
                )
    completed.sort(key=lambda row: (row[0], row[-1]))
    return {
        "disk": np.array([r[0] for r in completed], dtype=np.int64),
        "other": np.array([r[1] for r in completed], dtype=object),
        "x_px": np.array([r[2] for r in completed], dtype=np.float64),
        "y_px": np.array([r[3] for r in completed], dtype=np.float64),
        "fx_N": np.array([r[4] for r in completed], dtype=np.float64),
        "fy_N": np.array([r[5] for r in completed], dtype=np.float64),
    }


def scene_from_dict(spec):
    """Validate a scene dict and return a :class:`Scene`.

    Raises
    ------
    InputError
        With a one-line message naming the offending field, for malformed or
        incomplete input, a non-positive radius, a contact point more than
        ``RIM_TOLERANCE_PX`` off its rim, an unknown material, or a disk whose
        forces do not balance.
    """
    if not isinstance(spec, dict):
        raise InputError("scene: expected a JSON object with shape, px_per_m, field, disks, contacts")
    shape = _require(spec, "shape", "scene", "[height, width] of the image in px")
    if (not isinstance(shape, (list, tuple)) or len(shape) != 2
            or any(isinstance(s, bool) or not isinstance(s, numbers.Integral) or s <= 0 for s in shape)):
        raise InputError(f"scene.shape: expected [height, width] as two positive integers, got {shape!r}")
    shape = (int(shape[0]), int(shape[1]))
    px_per_m = positive_number(_require(spec, "px_per_m", "scene", "pixels per metre"), "scene.px_per_m")
    field = choice(_require(spec, "field", "scene", "'light' or 'dark'"), "scene.field", FIELDS)

    material_name = spec.get("material")
    material = load_material(material_name) if material_name is not None else None
    values = {}
    for key, attr in (("thickness_m", "thickness_m"), ("fringe_constant_N_per_m", "fringe_constant_N_per_m")):
        if key in spec:
            values[key] = positive_number(spec[key], f"scene.{key}")
        elif material is not None and getattr(material, attr) is not None:
            values[key] = getattr(material, attr)
        else:
            raise InputError(f"scene: missing key '{key}'; give it, or name a material preset under 'material'")

    disks = _parse_disks(_require(spec, "disks", "scene", "list of disks"), shape)
    contacts = _parse_contacts(_require(spec, "contacts", "scene", "list of contact forces"), disks)

    for k, disk in enumerate(disks["disk"]):
        rows = contacts["disk"] == disk
        center = (disks["x_px"][k], disks["y_px"][k])
        points = np.column_stack([contacts["x_px"][rows], contacts["y_px"][rows]])
        forces = np.column_stack([contacts["fx_N"][rows], contacts["fy_N"][rows]])
        try:
            check_equilibrium(center, disks["r_px"][k], points, forces, name=f"scene.contacts of disk {disk}")
        except UnbalancedForcesError as exc:
            (fx, fy), torque = exc.residual_force, exc.residual_torque
            largest = float(np.max(np.hypot(forces[:, 0], forces[:, 1])))
            raise InputError(
                f"scene.contacts of disk {disk}: forces are not in equilibrium: residual force "
                f"({fx:.4g}, {fy:.4g}) N, residual torque {torque:.4g} N*px (largest force {largest:.4g} N); "
                "fix the forces so they balance (the nearest balanced set is "
                "photolattice.elastic.project_to_equilibrium)"
            ) from None
    return Scene(shape=shape, px_per_m=px_per_m, field=field, disks=disks, contacts=contacts,
                 material=material_name, **values)


def scene_truth_tables(scene, *, frame=0):
    """The scene's disks and contacts as truth tables (ARCHITECTURE.md columns).

    Returns
    -------
    disks : dict
        ``frame, disk, x_px, y_px, r_px, x_m, y_m, r_m`` (metres from the centre
        of pixel (0, 0), y down).
    contacts : dict
        ``frame, disk, other, x_px, y_px, fx_N, fy_N, normal_N, tangential_N,
        method`` with ``method = 'truth'``; ``normal_N`` > 0 in compression,
        ``tangential_N`` along ``t = (-n_y, n_x)``.
    """
    d = scene.disks
    c = scene.contacts
    n_d, n_c = len(d["disk"]), len(c["disk"])
    disks = {
        "frame": np.full(n_d, frame, dtype=np.int64),
        "disk": d["disk"].copy(),
        "x_px": d["x_px"].copy(),
        "y_px": d["y_px"].copy(),
        "r_px": d["r_px"].copy(),
        "x_m": d["x_px"] / scene.px_per_m,
        "y_m": d["y_px"] / scene.px_per_m,
        "r_m": d["r_px"] / scene.px_per_m,
    }
    index = {int(k): i for i, k in enumerate(d["disk"])}
    row_disk = np.array([index[int(k)] for k in c["disk"]], dtype=np.int64)
    normal, tangential = normal_tangential(np.column_stack([d["x_px"][row_disk], d["y_px"][row_disk]]),
                                           np.column_stack([c["x_px"], c["y_px"]]),
                                           np.column_stack([c["fx_N"], c["fy_N"]]))
    contacts = {
        "frame": np.full(n_c, frame, dtype=np.int64),
        "disk": c["disk"].copy(),
        "other": c["other"].copy(),
        "x_px": c["x_px"].copy(),
        "y_px": c["y_px"].copy(),
        "fx_N": c["fx_N"].copy(),
        "fy_N": c["fy_N"].copy(),
        "normal_N": normal,
        "tangential_N": tangential,
        "method": np.array(["truth"] * n_c, dtype=object),
    }
    return disks, contacts
