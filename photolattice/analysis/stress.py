"""Each disk's mean stress from its measured contact forces (the per-particle stress tensor).

Granular physics reads a packing through its particles' stresses: the pressure each disk
carries, and the major principal direction along which force chains run. The mean stress of a
disk follows from its rim forces alone (:func:`..elastic.mean_disk_stresses`, Hill; seed Part I
eq. 4.7 for one disk), so every frame whose forces are measured gives it.
"""

import numpy as np

from ..elastic import mean_disk_stresses

#: The disks table's stress columns (image axes, y down; tension positive; pressure compression positive).
STRESS_COLUMNS = ("sxx_Pa", "syy_Pa", "sxy_Pa", "pressure_Pa")


def disk_stresses(disks, contacts, *, px_per_m, thickness_m):
    """The mean stress of each disk of one frame from the forces of its contact rows.

    Parameters
    ----------
    disks : dict of (N,) arrays
        ``disk, x_px, y_px, r_px`` of the frame (and ``cut_by_border``, if known).
    contacts : dict of (M,) arrays
        ``disk, x_px, y_px, fx_N, fy_N``: the force on ``disk`` at each of its contacts (walls
        included), image axes.
    px_per_m : float
        The image scale.
    thickness_m : float or None
        The disks' thickness; None gives NaN stresses (the forces alone do not fix them).

    Returns
    -------
    dict of (N,) float64 arrays
        :data:`STRESS_COLUMNS`: ``sxx_Pa, syy_Pa, sxy_Pa`` in image axes (y down, so ``sxy``
        has the opposite sign of a y-up frame's), tension positive; ``pressure_Pa``
        ``-(sxx + syy) / 2``, compression positive. NaN for a disk with no contact rows or
        with a row whose force was not measured (``roi-unreadable``, ``fit-failed``), and for a
        disk cut by the image border (a true ``cut_by_border``).
    """
    n = len(disks["disk"])
    out = {c: np.full(n, np.nan) for c in STRESS_COLUMNS}
    if thickness_m is None or n == 0:
        return out
    row_of = {d: k for k, d in enumerate(disks["disk"])}
    owner = np.array([row_of[d] for d in contacts["disk"]], dtype=np.int64)
    points = np.column_stack([np.asarray(contacts["x_px"], dtype=float), np.asarray(contacts["y_px"], dtype=float)])
    forces = np.column_stack([np.asarray(contacts["fx_N"], dtype=float), np.asarray(contacts["fy_N"], dtype=float)])
    measured = np.isfinite(forces).all(axis=1)
    # A disk counts when it has contact rows and every one of them carries a force, and it is
    # whole in the frame (one cut by the border has contacts beyond it, whose forces are unknown).
    counted = (np.bincount(owner, minlength=n) > 0) & (np.bincount(owner, ~measured, minlength=n) == 0)
    if "cut_by_border" in disks:
        counted &= ~np.asarray(disks["cut_by_border"]).astype(bool)
    centres = np.column_stack([np.asarray(disks["x_px"], dtype=float), np.asarray(disks["y_px"], dtype=float)])
    stress = mean_disk_stresses(centres / px_per_m, np.asarray(disks["r_px"], dtype=float) / px_per_m, thickness_m,
                                owner[measured], points[measured] / px_per_m, forces[measured])
    out["sxx_Pa"][counted] = stress[counted, 0, 0]
    out["syy_Pa"][counted] = stress[counted, 1, 1]
    out["sxy_Pa"][counted] = stress[counted, 0, 1]
    out["pressure_Pa"][counted] = -0.5 * (stress[counted, 0, 0] + stress[counted, 1, 1])
    return out
