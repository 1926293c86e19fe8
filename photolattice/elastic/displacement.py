"""Disk displacements for the lattice bar areas (seed Part I 3.1.6, Appendix A1).

Plane stress throughout; for plane strain pass the moduli from
:func:`plane_strain_moduli`. PHYSICS.md section 4.

The shortening along the load axis of a disk under point loads is
logarithmically infinite. We regularise it with Hertzian contacts of half-width
``a`` at the two poles (:func:`diametral_shortening`), not with the seed's
yield-point extrapolation of A1.8-A1.10; this one function holds that choice.
"""

import numpy as np

from .._shared.validation import positive_number


def plane_strain_moduli(youngs_modulus, poisson_ratio):
    """(E', nu') = (E / (1 - nu^2), nu / (1 - nu)) for plane-strain use of plane-stress formulas."""
    return youngs_modulus / (1.0 - poisson_ratio**2), poisson_ratio / (1.0 - poisson_ratio)


def hertz_half_width(force, thickness, radii, youngs_moduli, poisson_ratios):
    """Half-width a of the Hertzian contact strip between two cylinders (or a cylinder and a wall).

    ``a = sqrt(4 P R* / (pi t E*))`` with ``1/R* = sum 1/R_i`` and
    ``1/E* = sum (1 - nu_i^2) / E_i``. A flat wall has radius ``numpy.inf``.

    Parameters
    ----------
    force : float
        Contact force P, N (>= 0).
    thickness : float
        Contact length t, m.
    radii, youngs_moduli, poisson_ratios : sequence of 2 floats
        Of the two bodies.
    """
    force = positive_number(force, "force", allow_zero=True)
    thickness = positive_number(thickness, "thickness")
    inv_radius = sum(0.0 if np.isinf(r) else 1.0 / positive_number(r, "radius") for r in radii)
    if inv_radius == 0:
        raise ValueError("radii: at least one body must be curved")
    inv_modulus = sum((1.0 - nu**2) / positive_number(e, "youngs_modulus")
                      for e, nu in zip(youngs_moduli, poisson_ratios))
    return float(np.sqrt(4.0 * force / inv_radius / (np.pi * thickness / inv_modulus)))


def diametral_expansion(force, youngs_modulus, poisson_ratio, thickness):
    """Increase of the diameter perpendicular to two diametral point loads P.

    ``dD = (P / (pi E t)) (4 - pi + pi nu)``: the integral of eps_xx along the
    diameter across the load axis; exact for point loads.
    """
    return force / (np.pi * youngs_modulus * thickness) * (4.0 - np.pi + np.pi * poisson_ratio)


def diametral_shortening(force, radius, youngs_modulus, poisson_ratio, thickness, half_width):
    """Shortening of the loaded diameter under two Hertzian contacts of half-width ``a``.

    ``dD = (2P / (pi E t)) (2 ln(4R/a) - 1)`` (plane stress). ``poisson_ratio``
    is accepted for a uniform signature; to this order the result does not depend on it.
    """
    del poisson_ratio
    half_width = positive_number(half_width, "half_width")
    return 2.0 * force / (np.pi * youngs_modulus * thickness) * (2.0 * np.log(4.0 * radius / half_width) - 1.0)


def hertz_core_radius(half_width, poisson_ratio):
    """Distance at which a load point's own Flamant displacement is evaluated.

    The displacement of a load point under its own point force is logarithmically
    infinite. Evaluating the Flamant log term at ``rho0 = (a / 2) exp(nu / 2)``
    makes the superposition of :func:`rim_displacements` give exactly the
    Hertz-regularised shortening of :func:`diametral_shortening` for a diametral
    pair: ``(2P/(pi E t)) [2 ln(2R/rho0) - (1 - nu)] = (2P/(pi E t)) [2 ln(4R/a) - 1]``.
    This is the one place that choice is made (PHYSICS.md section 4).
    """
    return 0.5 * np.asarray(half_width, dtype=np.float64) * np.exp(0.5 * poisson_ratio)


