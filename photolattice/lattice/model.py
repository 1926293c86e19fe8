"""The lattice type model under the vertical load (Part I 3.1, 4.4-4.5; flow chart Fig. 3.13).

One analysis, in the seed's order, repeated until the bar areas settle:

1. initial areas ``A = P L / (E delta)`` from a disk of the mean diameter under a
   diametral load P = load / number of top contacts (3.1.1, Fig. 3.2);
2. solve the truss; bars in tension get zero force and the area AWBAR = 1e-8 x the
   largest area, and the unbalanced forces are redistributed by solving again (3.1.6);
3. contacts whose shear ratio exceeds mu have their excess ``dS = (r - mu) N``
   (eq. 3.20) moved off as initial bar forces, resolved into the bars of each disk at
   the contact by their stiffnesses with the back nodes hinged (3.1.7, Fig. 3.8), and
   the initial-stress analysis (a solve with the same factorisation) redistributes
   it; repeated until every ratio is <= mu (1 + friction_rtol);
4. new areas from eq. 3.19, ``A = F L / (E delta)``, with ``delta`` the chord
   shortening of the elastic disk under its current contact forces (the
   superposition of 3.1.6, done exactly: :func:`photolattice.elastic.rim_displacements`),
   accelerated by Anderson mixing, and capped at ``MAX_AREA_RATIO`` times the disk's
   diametral section d t (where the chord barely shortens, eq. 3.19 has no bound); back to
   2 until the largest area and every contact force change by less than ``area_rtol``.

Contacts whose normal force is below 0.1 % of the largest are debonded (the seed's
critical value, 3.3.2) and exempt from the friction test.
"""

import copy
import hashlib
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._shared.blas import with_single_blas_thread
from .._shared.errors import InputError, NumericalError
from .._shared.validation import positive_number
from ..elastic import RimDisplacements, diametral_shortening, hertz_core_radius, hertz_half_width
from .contacts import DEFAULT_GAP_RTOL, WALL_CODES, find_contacts, require_held
from .eigen2x2 import eigenvalues_2x2, eigh_2x2
from .solver import TrussGeometry, TrussSolver, bond_map, matvec
from .truss import build_lattice

#: Contacts below this fraction of the largest normal force are split (debonded): the seed's
#: initial critical value, 0.1 % of the largest contact force (Part I 3.3.2).
OPEN_RTOL = 1e-3

#: Weak-bar area relative to the largest disk-bar area (Part I 3.1.6, 3.3.2).
AWBAR_RATIO = 1e-8
#: A bar that eq. 3.19 thins below this fraction of the largest area becomes weak (AWBAR).
THIN_RATIO = 1e-3
#: Bar forces and chord shortenings below this fraction of the largest are round-off.
NOISE_RTOL = 1e-9
#: Steps of Anderson mixing kept for the eq. 3.19 iteration.
ANDERSON_DEPTH = 5
#: What the area iterations' mixing can extrapolate (see solve_vertical_load's area_mixing).
AREA_MIXINGS = ("areas", "log-areas")
#: Area of the weak bars at a node that weak bars alone would hold, relative to the largest.
FLOPPY_RATIO = 1e-3
#: Thin bars are made weak every this many area iterations.
THIN_EVERY = 10
#: Steps of Anderson mixing kept for the friction passes (while the sliding set holds).
FRICTION_ANDERSON = 5
#: Platen-bar area relative to the largest disk-bar area (Part I 3.3.2).
PLATEN_RATIO = 1e6
#: Largest area of a disk bar, relative to its disk's diametral section d t. Eq. 3.19's
#: F L / (E delta) has no bound where the elastic disk barely shortens a chord that the truss
#: loads (the superposed displacements of 3.1.6 nearly cancel along it): such bars came out at
#: up to 1e6 d t in the dense shear test and 13 d t in a 10,000-disk packing. The largest area
#: also sets the platen's (x PLATEN_RATIO) and the weak bars' (x AWBAR_RATIO), so one such bar
#: swung the whole lattice from iteration to iteration and the areas never settled. A chord bar of
#: 2 d t is stiffer, 2 E t d / L >= 2 E t, than the disk itself between two opposite contacts
#: (about E t / 5, PHYSICS.md section 4); the converged bars of the seed's packings stay under
#: 0.15 d t, and those of 1,000-disk random packings (seeds 0-5) under 1.2 d t.
MAX_AREA_RATIO = 2.0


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


class CheckpointMismatchError(InputError):
    """A checkpoint to resume from was written by an analysis of other inputs."""


#: What a checkpoint of solve_vertical_load holds (besides the counts and timings, by name).
CHECKPOINT_VERSION = 1


def _analysis_fingerprint(packing, contacts, material, vertical_load_N, **settings):
    """SHA-256 of everything an analysis's iterations depend on: the packing, its contacts,
    the material, the load and the settings (a checkpoint resumes only the same analysis)."""
    digest = hashlib.sha256(f"photolattice solve_vertical_load checkpoint {CHECKPOINT_VERSION}".encode())
    for values in (packing.x_m, packing.y_m, packing.r_m, np.asarray(packing.box, dtype=np.float64),
                   np.asarray(contacts.disk, dtype=np.int64), np.asarray(contacts.other, dtype=np.int64)):
        array = np.ascontiguousarray(values)
        digest.update(str(array.shape).encode())
        digest.update(array.tobytes())
    fields = [material.youngs_modulus_Pa, material.poisson_ratio, material.friction_coefficient,
              material.thickness_m, float(vertical_load_N)]
    digest.update(repr([float(v) for v in fields]).encode())
    digest.update(repr(sorted(settings.items())).encode())
    return digest.hexdigest()


def _checkpoint_data(fingerprint, area_iteration, *, weak, weak_before, disk_area, history, previous_force,
                     area_change, largest_change, force_change, counts, timings, residuals, elapsed_s):
    def rows(arrays):   # the mixing's history, one row per step (none just after a restart)
        return np.array(arrays, dtype=np.float64) if arrays else np.zeros((0, 0))

    data = {
        "version": np.int64(CHECKPOINT_VERSION),
        "fingerprint": np.str_(fingerprint),
        "area_iteration": np.int64(area_iteration),
        "weak": weak.copy(), "weak_before": weak_before.copy(), "disk_area": disk_area.copy(),
        "history_x": rows(history.x), "history_f": rows(history.f),
        "previous_force": (np.zeros((0, 2)) if previous_force is None else previous_force.copy()),
        "area_change": np.float64(area_change), "largest_change": np.float64(largest_change),
        "force_change": np.float64(force_change),
        "residuals": np.array(residuals, dtype=np.float64),
        "elapsed_s": np.float64(elapsed_s),
    }
    data.update({"count_" + k: np.asarray(v) for k, v in counts.items()})
    data.update({"timing_" + k: np.float64(v) for k, v in timings.items()})
    return data


def _checked_resume(resume, fingerprint, weak_shape, area_shape):
    """``resume`` if it is a checkpoint of this analysis; CheckpointMismatchError otherwise."""
    try:
        version = int(resume["version"])
        written_for = str(resume["fingerprint"])
    except (KeyError, TypeError, ValueError):
        raise CheckpointMismatchError("resume: not a checkpoint of solve_vertical_load (no version and "
                                      "fingerprint in it)") from None
    if version != CHECKPOINT_VERSION:
        raise CheckpointMismatchError(f"resume: a checkpoint of version {version}; this photolattice writes and "
                                      f"reads version {CHECKPOINT_VERSION}: start the analysis again")
    if written_for != fingerprint:
        raise CheckpointMismatchError("resume: the checkpoint was written by an analysis of another packing, load, "
                                      "material or setting; start without it (or delete the file)")
    if resume["weak"].shape != weak_shape or resume["disk_area"].shape != area_shape:
        raise CheckpointMismatchError("resume: the checkpoint's arrays do not fit this lattice")
    return resume


