"""Stress in a disk loaded by point forces on its rim (Michell 1902).

The field is a superposition of one Flamant radial field per force plus one
isotropic term that cancels the uniform normal traction the Flamant fields
leave on the rim (PHYSICS.md section 2; the seed's two-force special case is
Part I Appendix A1, eqs. A1.1-A1.3):

    sigma(x) = -(2 / (pi t)) sum_k (F_k . r_k) r_k (x) r_k / |r_k|^4
               + I sum_k (-F_k . n_k) / (pi D t),      r_k = x - p_k

The solution exists only for a set in force and torque equilibrium; an
unbalanced set is rejected (:func:`check_equilibrium`) or projected onto the
nearest balanced set on request (:func:`project_to_equilibrium`).
"""

import numpy as np

from .._shared.errors import InputError, UnbalancedForcesError
from .._shared.validation import as_float_array, positive_number

#: Relative tolerance of the equilibrium check: residual force over the largest
#: force, residual torque over (largest force x radius). Loose enough for force
#: tables written with six significant digits, tight enough that the stress
#: error it admits (of the same relative size) is invisible in a fringe image.
BALANCE_RTOL = 1e-4

#: How far (relative to the radius) a given contact point may lie off the rim
#: before it is rejected rather than projected onto the rim.
RIM_RTOL = 0.05


def _forces_and_points(center, radius, contact_points, forces):
    center = as_float_array(center, "center", shape=(2,))
    radius = positive_number(radius, "radius")
    points = as_float_array(contact_points, "contact_points").reshape(-1, 2)
    forces = as_float_array(forces, "forces").reshape(-1, 2)
    if len(points) != len(forces):
        raise InputError(
            f"contact_points and forces: got {len(points)} points but {len(forces)} forces; "
            "give one force per contact point"
        )
    return center, radius, points, forces


def rim_points(center, radius, contact_points):
    """Project contact points onto the rim and return them with their outward normals.

    Parameters
    ----------
    center : (2,) array_like
        Disk centre.
    radius : float
        Disk radius, same unit as ``center``.
    contact_points : (K, 2) array_like
        Points on or within ``RIM_RTOL * radius`` of the rim.

    Returns
    -------
    points : (K, 2) ndarray
        The points moved radially onto the rim.
    normals : (K, 2) ndarray
        Outward unit normals at those points.
    """
    center = as_float_array(center, "center", shape=(2,))
    radius = positive_number(radius, "radius")
    points = as_float_array(contact_points, "contact_points").reshape(-1, 2)
    offset = points - center
    dist = np.hypot(offset[:, 0], offset[:, 1])
    bad = np.abs(dist - radius) > RIM_RTOL * radius
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"contact_points[{k}]: lies {dist[k] - radius:+.3g} from the rim of a disk of radius "
            f"{radius:.4g}; put contact points on the rim"
        )
    normals = offset / dist[:, None]
    return center + radius * normals, normals


def normal_tangential(center, contact_points, forces):
    """Split rim forces into normal and tangential components.

    Parameters
    ----------
    center : (2,) or (K, 2) array_like
        The disk centre, or one centre per contact (contacts of several disks).
    contact_points, forces : (K, 2) array_like

    Returns
    -------
    normal : (K,) ndarray
        ``-F . n``: positive in compression (force pointing into the disk).
    tangential : (K,) ndarray
        ``F . t`` with ``t = (-n_y, n_x)`` (PHYSICS.md section 1).
    """
    points = as_float_array(contact_points, "contact_points").reshape(-1, 2)
    forces = as_float_array(forces, "forces").reshape(-1, 2)
    center = as_float_array(center, "center")
    if center.shape not in ((2,), points.shape):
        raise InputError(f"center: expected shape (2,) or {points.shape}, got {center.shape}")
    offset = points - center
    n = offset / np.hypot(offset[:, 0], offset[:, 1])[:, None]
    normal = -(forces * n).sum(axis=1)
    tangential = -forces[:, 0] * n[:, 1] + forces[:, 1] * n[:, 0]
    return normal, tangential


