"""Assembly measures of a lattice state (Part I 4.6, 4.8): Hill stress, ratios, volume.

Sign conventions (soil mechanics, as the seed's figures): normal stresses are
compression positive; the shear stress ``txy`` is positive for forward shear (the
platen moving in +x); the volumetric strain is positive in dilation.
"""

import numpy as np

from .contacts import WALL_CODES, WALL_NAMES

#: The central core (Part I Fig. 4.3): disks whose centres lie in the middle third of the
#: width and the middle half of the height of the initial packing.
CORE_WIDTH_FRACTION = 1.0 / 3.0
CORE_HEIGHT_FRACTION = 0.5


def hill_stress(points_m, forces_N, volume_m3):
    """Hill's average stress (eq. 4.7), ``sigma_ij = (1/V) sum_m x_i^m T_j^m``, tension positive.

    Parameters
    ----------
    points_m : (M, 2) array
        Where the external forces act on the region's boundary, m.
    forces_N : (M, 2) array
        The forces on the region, N.
    volume_m3 : float
        The region's area times the disk thickness, m^3.

    Returns
    -------
    (2, 2) ndarray
        ``[[s_xx, s_xy], [s_yx, s_yy]]`` with ``s_ij = sum x_i T_j / V``, Pa. The moments are
        taken about the forces' centroid, so a force system out of balance by round-off
        does not depend on where the origin is.
    """
    x = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(forces_N, dtype=np.float64).reshape(-1, 2)
    if len(x) == 0:
        return np.zeros((2, 2))
    x = x - x.mean(axis=0)
    return x.T @ t / float(volume_m3)


def principal_stresses(sxx, syy, txy):
    """Principal stresses (eqs. 4.8-4.9) and the angle psi of the major principal plane (4.10).

    Compression-positive ``sxx, syy``; ``txy`` positive in forward shear. ``psi`` (degrees)
    solves ``tan 2 psi = 2 txy / (syy - sxx)`` (eq. 4.10 in these signs) on the branch that
    is 0 when the vertical stress is the major one and there is no shear.
    """
    centre = 0.5 * (sxx + syy)
    radius = np.hypot(0.5 * (sxx - syy), txy)
    psi = 0.5 * np.degrees(np.arctan2(2.0 * txy, syy - sxx))
    return centre + radius, centre - radius, psi


def stress_ratios(sigma):
    """Compression-positive ``sxx, syy``, forward-positive ``txy`` and the ratios of 4.6.

    ``sigma`` is :func:`hill_stress` (tension positive). The shear stress is the mean of the
    two off-diagonal terms (equal when the region is in moment balance); the ratios are
    ``txy / sxx`` on vertical planes and ``txy / syy`` on horizontal planes.
    """
    sxx, syy = -sigma[0, 0], -sigma[1, 1]
    txy = 0.5 * (sigma[0, 1] + sigma[1, 0])
    s1, s3, psi = principal_stresses(sxx, syy, txy)
    with np.errstate(divide="ignore", invalid="ignore"):
        rv = txy / sxx if sxx else np.nan
        rh = txy / syy if syy else np.nan
    return {"sxx_Pa": sxx, "syy_Pa": syy, "txy_Pa": txy, "s1_Pa": s1, "s3_Pa": s3, "psi_deg": psi,
            "ratio_vertical": rv, "ratio_horizontal": rh}


def core_disks(packing, *, width_fraction=CORE_WIDTH_FRACTION, height_fraction=CORE_HEIGHT_FRACTION):
    """Ids of the disks of the central core (Part I Fig. 4.3) of an unsheared packing."""
    left, right, bottom, top = packing.box
    cx, cy = 0.5 * (left + right), 0.5 * (bottom + top)
    inside = ((np.abs(packing.x_m - cx) <= 0.5 * width_fraction * (right - left))
              & (np.abs(packing.y_m - cy) <= 0.5 * height_fraction * (top - bottom)))
    return packing.disk_id[inside]


def _wall_rows(table, wall):
    return np.asarray(table["other"]).astype(str) == wall


