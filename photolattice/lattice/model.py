"""The lattice type model under the vertical load (Part I 3.1, 4.4-4.5; flow chart Fig. 3.13).

One analysis, in the seed's order:

1. initial areas ``A = P L / (E delta)`` from a disk under a diametral load P
   (3.1.1, Fig. 3.2);
2. solve the truss; bars in tension get zero force and the area AWBAR = 1e-8 x the
   largest area, and the unbalanced forces are redistributed by solving again
   (3.1.6);
3. contacts whose shear ratio exceeds mu get their excess ``dS = (r - mu) N``
   (eq. 3.20) redistributed as initial bar forces, resolved into the bars of each
   disk at the contact by their stiffnesses with the back nodes held (3.1.7, Fig.
   3.8), until every ratio is <= mu within ``friction_rtol``;
4. new areas from eq. 3.19 with the elastic disk's chord shortenings under the
   current contact forces (superposition of 3.1.6, exact here); repeat from 2 until
   the largest area changes by < ``area_rtol`` of the largest area.
"""

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._shared.errors import InputError, NumericalError
from .._shared.validation import positive_number
from ..elastic import diametral_shortening, hertz_core_radius, hertz_half_width, rim_displacements
from .contacts import DEFAULT_GAP_RTOL, WALL_CODES, FloatingDisksError, find_contacts, floating_disks
from .solver import TrussSolver
from .truss import build_lattice

#: Weak-bar area relative to the largest disk-bar area (Part I 3.1.6, 3.3.2).
AWBAR_RATIO = 1e-8
#: Platen-bar area relative to the largest disk-bar area (Part I 3.3.2).
PLATEN_RATIO = 1e6


@dataclass(frozen=True)
class DiskMaterial:
    """What the lattice needs of the disks' material (SI units)."""

    youngs_modulus_Pa: float
    poisson_ratio: float
    friction_coefficient: float
    thickness_m: float
    name: str = "material"

    def __post_init__(self):
        positive_number(self.youngs_modulus_Pa, "youngs_modulus_Pa")
        positive_number(self.thickness_m, "thickness_m")
        positive_number(self.friction_coefficient, "friction_coefficient", allow_zero=True)
        if not -1.0 < float(self.poisson_ratio) < 0.5:
            raise InputError(f"poisson_ratio: must be in (-1, 0.5), got {self.poisson_ratio!r}")