def equilibrium_residual(center, contact_points, forces):
    """Residual force (2,) and torque about ``center`` (scalar, x-cross-y sense)."""
    center = as_float_array(center, "center", shape=(2,))
    points = as_float_array(contact_points, "contact_points").reshape(-1, 2)
    forces = as_float_array(forces, "forces").reshape(-1, 2)
    arm = points - center
    force = forces.sum(axis=0)
    torque = float(np.sum(arm[:, 0] * forces[:, 1] - arm[:, 1] * forces[:, 0]))
    return force, torque


def check_equilibrium(center, radius, contact_points, forces, *, rtol=BALANCE_RTOL, name="disk"):
    """Raise :class:`UnbalancedForcesError` if the set is not in equilibrium.

    The residual force is compared with ``rtol`` times the largest force, the
    residual torque with ``rtol`` times the largest force times the radius.
    """
    center, radius, points, forces = _forces_and_points(center, radius, contact_points, forces)
    if len(forces) == 0:
        return
    force, torque = equilibrium_residual(center, points, forces)
    scale = float(np.max(np.hypot(forces[:, 0], forces[:, 1])))
    if scale == 0.0:
        return
    if np.hypot(*force) > rtol * scale or abs(torque) > rtol * scale * radius:
        raise UnbalancedForcesError(
            f"{name}: forces are not in equilibrium: residual force ({force[0]:.4g}, {force[1]:.4g}) N, "
            f"residual torque {torque:.4g} N*(length unit) (largest force {scale:.4g} N); "
            "give a balanced set or project it with project_to_equilibrium",
            force,
            torque,
        )


def equilibrium_matrix(center, contact_points):
    """The (3, 2K) matrix A with ``A f = (sum F_x, sum F_y, torque about center)``.

    ``f = (F_1x, F_1y, F_2x, ...)``; its null space is the balanced force sets.
    """
    center = as_float_array(center, "center", shape=(2,))
    arm = as_float_array(contact_points, "contact_points").reshape(-1, 2) - center
    constraints = np.zeros((3, 2 * len(arm)))
    constraints[0, 0::2] = 1.0
    constraints[1, 1::2] = 1.0
    constraints[2, 0::2] = -arm[:, 1]
    constraints[2, 1::2] = arm[:, 0]
    return constraints


def project_to_equilibrium(center, contact_points, forces):
    """The balanced force set nearest (least squares) to the given one.

    Minimises ``sum |F_k - F_k0|^2`` subject to zero resultant force and zero
    torque about ``center``: a linear projection ``f - A^T (A A^T)^+ A f``, computed
    with an orthonormal basis of the rows of A.

    Returns
    -------
    (K, 2) ndarray
        The projected forces.
    """
    forces = as_float_array(forces, "forces").reshape(-1, 2)
    constraints = equilibrium_matrix(center, contact_points)
    f = forces.reshape(-1)
    # Orthonormal basis of the constraints' row space (SVD): projecting with it keeps full
    # precision where A A^T is ill-conditioned (two nearly coincident or opposite points).
    _, singular, vt = np.linalg.svd(constraints, full_matrices=False)
    basis = vt[singular > 1e-12 * singular.max()]
    return (f - basis.T @ (basis @ f)).reshape(-1, 2)