def _flamant_unit_fields(dx, dy, mx, my, youngs_modulus, poisson_ratio, thickness):
    """Plane-stress Flamant displacements of unit forces along the inward normal and the tangent.

    ``(dx, dy)`` is the offset of the field point from the load point, ``(mx, my)``
    the inward unit normal there (the tangent is ``t = (-n_y, n_x) = (my, -mx)``,
    PHYSICS.md section 1). With theta measured from the force direction and
    ``k = F / (pi E t)`` (rigid-body terms dropped; they change no chord length):
        u_r     = -k [2 cos(theta) ln r + (1 - nu) theta sin(theta)]
        u_theta =  k [2 sin(theta) ln r + (1 + nu) sin(theta) - (1 - nu) theta cos(theta)]
    Field points lie in the disk, so the angle ``phi`` from the inward normal is in
    (-pi/2, pi/2) and theta = phi (normal force) or phi + pi/2 (tangential force)
    never crosses the branch cut. Returns ``(u_normal, u_tangential)``, each a pair
    ``(ux, uy)`` per unit force.
    """
    nu = poisson_ratio
    k = 1.0 / (np.pi * youngs_modulus * thickness)
    r = np.hypot(dx, dy)
    log_r = np.log(r)
    # phi: angle of the offset measured from the inward normal, counter-clockwise.
    phi = np.arctan2(mx * dy - my * dx, mx * dx + my * dy)
    er_x, er_y = dx / r, dy / r
    et_x, et_y = -er_y, er_x
    fields = []
    for theta in (phi, phi + 0.5 * np.pi):
        sin_t, cos_t = np.sin(theta), np.cos(theta)
        u_r = -k * (2.0 * cos_t * log_r + (1.0 - nu) * theta * sin_t)
        u_t = k * (2.0 * sin_t * log_r + (1.0 + nu) * sin_t - (1.0 - nu) * theta * cos_t)
        fields.append((u_r * er_x + u_t * et_x, u_r * er_y + u_t * et_y))
    return fields


def rim_displacements(offsets, forces, *, radius, youngs_modulus, poisson_ratio, thickness,
                      core_radius):
    """Displacements of the contact points of disks under balanced rim forces (Part I 3.1.6).

    The superposition of eqs. 3.15-3.18, done exactly: one Flamant field per force
    plus the isotropic term of the Michell solution (see :mod:`.michell`),
    evaluated at every contact point of the same disk. A point's own force is
    evaluated at ``core_radius`` (:func:`hertz_core_radius`) inside the rim along
    the normal, the other forces at their true distances. Vectorised over disks.

    Parameters
    ----------
    offsets : (D, K, 2) array_like
        Contact points relative to their disk's centre, on the rim (m). Disks with
        fewer than K points pad with any rim points carrying zero force.
    forces : (D, K, 2) array_like
        Forces on the disks at those points (N); each disk's set must balance.
    radius : float or (D,) array_like
        Disk radii, m.
    youngs_modulus, poisson_ratio : float or (D,) array_like
        Plane-stress moduli of each disk.
    thickness : float
        Disk thickness, m.
    core_radius : (D, K) array_like
        Self-term distance of each point, m (> 0).

    Returns
    -------
    (D, K, 2) ndarray
        Displacements of the points, up to a rigid-body motion of each disk.
    """
    rim = RimDisplacements(offsets, radius=radius, youngs_modulus=youngs_modulus, poisson_ratio=poisson_ratio,
                           thickness=thickness)
    return rim(forces, core_radius)