@dataclass
class LatticeState:
    """A solved lattice and the contact forces read from it.

    Attributes
    ----------
    packing, lattice, material
    areas : (B,) ndarray
        Bar areas, m^2 (weak bars at AWBAR, platen bars at 1e6 x the largest).
    weak : (B,) bool ndarray
        Bars set to AWBAR because they went into tension.
    bar_forces : (B,) ndarray
        Axial forces, compression positive, N.
    initial_forces : (B,) ndarray
        Initial bar forces from the friction redistribution, N.
    slot_forces : (D * n_max, 2) ndarray
        Force on each disk at each of its nodes (eqs. 3.12-3.13 before resolving).
    normal_N, shear_N : (K, 2) ndarray
        Normal (compression positive) and shear force at each contact on its two
        sides (column 0: ``contacts.disk``, column 1: ``contacts.other``; NaN for walls).
    u : (2M,) ndarray
        Nodal displacements, m.
    report : dict
        Iteration counts, residuals, timings.
    """

    packing: object
    lattice: object
    material: DiskMaterial
    vertical_load_N: float
    areas: np.ndarray
    weak: np.ndarray
    bar_forces: np.ndarray
    initial_forces: np.ndarray
    slot_forces: np.ndarray
    normal_N: np.ndarray
    shear_N: np.ndarray
    u: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def shear_ratio(self):
        """|S| / N at each contact (eq. 3.14), side of ``contacts.disk``; NaN where N <= 0."""
        n, s = self.normal_N[:, 0], self.shear_N[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(n > 0, np.abs(s) / n, np.nan)


def _slot_tables(lattice, packing):
    """For each contact, its slot on each side, and each slot's outward normal."""
    n_disks, n_max = lattice.disk_nodes.shape
    contacts = lattice.contacts
    slot_of = np.full((len(contacts), 2), -1, dtype=np.int64)
    flat_nodes = lattice.disk_nodes.ravel()
    slot_disk = np.repeat(np.arange(n_disks), n_max)
    valid = flat_nodes >= 0
    node_contact = np.where(valid, lattice.node_contact[np.where(valid, flat_nodes, 0)], -1)
    for slot in np.flatnonzero(node_contact >= 0):
        k = node_contact[slot]
        side = 0 if contacts.disk[k] == slot_disk[slot] else 1
        slot_of[k, side] = slot
    centres = np.column_stack([packing.x_m, packing.y_m])
    offset = np.zeros((n_disks * n_max, 2))
    offset[valid] = lattice.node_xy[flat_nodes[valid]] - centres[slot_disk[valid]]
    normal = np.zeros_like(offset)
    norm = np.hypot(offset[valid, 0], offset[valid, 1])
    normal[valid] = offset[valid] / norm[:, None]
    return slot_of, offset, normal, valid


def _slot_forces(lattice, bar_forces, direction, n_slots):
    """Force on each disk at each node: sum of its bars' forces along the bar (eqs. 3.12-3.13)."""
    forces = np.zeros((n_slots, 2))
    disk_bar = ~lattice.is_platen_bar
    s0, s1 = lattice.bar_slots[disk_bar, 0], lattice.bar_slots[disk_bar, 1]
    push = bar_forces[disk_bar, None] * direction[disk_bar]
    np.add.at(forces, s0, push)      # a compressed bar pushes its back node towards the fore node's side
    np.add.at(forces, s1, -push)
    return forces


def _normal_shear(slot_forces, slot_normal, slots):
    """Normal (``-F . n``) and shear (``F . t``, ``t = (-n_y, n_x)``) at the given slots."""
    f = slot_forces[slots]
    n = slot_normal[slots]
    return -(f * n).sum(axis=1), -f[:, 0] * n[:, 1] + f[:, 1] * n[:, 0]


def _initial_areas(packing, material, load_per_contact):
    """A = P L / (E delta) for a disk of the mean diameter under P (Part I 3.1.1, Fig. 3.2)."""
    radius = float(np.mean(packing.r_m))
    e, nu, t = material.youngs_modulus_Pa, material.poisson_ratio, material.thickness_m
    a = hertz_half_width(load_per_contact, t, (radius, radius), (e, e), (nu, nu))
    delta = diametral_shortening(load_per_contact, radius, e, nu, t, a)
    return load_per_contact * 2 * radius / (e * delta)


def _disk_bar_areas(state_parts, lattice, packing, material, length, direction, slot_offset,
                    slot_valid, contact_radius):
    """Areas of eq. 3.19 from the elastic disks' chord shortenings under the current forces."""
    slot_forces, bar_forces = state_parts
    n_disks, n_max = lattice.disk_nodes.shape
    e, nu, t = material.youngs_modulus_Pa, material.poisson_ratio, material.thickness_m
    offsets = slot_offset.reshape(n_disks, n_max, 2).copy()
    forces = slot_forces.reshape(n_disks, n_max, 2)
    valid = slot_valid.reshape(n_disks, n_max)
    radius = packing.r_m
    # Padding slots: distinct rim points carrying no force.
    pad_angle = np.arange(n_max) * 2 * np.pi / n_max + 0.123
    pad = radius[:, None, None] * np.stack([np.cos(pad_angle), np.sin(pad_angle)], axis=-1)[None]
    offsets = np.where(valid[..., None], offsets, pad)
    normal_force = np.clip(-(forces * offsets).sum(axis=-1) / radius[:, None], 0.0, None)
    # Hertz half-width a = sqrt(4 P R* / (pi t E*)) (elastic.hertz_half_width), one per contact.
    e_star = e / (2 * (1 - nu**2))
    half_width = np.sqrt(4 * normal_force * contact_radius.reshape(n_disks, n_max) / (np.pi * t * e_star))
    core = hertz_core_radius(np.maximum(half_width, 1e-9 * radius[:, None]), nu)
    u = rim_displacements(offsets, forces, radius=radius, youngs_modulus=e, poisson_ratio=nu,
                          thickness=t, core_radius=core).reshape(-1, 2)
    disk_bar = np.flatnonzero(~lattice.is_platen_bar)
    s0, s1 = lattice.bar_slots[disk_bar, 0], lattice.bar_slots[disk_bar, 1]
    shortening = ((u[s0] - u[s1]) * direction[disk_bar]).sum(axis=1)
    f = bar_forces[disk_bar]
    with np.errstate(divide="ignore", invalid="ignore"):
        area = f * length[disk_bar] / (e * shortening)
    usable = (f > 0) & (shortening > 0) & np.isfinite(area)
    return disk_bar, area, usable


def solve_vertical_load(packing, material, vertical_load_N, *, gap_rtol=DEFAULT_GAP_RTOL,
                        friction_rtol=1e-4, area_rtol=1e-6, tension_rtol=1e-9,
                        max_area_iterations=30, max_friction_iterations=100, progress=None):
    """Contact forces of ``packing`` under a vertical platen load (Part I 4.4-4.5).

    Parameters
    ----------
    packing : Packing
    material : DiskMaterial
    vertical_load_N : float
        Total load on the platen, N (> 0); shared equally by its top-chord nodes (4.5).
    gap_rtol : float
        Contact tolerance (:func:`.contacts.find_contacts`).
    friction_rtol : float
        Friction iterations stop when every shear ratio is <= mu (1 + friction_rtol).
    area_rtol : float
        Area iterations (eq. 3.19) stop when no area changes by more than this times the largest.
    tension_rtol : float
        A bar force below ``-tension_rtol`` times the largest bar force is tension.
    progress : callable, optional
        Called as ``progress(stage, iteration, change)`` after each area iteration.

    Returns
    -------
    LatticeState

    Raises
    ------
    InputError
        Zero or negative load, overlapping disks, no disk under the platen.
    FloatingDisksError
        Disks that no load path holds (remove them, e.g. with :func:`remove_floating`).
    NumericalError
        Iterations that do not converge, or a singular lattice.
    """
    started = time.perf_counter()
    if not isinstance(vertical_load_N, (int, float)) or not vertical_load_N > 0:
        raise InputError(f"vertical_load_N: must be a load > 0 N, got {vertical_load_N!r}")
    vertical_load_N = float(vertical_load_N)
    contacts = find_contacts(packing, gap_rtol=gap_rtol)
    floating = floating_disks(len(packing), contacts)
    if len(floating):
        ids = packing.disk_id[floating]
        shown = ", ".join(str(i) for i in ids[:20]) + (" ..." if len(ids) > 20 else "")
        raise FloatingDisksError(
            f"packing: {len(ids)} disk(s) are not held by any load path (fewer than two contacts, or "
            f"not connected to the bottom or side walls): {shown}; remove them (rattlers) or "
            "raise the contact tolerance",
            ids.tolist(),
        )
    lattice = build_lattice(packing, contacts)
    e, mu = material.youngs_modulus_Pa, material.friction_coefficient
    length, direction = lattice.bar_geometry()
    n_slots = lattice.disk_nodes.size
    slot_of, slot_offset, slot_normal, slot_valid = _slot_tables(lattice, packing)
    platen = lattice.is_platen_bar
    disk_bar = ~platen

    # Radius R* of each slot's contact (for the Hertz core of eq. 3.19's displacements).
    slot_disk = np.repeat(np.arange(len(packing)), lattice.disk_nodes.shape[1])
    contact_radius = packing.r_m[slot_disk].copy()
    for side in (0, 1):
        rows = np.flatnonzero(slot_of[:, side] >= 0)
        other = np.where(side == 0, contacts.other[rows], contacts.disk[rows])
        r_self = packing.r_m[slot_disk[slot_of[rows, side]]]
        r_other = np.where(other >= 0, packing.r_m[np.maximum(other, 0)], np.inf)
        contact_radius[slot_of[rows, side]] = 1.0 / (1.0 / r_self + 1.0 / r_other)

    loads = np.zeros(2 * lattice.n_nodes)
    loads[2 * lattice.top_chord + 1] = -vertical_load_N / len(lattice.top_chord)
    n_top = len(lattice.top_chord)

    base_area = _initial_areas(packing, material, vertical_load_N / n_top)
    disk_area = np.full(int(disk_bar.sum()), base_area)
    weak = np.zeros(lattice.n_bars, dtype=bool)
    prestress = np.zeros(lattice.n_bars)

    def areas_now():
        strong_max = float(np.max(disk_area[~weak[disk_bar]])) if np.any(~weak[disk_bar]) else base_area
        areas = np.empty(lattice.n_bars)
        areas[disk_bar] = np.where(weak[disk_bar], AWBAR_RATIO * strong_max, disk_area)
        areas[platen] = PLATEN_RATIO * strong_max
        return areas

    counts = {"area_iterations": 0, "tension_passes": 0, "friction_passes": 0,
              "friction_solves": 0, "factorisations": 0}
    residuals = []
    timings = {"factorise_s": 0.0, "solve_s": 0.0, "areas_s": 0.0}
    friction_converged = True
    contact_slots = slot_of[:, 0]
    has_b = slot_of[:, 1] >= 0
    transfer = np.zeros(len(contacts))          # friction transfers (eq. 3.20), N, warm-started
    active = np.zeros(len(contacts), dtype=bool)
    slide_sign = np.zeros(len(contacts))

    def factorise():
        t0 = time.perf_counter()
        solver = TrussSolver(lattice, areas_now(), e)
        timings["factorise_s"] += time.perf_counter() - t0
        counts["factorisations"] += 1
        return solver

    def state_of(solver, initial_forces):
        t0 = time.perf_counter()
        u, bar_forces = solver.solve(loads, initial_forces=initial_forces)
        timings["solve_s"] += time.perf_counter() - t0
        residuals.append(solver.last_residual)
        slot_forces = _slot_forces(lattice, bar_forces, direction, n_slots)
        normal, shear = _normal_shear(slot_forces, slot_normal, contact_slots)
        return u, bar_forces, slot_forces, normal, shear

    def equilibrate(solver, with_friction):
        """Tension (3.1.6) and friction (3.1.7) for the current areas; returns the solver too."""
        nonlocal weak, friction_converged
        best = None
        for _ in range(max_friction_iterations):
            counts["friction_passes"] += 1
            rows = np.flatnonzero(active)
            patterns = _transfer_patterns(lattice, solver.stiffness * ~weak, direction, slot_normal,
                                          slot_of, rows, slide_sign[rows], n_slots)
            if len(rows):
                transfer[rows] = _solve_transfers(
                    lambda f0: state_of(solver, f0)[3:], patterns, rows, slide_sign[rows], mu,
                    transfer[rows], friction_rtol, counts)
            prestress = patterns @ transfer[rows] if len(rows) else np.zeros(lattice.n_bars)
            u, bar_forces, slot_forces, normal, shear = state_of(solver, prestress)
            scale = float(np.max(np.abs(bar_forces[disk_bar])))
            tension = disk_bar & ~weak & (bar_forces < -tension_rtol * scale)
            if np.any(tension):
                # 3.1.6: tension bars get AWBAR and zero force; solving again redistributes.
                weak |= tension
                counts["tension_passes"] += 1
                solver = factorise()
                continue
            if not with_friction:
                return solver, (u, bar_forces, slot_forces, normal, shear, prestress)
            excess = np.where(normal > 0, np.abs(shear) - mu * normal, 0.0)
            new = ~active & (excess > friction_rtol * mu * np.maximum(normal, 0.0))
            # A contact that opened is no longer sliding; nor is one whose transfer had to reverse
            # (it would stick), but those are released one at a time and only once no contact
            # is newly over the limit: releasing all at once makes the active set cycle.
            worst = float(np.max(excess / np.maximum(normal, 1e-300), initial=0.0))
            if best is None or worst < best[0]:
                best = (worst, (u, bar_forces, slot_forces, normal, shear, prestress))
            opened = active & (normal <= 0)
            released = opened.copy()
            if not new.any() and not opened.any():
                reversed_ = np.flatnonzero(active & (transfer < -friction_rtol * mu * np.abs(normal)))
                if len(reversed_):
                    released[reversed_[np.argmin(transfer[reversed_] / np.abs(normal[reversed_]))]] = True
            if not new.any() and not released.any():
                return solver, (u, bar_forces, slot_forces, normal, shear, prestress)
            active[new] = True
            slide_sign[new] = np.sign(shear[new])
            active[released] = False
            transfer[released] = 0.0
        # The active set cycles without settling: keep the pass closest to the friction limit
        # and say so (the summary records how far above mu its worst contact is).
        friction_converged = False
        warnings.warn(
            f"friction redistribution (Part I 3.1.7): the set of sliding contacts did not settle in "
            f"{max_friction_iterations} passes; the largest shear ratio exceeds mu by "
            f"{best[0]:.3g} of N", RuntimeWarning, stacklevel=3)
        return solver, best[1]

    history = _Anderson(depth=6)
    area_change = np.inf
    previous_force = None
    weak_before = weak.copy()
    for area_iteration in range(1, max_area_iterations + 1):
        counts["area_iterations"] = area_iteration
        solver, (u, bar_forces, slot_forces, normal, shear, prestress) = equilibrate(factorise(), False)
        t0 = time.perf_counter()
        rows, new_area, usable = _disk_bar_areas(
            (slot_forces, bar_forces), lattice, packing, material, length, direction,
            slot_offset, slot_valid, contact_radius)
        timings["areas_s"] += time.perf_counter() - t0
        strong = ~weak[rows]
        target = disk_area.copy()
        take = strong & usable
        # No bar weaker than a weak bar: eq. 3.19 gives a bar that carries almost nothing an
        # area that tends to zero, which would make the lattice singular.
        target[take] = np.maximum(new_area[take], AWBAR_RATIO * float(np.max(disk_area[strong])))
        # The seed's criterion (3.1.6): the largest bar area settles to six decimals. Individual
        # small areas may still drift (eq. 3.19 has a family of fixed points: a disk of n nodes
        # has n(n-1)/2 bars but 2n-3 deformation modes); their largest change is reported.
        reference = float(np.max(disk_area[strong]))
        area_change = abs(float(np.max(target[strong])) - reference) / reference
        bar_area_change = float(np.max(np.abs(target - disk_area)[strong]) / reference)
        # ... so the contact forces, which those modes do not change, must settle too.
        contact_force = np.column_stack([normal, shear])
        force_change = (np.inf if previous_force is None else
                        float(np.max(np.abs(contact_force - previous_force)) / np.max(np.abs(contact_force))))
        previous_force = contact_force
        area_change = max(area_change, force_change)
        if progress is not None:
            progress("areas", area_iteration, area_change)
        if area_change < area_rtol:
            break
        # Eq. 3.19 as a fixed point A = G(A), accelerated (Anderson mixing on log A); the
        # history restarts whenever the set of weak bars changes.
        if not np.array_equal(weak, weak_before):
            history = _Anderson(depth=6)
            weak_before = weak.copy()
        log_target = np.log(target[strong])
        mixed = history.step(np.log(disk_area[strong]), log_target)
        if not np.all(np.abs(mixed - log_target) < 1.0):
            # The extrapolation left the neighbourhood of the plain step: take the plain step.
            history = _Anderson(depth=6)
            mixed = log_target
        disk_area = disk_area.copy()
        disk_area[strong] = np.exp(mixed)
    else:
        # Reported, not fatal: the state below is still an exact equilibrium of the lattice with
        # these areas; only its closeness to the elastic disks is short of area_rtol.
        warnings.warn(
            f"bar areas (eq. 3.19) did not settle in {max_area_iterations} iterations: last change "
            f"{area_change:.2g} (limit {area_rtol:g}); results use the last areas",
            RuntimeWarning, stacklevel=2)
    # With the converged areas (they changed by less than area_rtol in the last update), the
    # friction redistribution of 3.1.7, tension checks included, gives the reported state.
    used_areas = areas_now()
    solver, (u, bar_forces, slot_forces, normal, shear, prestress) = equilibrate(solver, True)
    if not np.array_equal(used_areas, areas_now()):
        used_areas = areas_now()
    prestress_final = prestress
    normal_both = np.full((len(contacts), 2), np.nan)
    shear_both = np.full((len(contacts), 2), np.nan)
    normal_both[:, 0], shear_both[:, 0] = normal, shear
    nb, sb = _normal_shear(slot_forces, slot_normal, slot_of[has_b, 1])
    normal_both[has_b, 1], shear_both[has_b, 1] = nb, sb
    report = dict(counts)
    report.update(
        areas_converged=bool(area_change < area_rtol),
        friction_converged=friction_converged,
        max_shear_ratio=float(np.nanmax(np.where(normal > 0, np.abs(shear) / np.where(normal > 0, normal, 1.0), np.nan))) if np.any(normal > 0) else 0.0,
        largest_change_area_or_force=area_change,
        largest_single_bar_area_change=bar_area_change,
        max_relative_residual=float(max(residuals)),
        final_relative_residual=float(residuals[-1]),
        weak_bars=int(weak.sum()),
        bars=int(lattice.n_bars),
        nodes=int(lattice.n_nodes),
        degrees_of_freedom=int((~lattice.fixed).sum()),
        timings_s={k: round(v, 4) for k, v in timings.items()},
        total_s=round(time.perf_counter() - started, 4),
    )
    return LatticeState(packing, lattice, material, vertical_load_N, used_areas, weak.copy(),
                        bar_forces, prestress_final, slot_forces, normal_both, shear_both, u, report)


class _Anderson:
    """Anderson mixing for a fixed point x = G(x) (type II, least squares over the last steps)."""

    def __init__(self, depth):
        self.depth = depth
        self.x, self.f = [], []

    def step(self, x, g):
        f = g - x
        self.x.append(x)
        self.f.append(f)
        self.x, self.f = self.x[-self.depth - 1:], self.f[-self.depth - 1:]
        if len(self.f) < 2:
            return g
        d_f = np.column_stack([b - a for a, b in zip(self.f[:-1], self.f[1:])])
        d_x = np.column_stack([b - a for a, b in zip(self.x[:-1], self.x[1:])])
        gamma, *_ = np.linalg.lstsq(d_f, f, rcond=None)
        return x + f - (d_x + d_f) @ gamma


def _transfer_patterns(lattice, stiffness, direction, slot_normal, slot_of, rows, signs, n_slots):
    """Initial bar forces of a unit shear transfer at each sliding contact (3.1.7, Fig. 3.8).

    Column c moves one newton of shear off contact ``rows[c]`` in the direction of its
    shear ``signs[c]``: the first disk's contact force changes by ``-sign t``, the other
    disk's by ``+sign t`` (the node stays in equilibrium). On each side the change is
    resolved into that disk's bars at the node by their stiffnesses with the back
    nodes hinged: the node moves by ``w``, ``(sum k e e^T) w = change``, and bar b takes
    ``k_b e_b . w``; these act as initial bar forces (eq. 3.10).

    Returns
    -------
    (B, len(rows)) scipy.sparse matrix
    """
    from scipy import sparse

    column_of_slot = np.full(n_slots, -1, dtype=np.int64)
    change = np.zeros((n_slots, 2))
    n = slot_normal[slot_of[rows, 0]]
    t = np.column_stack([-n[:, 1], n[:, 0]]) * signs[:, None]
    column_of_slot[slot_of[rows, 0]] = np.arange(len(rows))
    change[slot_of[rows, 0]] = -t
    two = slot_of[rows, 1] >= 0
    column_of_slot[slot_of[rows[two], 1]] = np.flatnonzero(two)
    change[slot_of[rows[two], 1]] = t[two]

    disk_bar = np.flatnonzero(~lattice.is_platen_bar)
    s0, s1 = lattice.bar_slots[disk_bar, 0], lattice.bar_slots[disk_bar, 1]
    k = stiffness[disk_bar]
    e = direction[disk_bar]
    active_slots = np.flatnonzero(column_of_slot >= 0)
    local = np.zeros((n_slots, 2, 2))
    kee = k[:, None, None] * e[:, :, None] * e[:, None, :]
    np.add.at(local, s0, kee)
    np.add.at(local, s1, kee)
    w = np.zeros((n_slots, 2))
    # pinv: a node left with a single strong bar still gets the part of the change along it.
    w[active_slots] = np.einsum("nij,nj->ni", np.linalg.pinv(local[active_slots], rcond=1e-10),
                                change[active_slots])
    # A bar pushes its disk with F e at the back node and -F e at the fore node (_slot_forces),
    # so these forces change the sum over a node's bars by exactly (sum k e e^T) w.
    rows_b, cols_b, vals_b = [], [], []
    for slots, sign in ((s0, 1.0), (s1, -1.0)):
        hit = column_of_slot[slots] >= 0
        rows_b.append(disk_bar[hit])
        cols_b.append(column_of_slot[slots[hit]])
        vals_b.append(sign * k[hit] * (e[hit] * w[slots[hit]]).sum(axis=1))
    return sparse.csc_matrix(
        (np.concatenate(vals_b), (np.concatenate(rows_b), np.concatenate(cols_b))),
        shape=(lattice.n_bars, len(rows)))


def _solve_transfers(normal_shear_of, patterns, rows, signs, mu, start, rtol, counts):
    """Transfers x (N) with ``sign S - mu N = 0`` at every sliding contact (eq. 3.20 made exact).

    The seed applies ``dS = (r - mu) N`` and repeats until the ratios settle; the
    ratios are linear in the transfers for a fixed set of sliding contacts, so the
    repetition converges to the solution of this linear system, solved here directly
    (dense for a few hundred contacts, GMRES beyond, warm-started). One lattice solve
    per column or per Krylov step, reusing the factorisation.
    """
    from scipy.sparse import linalg as splinalg

    def residual(x):
        counts["friction_solves"] += 1
        normal, shear = normal_shear_of(patterns @ x)
        return signs * shear[rows] - mu * normal[rows]

    base = residual(np.zeros(len(rows)))
    m = len(rows)
    if m <= 400:
        columns = np.column_stack([residual(col) - base for col in np.eye(m)])
        # Least squares: a contact whose bars are all weak has an empty column.
        return np.linalg.lstsq(columns, -base, rcond=1e-12)[0]
    operator = splinalg.LinearOperator((m, m), matvec=lambda v: residual(v) - base, dtype=np.float64)
    x, info = splinalg.gmres(operator, -base, x0=start, rtol=rtol * 1e-2, atol=0.0, restart=60,
                             maxiter=20)
    if info != 0:
        raise NumericalError(
            f"the friction transfers (Part I 3.1.7) did not converge for {m} sliding contacts "
            f"(GMRES info {info})")
    return x