def disk_stress(x, y, *, center, radius, thickness, contact_points, forces, rtol=BALANCE_RTOL):
    """Plane-stress field of a disk under balanced rim point forces.

    Parameters
    ----------
    x, y : array_like
        Evaluation points (any broadcastable shapes), same length unit as ``radius``.
    center : (2,) array_like
        Disk centre.
    radius : float
        Disk radius R (> 0).
    thickness : float
        Disk thickness t (> 0), same length unit.
    contact_points : (K, 2) array_like
        Points where the forces act; projected radially onto the rim.
    forces : (K, 2) array_like
        Forces acting on the disk, N. Must balance within ``rtol``.
    rtol : float
        Tolerance of :func:`check_equilibrium`.

    Returns
    -------
    sxx, syy, sxy : ndarray
        Stress components (N per length unit squared), tension positive.

    Notes
    -----
    Finite everywhere: at a load point itself the singular Flamant term is
    evaluated with ``|r|`` floored at ``1e-9 R``. Valid inside the disk only.
    """
    center, radius, points, forces = _forces_and_points(center, radius, contact_points, forces)
    thickness = positive_number(thickness, "thickness")
    points, normals = rim_points(center, radius, points)
    check_equilibrium(center, radius, points, forces, rtol=rtol)

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    shape = np.broadcast_shapes(x.shape, y.shape)
    sxx = np.zeros(shape)
    syy = np.zeros(shape)
    sxy = np.zeros(shape)
    floor = (1e-9 * radius) ** 2
    for (px, py), (fx, fy) in zip(points, forces):
        rx = x - px
        ry = y - py
        r2 = np.maximum(rx * rx + ry * ry, floor)
        # Flamant radial field: -(2/(pi t)) (F.r) r r / |r|^4
        w = (fx * rx + fy * ry) / (r2 * r2)
        sxx -= w * rx * rx
        syy -= w * ry * ry
        sxy -= w * rx * ry
    scale = 2.0 / (np.pi * thickness)
    sxx *= scale
    syy *= scale
    sxy *= scale
    # Isotropic term that makes the rim traction-free (PHYSICS.md section 2).
    iso = float(np.sum(-(forces * normals).sum(axis=1))) / (np.pi * 2.0 * radius * thickness)
    sxx += iso
    syy += iso
    return sxx, syy, sxy


def mean_disk_stress(center, radius, thickness, contact_points, forces):
    """The disk's stress averaged over its area, from its rim forces alone (Hill; seed Part I
    eq. 4.7 for one disk): ``sigma_ij = (1 / (pi R^2 t)) sum_k x_i^k F_j^k``, tension positive.

    It is the mean of :func:`disk_stress` over the disk (tested by quadrature), and needs no
    field: the per-particle stress of granular physics, whose major principal direction and
    pressure ``-(sigma_xx + sigma_yy) / 2`` label force chains.

    Parameters
    ----------
    center : (2,) array_like
    radius, thickness : float
        Same length unit as ``center``; the stress is in force per that unit squared.
    contact_points : (K, 2) array_like
        Where the forces act (on or near the rim), same unit.
    forces : (K, 2) array_like
        The forces on the disk, in balance.

    Returns
    -------
    (2, 2) ndarray
        ``[[s_xx, s_xy], [s_xy, s_yy]]``, symmetric: the antisymmetric part of ``sum x F``
        (the torque, zero in balance) is left out.
    """
    center, radius, points, forces = _forces_and_points(center, radius, contact_points, forces)
    thickness = positive_number(thickness, "thickness")
    return mean_disk_stresses(center[None, :], np.array([radius]), thickness, np.zeros(len(points), dtype=np.int64),
                              points, forces)[0]