class FrictionUnsettledError(NumericalError):
    """The friction redistribution (3.1.7) left contacts above mu after its pass limit."""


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
        Initial bar forces left by the friction redistribution (Part I 3.1.7), N.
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
    #: Contacts with a strong bar on every side (the others are split in all but name).
    held: np.ndarray = None

    @property
    def shear_ratio(self):
        """|S| / N at each contact (eq. 3.14), side of ``contacts.disk``; NaN where N <= 0."""
        n, s = self.normal_N[:, 0], self.shear_N[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(n > 0, np.abs(s) / n, np.nan)


def _slot_tables(lattice, packing):
    """For each contact, its slot on each side, and each slot's offset and outward normal."""
    n_disks, n_max = lattice.disk_nodes.shape
    contacts = lattice.contacts
    flat_nodes = lattice.disk_nodes.ravel()
    slot_disk = np.repeat(np.arange(n_disks), n_max)
    valid = flat_nodes >= 0
    slot_of_node = np.full(lattice.n_nodes, -1, dtype=np.int64)
    slot_of_node[flat_nodes[valid]] = np.flatnonzero(valid)
    slot_of = np.full((len(contacts), 2), -1, dtype=np.int64)
    slot_of[:, 0] = slot_of_node[lattice.contact_nodes[:, 0]]
    pair = contacts.other >= 0
    slot_of[pair, 1] = slot_of_node[lattice.contact_nodes[pair, 1]]
    centres = np.column_stack([packing.x_m, packing.y_m])
    offset = np.zeros((n_disks * n_max, 2))
    offset[valid] = lattice.node_xy[flat_nodes[valid]] - centres[slot_disk[valid]]
    normal = np.zeros_like(offset)
    norm = np.hypot(offset[valid, 0], offset[valid, 1])
    normal[valid] = offset[valid] / norm[:, None]
    return slot_of, offset, normal, valid


class _SlotForces:
    """Force on each disk at each node: sum of its bars' forces along the bar (eqs. 3.12-3.13).

    A compressed bar pushes its disk with ``F e`` at its back node and ``-F e`` at its fore node.
    The index arrays are the lattice's and are built once (this runs after every solve).
    """

    def __init__(self, lattice, direction, n_slots):
        self.disk_bar = np.flatnonzero(~lattice.is_platen_bar)
        self.direction = direction[self.disk_bar]
        self.slots = np.concatenate([lattice.bar_slots[self.disk_bar, 0], lattice.bar_slots[self.disk_bar, 1]])
        self.n_slots = n_slots

    def __call__(self, bar_forces):
        push = bar_forces[self.disk_bar, None] * self.direction
        fx = np.bincount(self.slots, np.concatenate([push[:, 0], -push[:, 0]]), minlength=self.n_slots)
        fy = np.bincount(self.slots, np.concatenate([push[:, 1], -push[:, 1]]), minlength=self.n_slots)
        return np.column_stack([fx, fy])


class _ContactForces:
    """Normal and shear force at given slots straight from the bar forces: one sparse product.

    The same sums as :class:`_SlotForces` followed by :func:`_normal_shear` (up to rounding),
    without building every slot's force: the friction passes need the contacts' forces after
    every solve, the slots' forces only once the passes end. Row ``i`` of the map is the normal
    force at ``slots[i]``, row ``len(slots) + i`` its shear.
    """

    def __init__(self, lattice, direction, slot_normal, slots):
        from scipy import sparse

        disk_bar = np.flatnonzero(~lattice.is_platen_bar)
        row_of_slot = np.full(lattice.disk_nodes.size, -1, dtype=np.int64)
        row_of_slot[slots] = np.arange(len(slots))
        rows, cols, vals = [], [], []
        for end, sign in ((0, 1.0), (1, -1.0)):
            slot = lattice.bar_slots[disk_bar, end]
            row = row_of_slot[np.maximum(slot, 0)]
            at = (slot >= 0) & (row >= 0)
            bars, row, slot = disk_bar[at], row[at], slot[at]
            d, n = direction[bars], slot_normal[slot]
            # The bar pushes the slot with sign F d: normal -sign (d . n), shear sign (d . t).
            rows += [row, len(slots) + row]
            cols += [bars, bars]
            vals += [-sign * (d * n).sum(axis=1), sign * (-d[:, 0] * n[:, 1] + d[:, 1] * n[:, 0])]
        self.map = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                     shape=(2 * len(slots), lattice.n_bars))
        self.n = len(slots)

    def __call__(self, bar_forces):
        both = matvec(self.map, bar_forces)
        return both[:self.n], both[self.n:]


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


def _rim_points(lattice, packing, material, slot_offset, slot_valid):
    """The disks' rim displacements (eqs. 3.15-3.18) at their nodes, for :func:`_disk_bar_areas`.

    Padding slots become distinct rim points that carry no force.
    """
    n_disks, n_max = lattice.disk_nodes.shape
    offsets = slot_offset.reshape(n_disks, n_max, 2).copy()
    valid = slot_valid.reshape(n_disks, n_max)
    radius = packing.r_m
    pad_angle = np.arange(n_max) * 2 * np.pi / n_max + 0.123
    pad = radius[:, None, None] * np.stack([np.cos(pad_angle), np.sin(pad_angle)], axis=-1)[None]
    offsets = np.where(valid[..., None], offsets, pad)
    return RimDisplacements(offsets, radius=radius, youngs_modulus=material.youngs_modulus_Pa,
                            poisson_ratio=material.poisson_ratio, thickness=material.thickness_m)


def _elastic_shortenings(slot_forces, lattice, packing, material, direction, rim, contact_radius):
    """The disk bars (indices) and their chords' shortenings (m) in the elastic disks under the
    slot forces: the rim displacements of eqs. 3.15-3.18, each contact's own force taken at the
    Hertz core of its normal force. ``rim`` is :func:`_rim_points` of the lattice."""
    n_disks, n_max = lattice.disk_nodes.shape
    nu, t = material.poisson_ratio, material.thickness_m
    offsets = rim.offsets
    forces = slot_forces.reshape(n_disks, n_max, 2)
    radius = packing.r_m
    normal_force = np.clip(-(forces * offsets).sum(axis=-1) / radius[:, None], 0.0, None)
    # Hertz half-width a = sqrt(4 P R* / (pi t E*)) (elastic.hertz_half_width), one per contact.
    e_star = material.youngs_modulus_Pa / (2 * (1 - nu**2))
    half_width = np.sqrt(4 * normal_force * contact_radius.reshape(n_disks, n_max) / (np.pi * t * e_star))
    core = hertz_core_radius(np.maximum(half_width, 1e-9 * radius[:, None]), nu)
    u = rim(forces, core).reshape(-1, 2)
    disk_bar = np.flatnonzero(~lattice.is_platen_bar)
    s0, s1 = lattice.bar_slots[disk_bar, 0], lattice.bar_slots[disk_bar, 1]
    return disk_bar, ((u[s0] - u[s1]) * direction[disk_bar]).sum(axis=1)