class RimDisplacements:
    """:func:`rim_displacements` for fixed points, many force sets (the area iterations of eq. 3.19).

    The Flamant fields between two different points depend on the geometry alone and are
    computed once; each call adds the self terms, which depend on the forces through the
    Hertz core radius. The numbers are those of :func:`rim_displacements`.
    """

    def __init__(self, offsets, *, radius, youngs_modulus, poisson_ratio, thickness):
        offsets = np.asarray(offsets, dtype=np.float64)
        n_disks = offsets.shape[0]
        self.offsets = offsets
        self.radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n_disks,))
        self.modulus = np.broadcast_to(np.asarray(youngs_modulus, dtype=np.float64), (n_disks,))
        self.nu = np.broadcast_to(np.asarray(poisson_ratio, dtype=np.float64), (n_disks,))
        self.thickness = thickness
        self.normals = offsets / np.hypot(offsets[..., 0], offsets[..., 1])[..., None]
        self.inward = -self.normals
        # Pairwise offsets field point a minus load point b: (D, Ka, Kb); the diagonal (a
        # point's own force) is filled per call.
        dx = offsets[:, :, None, 0] - offsets[:, None, :, 0]
        dy = offsets[:, :, None, 1] - offsets[:, None, :, 1]
        self.same = np.eye(offsets.shape[1], dtype=bool)[None]
        # Any point off the load point stands in on the diagonal until the call's self terms.
        dx = np.where(self.same, self.inward[:, None, :, 0], dx)
        dy = np.where(self.same, self.inward[:, None, :, 1], dy)
        self.fields = _flamant_unit_fields(dx, dy, self.inward[:, None, :, 0], self.inward[:, None, :, 1],
                                           self.modulus[:, None, None], self.nu[:, None, None], thickness)

    def __call__(self, forces, core_radius):
        offsets, inward, normals = self.offsets, self.inward, self.normals
        forces = np.asarray(forces, dtype=np.float64)
        core = np.broadcast_to(np.asarray(core_radius, dtype=np.float64), offsets.shape[:2])
        f_normal = (forces * inward).sum(axis=-1)                          # (D, K)
        f_tangent = forces[..., 0] * normals[..., 1] * -1.0 + forces[..., 1] * normals[..., 0]
        # A point's own force is evaluated at core_radius from it along the inward normal: the
        # same gauge (branch of theta, rigid terms) as at every other point, so the chord changes
        # do not depend on it (a log-only self term would break mirror symmetry by a
        # tangential-force translation).
        own = _flamant_unit_fields(inward[..., 0] * core, inward[..., 1] * core, inward[..., 0], inward[..., 1],
                                   self.modulus[:, None], self.nu[:, None], self.thickness)
        (unx, uny), (utx, uty) = [[np.where(self.same, o[:, None, :], f) for o, f in zip(own_pair, pair)]
                                  for own_pair, pair in zip(own, self.fields)]
        fn = f_normal[:, None, :]
        ft = f_tangent[:, None, :]
        ux = (unx * fn + utx * ft).sum(axis=2)
        uy = (uny * fn + uty * ft).sum(axis=2)
        # Isotropic Michell term: sigma0 = sum(N) / (2 pi R t), strain sigma0 (1 - nu) / E.
        sigma0 = f_normal.sum(axis=1) / (2.0 * np.pi * self.radius * self.thickness)
        strain = sigma0 * (1.0 - self.nu) / self.modulus
        ux += strain[:, None] * offsets[..., 0]
        uy += strain[:, None] * offsets[..., 1]
        return np.stack([ux, uy], axis=-1)


def disk_displacement(x, y, *, center, contact_points, forces, radius, youngs_modulus,
                      poisson_ratio, thickness):
    """Displacement field inside one disk under balanced rim point forces (interior points).

    The field of :func:`rim_displacements` at arbitrary points strictly inside the
    disk (up to a rigid-body motion). Its strains are those of
    :func:`photolattice.elastic.michell.disk_stress` through Hooke's law (tested).

    Returns
    -------
    ux, uy : ndarray
        Displacements, same unit as ``radius`` (forces in N, moduli in Pa).
    """
    center = np.asarray(center, dtype=np.float64)
    points = np.asarray(contact_points, dtype=np.float64).reshape(-1, 2) - center
    forces = np.asarray(forces, dtype=np.float64).reshape(-1, 2)
    x = np.asarray(x, dtype=np.float64) - center[0]
    y = np.asarray(y, dtype=np.float64) - center[1]
    normals = points / np.hypot(points[:, 0], points[:, 1])[:, None]
    f_normal = -(forces * normals).sum(axis=1)
    f_tangent = -forces[:, 0] * normals[:, 1] + forces[:, 1] * normals[:, 0]
    ux = np.zeros(np.broadcast_shapes(x.shape, y.shape))
    uy = np.zeros_like(ux)
    for p, n, fn, ft in zip(points, normals, f_normal, f_tangent):
        (unx, uny), (utx, uty) = _flamant_unit_fields(
            x - p[0], y - p[1], -n[0], -n[1], youngs_modulus, poisson_ratio, thickness)
        ux += unx * fn + utx * ft
        uy += uny * fn + uty * ft
    strain = f_normal.sum() / (2.0 * np.pi * radius * thickness) * (1.0 - poisson_ratio) / youngs_modulus
    return ux + strain * x, uy + strain * y
