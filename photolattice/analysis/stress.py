"""Each disk's mean stress from its measured contact forces (the per-particle stress tensor).

Granular physics reads a packing through its particles' stresses: the pressure each disk
carries, and the major principal direction along which force chains run. The mean stress of a
disk follows from its rim forces alone (:func:`..elastic.mean_disk_stress`, Hill; seed Part I
eq. 4.7 for one disk), so every frame whose forces are measured gives it.
"""

import numpy as np

from ..elastic import mean_disk_stress

#: The disks table's stress columns (image axes, y down; tension positive; pressure compression positive).
STRESS_COLUMNS = ("sxx_Pa", "syy_Pa", "sxy_Pa", "pressure_Pa")


def disk_stresses(disks, contacts, *, px_per_m, thickness_m):
    """The mean stress of each disk of one frame from the forces of its contact rows.

    Parameters
    ----------
    disks : dict of (N,) arrays
        ``disk, x_px, y_px, r_px`` of the frame.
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
        with a row whose force was not measured (``roi-unreadable``, ``fit-failed``).
    """
    n = len(disks["disk"])
    out = {c: np.full(n, np.nan) for c in STRESS_COLUMNS}
    if thickness_m is None or n == 0:
        return out
    row_of = {d: k for k, d in enumerate(disks["disk"])}
    points = np.column_stack([np.asarray(contacts["x_px"], dtype=float), np.asarray(contacts["y_px"], dtype=float)])
    forces = np.column_stack([np.asarray(contacts["fx_N"], dtype=float), np.asarray(contacts["fy_N"], dtype=float)])
    owner = np.array([row_of[d] for d in contacts["disk"]], dtype=np.int64)
    for k in range(n):
        mine = np.flatnonzero(owner == k)
        if mine.size == 0 or not np.all(np.isfinite(forces[mine])):
            continue
        centre = np.array([disks["x_px"][k], disks["y_px"][k]], dtype=float) / px_per_m
        stress = mean_disk_stress(centre, float(disks["r_px"][k]) / px_per_m, thickness_m,
                                  points[mine] / px_per_m, forces[mine])
        out["sxx_Pa"][k], out["syy_Pa"][k], out["sxy_Pa"][k] = stress[0, 0], stress[1, 1], stress[0, 1]
        out["pressure_Pa"][k] = -0.5 * (stress[0, 0] + stress[1, 1])
    return out