def bar_shortenings(state):
    """Each disk bar's shortening (m) in the truss and as a chord of the elastic disk it stands for.

    The truss's: ``g . u`` from the state's nodal displacements (for a shear step solved on
    carried bar forces, the increment's own). The elastic disk's: the chord's shortening under
    the state's contact forces, the delta that eq. 3.19 sizes the bar by (:func:`_disk_bar_areas`,
    the same arithmetic). Where the areas have settled the two agree on every strong bar without
    an initial force (a bar's length is (F - F0) L / (E A), and eq. 3.19 takes F).

    Returns
    -------
    bars : (n,) int ndarray
        The disk bars (platen bars left out).
    truss, elastic : (n,) ndarray
    """
    tables = LatticeTables(state.packing, state.lattice.contacts, state.material)
    lattice = state.lattice
    # build_lattice is deterministic: the same packing and contacts give the same bars.
    if not np.array_equal(tables.lattice.bar_nodes, lattice.bar_nodes):   # pragma: no cover
        raise ValueError("bar_shortenings: the state's lattice is not the one its packing and contacts build")
    bars, elastic = _elastic_shortenings(state.slot_forces, lattice, state.packing, state.material,
                                         tables.direction, tables.rim, tables.contact_radius)
    u = state.u.reshape(-1, 2)
    ends = lattice.bar_nodes[bars]
    truss = ((u[ends[:, 0]] - u[ends[:, 1]]) * tables.direction[bars]).sum(axis=1)
    return bars, truss, elastic


def _disk_bar_areas(state_parts, lattice, packing, material, length, direction, rim, contact_radius):
    """Areas of eq. 3.19 from the elastic disks' chord shortenings under the current forces.

    ``rim`` is :func:`_rim_points` of the lattice. Returns the disk-bar indices and their new
    areas: 0 for a bar with no use (round-off force or a lengthening chord), NaN for the bars
    of a disk that carries nothing.
    """
    slot_forces, bar_forces = state_parts
    n_disks = lattice.disk_nodes.shape[0]
    e = material.youngs_modulus_Pa
    disk_bar, shortening = _elastic_shortenings(slot_forces, lattice, packing, material, direction, rim,
                                                contact_radius)
    f = bar_forces[disk_bar]
    with np.errstate(divide="ignore", invalid="ignore"):
        area = f * length[disk_bar] / (e * shortening)
    # A force or shortening at round-off level gives an area that is noise (and would break
    # the symmetry of a symmetric packing): such a bar is not needed, and gets area 0 (thin).
    noise = NOISE_RTOL * float(np.max(np.abs(f)))
    usable = (f > noise) & (shortening > NOISE_RTOL * float(np.max(np.abs(shortening))))
    # A disk that carries nothing (a stress-free zone, Part I 3.3.2; the model has no weight)
    # has no forces to match: its bars keep their areas (returned as NaN) instead of all
    # thinning into weak bars, which would leave the disk held by nothing.
    owner = lattice.bar_disk[disk_bar]
    disk_force = np.zeros(n_disks)
    np.maximum.at(disk_force, owner, np.abs(f))
    idle = disk_force[owner] <= noise
    area = np.where(usable, area, 0.0)
    area[idle] = np.nan
    return disk_bar, area


class LatticeTables:
    """What an analysis needs of a packing's lattice besides its loads, areas and forces.

    The lattice (3.1.1) of ``packing`` on ``contacts``, its bar geometry, the slot tables, the
    rim displacement fields of eq. 3.19 (:class:`.elastic.RimDisplacements`), the stiffness
    pattern (:class:`.solver.TrussGeometry`) and the maps from bar forces to contact forces.
    They depend on the geometry alone, so analyses of the same packing, contacts and
    material objects can share them (``solve_vertical_load(..., tables=)``): the shear
    test's elastic increments solve the same positions again and again (Fig. 3.13). Built
    from the same inputs they are the same numbers, so sharing them changes no result.

    Raises
    ------
    FloatingDisksError
        Disks that no load path holds.
    """

    def __init__(self, packing, contacts, material):
        require_held(packing, contacts)
        self.packing, self.contacts, self.material = packing, contacts, material
        self.lattice = lattice = build_lattice(packing, contacts)
        self.length, self.direction = lattice.bar_geometry()
        self.n_slots = lattice.disk_nodes.size
        self.slot_of, slot_offset, self.slot_normal, slot_valid = _slot_tables(lattice, packing)
        self.rim = _rim_points(lattice, packing, material, slot_offset, slot_valid)
        # Radius R* of each slot's contact (for the Hertz core of eq. 3.19's displacements).
        slot_of = self.slot_of
        slot_disk = np.repeat(np.arange(len(packing)), lattice.disk_nodes.shape[1])
        contact_radius = packing.r_m[slot_disk].copy()
        for side in (0, 1):
            rows = np.flatnonzero(slot_of[:, side] >= 0)
            other = np.where(side == 0, contacts.other[rows], contacts.disk[rows])
            r_self = packing.r_m[slot_disk[slot_of[rows, side]]]
            r_other = np.where(other >= 0, packing.r_m[np.maximum(other, 0)], np.inf)
            contact_radius[slot_of[rows, side]] = 1.0 / (1.0 / r_self + 1.0 / r_other)
        self.contact_radius = contact_radius
        self.slot_forces_of = _SlotForces(lattice, self.direction, self.n_slots)
        self.contact_forces_of = _ContactForces(lattice, self.direction, self.slot_normal, slot_of[:, 0])
        self.geometry = TrussGeometry(lattice, bond_map(lattice))
        #: The first friction transfer of an analysis (its structure serves the later ones).
        self.transfers = [None]

    def fits(self, packing, contacts, material):
        """Whether these are the tables of exactly these objects."""
        return self.packing is packing and self.contacts is contacts and self.material is material