def assembly_measures(table, packing, thickness_m, *, core_ids=None, initial_area_m2=None):
    """The measures of one step from its lattice contact table (:func:`.tables.lattice_contact_table`).

    Parameters
    ----------
    table : dict
        Contact rows of the step: ``disk, other, x_m, y_m, fx_N, fy_N`` (force on ``disk``).
    packing : Packing
        The whole packing at this step (its box gives the volume).
    thickness_m : float
    core_ids : array of int, optional
        Disks of the central core (:func:`core_disks` of the initial packing).
    initial_area_m2 : float, optional
        The box area at the start, for the volumetric strain.

    Returns
    -------
    dict
        ``sxx_Pa, syy_Pa, txy_Pa, s1_Pa, s3_Pa, psi_deg, ratio_vertical, ratio_horizontal`` of
        the whole assembly (from the wall forces, eq. 4.7), the same with ``_core`` for the
        core (from the forces its neighbours put on it), ``bottom_ratio`` and
        ``bottom_ratio_middle`` (sum of the bottom shear forces over the sum of their
        normal forces, on the whole bottom and its middle third), ``void_ratio``,
        ``volumetric_strain`` and ``max_contact_N``.
    """
    other = np.asarray(table["other"]).astype(str)
    disk = np.asarray(table["disk"])
    points = np.column_stack([table["x_m"], table["y_m"]])
    forces = np.column_stack([table["fx_N"], table["fy_N"]])
    area = packing.width_m * packing.height_m
    walls = np.isin(other, list(WALL_NAMES.values()))
    out = stress_ratios(hill_stress(points[walls], forces[walls], area * thickness_m))
    if core_ids is not None and len(core_ids):
        in_core = np.isin(disk, core_ids)
        other_id = np.array([int(o) if o.lstrip("-").isdigit() else -1 for o in other])
        from_outside = in_core & (walls | ~np.isin(other_id, core_ids))
        present = np.isin(packing.disk_id, core_ids)
        solid = float(np.sum(np.pi * packing.r_m[present] ** 2))
        core_area = solid * area / float(np.sum(np.pi * packing.r_m**2))
        core = stress_ratios(hill_stress(points[from_outside], forces[from_outside], core_area * thickness_m))
        out.update({f"{k.replace('_Pa', '')}_core{'_Pa' if k.endswith('_Pa') else ''}": v
                    for k, v in core.items()})
    bottom = _wall_rows(table, "bottom")
    out["bottom_ratio"] = _boundary_ratio(forces[bottom])
    left, right = packing.box[0], packing.box[1]
    middle = bottom & (np.abs(points[:, 0] - 0.5 * (left + right)) <= (right - left) / 6.0)
    out["bottom_ratio_middle"] = _boundary_ratio(forces[middle])
    solid = float(np.sum(np.pi * packing.r_m**2))
    out["void_ratio"] = (area - solid) / solid
    out["volumetric_strain"] = 0.0 if initial_area_m2 is None else (area - initial_area_m2) / initial_area_m2
    magnitude = np.hypot(forces[:, 0], forces[:, 1])
    out["max_contact_N"] = float(magnitude.max()) if len(magnitude) else 0.0
    return {k: float(v) for k, v in out.items()}


def _boundary_ratio(forces_on_disks):
    """Shear over normal force summed on the bottom (resisting forward shear: -fx over fy)."""
    normal = float(np.sum(forces_on_disks[:, 1]))
    return float(-np.sum(forces_on_disks[:, 0]) / normal) if normal > 0 else float("nan")


def boundary_distribution(table, wall):
    """Normal and shear force at each contact on one wall, ordered along it (Figs. 4.15-4.16).

    Returns ``position_m`` (x along the top and bottom, y along the sides), ``normal_N`` and
    ``shear_N`` (forward-positive: -fx on the bottom, +fx on the top; on the frictionless
    side walls the shear is 0).
    """
    if wall not in WALL_CODES:
        raise ValueError(f"wall: one of {sorted(WALL_CODES)}, got {wall!r}")
    rows = _wall_rows(table, wall)
    x = np.asarray(table["x_m"])[rows]
    y = np.asarray(table["y_m"])[rows]
    fx = np.asarray(table["fx_N"])[rows]
    fy = np.asarray(table["fy_N"])[rows]
    if wall in ("bottom", "top"):
        position, normal, shear = x, np.abs(fy), (-fx if wall == "bottom" else fx)
    else:
        position, normal, shear = y, np.abs(fx), fy
    order = np.argsort(position)
    return {"position_m": position[order], "normal_N": normal[order], "shear_N": shear[order]}