def mean_disk_stresses(centers, radii, thickness, owner, contact_points, forces):
    """:func:`mean_disk_stress` of many disks at once: ``(N, 2, 2)``, the force ``k`` acting on
    disk ``owner[k]`` at ``contact_points[k]`` (a disk with no force gets zeros). The sums run
    by ``np.bincount``, so a packing of 1e5 disks takes one pass over its contacts."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    radii = np.asarray(radii, dtype=np.float64)
    owner = np.asarray(owner, dtype=np.int64)
    arm = np.asarray(contact_points, dtype=np.float64).reshape(-1, 2) - centers[owner]
    forces = np.asarray(forces, dtype=np.float64).reshape(-1, 2)
    n = len(centers)
    moment = np.empty((n, 2, 2))
    for i in range(2):
        for j in range(2):
            moment[:, i, j] = np.bincount(owner, arm[:, i] * forces[:, j], minlength=n)
    return 0.5 * (moment + moment.transpose(0, 2, 1)) / (np.pi * radii * radii * thickness)[:, None, None]


def _unit_field_inputs(x, y, center, radius, thickness, contact_points):
    """The checked inputs of the unit fields: rim points, x, y (float), their broadcast shape,
    the radius and the thickness."""
    center = as_float_array(center, "center", shape=(2,))
    radius = positive_number(radius, "radius")
    thickness = positive_number(thickness, "thickness")
    points, _ = rim_points(center, radius, as_float_array(contact_points, "contact_points").reshape(-1, 2))
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    return points, x, y, np.broadcast_shapes(x.shape, y.shape), radius, thickness


def isochromatic_unit_fields(x, y, *, center, radius, thickness, contact_points):
    """What the isochromatics see of a unit force at each rim point: ``sxx - syy`` and
    ``2 sxy`` of a unit force along x, then along y, at each of the K points.

    The isotropic term of :func:`disk_stress` cancels in both, so they are the Flamant fields
    alone, and each single force has them even though it cannot be loaded alone. For a
    balanced set F the two quantities are ``F.ravel() @ difference`` and ``F.ravel() @ shear``:
    a fit over many trial sets evaluates the 2K fields once. The full-field fit uses these and
    the renderer :func:`disk_stress`: the same physics by separate code, so a render-then-fit
    round trip checks one against the other (and a test checks their superposition).

    Returns
    -------
    difference, shear : (2K, ...) ndarray
        Rows 2k and 2k + 1 belong to the x and y unit forces at point k (N per length unit
        squared per N), over the broadcast shape of x and y.
    """
    points, x, y, shape, radius, thickness = _unit_field_inputs(x, y, center, radius, thickness, contact_points)
    difference = np.empty((2 * len(points),) + shape)
    shear = np.empty((2 * len(points),) + shape)
    floor = (1e-9 * radius) ** 2
    scale = 2.0 / (np.pi * thickness)
    for k, (px, py) in enumerate(points):
        rx = x - px
        ry = y - py
        r2 = np.maximum(rx * rx + ry * ry, floor)
        # Flamant (disk_stress): sigma = -(2/(pi t)) (F.r) r r / |r|^4, so for F = e_x:
        # sxx - syy = -(2/(pi t)) rx (rx^2 - ry^2) / |r|^4 and 2 sxy = -(2/(pi t)) rx 2 rx ry / |r|^4.
        q = scale / (r2 * r2)
        a = (rx * rx - ry * ry) * q
        b = 2.0 * rx * ry * q
        difference[2 * k] = -rx * a
        difference[2 * k + 1] = -ry * a
        shear[2 * k] = -rx * b
        shear[2 * k + 1] = -ry * b
    return difference, shear


def _conjugate_offsets(points, x, y, radius):
    """Per rim point k: ``k, rx, ry`` (the offsets of x, y from it) and ``zb = rx - i ry``,
    kept off zero by 1e-9 of the radius (the fields' closed forms divide by its powers)."""
    floor = 1e-9 * radius
    for k, (px, py) in enumerate(points):
        rx = x - px
        ry = y - py
        zb = rx - 1j * ry
        yield k, rx, ry, np.where(np.abs(zb) < floor, floor, zb)


def isochromatic_unit_gradients(x, y, *, center, radius, thickness, contact_points):
    """The spatial gradients of :func:`isochromatic_unit_fields`: d/dx and d/dy of
    ``sxx - syy`` and of ``2 sxy`` for the unit forces along x, then y, at each rim point.

    In complex form the Flamant fields are ``W = D + i T = -(2/(pi t)) (F.r) / conj(z)^2``,
    z = (x - px) + i (y - py): for F = e_x ``W = -s rx zb^-2`` (s = 2/(pi t), zb = conj z), so
    ``dW/dx = -s (zb^-2 - 2 rx zb^-3)`` and ``dW/dy = -s (2 i rx zb^-3)``; for F = e_y
    ``dW/dx = s 2 ry zb^-3`` and ``dW/dy = -s (zb^-2 + 2 i ry zb^-3)``. What the fit's model of
    a camera's blur needs (the fringe order's gradient, :func:`..optics.blur_attenuation`).

    Returns
    -------
    d_difference_dx, d_difference_dy, d_shear_dx, d_shear_dy : (2K, ...) ndarray
        Rows as in :func:`isochromatic_unit_fields`, per length unit.
    """
    points, x, y, shape, radius, thickness = _unit_field_inputs(x, y, center, radius, thickness, contact_points)
    along_x = np.empty((2 * len(points),) + shape, dtype=np.complex128)
    along_y = np.empty_like(along_x)
    scale = 2.0 / (np.pi * thickness)
    for k, rx, ry, zb in _conjugate_offsets(points, x, y, radius):
        inv2 = 1.0 / (zb * zb)
        inv3 = inv2 / zb
        along_x[2 * k] = -scale * (inv2 - 2.0 * rx * inv3)
        along_y[2 * k] = -scale * (2j * rx * inv3)
        along_x[2 * k + 1] = scale * 2.0 * ry * inv3
        along_y[2 * k + 1] = -scale * (inv2 + 2j * ry * inv3)
    return along_x.real, along_y.real, along_x.imag, along_y.imag


def isochromatic_unit_hessians(x, y, *, center, radius, thickness, contact_points):
    """The second spatial derivatives of :func:`isochromatic_unit_fields`.

    From the complex form of :func:`isochromatic_unit_gradients` (W = D + i T, zb = conj z,
    d zb / dx = 1, d zb / dy = -i): for F = e_x, ``W_xx = -s (6 rx zb^-4 - 4 zb^-3)``,
    ``W_xy = -s (2 i zb^-3 - 6 i rx zb^-4)``, ``W_yy = 6 s rx zb^-4``; for F = e_y,
    ``W_xx = -6 s ry zb^-4``, ``W_xy = 2 s (zb^-3 + 3 i ry zb^-4)``,
    ``W_yy = -s (4 i zb^-3 - 6 ry zb^-4)``. What the fit's model of a camera's blur needs for
    the curvature of the fringe order (a Gaussian's average over a quadratic order field).

    Returns
    -------
    d_difference_dxx, d_difference_dxy, d_difference_dyy, d_shear_dxx, d_shear_dxy, d_shear_dyy : (2K, ...) ndarray
        Rows as in :func:`isochromatic_unit_fields`, per length unit squared.
    """
    points, x, y, shape, radius, thickness = _unit_field_inputs(x, y, center, radius, thickness, contact_points)
    xx = np.empty((2 * len(points),) + shape, dtype=np.complex128)
    xy = np.empty_like(xx)
    yy = np.empty_like(xx)
    scale = 2.0 / (np.pi * thickness)
    for k, rx, ry, zb in _conjugate_offsets(points, x, y, radius):
        inv3 = 1.0 / (zb * zb * zb)
        inv4 = inv3 / zb
        xx[2 * k] = -scale * (6.0 * rx * inv4 - 4.0 * inv3)
        xy[2 * k] = -scale * (2j * inv3 - 6j * rx * inv4)
        yy[2 * k] = 6.0 * scale * rx * inv4
        xx[2 * k + 1] = -6.0 * scale * ry * inv4
        xy[2 * k + 1] = 2.0 * scale * (inv3 + 3j * ry * inv4)
        yy[2 * k + 1] = -scale * (4j * inv3 - 6.0 * ry * inv4)
    return xx.real, xy.real, yy.real, xx.imag, xy.imag, yy.imag


def principal_stress_difference(sxx, syy, sxy):
    """Isochromatic quantity sigma_1 - sigma_2 = sqrt((sxx - syy)^2 + 4 sxy^2) (>= 0)."""
    sxx = np.asarray(sxx, dtype=np.float64)
    syy = np.asarray(syy, dtype=np.float64)
    sxy = np.asarray(sxy, dtype=np.float64)
    return np.sqrt((sxx - syy) ** 2 + 4.0 * sxy * sxy)