# One BLAS thread: the path must not depend on how many cores the machine has (_shared.blas).
@with_single_blas_thread
def solve_vertical_load(packing, material, vertical_load_N, *, gap_rtol=DEFAULT_GAP_RTOL,
                        friction_rtol=1e-4, area_rtol=1e-6, tension_rtol=1e-9,
                        max_area_iterations=300, max_friction_iterations=5000, progress=None,
                        contacts=None, boundary_shear=0.0, start_areas=None, start_forces=None,
                        open_rtol=OPEN_RTOL, area_mixing="areas", warn=True, tables=None,
                        friction_fallback_rtol=0.0, checkpoint=None, resume=None):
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
        Area iterations (eq. 3.19) stop when the largest area and every contact force change by
        less than this, relative to the largest.
    tension_rtol : float
        A bar force below ``-tension_rtol`` times the largest bar force is tension.
    progress : callable, optional
        Called as ``progress(stage, iteration, change)`` after each area iteration.
    contacts : Contacts, optional
        The contacts to build the lattice on (default: :func:`.contacts.find_contacts`).
    boundary_shear : float
        Simple-shear distortion of the boundaries on top of the vertical load (Part I 4.5,
        Fig. 4.1): side-wall nodes move by ``boundary_shear (y - bottom)`` in x and the
        platen by ``boundary_shear (top - bottom)``, as prescribed displacements (3.1.3).
    start_areas : callable, optional
        ``start_areas(lattice)`` gives starting areas of the disk bars (NaN: the default of
        Fig. 3.2), e.g. carried over from the previous step of a shear test.
    start_forces : callable, optional
        ``start_forces(lattice)`` gives initial forces of the disk bars (N, compression
        positive; NaN or 0 for none): the previous step's bar forces carried into a re-formed
        lattice, so that the analysis continues from them (the initial-load analysis of
        3.2.2) and ``boundary_shear`` is an increment on top of them.
    open_rtol : float
        Critical normal force, relative to the largest, below which a contact is split (3.3.2).
    area_mixing : {"areas", "log-areas"}
        What the Anderson mixing of the area iterations extrapolates: the areas (default), or
        their logarithms (what every analysis did before session 11; the shear test still
        does, :data:`.shear.SHEAR_AREA_MIXING`). Both converge to the same criterion.
    warn : bool
        Warn when the areas do not settle (otherwise only ``report["areas_converged"]``).
    tables : LatticeTables, optional
        The lattice tables of ``packing`` on ``contacts`` for ``material`` (the same objects),
        kept from an earlier analysis of the same geometry; built here otherwise.
    friction_fallback_rtol : float
        Where the friction passes reach ``max_friction_iterations`` with every contact's shear
        ratio within mu (1 + friction_fallback_rtol), the last pass's state is kept (an exact
        equilibrium of its initial forces) instead of raising, and counted in
        ``report["friction_unsettled_solves"]`` with the largest ratio over mu in
        ``report["friction_unsettled_max_ratio"]``. 0 (the default): always raise.
    checkpoint : callable, optional
        Called as ``checkpoint(data)`` after every area iteration that the analysis goes on
        from, ``data`` a dict of arrays and numbers: everything the next iteration starts from
        (the areas, the weak bars, the mixing's history, the counts). A long analysis (1e5
        disks: hours) written to disk this way (``photolattice.io.write_checkpoint``) can be
        continued after an interruption with ``resume``.
    resume : dict, optional
        The ``data`` of an earlier ``checkpoint`` call of an analysis with the same inputs: the
        analysis continues from the iteration after it, to the same result, bit for bit, as
        without the interruption. Not with ``start_areas`` or ``start_forces``.

    Returns
    -------
    LatticeState

    Raises
    ------
    InputError
        Zero or negative load, overlapping disks, no disk under the platen.
    FloatingDisksError
        Disks that no load path holds (remove them, e.g. with :func:`.contacts.remove_floating`).
    NumericalError
        Iterations that do not converge, or a singular lattice; :class:`FrictionUnsettledError`
        for friction passes that reach their limit (beyond ``friction_fallback_rtol``).
    ValueError
        ``tables`` built for other packing, contacts or material objects.
    CheckpointMismatchError
        ``resume`` written by an analysis of other inputs (another packing, load, material or
        setting).
    """
    started = time.perf_counter()
    if area_mixing not in AREA_MIXINGS:
        raise InputError(f"area_mixing: must be one of {', '.join(AREA_MIXINGS)}, got {area_mixing!r}")
    if not isinstance(vertical_load_N, (int, float)) or not vertical_load_N > 0:
        raise InputError(f"vertical_load_N: must be a load > 0 N, got {vertical_load_N!r}")
    vertical_load_N = float(vertical_load_N)
    if contacts is None:
        contacts = find_contacts(packing, gap_rtol=gap_rtol)
    if (checkpoint is not None or resume is not None) and (start_areas is not None or start_forces is not None):
        raise InputError("checkpoint, resume: not with start_areas or start_forces (a shear step is short; "
                         "its state is the step before it)")
    if tables is None:
        tables = LatticeTables(packing, contacts, material)
    elif not tables.fits(packing, contacts, material):
        raise ValueError("tables: built for another packing, contacts or material than this analysis's "
                         "(pass the same objects, or none)")
    lattice = tables.lattice
    e, mu = material.youngs_modulus_Pa, material.friction_coefficient
    length, direction = tables.length, tables.direction
    slot_of, slot_normal = tables.slot_of, tables.slot_normal
    rim, contact_radius = tables.rim, tables.contact_radius
    platen = lattice.is_platen_bar
    disk_bar = ~platen

    loads = np.zeros(2 * lattice.n_nodes)
    loads[2 * lattice.top_chord + 1] = -vertical_load_N / len(lattice.top_chord)
    # Read-only: every solve's right-hand side reuses its part by identity (TrussSolver._cached).
    loads.flags.writeable = False
    n_top = len(lattice.top_chord)

    base_area = _initial_areas(packing, material, vertical_load_N / n_top)
    disk_area = np.full(int(disk_bar.sum()), base_area)
    if start_areas is not None:
        carried = np.asarray(start_areas(lattice), dtype=np.float64)
        disk_area = np.where(np.isfinite(carried) & (carried > 0), carried, base_area)
    offsets = _shear_offsets(lattice, packing, boundary_shear) if boundary_shear else None
    if offsets is not None:
        offsets.flags.writeable = False
    carried_forces = np.zeros(lattice.n_bars)
    if start_forces is not None:
        given = np.asarray(start_forces(lattice), dtype=np.float64)
        carried_forces[disk_bar] = np.where(np.isfinite(given), given, 0.0)
    weak = np.zeros(lattice.n_bars, dtype=bool)
    area_cap = MAX_AREA_RATIO * 2 * packing.r_m[lattice.bar_disk[disk_bar]] * material.thickness_m
    disk_area = np.minimum(disk_area, area_cap)

    floppy_slots = _FloppySlots(lattice, direction)
    slot_forces_of = tables.slot_forces_of

    def areas_now():
        strong_max = float(np.max(disk_area[~weak[disk_bar]])) if np.any(~weak[disk_bar]) else base_area
        areas = np.empty(lattice.n_bars)
        areas[disk_bar] = np.where(weak[disk_bar], AWBAR_RATIO * strong_max, disk_area)
        areas[platen] = PLATEN_RATIO * strong_max
        # A node left without two strong bars in different directions hangs by weak bars
        # alone (1e-8): the matrix is then singular to working precision. Its weak bars get
        # FLOPPY_RATIO instead, which keeps it in place and still carries next to nothing.
        floppy = floppy_slots(areas)
        if floppy.any():
            slots = lattice.bar_slots
            at_floppy = disk_bar & weak & (floppy[np.maximum(slots[:, 0], 0)] | floppy[np.maximum(slots[:, 1], 0)])
            areas[at_floppy] = FLOPPY_RATIO * strong_max
        return areas

    counts = {"area_iterations": 0, "tension_passes": 0, "friction_passes": 0, "friction_debonds": 0,
              "factorisations": 0, "low_rank_updates": 0, "rounding_floor_solves": 0,
              "friction_unsettled_solves": 0, "friction_unsettled_max_ratio": 0.0,
              "extended_precision_solves": 0, "capped_area_updates": 0}
    residuals = []
    timings = {"factorise_s": 0.0, "solve_s": 0.0, "areas_s": 0.0}
    contact_forces_of = tables.contact_forces_of
    has_b = slot_of[:, 1] >= 0
    can_slide = ~np.isin(contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))

    unknowns = [0]

    geometry = tables.geometry

    # The areas of the last factorisation: equilibrate() returns the state of that solver, and
    # no area or weak bar changes between it and the return, so the area iteration reads them
    # here instead of building them again (the shear test runs 12,000 area iterations).
    factorised_areas = [None]

    def factorise(previous=None):
        # After a tension pass or a debond only a few bars change: ``previous`` may then serve
        # through a low-rank update (TrussSolver.with_areas) instead of a new factorisation.
        t0 = time.perf_counter()
        areas = factorised_areas[0] = areas_now()
        if previous is None:
            solver = TrussSolver(lattice, areas, e, geometry=geometry)
        else:
            solver = previous.with_areas(areas, e)
        unknowns[0] = solver.n_unknowns
        timings["factorise_s"] += time.perf_counter() - t0
        counts["low_rank_updates" if solver.low_rank else "factorisations"] += 1
        return solver

    def state_of(solver, prestress):
        t0 = time.perf_counter()
        u, bar_forces = solver.solve(loads, initial_forces=prestress, offsets=offsets)
        timings["solve_s"] += time.perf_counter() - t0
        residuals.append(solver.last_residual)
        # A solve refined in extended precision that still ends at the floor counts in both.
        counts["rounding_floor_solves"] += int(solver.at_rounding_floor)
        counts["extended_precision_solves"] += int(solver.extended_precision)
        normal, shear = contact_forces_of(bar_forces)
        return u, bar_forces, normal, shear

    held_for = [None, None]

    def held_contacts(weak_now):
        # The friction passes ask at every pass; the weak set changes far less often.
        if held_for[0] is not None and np.array_equal(held_for[0], weak_now):
            return held_for[1]
        count = _strong_bar_count(lattice, weak_now)
        held = count[slot_of[:, 0]] > 0
        held &= np.where(slot_of[:, 1] >= 0, count[np.maximum(slot_of[:, 1], 0)] > 0, True)
        held_for[:] = [weak_now.copy(), held]
        return held

    # The first friction transfer built: later ones (each area iteration, and later analyses
    # with the same tables) share its structure.
    transfers = tables.transfers

    # The disk bars: build_lattice puts the platen's bars last, so a slice, which reads them as a
    # view where the mask makes a copy (the friction passes read them after every solve).
    n_disk_bars = int(disk_bar.sum())
    disk_bars = slice(0, n_disk_bars) if disk_bar[:n_disk_bars].all() else disk_bar

    def equilibrate():
        """Tension (3.1.6) and friction (3.1.7) at the current areas.

        Friction as the seed does it: every contact over mu has its excess
        ``dS = (r - mu) N`` (eq. 3.20) moved off as initial bar forces, resolved into
        the bars of each disk at the contact by their stiffnesses with the back nodes
        hinged (Fig. 3.8); the initial-stress analysis (one more solve with the same
        factorisation) redistributes it; repeat until every ratio is <= mu.
        """
        nonlocal weak
        solver = factorise()
        # Cold start: initial forces left by other areas are not a consistent starting point
        # (warm starts were tried: the friction path then differs and the areas do not settle).
        # Forces carried from a previous step are the state this analysis continues from.
        prestress = np.where(weak, 0.0, carried_forces)
        transfer = transfer_for = mixing = mixing_rows = None
        like = transfers[0]
        last = None
        # The strong disk bars, and the contacts the friction test applies to on this weak set
        # (None: the weak set changed since they were found).
        strong_disk = testable = None
        for _ in range(max_friction_iterations):
            u, bar_forces, normal, shear = state_of(solver, prestress)
            # The fallback after the loop keeps the last pass's state, if that pass was a
            # friction pass (a tension pass or a debond changes the lattice and initial forces).
            last = None
            if strong_disk is None:
                # A contact whose side has no strong bar left is split in all but name: what it
                # carries goes through weak bars, and no friction limit applies to it.
                strong_disk, testable = disk_bar & ~weak, can_slide & held_contacts(weak)
            scale = float(np.abs(bar_forces[disk_bars]).max())
            tension = strong_disk & (bar_forces < -tension_rtol * scale)
            if tension.any():
                # 3.1.6: tension bars get AWBAR and zero force; solving again redistributes.
                weak |= tension
                strong_disk = None
                prestress[tension] = 0.0
                counts["tension_passes"] += 1
                solver = factorise(solver)
                continue
            excess = np.where(normal > 0, np.abs(shear) - mu * normal, -np.inf)
            # Contacts below OPEN_RTOL of the largest force are debonded (3.3.2): no friction test.
            loaded = normal > open_rtol * float(normal.max())
            over = testable & loaded & (excess > friction_rtol * mu * normal)
            if not over.any():
                return prestress, (u, bar_forces, slot_forces_of(bar_forces), normal, shear)
            counts["friction_passes"] += 1
            if counts["friction_passes"] % 25 == 0:
                # A contact side held by a single strong bar can only push along that bar: if
                # the bar leans further from the normal than friction allows, no redistribution
                # helps; the contact lets go (debonds, 3.1.8): its bars on that side go weak.
                stuck = _single_bar_sides(lattice, weak, slot_of, np.flatnonzero(over))
                if stuck.any():
                    weak |= stuck
                    strong_disk = None
                    prestress[stuck] = 0.0
                    counts["friction_debonds"] += 1
                    solver = factorise(solver)
                    continue
            # An exact equilibrium of its initial forces (a new array is bound to prestress
            # below, never this one changed in place), with the contacts still over mu.
            last = prestress, u, bar_forces, normal, shear, over
            rows = np.flatnonzero(over)
            if transfer is None or transfer_for is not solver:
                if transfer is None:
                    transfer = _ShearTransfer(lattice, solver.stiffness * ~weak, direction, slot_normal, slot_of,
                                              like=like)
                    transfers[0] = transfer
                else:   # after a tension pass or a debond: the same lattice, a few bars changed
                    transfer = transfer.with_stiffness(solver.stiffness * ~weak)
                transfer_for = solver
                mixing, mixing_rows = _Anderson(FRICTION_ANDERSON), None
            step = prestress + transfer.initial_forces(rows, np.sign(shear[rows]) * excess[rows])
            if mixing_rows is not None and np.array_equal(rows, mixing_rows):
                # Same sliding set as last pass: the passes are a fixed-point iteration on the
                # initial forces; Anderson mixing reaches its limit in far fewer solves.
                prestress = mixing.step(prestress, step)
            else:
                mixing, mixing_rows = _Anderson(FRICTION_ANDERSON), rows
                mixing.step(prestress, step)
                prestress = step
        ratio = np.inf
        if last is not None:
            used, u, bar_forces, normal, shear, over = last
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = float(np.max(np.abs(shear[over]) / (mu * normal[over])))
            if friction_fallback_rtol > 0 and ratio <= 1.0 + friction_fallback_rtol:
                counts["friction_unsettled_solves"] += 1
                counts["friction_unsettled_max_ratio"] = max(counts["friction_unsettled_max_ratio"], ratio)
                return used, (u, bar_forces, slot_forces_of(bar_forces), normal, shear)
        raise FrictionUnsettledError(
            f"the friction redistribution (Part I 3.1.7) left contacts above mu after "
            f"{max_friction_iterations} passes (shear ratios up to {ratio:.4g} mu); raise max_friction_iterations"
        )

    area_change = largest_change = force_change = np.inf
    previous_force = None
    history = _Anderson(ANDERSON_DEPTH)
    weak_before = weak.copy()
    first_iteration = 1
    seconds_before = 0.0
    fingerprint = None
    if checkpoint is not None or resume is not None:
        fingerprint = _analysis_fingerprint(
            packing, contacts, material, vertical_load_N, gap_rtol=gap_rtol, friction_rtol=friction_rtol,
            area_rtol=area_rtol, tension_rtol=tension_rtol, max_friction_iterations=max_friction_iterations,
            boundary_shear=boundary_shear, open_rtol=open_rtol, area_mixing=area_mixing,
            friction_fallback_rtol=friction_fallback_rtol)
    if resume is not None:
        saved = _checked_resume(resume, fingerprint, weak.shape, disk_area.shape)
        weak, weak_before = saved["weak"].copy(), saved["weak_before"].copy()
        disk_area = saved["disk_area"].copy()
        history.x = [row.copy() for row in saved["history_x"]]
        history.f = [row.copy() for row in saved["history_f"]]
        previous_force = saved["previous_force"].copy() if saved["previous_force"].size else None
        area_change, largest_change, force_change = (float(saved[k]) for k in (
            "area_change", "largest_change", "force_change"))
        counts.update({k: type(counts[k])(saved["count_" + k]) for k in counts})
        timings.update({k: float(saved["timing_" + k]) for k in timings})
        residuals.extend(float(v) for v in saved["residuals"])
        first_iteration = int(saved["area_iteration"]) + 1
        seconds_before = float(saved["elapsed_s"])
        if first_iteration > max_area_iterations:
            raise InputError(f"resume: the checkpoint is after area iteration {first_iteration - 1}, and "
                             f"max_area_iterations is {max_area_iterations}: allow more iterations to continue")
    for area_iteration in range(first_iteration, max_area_iterations + 1):
        counts["area_iterations"] = area_iteration
        # The areas follow the contact forces after the tension and friction redistributions
        # of this step (the flow chart of Fig. 3.13 repeats the whole analysis).
        prestress, (u, bar_forces, slot_forces, normal, shear) = equilibrate()
        used_areas, used_weak = factorised_areas[0], weak.copy()
        t0 = time.perf_counter()
        rows, new_area = _disk_bar_areas(
            (slot_forces, bar_forces), lattice, packing, material, length, direction, rim, contact_radius)
        timings["areas_s"] += time.perf_counter() - t0
        strong = ~weak[rows]
        reference = float(np.max(disk_area[strong]))
        target = disk_area.copy()
        update = strong & np.isfinite(new_area)
        # Bars eq. 3.19 has no use for come back as 0; floor them at AWBAR (positive, for the
        # mixing below) until the thinning rule makes them weak.
        target[update] = np.maximum(new_area[update], AWBAR_RATIO * reference)
        capped = update & (target > area_cap)
        target[capped] = area_cap[capped]
        counts["capped_area_updates"] += int(capped.sum())
        # Convergence: the seed's (the largest area settles, 3.1.6) and the contact forces'.
        largest_change = abs(float(np.max(target[strong])) - reference) / reference
        contact_force = np.column_stack([normal, shear])
        force_change = (np.inf if previous_force is None else
                        float(np.max(np.abs(contact_force - previous_force)) / np.max(np.abs(contact_force))))
        previous_force = contact_force
        area_change = max(largest_change, force_change)
        # Eq. 3.19 thins a bar that the elastic disk does not need (a chord towards an unloaded
        # bondless node, say) geometrically towards zero; one thinner than THIN_RATIO of the
        # largest becomes a weak bar (AWBAR), as a tension bar does, so the lattice never
        # approaches singularity by degrees.
        thin = rows[strong & (target < THIN_RATIO * reference)]
        if area_iteration % THIN_EVERY:
            # Thinning restarts the mixing history; doing it every few steps lets the mixing work.
            thin = thin[:0]
        # Eq. 3.19 as a fixed point A = G(A), accelerated by Anderson mixing on A itself; the
        # history restarts whenever the set of weak bars changes. Not on log A: the bars the
        # elastic disk has no use for shrink towards A = 0 ever more slowly (about 1/k^2 in
        # the dense packing), a root that log A puts at minus infinity, out of the mixing's
        # reach; on A the mixing extrapolates to it (dense 72 area iterations instead of 177,
        # hexagonal 95 / 1,008 disks 89 / 94 instead of 171 / 170, bench/RESULTS.md).
        if thin.size:
            weak[thin] = True
        if not np.array_equal(weak, weak_before):
            history = _Anderson(ANDERSON_DEPTH)
            weak_before = weak.copy()
            disk_area = target
        else:
            disk_area_before, disk_area = disk_area, target.copy()
            # Keep each accelerated step within a factor e of the plain one (and so > 0).
            if area_mixing == "areas":
                mixed = history.step(disk_area_before[strong], target[strong])
                disk_area[strong] = np.clip(mixed, target[strong] / np.e, target[strong] * np.e)
            else:
                mixed = history.step(np.log(disk_area_before[strong]), np.log(target[strong]))
                plain = np.log(target[strong])
                disk_area[strong] = np.exp(np.clip(mixed, plain - 1.0, plain + 1.0))
            # The mixing may extrapolate past the cap that the plain step keeps.
            np.minimum(disk_area, area_cap, out=disk_area)
        if progress is not None:
            progress("areas", area_iteration, area_change)
        if area_change < area_rtol:
            break
        if checkpoint is not None and area_iteration < max_area_iterations:
            checkpoint(_checkpoint_data(
                fingerprint, area_iteration, weak=weak, weak_before=weak_before, disk_area=disk_area,
                history=history, previous_force=previous_force, area_change=area_change,
                largest_change=largest_change, force_change=force_change, counts=counts, timings=timings,
                residuals=residuals, elapsed_s=seconds_before + time.perf_counter() - started))
    else:
        # Reported, not fatal: the state is still an exact equilibrium of the lattice with
        # these areas; only its closeness to the elastic disks is short of area_rtol.
        if warn:
            # Both parts of the criterion: where only the largest area wanders (a bar whose
            # elastic chord barely shortens, eq. 3.19's F L / (E delta)), the forces may have
            # settled far better than the criterion says.
            warnings.warn(
                f"bar areas (eq. 3.19) did not settle in {max_area_iterations} iterations: in the last, "
                f"the largest area changed by {largest_change:.2g} and the contact forces by up to "
                f"{force_change:.2g} of the largest (limit {area_rtol:g} for both); results use the last areas",
                RuntimeWarning, stacklevel=2)
    # The reported state is the last analysis: its areas changed by less than area_rtol after it.
    normal_both = np.full((len(contacts), 2), np.nan)
    shear_both = np.full((len(contacts), 2), np.nan)
    normal_both[:, 0], shear_both[:, 0] = normal, shear
    nb, sb = _normal_shear(slot_forces, slot_normal, slot_of[has_b, 1])
    normal_both[has_b, 1], shear_both[has_b, 1] = nb, sb
    closed = (normal > open_rtol * float(np.max(normal))) & held_contacts(used_weak)
    report = dict(counts)
    report.update(
        areas_converged=bool(area_change < area_rtol),
        area_iteration_change=area_change,
        largest_area_change=largest_change,
        contact_force_change=force_change,
        max_shear_ratio=float(np.max(np.abs(shear[closed]) / normal[closed])) if closed.any() else 0.0,
        debonded_contacts=int(np.sum(~closed)),
        max_relative_residual=float(max(residuals)),
        final_relative_residual=float(residuals[-1]),
        weak_bars=int(weak.sum()),
        bars=int(lattice.n_bars),
        nodes=int(lattice.n_nodes),
        unknowns=int(unknowns[0]),
        timings_s={k: round(v, 4) for k, v in timings.items()},
        total_s=round(time.perf_counter() - started, 4),
        # A resumed analysis: the iteration it continued after, and the seconds of the analysis
        # before the interruption (total_s is this run's own).
        resumed_after_area_iteration=first_iteration - 1,
        seconds_before_resume=round(seconds_before, 4),
        open_rtol=float(open_rtol),
        boundary_shear=float(boundary_shear),
    )
    return LatticeState(packing, lattice, material, vertical_load_N, used_areas, used_weak,
                        bar_forces, prestress, slot_forces, normal_both, shear_both, u, report,
                        held_contacts(used_weak).copy())


def _shear_offsets(lattice, packing, boundary_shear):
    """Prescribed displacements of simple shear (Part I 4.5, Fig. 4.1): a triangular variation.

    Side-wall nodes move by ``gamma (y - bottom)`` in x; the rigid platen (every platen
    node, and the disk nodes that follow it) by ``gamma (top - bottom)``.
    """
    _, _, bottom, top = packing.box
    contacts = lattice.contacts
    u0 = np.zeros(2 * lattice.n_nodes)
    side = np.isin(contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))
    nodes = lattice.contact_nodes[side, 0]
    u0[2 * nodes] = boundary_shear * (lattice.node_xy[nodes, 1] - bottom)
    top_nodes = np.concatenate([lattice.platen_nodes,
                                lattice.contact_nodes[contacts.other == WALL_CODES["top"], 0]])
    u0[2 * top_nodes] = boundary_shear * (top - bottom)
    return u0


def disk_bar_keys(lattice, packing):
    """A name for each disk bar that survives re-forming the lattice at new positions.

    ``(disk id, key_a, key_b)`` with ``key_a <= key_b``: a contact node's key is the id of the
    disk across the contact (or the wall code), a bondless node's ``10**9 + its slot``.
    """
    n_disks, n_max = lattice.disk_nodes.shape
    contacts = lattice.contacts
    slot_key = np.full(n_disks * n_max, -1, dtype=np.int64)
    slot_key[:] = 10**9 + np.tile(np.arange(n_max), n_disks)
    slot_of, _, _, _ = _slot_tables(lattice, packing)
    ids = packing.disk_id
    other = contacts.other
    slot_key[slot_of[:, 0]] = np.where(other >= 0, ids[np.maximum(other, 0)], other)
    pair = slot_of[:, 1] >= 0
    slot_key[slot_of[pair, 1]] = ids[contacts.disk[pair]]
    disk_bar = np.flatnonzero(~lattice.is_platen_bar)
    ka = slot_key[lattice.bar_slots[disk_bar, 0]]
    kb = slot_key[lattice.bar_slots[disk_bar, 1]]
    owner = ids[lattice.bar_disk[disk_bar]]
    return list(zip(owner.tolist(), np.minimum(ka, kb).tolist(), np.maximum(ka, kb).tolist()))


def _node_stiffness(lattice, weights, direction, bars):
    """Per disk-node slot, ``sum w e e^T`` over the given disk bars meeting there: (n_slots, 2, 2)."""
    n_slots = lattice.disk_nodes.size
    e = direction[bars]
    weighted = weights[bars, None] * e
    # Both ends of every bar, the first ends first: bincount adds in that order, as two
    # np.add.at passes over the ends would (the same sums to the last bit, 3 x faster).
    ends = np.concatenate([lattice.bar_slots[bars, 0], lattice.bar_slots[bars, 1]])
    local = np.empty((n_slots, 2, 2))
    # The lower triangle, which every reader takes (eigen2x2, as np.linalg.eigh); the upper
    # entry is the lower one (summed on its own it differs only in its last bits).
    for i, j in ((0, 0), (1, 0), (1, 1)):
        term = weighted[:, i] * e[:, j]
        local[:, i, j] = np.bincount(ends, np.concatenate([term, term]), minlength=n_slots)
    local[:, 0, 1] = local[:, 1, 0]
    return local


def _at_slots(bar_slots, slots, n_slots):
    """Bars (mask) with an end at any of ``slots`` (a lookup table: np.isin sorts both arrays).
    Platen bars (slots -1) read the last slot's entry; callers mask them out."""
    marked = np.zeros(n_slots, dtype=bool)
    marked[slots] = True
    return marked[bar_slots[:, 0]] | marked[bar_slots[:, 1]]


def _strong_bar_count(lattice, weak):
    """Per disk-node slot, how many strong (not weak) disk bars meet there."""
    n_slots = lattice.disk_nodes.size
    strong = ~weak & (lattice.bar_disk >= 0)
    return (np.bincount(lattice.bar_slots[strong, 0], minlength=n_slots)
            + np.bincount(lattice.bar_slots[strong, 1], minlength=n_slots))


class _FloppySlots:
    """Disk-node slots whose bars (weak ones aside) span less than two directions.

    Called for every factorisation; between two calls a tension pass changes a few bars,
    so only the nodes at bars that changed (in area or in being strong) are recomputed.
    Each node's sum runs over the same bars in the same order, so the kept eigenvalues are
    the numbers a full recomputation gives.
    """

    def __init__(self, lattice, direction):
        self.lattice, self.direction = lattice, direction
        self.disk_bar = lattice.bar_disk >= 0
        self.used = lattice.disk_nodes.ravel() >= 0
        self._areas = self._strong = self._values = None

    def __call__(self, areas):
        lattice, disk_bar = self.lattice, self.disk_bar
        strong = disk_bar & (areas > 100 * AWBAR_RATIO * float(np.max(areas[disk_bar])))
        changed = None
        if self._values is not None:
            changed = np.flatnonzero((strong != self._strong) | (strong & (areas != self._areas)))
        if changed is None or changed.size > lattice.n_bars // 4:
            values = eigenvalues_2x2(_node_stiffness(lattice, areas, self.direction, np.flatnonzero(strong)))
        else:
            slots = lattice.bar_slots
            touched = np.unique(slots[changed].ravel())
            at_touched = strong & _at_slots(slots, touched, lattice.disk_nodes.size)
            local = _node_stiffness(lattice, areas, self.direction, np.flatnonzero(at_touched))
            values = self._values.copy()
            values[touched] = eigenvalues_2x2(local[touched])
        self._areas, self._strong, self._values = areas.copy(), strong, values
        return self.used & (values[:, 0] <= 1e-6 * np.maximum(values[:, 1], 1e-300))


def _single_bar_sides(lattice, weak, slot_of, rows):
    """Bars (mask) at the contact sides in ``rows`` that are held by at most one strong bar."""
    n_slots = lattice.disk_nodes.size
    strong = ~weak & (lattice.bar_disk >= 0)
    slots = lattice.bar_slots
    count = _strong_bar_count(lattice, weak)
    sides = slot_of[rows].ravel()
    sides = sides[sides >= 0]
    lonely = np.zeros(n_slots, dtype=bool)
    lonely[sides[count[sides] <= 1]] = True
    return strong & (lonely[np.maximum(slots[:, 0], 0)] | lonely[np.maximum(slots[:, 1], 0)])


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


class _ShearTransfer:
    """Initial bar forces that move shear off contacts (3.1.7, Fig. 3.8), for fixed stiffnesses.

    Moving ``dS`` off a contact changes the first disk's contact force by ``-dS t`` and the
    other disk's by ``+dS t`` (the node stays in equilibrium). On each side the change
    is resolved into that disk's bars at the node by their stiffnesses with the back
    nodes hinged: the node moves by ``w`` with ``(sum k e e^T) w = change`` and bar b
    takes ``k_b e_b . w`` as an initial force (eq. 3.10). The 2 x 2 inverses and the
    slot-to-bar map depend only on the stiffnesses, so they are built once per
    factorisation.
    """

    def __init__(self, lattice, stiffness, direction, slot_normal, slot_of, *, like=None):
        from scipy import sparse

        n_slots = lattice.disk_nodes.size
        self.lattice, self.direction = lattice, direction
        self.slot_of = slot_of
        disk_bar = np.flatnonzero(~lattice.is_platen_bar)
        self.disk_bar = disk_bar
        self.stiffness = stiffness
        k = stiffness[disk_bar]
        e = direction[disk_bar]
        self.inverse = self._inverses(_node_stiffness(lattice, stiffness, direction, disk_bar))
        if like is not None:
            # Another transfer of the same lattice (an earlier area iteration): the same structure.
            self._entry, self._indices, self._indptr, self._shape = (like._entry, like._indices, like._indptr,
                                                                     like._shape)
            self._tangent, self._has_two = like._tangent, like._has_two
        else:
            # A bar pushes its disk with F e at the back node and -F e at the fore node
            # (_slot_forces), so F_b = k_b e_b . w(back) - k_b e_b . w(fore) changes the sum over a
            # node's bars by exactly (sum k e e^T) w.
            s0, s1 = lattice.bar_slots[disk_bar, 0], lattice.bar_slots[disk_bar, 1]
            rows = np.concatenate([disk_bar, disk_bar, disk_bar, disk_bar])
            cols = np.concatenate([2 * s0, 2 * s0 + 1, 2 * s1, 2 * s1 + 1])
            # Built with each entry's position as its value (no two entries share a place), so
            # that new stiffnesses fill the same structure (with_stiffness).
            where = sparse.csr_matrix((np.arange(1.0, len(rows) + 1), (rows, cols)),
                                      shape=(lattice.n_bars, 2 * n_slots))
            self._entry = where.data.astype(np.int64) - 1
            self._indices, self._indptr, self._shape = where.indices, where.indptr, where.shape
            # Per contact: its tangent t = (-n_y, n_x) on the first side, and whether it has
            # a second (a disk-disk contact).
            first = slot_normal[slot_of[:, 0]]
            self._tangent = np.column_stack([-first[:, 1], first[:, 0]])
            self._has_two = slot_of[:, 1] >= 0
        self.to_bars = self._bar_map(k, e)
        self.n_slots = n_slots

    @staticmethod
    def _inverses(local):
        # Pseudo-inverse with a cut-off: a node with one stiff bar (the others thin) takes only
        # the part of the change along it, not a huge push into the thin bars.
        values, vectors = eigh_2x2(local)
        keep = values > 1e-3 * values[:, 1:2]
        inv_values = np.where(keep, 1.0 / np.where(keep, values, 1.0), 0.0)
        # V diag(1 / lambda) V^T entry by entry: np.einsum("nij,nj,nkj->nik")'s sums, term by
        # term in its order from a zero start (the same bits), without its slow three-operand loop.
        inverse = np.empty_like(vectors)
        for i in range(2):
            scaled0 = vectors[:, i, 0] * inv_values[:, 0]
            scaled1 = vectors[:, i, 1] * inv_values[:, 1]
            for k in range(2):
                inverse[:, i, k] = (0.0 + scaled0 * vectors[:, k, 0]) + scaled1 * vectors[:, k, 1]
        return inverse

    def _bar_map(self, k, e):
        from scipy import sparse

        vals = np.concatenate([k * e[:, 0], k * e[:, 1], -k * e[:, 0], -k * e[:, 1]])
        return sparse.csr_matrix((vals[self._entry], self._indices, self._indptr), shape=self._shape)

    def with_stiffness(self, stiffness):
        """The transfer for new stiffnesses: only the nodes at changed bars are recomputed.

        A tension pass changes a few bars; the 2 x 2 inverses elsewhere are the same numbers
        (each node's sum runs over the same bars in the same order), so they are kept.
        """
        new = copy.copy(self)
        new.stiffness = stiffness
        disk_bar = self.disk_bar
        k = stiffness[disk_bar]
        changed = np.flatnonzero(k != self.stiffness[disk_bar])
        if changed.size == 0:
            return new
        slots = self.lattice.bar_slots[disk_bar]
        touched = np.unique(slots[changed].ravel())
        # Every disk bar at a touched node, in bar order (the sums of _node_stiffness).
        at_touched = _at_slots(slots, touched, self.n_slots)
        local = _node_stiffness(self.lattice, stiffness, self.direction, disk_bar[at_touched])
        new.inverse = self.inverse.copy()
        new.inverse[touched] = self._inverses(local[touched])
        new.to_bars = self._bar_map(k, self.direction[disk_bar])
        return new

    def initial_forces(self, rows, signed_amount):
        """Initial bar forces moving ``signed_amount`` (N, along +t) off contacts ``rows``."""
        t = self._tangent[rows] * signed_amount[:, None]
        two = self._has_two[rows]
        if len(rows) * 8 < self.n_slots:
            # Each slot holds one side of one contact: these are distinct (no np.unique
            # needed), and each takes its own change: -t on the first side, +t on the second.
            touched = np.concatenate([self.slot_of[rows, 0], self.slot_of[rows[two], 1]])
            w = np.zeros((self.n_slots, 2))
            w[touched] = np.einsum("nij,nj->ni", self.inverse[touched], np.concatenate([-t, t[two]]))
        else:   # many rows: every slot at once costs less than finding the touched ones
            change = np.zeros((self.n_slots, 2))
            change[self.slot_of[rows, 0]] = -t
            change[self.slot_of[rows[two], 1]] = t[two]
            w = np.einsum("nij,nj->ni", self.inverse, change)
        return matvec(self.to_bars, w.ravel())


def solve_held_disks(packing, material, vertical_load_N, *, gap_rtol=DEFAULT_GAP_RTOL, pairs=None, retries=5,
                     **options):
    """:func:`solve_vertical_load` on the disks that a load path holds (Part I Fig. 3.15).

    For packings measured from images, where rattlers and loose groups are common: the
    floating disks (:func:`.contacts.floating_disks`) are left out first, then any group
    that still makes the lattice singular (the disks the failed solve names), up to
    ``retries`` times; the platen rests on the highest disk left. ``pairs`` (disk id,
    other) fixes the contacts (:func:`.contacts.contacts_from_pairs`, e.g. the ones an
    analysis confirmed) instead of finding them from the geometry. Returns the state and
    the ids left out.
    """
    from .contacts import contacts_from_pairs, remove_floating
    from .solver import SingularLatticeError

    def contacts_of(p):
        return find_contacts(p, gap_rtol=gap_rtol) if pairs is None else contacts_from_pairs(p, pairs)

    dropped = []
    for _ in range(retries + 1):
        packing, gone = remove_floating(packing, contacts_of=contacts_of)
        dropped.extend(gone)
        if pairs is None:
            # The platen comes down onto the highest disk left.
            packing = packing.moved(packing.x_m, packing.y_m, top=float(np.max(packing.y_m + packing.r_m)))
        try:
            state = solve_vertical_load(packing, material, vertical_load_N, gap_rtol=gap_rtol,
                                        contacts=contacts_of(packing), **options)
            return state, dropped
        except SingularLatticeError as exc:
            if not exc.disks:
                raise
            keep = np.ones(len(packing), dtype=bool)
            keep[exc.disks] = False
            dropped.extend(packing.disk_id[exc.disks].tolist())
            packing = packing.subset(keep)
    raise NumericalError(f"the lattice stayed singular after leaving out {len(dropped)} disks ({dropped[:20]})")
