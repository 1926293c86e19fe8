"""Non-ideal simple shear of a lattice to large strain (Part I 3.1.8, 3.2.2, 3.3.2, 4.4-4.8).

The test follows the flow chart of Fig. 3.13:

1. the vertical load alone (step 0, :func:`.model.solve_vertical_load`);
2. elastic increments of the simple-shear boundary distortion (``1e-5`` each, 3.2.1):
   side-wall nodes move by ``d_gamma (y - bottom)``, the platen by ``d_gamma H`` (Fig. 4.1);
   each continues from the previous step's bar forces (carried bar by bar as initial
   forces) with tension and friction redistributed, until a mechanism is found (3.2.2):
   the shear load grows by less than 0.5 % of its first increment (3.3.2), or every disk
   has at least ``n - 2`` of its ``n`` contacts at mu while CR < 1.2;
3. then the mechanism framework (3.2.2, Fig. 3.11b): a node at every centroid, a bar
   between the centroids of every two disks in contact, stiff (1e8) for non-sliding
   contacts and weak (1) for sliding and stick-and-slip ones, hinges at the bottom,
   rollers on the side walls, the rigid platen free vertically; increments of ``1e-3``.
   Contacts only push (an active set: bars the motion lengthens drop out, weak bars it
   shortens hold). After each increment the disks are moved, overlaps removed, the
   contacts re-formed (old ones split beyond a 2 % gap, 3.3.2; new ones made within the
   contact tolerance, beyond the seed: its recommendation 1 of 5.1) and the lattice
   re-formed at the new positions, with the bar areas and bar forces carried over bar by
   bar (the initial-load analysis of 3.2.2). The mechanism criterion is checked again; if
   it fails, up to ``elastic_per_step`` elastic increments follow within the step. An
   increment that cannot place the disks, or after which the lattice opens more than
   COLLAPSE_FRACTION of its contacts at once, is halved (beyond the seed, which keeps 1e-3).

Where this differs from the seed: the turned side walls push horizontally (their
rollers), the friction redistribution inside a step is the one of the vertical-load
analysis, and the areas iterate (eq. 3.19) only a few times per step, continuing from the
previous step's.
"""

import itertools
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, sparse
from scipy.sparse import linalg as splinalg
from scipy.spatial import cKDTree

from .._shared.blas import generator_with_single_blas_thread
from .._shared.errors import InputError, NumericalError
from .._shared.validation import whole_number
from .contacts import WALL_CODES, OverlapError, find_contacts, remove_floating, wall_clearance, wall_lines
from .measures import assembly_measures, core_disks
from .model import OPEN_RTOL, FrictionUnsettledError, LatticeTables, disk_bar_keys, solve_vertical_load
from .solver import SingularLatticeError
from .tables import constraint_ratio, contact_states, lattice_contact_table

#: Shear-strain increment while the lattice carries the load elastically (3.2.1).
ELASTIC_INCREMENT = 1e-5
#: Shear-strain increment of the mechanism framework (3.2.2).
MECHANISM_INCREMENT = 1e-3
#: How an elastic increment before the first mechanism is solved (``simple_shear(elastic_phase=)``):
#: "carried", the increment of the boundary distortion on top of the previous step's bar forces
#: (the initial-load analysis of 3.2.2, as after a framework increment); "total", the vertical
#: load and the whole distortion so far solved afresh as step 0 is (from Fig. 3.2's areas, eq.
#: 3.19 to convergence: the analysis of Fig. 3.13 repeated). Carried, the increment meets the
#: truss's stiffness at its areas, which eq. 3.19 sized for the forces it carries, not for a
#: change of them: an interior disk's truss is 8-9 x softer than the elastic disk under
#: pure-shear rim forces (bench/seed_onset.py). Total, each step's truss again reproduces the
#: elastic disks under all their forces, so the increments follow the elastic disks
#: (tests/lattice/test_shear.py; bench/RESULTS.md, session 47).
ELASTIC_PHASES = ("carried", "total")
#: The seed's reason for its elastic increment (3.2.1): 1e-5 was "chosen in order to keep the
#: increase in the value of the shear stress ratios below 20% of the coefficient of friction".
#: Each step records the largest such rise (``measures["ratio_rise"]``, :func:`largest_ratio_rise`);
#: the command line says when the increments rise by more than this fraction of mu.
SEED_RATIO_RISE = 0.2
#: Mechanism when the shear load grows by less than this fraction of its first increment (3.3.2).
LOAD_INCREMENT_RATIO = 5e-3
#: Mechanism by the sliding rule only while CR is below this (3.2.2).
MECHANISM_CR = 1.2
#: Framework bars: non-sliding contacts are this much stiffer than the others (3.2.2).
STIFF_RATIO = 1e8
#: A framework bar lengthened (shortened) by more than this fraction of the platen's increment opens (holds).
LOCK_RTOL = 1e-3
#: A framework displacement above this multiple of the platen's increment is undetermined.
UNDETERMINED_RATIO = 5.0
#: Rounds of the contacts' active set per framework increment.
LOCK_RELEASES = 200
#: Stick-and-slip: disks within this fraction of the sum of their radii are linked by a weak bar (3.3.2).
STICK_SLIP_RTOL = 2e-3
#: Contacts split when their gap exceeds this fraction of the sum of the radii (3.3.2).
SPLIT_RTOL = 2e-2
#: The seed's rebonding tolerance at the boundary lines, 0.0001 mm (3.1.8 step 4).
WALL_TOLERANCE_M = 1e-7
#: The critical normal force rises from OPEN_RTOL to this as CR falls to 1 (3.3.2).
OPEN_RTOL_AT_CR1 = 2e-2
#: "Reached mu" in the mechanism test: within 1 % (the seed's computations lose about 2 %, 3.3.2).
AT_MU_RTOL = 1e-2
#: A solve whose friction passes reach their limit with every shear ratio within 2 % of mu (the
#: seed's own precision, 3.3.2) keeps its last pass (``solve_vertical_load``'s
#: ``friction_fallback_rtol``), counted per step. The dense test with its load changed by 3e-12
#: of itself stopped at 43.9 % on friction passes that cycle 0.02-1.4 % above mu; with this it
#: reaches 50 % (bench/RESULTS.md, session 20). Beyond 2 % the solve fails, and the increment is
#: halved or dropped as for a lost platen.
FRICTION_FALLBACK_RTOL = 2e-2
#: Times the platen may come down onto the held disks, per solve.
PLATEN_DROPS = 5
#: Largest drop of the platen onto the held disks, in mean radii (see ``solve``).
PLATEN_DROP_LIMIT = 0.05
#: Largest contact force a step's solve may carry, in platen loads. On the five dense paths that
#: reach 50 % on the AMD machine the largest force over every step is at most 1.13 loads (303 N),
#: on the loose test 0.19 (bench/RESULTS.md, session 23); on the Intel machine's seven dense
#: paths the largest force per 5 % of strain stayed within 1.32. A lattice near a mechanism can
#: hold its carried bar forces as a self-stress far beyond that: the dense test with its load
#: changed by 4e-12 of itself reached 3.6e4 N at 30 % and 1e19 N at 40 %, an equilibrium of the
#: truss but not of the disks; with a limit of 10 it went on at up to 7.4 loads. Such a solve is
#: refused as a lost platen is (the increment halved, or dropped as a mechanism).
FORCE_LIMIT_LOADS = 3.0
#: Rounds of leaving out the disks a singular lattice names, per solve.
SINGULAR_RETRIES = 12
#: The sweeps of projection after a framework increment stop when no disk moves by more than
#: this fraction of a radius (or after their 2 x 300 sweeps).
PLACE_RTOL = 1e-7
#: Newton placement (:func:`_newton_placement`): the penalties on the squared violations of
#: the linearised hard and soft constraints, against the squared displacements in mean radii
#: (a hard violation left is the force of the soft ones over PLACE_PENALTY: about 1e-8 of a
#: radius where the stiff bars are 1e-4 of a radius from being a mechanism);
PLACE_PENALTY = 1e8
PLACE_SOFT_PENALTY = 1e4
#: at most this many linearisations, each reducing the largest violation at least by
#: NEWTON_CONVERGENCE (the loose test's placements need one or two);
NEWTON_OUTER = 4
NEWTON_CONVERGENCE = 0.1
#: done, after at least one linearisation, when no hard constraint is violated by more than
#: this many mean radii: the second order of a step of 1e-3 radii, and 1/4000 of the contact
#: tolerance (the sweeps accept 3e-3);
NEWTON_ACCEPT_RADII = 1e-6
#: at most this many Newton steps per stage of a linearisation (the loose test's placements
#: take 7-17 in all, median, and up to 37; bench/RESULTS.md, session 22);
NEWTON_INNER = 30
#: the hard penalty's stages, as fractions of PLACE_PENALTY, on the first linearisation (the
#: later ones start from its active set, at the full penalty). At the full penalty at once,
#: the loose test's placements from 10 % on needed 23-65 steps; through these, 14-59;
NEWTON_CONTINUATION = (1e-4, 1e-2, 1.0)
#: no solution when the hard violations left after two Newton steps add up (in squares) to
#: more than this many mean radii, squared;
NEWTON_INFEASIBLE_RADII = 1e-4
#: no disk may end further than this many mean radii from where the framework's linear step
#: put it: a correction of second order is 1e-3 of a radius (the loose test's), and a Newton
#: step of the dense test with its load changed by 2e-12 of itself, at 11 %, moved 88 disks by
#: up to 0.155 r (bench/RESULTS.md, session 22). Within it, only the pairs within
#: 2 x NEWTON_MOVE_RADII of touching at the start can come to overlap: those are the ones checked;
NEWTON_MOVE_RADII = 0.05
#: dense Cholesky factorisation up to this many unknowns, sparse LU beyond.
NEWTON_DENSE_UNKNOWNS = 1500
#: Times a framework increment that opens too many contacts is halved before it is taken as
#: it is.
INCREMENT_HALVINGS = 4
#: Times a framework increment that cannot be taken at all (the disks cannot be placed, no
#: held disk reaches the platen, the friction passes do not settle, a force over the limit) is
#: halved before the test stops: INCREMENT_HALVINGS and two more, down to 1/64 of it (1.6e-5
#: of strain, near the elastic increment).
FAILED_INCREMENT_HALVINGS = INCREMENT_HALVINGS + 2
#: A framework increment whose re-formed lattice has this fraction fewer closed contacts than
#: before it is halved (steps that keep their contacts change the count by up to 5 %).
COLLAPSE_FRACTION = 0.1
#: Elastic increments after a framework step that left no mechanism, before the next framework
#: is formed anyway (3.2.2 goes on loading until there is one).
ELASTIC_RUN_AFTER_MECHANISM = 400
#: Largest shear strain accepted: a column of disks turning about its base lies flat at 1.
MAX_SHEAR_STRAIN = 0.9
#: The area iterations of the shear test mix log areas, as every analysis did before session
#: 11. With the areas themselves mixed (the vertical-load default, 2.5 x fewer iterations) the
#: loose test is unchanged to 0.5 % in its forces, but the dense test found no mechanism in 400
#: elastic increments: its first one, at 0.189 %, comes with a sudden loss of 34 contacts that
#: the other path does not meet (bench/RESULTS.md, session 11). Kept until the mechanism test
#: no longer hangs on such an event.
SHEAR_AREA_MIXING = "log-areas"


class ShearStepError(NumericalError):
    """A step of the shear test failed; ``steps`` are the ones computed before it."""

    def __init__(self, message, step, shear_strain):
        super().__init__(message)
        self.step = step
        self.shear_strain = shear_strain


class _RecoverableStepError(ShearStepError):
    """An increment's solve that the test recovers from: a framework increment is halved, a
    reload after one is dropped and the state before it counts as a mechanism."""


class PlatenLostError(_RecoverableStepError):
    """No disk that a load path holds reaches the platen at this step (see ``simple_shear``)."""


class FrictionUnsettledStepError(_RecoverableStepError):
    """A step's friction redistribution did not settle within its pass limit (see ``simple_shear``)."""


class ForcesUnboundedStepError(_RecoverableStepError):
    """A step's solve carries a contact force over FORCE_LIMIT_LOADS platen loads (see ``simple_shear``)."""


class PlacementOverlapError(_RecoverableStepError):
    """The disks as a framework increment (or the platen coming down) placed them overlap by
    more than the contact tolerance: the increment is halved, as for a placement that fails.
    Before session 49 the re-formed lattice refused such positions as bad input ("fix the disks
    table") and the test stopped: a scratch variant of the dense test, two area iterations in
    its reloads, at 32.3 %, disks 22 and 34 placed 7.6 % into each other (bench/RESULTS.md)."""


class _NoDiskUnderPlaten(InputError):
    """Raised inside a step's solve; the step turns it into :class:`PlatenLostError`."""


class _ForcesUnbounded(NumericalError):
    """Raised inside a step's solve; the step turns it into :class:`ForcesUnboundedStepError`."""


@dataclass
class ShearStep:
    """One step of the test.

    ``phase`` is ``vertical`` (step 0), ``elastic`` or ``mechanism``; ``mechanism`` says whether
    the criterion of 3.2.2 held after the step; ``state`` is the lattice solved at this step
    (on the disks that a load path holds); ``packing`` is the whole packing at this step.
    """

    step: int
    shear_strain: float
    phase: str
    mechanism: bool
    packing: object
    state: object
    table: dict
    measures: dict
    framework: dict = field(default=None)
    floating: list = field(default_factory=list)


def check_shear_inputs(shear_strain, elastic_increment=ELASTIC_INCREMENT, mechanism_increment=MECHANISM_INCREMENT):
    """Raise InputError if :func:`simple_shear` cannot take these strains and increments (what it
    checks when its first step is asked for; a caller that prints before that checks first)."""
    for name, value in (("shear_strain", shear_strain), ("elastic_increment", elastic_increment),
                        ("mechanism_increment", mechanism_increment)):
        if not isinstance(value, (int, float)) or not np.isfinite(value):
            raise InputError(f"{name}: must be a number, got {value!r}")
    if shear_strain < 0:
        raise InputError(f"shear_strain: must be >= 0 (forward shear), got {shear_strain!r}")
    if shear_strain > MAX_SHEAR_STRAIN:
        raise InputError(
            f"shear_strain: {shear_strain:g} is more than this model can take ({MAX_SHEAR_STRAIN:g}: a "
            "column of disks turning about its base lies flat at 1); ask for less")
    if not 0 < elastic_increment < mechanism_increment:
        raise InputError(
            f"elastic_increment {elastic_increment!r} and mechanism_increment {mechanism_increment!r}: need "
            "0 < elastic < mechanism (the seed: 1e-5 and 1e-3)")
    if mechanism_increment > 0.05:
        raise InputError(
            f"mechanism_increment: {mechanism_increment:g} is too coarse for the framework's linear steps "
            "(the seed uses 1e-3); use <= 0.05")
    if 0 < shear_strain < elastic_increment:
        raise InputError(
            f"shear_strain {shear_strain:g} is smaller than one elastic increment ({elastic_increment:g}); "
            "ask for at least one increment, or lower --elastic-increment")


# One BLAS thread while a step is computed, as in solve_vertical_load (_shared.blas).
@generator_with_single_blas_thread
def simple_shear(packing, material, vertical_load_N, shear_strain, *,
                 elastic_increment=ELASTIC_INCREMENT, mechanism_increment=MECHANISM_INCREMENT,
                 max_elastic_increments=1000, elastic_per_step=10, area_iterations=5, gap_rtol=2e-3,
                 mechanism_at_flow_load=True, progress=None, contacts=None, elastic_phase="carried"):
    """Simple shear of ``packing`` under a constant vertical load, step by step (a generator).

    Parameters
    ----------
    packing : Packing
        The packing before shear (upright walls).
    material : DiskMaterial
    vertical_load_N : float
        Platen load, N, constant through the test (4.5).
    shear_strain : float
        Final shear strain: platen displacement over the initial height (>= 0).
    elastic_increment, mechanism_increment : float
        The seed's 1e-5 and 1e-3 (3.2.1-3.2.2).
    max_elastic_increments : int
        Elastic increments before the first mechanism; without one by then the test stops
        with an error. 1,000 (0.01 shear strain at 1e-5): the dense test's first mechanism
        comes at 0.19-0.40 % from one rounding of its path to another (bench/RESULTS.md), and
        400 stopped some paths just short of it.
    elastic_per_step : int
        After a framework increment that leaves no mechanism, at most this many elastic
        increments (each adding ``elastic_increment`` to the strain) in the same step to reach
        one again; the step's ``mechanism`` says whether they did. If they did not, the next
        steps are elastic ones until there is a mechanism (Fig. 3.13), at most
        ELASTIC_RUN_AFTER_MECHANISM of them before the framework is formed anyway.
    area_iterations : int
        Eq. 3.19 iterations per step after step 0 (which iterates to convergence); the areas
        continue from the previous step, bar by bar.
    mechanism_at_flow_load : bool
        After the first mechanism, an elastic increment that brings the shear load back to
        (or above) the load of the last mechanism counts as a mechanism too: a mechanism
        deforms "with no increase in stress" (Part I 2, CR = 1), so the reloading after a
        framework increment stops at the load the packing flowed at (3.2.2: "incremental
        load is applied. The criterion for mechanism is again checked"). On by default
        since session 18: the loose test keeps near the seed's forces (31.1 / 44.5 N at
        10 / 30 %, seed 30.9 / 36.7 N; 31.8 / 78.5 N without) in 527 steps instead of
        8,057, and the dense test, which came apart with it in session 11 (CR 0.1-0.6 from
        5 %), now reaches 50 % in 944 steps instead of 4,400, as far as without the rule on
        two perturbed paths of three (bench/RESULTS.md, "Simple shear", session 18). False
        gives the reloading of sessions 10-17: elastic increments until one of 3.2.2's two
        rules holds.
    progress : callable, optional
        ``progress(step, shear_strain, phase)`` after each step.
    contacts : Contacts, optional
        The contacts of step 0 (default: :func:`.contacts.find_contacts` within ``gap_rtol``),
        e.g. the ones an analysis of a frame confirmed (:func:`.contacts.contacts_from_pairs`);
        later steps keep those that stay closed, until their gap passes 3.3.2's 2 %.
    elastic_phase : {"carried", "total"}
        How the elastic increments before the first mechanism are solved (ELASTIC_PHASES).
        "carried" (the default, every figure of bench/RESULTS.md before session 47): each
        increment's distortion on top of the previous step's bar forces, ``area_iterations``
        of eq. 3.19. "total": the vertical load and the whole distortion so far, from no
        initial forces, as step 0 is solved (from Fig. 3.2's areas, eq. 3.19 to convergence
        within :func:`.model.solve_vertical_load`'s limit), so that every disk's truss reproduces the
        elastic disk (eq. 3.19) under all its forces, the shear's included. The increments then
        follow the elastic disks' shear stiffness, 8-9 x the carried truss's: the loose
        packing's vertical-plane obliquity reaches 19 deg at 0.002 % (seed 26.5 deg; 2.5 deg
        carried), the dense packing's first mechanism comes at 0.017 % (seed 0.04 %; 0.473 %
        carried), where it loses 14-85 contacts. Each such step is a function of its strain
        alone (no state carried but the closed contacts and 3.3.2's critical force), so the
        loads changed by 1e-12 of themselves give the same onset, where the carried test takes
        other paths. After the first mechanism both solve the same way.

    Yields
    ------
    ShearStep
        Step 0 (vertical load), then one per increment until ``shear_strain``.

    Raises
    ------
    InputError
        Bad strain or increments.
    ShearStepError
        A step whose lattice cannot be solved (singular, or no load path left); the steps
        already yielded stand.
    """
    check_shear_inputs(shear_strain, elastic_increment, mechanism_increment)
    if elastic_phase not in ELASTIC_PHASES:
        raise InputError(f"elastic_phase: must be one of {', '.join(ELASTIC_PHASES)}, got {elastic_phase!r}")
    whole_number(elastic_per_step, "elastic_per_step")
    height0 = packing.height_m
    area0 = packing.width_m * packing.height_m
    thickness = material.thickness_m
    core = core_disks(packing)
    areas, forces = {}, {}
    # The bar names of the lattice last asked about: each solve asks three times (the carried
    # areas, the carried forces, then remember) about the lattice it builds.
    named = [None, None]

    def bar_keys(lattice, packing):
        if named[0] is not lattice:
            named[:] = [lattice, disk_bar_keys(lattice, packing)]
        return named[1]

    def remember(state):
        """Carry this state's bar areas and forces into the next lattice, bar by bar."""
        keys = bar_keys(state.lattice, state.packing)
        disk_bar = ~state.lattice.is_platen_bar
        weak = state.weak[disk_bar]
        # As Python floats (tolist): the same numbers, without a NumPy scalar per bar.
        areas.update(zip(keys, np.where(weak, np.nan, state.areas[disk_bar]).tolist()))
        forces.update(zip(keys, np.where(weak, 0.0, state.bar_forces[disk_bar]).tolist()))

    def carried(table, held):
        def of(lattice):
            keys = bar_keys(lattice, held)
            return np.fromiter(map(table.get, keys, itertools.repeat(np.nan)), dtype=np.float64, count=len(keys))
        return of

    # The last positions solved, with the keys kept there, the disks held, their contacts and
    # lattice tables: the elastic increments before the first mechanism and the reloads after
    # a framework increment solve the same positions again (Fig. 3.13), and the same inputs
    # give the same held disks, contacts and tables, so they are reused, not rebuilt.
    solved = {"current": None, "keep": None, "held": None, "contacts": None, "tables": None}
    # Since the last recorded step: placements that took _place's fallback, and solves refused
    # for a contact force over FORCE_LIMIT_LOADS platen loads.
    fallbacks = {"wall_normal": 0, "force_limit": 0}
    # Whether the Newton placement is still tried first (until it first fails).
    newton = NewtonSwitch()

    def solve(current, d_gamma, keep, open_rtol, step, gamma, afresh=False):
        """The lattice at ``current`` positions, on the disks a load path holds, continuing
        from the carried bar forces with a boundary distortion increment ``d_gamma``; with
        ``afresh`` (elastic_phase "total"), as step 0 is under the whole distortion ``gamma``:
        no initial forces, Fig. 3.2's areas, eq. 3.19 to convergence. Started from the previous
        step's areas instead, a whole solve lands on another of the iterations' fixed points
        (re-solving the dense packing's vertical load from its own converged areas leaves
        296 weak bars instead of 504, forces up to 0.89 N apart), and the first increment then
        carries that jump besides the distortion's.

        Disks that no load path holds are left out (Fig. 3.15): first those that
        :func:`floating_disks` finds, then any group that still makes the lattice singular
        (a few rounds), as the seed's rule of at least three held nodes does (3.3.2).
        """
        excluded = np.zeros(len(current), dtype=bool)
        lowered = 0
        last_singular = None
        again = solved["current"] is current and solved["keep"] == keep

        found = [None, None]

        def contacts_of(p):
            # remove_floating ends by finding the contacts of the packing it returns: kept.
            if found[0] is not p:
                found[:] = [p, find_contacts(p, gap_rtol=gap_rtol, wall_gap_m=WALL_TOLERANCE_M, keep=keep,
                                             keep_rtol=SPLIT_RTOL)]
            return found[1]

        try:
            for _ in range(SINGULAR_RETRIES + 1):
                while True:
                    if again and not excluded.any() and not lowered:
                        # What the last solve found here (it reached the platen, nothing left out).
                        held, contacts = solved["held"], solved["contacts"]
                        break
                    held, _ = remove_floating(current.subset(~excluded) if excluded.any() else current,
                                              contacts_of=contacts_of)
                    contacts = contacts_of(held)
                    if np.any(contacts.other == WALL_CODES["top"]):
                        break
                    # The platen rested on disks no load path holds: it comes down, under its
                    # load, onto the highest of the held ones, pressing those others down
                    # into the room around them. It cannot pass through them: a drop of more
                    # than PLATEN_DROP_LIMIT radii would (the dense test at 49 %, where the
                    # whole top row was left out, would have come down 1.77 radii).
                    top = float(np.max(held.y_m + held.r_m))
                    if top >= current.box[3] or lowered == PLATEN_DROPS:
                        raise _NoDiskUnderPlaten("no disk held by a load path reaches the platen")
                    drop = (current.box[3] - top) / float(np.mean(current.r_m))
                    if drop > PLATEN_DROP_LIMIT:
                        under = _disks_under_platen(current, held)
                        raise _NoDiskUnderPlaten(
                            f"no disk held by a load path reaches the platen: the highest held disk is "
                            f"{drop:.2g} radii below it, under disks {under} that no load path holds (left "
                            "out as floating or singular); the platen cannot come down through them")
                    current, fallback = _lower_platen(current, top, newton)
                    fallbacks["wall_normal"] += fallback
                    lowered += 1
                try:
                    if solved["held"] is held and solved["contacts"] is contacts:
                        tables = solved["tables"]
                    else:
                        tables = LatticeTables(held, contacts, material)
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", RuntimeWarning)
                        state = solve_vertical_load(
                            held, material, vertical_load_N, contacts=contacts,
                            boundary_shear=gamma if afresh else d_gamma,
                            start_areas=None if afresh else carried(areas, held),
                            start_forces=None if afresh else carried(forces, held), open_rtol=open_rtol,
                            # Afresh, step 0's limit on the area iterations (solve_vertical_load's).
                            **({} if afresh else {"max_area_iterations": area_iterations}),
                            area_mixing=SHEAR_AREA_MIXING, warn=False, tables=tables,
                            friction_fallback_rtol=FRICTION_FALLBACK_RTOL)
                    break
                except SingularLatticeError as singular:
                    last_singular = singular
                    excluded |= np.isin(current.disk_id, held.disk_id[singular.disks])
            else:
                raise last_singular
            magnitude = np.hypot(state.normal_N, state.shear_N)   # NaN on a wall contact's wall side
            largest = float(np.max(magnitude[np.isfinite(magnitude)], initial=0.0))
            if largest > FORCE_LIMIT_LOADS * vertical_load_N:
                fallbacks["force_limit"] += 1
                raise _ForcesUnbounded(
                    f"the largest contact force is {largest:.3g} N, {largest / vertical_load_N:.3g} times the "
                    f"platen load (limit {FORCE_LIMIT_LOADS:g}): the lattice is near a mechanism and holds its "
                    "carried bar forces as a self-stress the disks cannot carry")
        except OverlapError as exc:
            raise PlacementOverlapError(
                f"simple shear, step {step} (shear strain {gamma:.6g}): the disks as placed at this step's "
                f"positions overlap: {exc.what}", step, gamma) from exc
        except (NumericalError, InputError) as exc:
            kind = (PlatenLostError if isinstance(exc, _NoDiskUnderPlaten) else
                    FrictionUnsettledStepError if isinstance(exc, FrictionUnsettledError) else
                    ForcesUnboundedStepError if isinstance(exc, _ForcesUnbounded) else ShearStepError)
            raise kind(f"simple shear, step {step} (shear strain {gamma:.6g}): {exc}", step, gamma) from exc
        if not excluded.any():
            solved.update(current=current, keep=keep, held=held, contacts=contacts, tables=tables)
        dropped = sorted(set(current.disk_id.tolist()) - set(held.disk_id.tolist()))
        return state, dropped, current

    # The largest rise of a loaded contact's shear ratio over the elastic increments since the
    # last recorded step (3.2.1's measure of an increment; NaN if there was none).
    rises = []

    def record(step, gamma, phase, mechanism, current, state, dropped, framework=None):
        table = lattice_contact_table(state, step=step, shear_strain=gamma)
        measures = assembly_measures(table, current, thickness, core_ids=core, initial_area_m2=area0)
        measures["constraint_ratio"] = constraint_ratio(state)
        measures["shear_load_N"] = shear_load(state)
        # How the step's solves met the residual check (solver.TrussSolver.solve): accepted at the
        # float64 rounding floor, or refined in extended precision. Kept here, as the state is not.
        measures["rounding_floor_solves"] = int(state.report.get("rounding_floor_solves", 0))
        measures["extended_precision_solves"] = int(state.report.get("extended_precision_solves", 0))
        measures["friction_unsettled_solves"] = int(state.report.get("friction_unsettled_solves", 0))
        # Bar areas that eq. 3.19 asked beyond model.MAX_AREA_RATIO d t, held at the cap.
        measures["capped_area_updates"] = int(state.report.get("capped_area_updates", 0))
        # Placements that took _place's fallback since the last step was recorded (tries that
        # were halved or dropped included).
        measures["wall_normal_placements"] = fallbacks["wall_normal"]
        # Solves refused for a contact force over FORCE_LIMIT_LOADS platen loads since then.
        measures["force_limit_refusals"] = fallbacks["force_limit"]
        fallbacks["wall_normal"] = fallbacks["force_limit"] = 0
        # Placements found by Newton's method since then (the others were the sweeps').
        measures["newton_placements"] = newton.placed_since_asked()
        measures["ratio_rise"] = max(rises) if rises else np.nan
        rises.clear()
        result = ShearStep(step, gamma, phase, bool(mechanism), current, state, table, measures, framework,
                           dropped)
        if progress is not None:
            progress(step, gamma, phase)
        return result

    # Step 0: the vertical load (Part I 4.5), areas to convergence.
    try:
        state0 = solve_vertical_load(packing, material, vertical_load_N, gap_rtol=gap_rtol, contacts=contacts,
                                     area_mixing=SHEAR_AREA_MIXING, warn=False,
                                     friction_fallback_rtol=FRICTION_FALLBACK_RTOL)
    except (NumericalError, InputError) as exc:
        raise ShearStepError(f"simple shear, step 0 (vertical load): {exc}", 0, 0.0) from exc
    remember(state0)
    cr0 = constraint_ratio(state0)
    yield record(0, 0.0, "vertical", False, packing, state0, [])
    if shear_strain == 0:
        return

    def open_rtol_for(cr):
        # 3.3.2: 0.1 % of the largest contact force at the start, 2 % when CR reaches 1.
        if cr0 <= 1.0:
            return OPEN_RTOL_AT_CR1
        f = np.clip((cr0 - cr) / (cr0 - 1.0), 0.0, 1.0)
        return OPEN_RTOL + f * (OPEN_RTOL_AT_CR1 - OPEN_RTOL)

    step = 0
    gamma = 0.0
    current = packing
    state = state0
    first_increment = None
    in_mechanism = False
    flow_load = None     # the shear load of the last mechanism; None before the first one
    elastic_run = 0
    cr = cr0
    tol = 1e-12

    def back_at_flow_load(state):
        return mechanism_at_flow_load and flow_load is not None and shear_load(state) >= flow_load

    while gamma < shear_strain - tol:
        step += 1
        keep = _closed_keys(state)
        if not in_mechanism and flow_load is not None and elastic_run >= ELASTIC_RUN_AFTER_MECHANISM:
            # No mechanism again after this many elastic increments on a re-formed lattice: the
            # framework is formed anyway (what every step did before, bench/RESULTS.md).
            in_mechanism, elastic_run = True, 0
        if not in_mechanism:
            d_gamma = min(elastic_increment, shear_strain - gamma)
            gamma += d_gamma
            elastic_run += 1
            if flow_load is None and elastic_run > max_elastic_increments:
                raise ShearStepError(
                    f"simple shear, step {step} (shear strain {gamma:.6g}): no mechanism after "
                    f"{max_elastic_increments} elastic increments of {elastic_increment:g}; raise "
                    "max_elastic_increments or check the packing", step, gamma)
            load_before = shear_load(state)
            before = state
            try:
                # Before the first mechanism no framework has moved the disks: "total" solves the
                # whole distortion on them (ELASTIC_PHASES).
                state, dropped, current = solve(current, d_gamma, keep, open_rtol_for(cr), step, gamma,
                                                afresh=elastic_phase == "total" and flow_load is None)
            except _RecoverableStepError:
                if flow_load is None:
                    raise
                # After a framework step (an elastic run on a re-formed lattice): the increment
                # leaves no held disk under the platen, so the state before it cannot carry an
                # additional load: a mechanism (3.2.2), as in the reload loop below. The
                # increment is dropped and the framework moves the state before it.
                gamma -= d_gamma
                step -= 1
                in_mechanism, elastic_run = True, 0
                flow_load = shear_load(state)
                continue
            # The load increment per elastic increment (3.3.2's test is on this).
            increment = (shear_load(state) - load_before) * elastic_increment / d_gamma
            if first_increment is None:
                first_increment = increment
            rises.append(largest_ratio_rise(before, state))
            remember(state)
            cr = constraint_ratio(state)
            in_mechanism = _is_mechanism(state, increment, first_increment) or back_at_flow_load(state)
            if in_mechanism:
                elastic_run = 0
                flow_load = shear_load(state)
            yield record(step, gamma, "elastic", in_mechanism, current, state, dropped)
            continue
        # The mechanism framework (3.2.2): move the disks, re-form the lattice at the new
        # positions and bring the carried bar forces to equilibrium there.
        d_gamma = min(mechanism_increment, shear_strain - gamma)
        framework = mechanism_framework(current, state)
        closed_before = _closed_count(state)
        for halving in range(FAILED_INCREMENT_HALVINGS + 1):
            last_try = halving == FAILED_INCREMENT_HALVINGS
            try:
                moved, fallback = _place(current, framework, d_gamma * height0, newton)
                fallbacks["wall_normal"] += fallback
            except NumericalError as exc:
                # The framework's step is linear: where its bars turn fast, a whole increment
                # pushes disks into each other. Half the increment, from the same positions.
                if last_try:
                    raise ShearStepError(
                        f"simple shear, step {step} (shear strain {gamma + d_gamma:.6g}, the increment halved "
                        f"{FAILED_INCREMENT_HALVINGS} times): {exc}", step, gamma + d_gamma) from exc
                d_gamma /= 2
                continue
            try:
                trial, dropped, placed = solve(moved, 0.0, keep, open_rtol_for(cr), step, gamma + d_gamma)
            except _RecoverableStepError:
                # The increment moved the disks under the platen out of every load path (the
                # dense test at 33-34 % on two of three paths, bench/RESULTS.md): as for disks
                # that cannot be placed, half the increment, from the same positions.
                if last_try:
                    raise
                d_gamma /= 2
                continue
            # The carried bar forces fit the geometry they came from. Where an increment moves
            # the disks too far for them (1.6e-2 of a radius against an elastic contact
            # shortening of 4e-4, in a state saved from the dense test at 19.7 %), the
            # re-formed lattice pulls apart in a tension cascade: a fifth of its contacts open
            # at once. A quarter of that increment kept them; so such an increment is halved,
            # from the same positions, up to INCREMENT_HALVINGS times (then taken as it is).
            if halving >= INCREMENT_HALVINGS or not _contacts_collapsed(closed_before, trial):
                break
            d_gamma /= 2
        gamma += d_gamma
        state, current = trial, placed
        remember(state)
        cr = constraint_ratio(state)
        mechanism = _sliding_rule(state)
        loaded = 0
        while not mechanism and loaded < elastic_per_step:
            # Not a mechanism on the new geometry: elastic increments (the incremental load of
            # 3.2.2) until it is one again, at most elastic_per_step of them in this step.
            load_before = shear_load(state)
            loaded += 1
            try:
                trial, trial_dropped, trial_current = solve(current, elastic_increment, _closed_keys(state),
                                                            open_rtol_for(cr), step, gamma + elastic_increment)
            except _RecoverableStepError:
                # The increment leaves no held disk under the platen: the state cannot carry
                # it, a mechanism, as a collapse below is.
                mechanism = True
                break
            if _contacts_collapsed(_closed_count(state), trial):
                # The packing cannot take this load increment: it comes apart (the dense test at
                # 6.8 %: 134 -> 23 closed contacts, CR 0.81 -> 0.17, the whole load on one
                # contact, 19 disks floating, after a framework increment that kept them all).
                # A state that cannot carry an additional load is a mechanism (3.2.2); the
                # increment is dropped and the framework moves the state before it.
                mechanism = True
                break
            gamma += elastic_increment
            rises.append(largest_ratio_rise(state, trial))
            state, dropped, current = trial, trial_dropped, trial_current
            remember(state)
            cr = constraint_ratio(state)
            mechanism = (_is_mechanism(state, shear_load(state) - load_before, first_increment)
                         or back_at_flow_load(state))
        if mechanism:
            flow_load = shear_load(state)
        # Fig. 3.13: the framework moves a mechanism only. A state that is still none after
        # these increments goes on with elastic increments (next steps) until it is one again;
        # a framework formed on it is rigid, and forcing it through the increment pulled the
        # dense packing apart (CR 0.96 -> 0.23, 69 -> 1,819 N at 3.4 %, bench/RESULTS.md).
        if not mechanism:
            in_mechanism = False
            elastic_run = 0
        yield record(step, gamma, "mechanism", mechanism, current, state, dropped, framework)


def _contact_ratios(state, loaded_rtol):
    """Shear stress ratio |S| / N (3.14), capped at mu, of each contact of ``state`` with a
    normal force above ``loaded_rtol`` of the largest, keyed by disk ids (a wall by its code)."""
    keys, ratio, normal, largest = _ratio_table(state)
    if not largest > 0:
        return {}
    loaded = normal > loaded_rtol * largest
    return dict(zip(keys[loaded].tolist(), ratio[loaded].tolist()))


def _ratio_table(state):
    """Every compressed contact of ``state``: its key (disk ids, or disk id and wall code), its
    ratio |S| / N up to mu and its normal force, with the largest normal force.

    On arrays: the same numbers, element by element, as a loop over the contacts in Python
    floats (IEEE division, abs and min are the same operations), at a seventh of its cost.
    """
    contacts = state.lattice.contacts
    ids = state.packing.disk_id
    normal, shear = state.normal_N[:, 0], state.shear_N[:, 0]
    mu = state.material.friction_coefficient
    largest = float(np.nanmax(normal, initial=0.0))
    pressed = np.flatnonzero(normal > 0) if largest > 0 else np.zeros(0, dtype=np.int64)
    a = ids[contacts.disk[pressed]].astype(np.int64)
    b = contacts.other[pressed].astype(np.int64)
    pair = b >= 0
    other = np.where(pair, ids[np.maximum(b, 0)], b).astype(np.int64)
    keys = np.empty(len(pressed), dtype=object)
    keys[:] = list(zip(np.where(pair, np.minimum(a, other), a).tolist(),
                       np.where(pair, np.maximum(a, other), b).tolist()))
    ratio = np.minimum(mu, np.abs(shear[pressed]) / normal[pressed])
    return keys, ratio, normal[pressed], largest


def largest_ratio_rise(before, after):
    """The largest rise of a contact's shear stress ratio |S| / N from state ``before`` to state
    ``after`` (0 if none rose).

    Over the contacts of ``before`` loaded above OPEN_RTOL_AT_CR1 (2 %) of its largest normal
    force, whose ratios are not lost in the noise of a vanishing normal force. A contact that
    lets go by ``after`` (no compression left) has, in effect, reached mu: it holds no shear.
    Ratios are taken up to mu (below the critical normal force a contact is exempt from
    friction, 3.3.2). 3.2.1 chose the seed's elastic increment "to keep the increase in the
    value of the shear stress ratios below 20% of the coefficient of friction" (SEED_RATIO_RISE).
    """
    mu = after.material.friction_coefficient
    old, new = _contact_ratios(before, OPEN_RTOL_AT_CR1), _contact_ratios(after, 0.0)
    rises = [new.get(key, mu) - ratio for key, ratio in old.items()]
    return max(0.0, max(rises, default=0.0))


def _closed_count(state):
    """Contacts of ``state`` that are not debonded."""
    return int(np.sum(contact_states(state) != "debonded"))


def _contacts_collapsed(closed_before, state):
    """Whether ``state`` has more than COLLAPSE_FRACTION fewer closed contacts than ``closed_before``."""
    return _closed_count(state) < (1 - COLLAPSE_FRACTION) * closed_before


def shear_load(state):
    """Shear force the bottom wall resists (the 'applied load' of simple shear, 3.3.2), N."""
    contacts = state.lattice.contacts
    bottom = contacts.other == WALL_CODES["bottom"]
    # Force on the disk along +x is shear_N at the bottom (t = (1, 0) for n = (0, -1)).
    return float(-np.sum(state.shear_N[bottom, 0]))


def _closed_keys(state):
    """The contacts of ``state`` that are closed, by disk id (for :func:`find_contacts` ``keep``)."""
    contacts = state.lattice.contacts
    ids = state.packing.disk_id
    closed = contact_states(state) != "debonded"
    keys = set()
    for a, b in zip(contacts.disk[closed], contacts.other[closed]):
        if b >= 0:
            keys.add((min(int(ids[a]), int(ids[b])), max(int(ids[a]), int(ids[b]))))
        else:
            keys.add((int(ids[a]), int(b)))
    return keys


def _free_contacts(state):
    """Per contact: closed (not debonded), and free to slide (at mu, or a frictionless wall)."""
    contacts = state.lattice.contacts
    states = contact_states(state)
    closed = states != "debonded"
    side = np.isin(contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))
    normal, shear = state.normal_N[:, 0], state.shear_N[:, 0]
    mu = state.material.friction_coefficient
    at_mu = np.abs(shear) >= mu * (1 - AT_MU_RTOL) * normal
    return closed, closed & (at_mu | (states == "sliding") | side)


def _sliding_rule(state):
    """3.2.2 (2): (n - 2) of the n contacts of every disk at mu, while CR < 1.2.

    "At mu" is within AT_MU_RTOL here, in the per-disk count and in CR alike.
    """
    contacts = state.lattice.contacts
    closed, free = _free_contacts(state)
    c = int(closed.sum())
    if c == 0 or c * (2.0 - free.sum() / c) / (3.0 * len(state.packing)) >= MECHANISM_CR:
        return False
    n_disks = len(state.packing)
    pair = contacts.other >= 0
    n = np.bincount(contacts.disk[closed], minlength=n_disks) + np.bincount(
        contacts.other[closed & pair], minlength=n_disks)
    s = np.bincount(contacts.disk[free], minlength=n_disks) + np.bincount(
        contacts.other[free & pair], minlength=n_disks)
    return bool(np.all(s >= n - 2))


def _is_mechanism(state, increment, first_increment):
    """3.2.2: the load increment rule (1) with the 0.5 % threshold of 3.3.2, or the sliding rule (2)."""
    if first_increment is not None and first_increment > 0 and increment < LOAD_INCREMENT_RATIO * first_increment:
        return True
    return _sliding_rule(state)


def mechanism_framework(packing, state):
    """The framework of 3.2.2 for the packing at ``state``: bars between centroids.

    Returns a dict of arrays: ``a, b`` (packing rows; ``b`` < 0 is a wall code), ``normal``
    (unit, from ``a`` towards ``b``), ``stiff`` (non-sliding), and the same for weak
    stick-and-slip links between disks within STICK_SLIP_RTOL that the lattice has split.
    """
    contacts = state.lattice.contacts
    closed, free = _free_contacts(state)
    rows_of = {int(i): k for k, i in enumerate(packing.disk_id)}
    ids = state.packing.disk_id
    a = np.array([rows_of[int(ids[i])] for i in contacts.disk], dtype=np.int64)
    b = np.array([rows_of[int(ids[j])] if j >= 0 else int(j) for j in contacts.other], dtype=np.int64)
    side = np.isin(contacts.other, (WALL_CODES["left"], WALL_CODES["right"]))
    # Frictionless side walls are rollers: stiff along the wall normal (3.2.2).
    stiff = (closed & ~free) | (closed & side)
    link = closed.copy()
    # Stick-and-slip (3.3.2): split contacts between disks still within 0.2 % are weak links.
    centres = np.column_stack([packing.x_m, packing.y_m])
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2 * packing.r_m.max() * (1 + STICK_SLIP_RTOL), output_type="ndarray")
    have = set(zip(np.minimum(a, b)[link & (b >= 0)].tolist(), np.maximum(a, b)[link & (b >= 0)].tolist()))
    extra = []
    for i, j in pairs.reshape(-1, 2):
        if (min(i, j), max(i, j)) in have:
            continue
        gap = np.hypot(*(centres[j] - centres[i])) - packing.r_m[i] - packing.r_m[j]
        if gap <= STICK_SLIP_RTOL * (packing.r_m[i] + packing.r_m[j]):
            extra.append((i, j))
    # The same at the walls: a disk within 0.2 % of its diameter of a wall it has split from.
    have_wall = set(zip(a[link & (b < 0)].tolist(), b[link & (b < 0)].tolist()))
    for code, _, _ in wall_lines(packing):
        gap = wall_clearance(packing, centres, code)[0] - packing.r_m
        for i in np.flatnonzero(gap <= STICK_SLIP_RTOL * 2 * packing.r_m):
            if (int(i), code) not in have_wall:
                extra.append((int(i), code))
    extra = np.array(extra, dtype=np.int64).reshape(-1, 2)
    a = np.concatenate([a[link], extra[:, 0]])
    b = np.concatenate([b[link], extra[:, 1]])
    stiff = np.concatenate([stiff[link], np.zeros(len(extra), dtype=bool)])
    normal = np.zeros((len(a), 2))
    pair = b >= 0
    stiff = stiff | (~pair & np.isin(b, (WALL_CODES["left"], WALL_CODES["right"])))
    d = centres[b[pair]] - centres[a[pair]]
    normal[pair] = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    wall_normal = {code: n for code, _, n in wall_lines(packing)}
    end = np.zeros((len(a), 2))
    end[pair] = centres[b[pair]]
    for k in np.flatnonzero(~pair):
        normal[k] = wall_normal[int(b[k])]
        end[k] = wall_clearance(packing, centres[a[k]][None], int(b[k]))[1][0]
    return {"a": a, "b": b, "normal": normal, "stiff": stiff, "start_xy": centres[a], "end_xy": end}


def _framework_increment(packing, framework, platen_dx):
    """Centroid displacements and platen rise for one framework increment (linear, 3.2.2).

    Unknowns: (u, v) of every centroid and the platen's vertical displacement. Each bar
    resists the change of the distance it spans, ``n . (u_b - u_a)``, with stiffness 1e8
    (non-sliding) or 1 (sliding, stick-and-slip). Walls: the bottom is fixed (hinges), the
    side walls turn about their bottom ends (the triangular displacement of Fig. 4.1, here
    ``platen_dx (y - bottom) / H``), the platen moves by ``platen_dx`` and is free vertically.
    """
    n = len(packing)
    a, b, normal, stiff = framework["a"], framework["b"], framework["normal"], framework["stiff"]
    left, right, bottom, top = packing.box
    height = top - bottom
    n_dof = 2 * n + 1
    m = len(a)
    pair, top_link = b >= 0, b == WALL_CODES["top"]
    wall_link = ~pair
    ai, bi = a.astype(np.int64), np.maximum(b, 0).astype(np.int64)
    nx, ny = normal[:, 0], normal[:, 1]
    # One row of g per bar, its entries in the order n . (u_b - u_a) names them: a pair's
    # (u_a, v_a, u_b, v_b); a platen link's platen unknown first, then its disk's (u, v);
    # another wall link's disk (u, v). The wall's motion at the disk moves to the right side.
    cols = np.zeros((m, 4), dtype=np.int64)
    vals = np.zeros((m, 4))
    used = np.zeros((m, 4), dtype=bool)
    cols[pair] = np.column_stack([2 * ai, 2 * ai + 1, 2 * bi, 2 * bi + 1])[pair]
    vals[pair] = np.column_stack([-nx, -ny, nx, ny])[pair]
    used[pair] = True
    disk_first = wall_link & ~top_link
    cols[disk_first, :2] = np.column_stack([2 * ai, 2 * ai + 1])[disk_first]
    vals[disk_first, :2] = np.column_stack([-nx, -ny])[disk_first]
    used[disk_first, :2] = True
    cols[top_link, :3] = np.column_stack([np.full(m, 2 * n), 2 * ai, 2 * ai + 1])[top_link]
    vals[top_link, :3] = np.column_stack([ny, -nx, -ny])[top_link]
    used[top_link, :3] = True
    g = sparse.csr_matrix((vals[used], (np.nonzero(used)[0], cols[used])), shape=(m, n_dof))
    # -n . wall for the wall's motion (w, 0): the bottom still, the platen by platen_dx, the
    # side walls by the triangular displacement at the disk's height.
    wall_x = np.where(b == WALL_CODES["bottom"], 0.0,
                      np.where(top_link, platen_dx, platen_dx * (packing.y_m[ai] - bottom) / height))
    target = np.where(pair, 0.0, -(nx * wall_x + ny * 0.0))
    # K = g^T diag(k) g from g^T's rows scaled by k: the same sums as the triple product
    # (each entry's terms in bar order; spsolve takes the canonical form either way), without
    # converting diag(k) every round. The tiny spring to where each centroid is (below) keeps
    # disks with no links (rattlers) in place.
    g_t = g.T.tocsr()
    spring = sparse.identity(n_dof, format="csc") * 1e-6
    stiff = stiff.copy()
    active = np.ones(len(a), dtype=bool)
    pressed = np.zeros(len(a), dtype=bool)
    rounds = 0
    for rounds in range(1, LOCK_RELEASES + 1):
        rigid = stiff | pressed
        k = np.where(active, np.where(rigid, STIFF_RATIO, 1.0), 0.0)
        scaled = g_t.copy()
        scaled.data = scaled.data * k[scaled.indices]
        stiffness = (scaled @ g).tocsc() + spring
        u = splinalg.spsolve(stiffness, g.T @ (k * target))
        if not np.all(np.isfinite(u)):
            raise NumericalError("the mechanism framework could not be solved (non-finite displacements)")
        # Contacts only push (an active set, a few rounds): a bar the motion lengthens is a
        # contact that opens, and drops out; a weak bar it shortens would let two disks into
        # each other, so it holds (becomes rigid) for this increment.
        extension = g @ u - target
        limit = LOCK_RTOL * abs(platen_dx)
        # (A bar once held stays held in this increment, so the rounds cannot cycle.)
        opening = active & ~pressed & (extension > limit)
        closing = ~(active & rigid) & (extension < -limit)
        if not opening.any() and not closing.any():
            break
        active = (active & ~opening) | closing
        pressed |= closing
    else:
        raise NumericalError(
            f"the mechanism framework did not settle which contacts open and which hold in "
            f"{LOCK_RELEASES} rounds")
    framework["opened"] = int((~active).sum())
    framework["pressed"] = int(pressed.sum())
    framework["rounds"] = rounds
    framework["stiff"] = stiff
    disp = u[: 2 * n].reshape(n, 2).copy()
    # A disk the framework leaves undetermined (its links open, held by the tiny spring
    # alone, or squeezed along a free direction) would move far more than the boundary does;
    # it follows the homogeneous simple shear of the increment instead.
    loose = np.hypot(disp[:, 0], disp[:, 1]) > UNDETERMINED_RATIO * abs(platen_dx)
    disp[loose] = np.column_stack([platen_dx * (packing.y_m[loose] - bottom) / height,
                                   np.zeros(int(loose.sum()))])
    framework["undetermined"] = int(loose.sum())
    return disp, float(u[2 * n])


def _disks_under_platen(packing, held):
    """Ids of the disks not in ``held`` whose tops are above the highest held disk's top."""
    top = float(np.max(held.y_m + held.r_m))
    out = ~np.isin(packing.disk_id, held.disk_id) & (packing.y_m + packing.r_m > top)
    return packing.disk_id[out].tolist()


class NewtonSwitch:
    """Whether the shear test still places the disks by Newton's method.

    Newton places every framework increment of the loose test (489 of 489 to 50 %), and the
    test takes 0.75-0.81 of its time with the sweeps. The dense packing's increments it cannot
    place in the first percents of shear, where the sweeps do. Where it was let try again
    later (it placed up to 785 increments a path), 2 of 5 dense paths (the load as given, and
    changed by 1e-12 to 5e-12 of itself) stopped short of 50 % (at 1.9 and 48.2 %; with the
    sweeps alone 7 of 7 reach it) and none ran faster (319-397 s against 279-460 s;
    bench/RESULTS.md, session 22). So after its first failure in a test the sweeps place
    every increment. ``tried``, ``placed``: counts.
    """

    def __init__(self):
        self.failed, self.tried, self.placed = False, 0, 0
        self._placed_asked = 0

    def ready(self):
        return not self.failed

    def record(self, placed):
        self.tried += 1
        self.placed += int(placed)
        self.failed = self.failed or not placed

    def placed_since_asked(self):
        """Placements by Newton since this was last asked (per step of the shear test)."""
        since, self._placed_asked = self.placed - self._placed_asked, self.placed
        return since


def _lower_platen(packing, top, newton=None):
    """The platen brought down to ``top``; disks above it pushed down with it and settled
    (:func:`_place`: the packing, and whether the placement took the fallback)."""
    y = np.minimum(packing.y_m, top - packing.r_m)
    lowered = packing.moved(packing.x_m, y, top=top)
    empty = {"a": np.zeros(0, dtype=np.int64), "b": np.zeros(0, dtype=np.int64),
             "normal": np.zeros((0, 2)), "stiff": np.zeros(0, dtype=bool)}
    return _place(lowered, empty, 0.0, newton)


def _place(packing, framework, platen_dx, newton=None):
    """:func:`_advance`, and where it cannot place the disks, again with them moved out of the
    turned side walls along the walls' normals (the dense test with its load changed by 1e-12
    of itself, from 22.5 %: bench/RESULTS.md, session 21). Returns the placed packing and
    whether it took that fallback; raises NumericalError when neither places the disks."""
    try:
        return _advance(packing, framework, platen_dx, newton=newton), False
    except NumericalError:
        return _advance(packing, framework, platen_dx, wall_normals=True), True


def _advance(packing, framework, platen_dx, *, sweeps=300, wall_normals=False, newton=None):
    """Move the disks by one framework increment and restore the contact geometry.

    The linear step changes the lengths of the stiff bars and opens small overlaps to
    second order. Newton's method (:func:`_newton_placement`) finds the nearest positions
    that leave no two disks overlapping and every disk inside the walls and under the
    platen, with the stiff bars at their lengths and the platen flat on the disks it holds
    (in the least-squares sense where these cannot all hold exactly); the side walls have
    turned by the increment's triangular displacement. Where Newton finds none, as after
    the dense packing's framework increments in its first percents of shear, and after that
    in the same test (:class:`NewtonSwitch`), sweeps of projection (:func:`_sweep_placement`)
    place the disks within the contact tolerance, as every placement did before session 22.
    With ``wall_normals`` the sweeps alone are used (the fallback of :func:`_place`).

    ``newton`` (a :class:`NewtonSwitch`, kept by the shear test) says whether to try Newton
    first and is told how each try went; without one, Newton is always tried first.
    """
    u, dv = _framework_increment(packing, framework, platen_dx)
    if not wall_normals and (newton is None or newton.ready()):
        placed = _newton_placement(packing, framework, platen_dx, u, dv)
        if newton is not None:
            newton.record(placed is not None)
        if placed is not None:
            return placed
    return _sweep_placement(packing, framework, platen_dx, u, dv, sweeps=sweeps, wall_normals=wall_normals)


def _framework_held(framework, n):
    """Per wall code, which of the ``n`` disks a stiff framework link holds at that wall."""
    a, b, stiff = framework["a"], framework["b"], framework["stiff"]
    held = {}
    for code in WALL_CODES.values():
        held[code] = np.zeros(n, dtype=bool)
        held[code][a[stiff & (b == code)]] = True
    return held


def _newton_placement(packing, framework, platen_dx, u, dv):
    """The positions nearest to the framework's linear step ``u`` (platen rise ``dv``) that
    satisfy the placement's hard constraints and keep its soft ones as well as they allow,
    by Newton's method; None where the hard constraints cannot be met.

    Unknowns: the centres, in mean radii, and the platen's height (free where the platen
    holds disks, and then nearly weightless: it follows them). Hard constraints: no two
    disks overlapping; no disk outside the turned side walls (clearance along the rollers,
    :func:`.contacts.wall_clearance`), the bottom or the platen; the disks a stiff link
    holds at a side wall or the bottom on it. Soft ones: the stiff bars at their lengths
    before the increment, and the disks the platen holds at its height (the rigid platen
    is flat). After the dense packing's framework increments, and the loose packing's from
    about 10 % shear, the soft ones cannot all be kept exactly (the stiff bars and the
    disks around them are not quite a mechanism); the sweeps let them go after half their
    sweeps (:func:`_sweep_placement`), here they are kept in the least-squares sense (the
    loose test's stiff bars end within 5e-9 to 5e-6 of a radius of their lengths, the
    dense test's within 2e-6, median, and 4e-4: bench/RESULTS.md, session 22).

    Each outer iteration linearises the constraints at the current positions and minimises
    ``|dz|^2 / 2 + sum(penalty v^2) / 2`` over the step ``dz``, ``v`` the violations
    (inequalities count only where violated): PLACE_PENALTY on the hard constraints,
    PLACE_SOFT_PENALTY on the soft ones. The positions are accepted, after at least one
    linearisation, once no hard constraint is violated by more than NEWTON_ACCEPT_RADII of a
    mean radius. None is returned (and the sweeps take over) when the hard constraints'
    linearisation has no solution, when a disk would end further than NEWTON_MOVE_RADII from
    the linear step, or when the iterations do not settle.
    """
    r_mean = float(packing.r_m.mean())
    n = len(packing)
    n_var = 2 * n + 1
    scale = 1.0 / r_mean
    before = np.column_stack([packing.x_m, packing.y_m]) * scale
    start = before + u * scale
    r = packing.r_m * scale
    left, right, bottom, top = (v * scale for v in packing.box)
    a, b, stiff = framework["a"], framework["b"], framework["stiff"]
    pair_stiff = stiff & (b >= 0)
    sa, sb = a[pair_stiff], b[pair_stiff]
    length0 = np.hypot(*(before[sb] - before[sa]).T)
    slope = packing.wall_slope + platen_dx / (packing.box[3] - packing.box[2])
    held = _framework_held(framework, n)
    at_top = held[WALL_CODES["top"]]
    level_free = bool(at_top.any())
    pa, pb = cKDTree(start).query_pairs(2 * r.max() + 2 * NEWTON_MOVE_RADII,
                                        output_type="ndarray").reshape(-1, 2).T
    r_pair = r[pa] + r[pb]
    n_top = int(at_top.sum())
    top_rows = np.flatnonzero(at_top)
    # Rows: pairs, left, right, bottom, platen (hard), then stiff bars and the platen's held
    # disks (soft, equalities).
    no = np.zeros(n, dtype=bool)
    equality = np.concatenate([np.zeros(len(pa), dtype=bool), held[WALL_CODES["left"]], held[WALL_CODES["right"]],
                               held[WALL_CODES["bottom"]], no, np.ones(len(sa) + n_top, dtype=bool)])
    n_hard = len(pa) + 4 * n
    penalty = np.full(n_hard + len(sa) + n_top, PLACE_SOFT_PENALTY)
    penalty[:n_hard] = PLACE_PENALTY
    # Each row's (up to) four unknowns; unused ones carry a zero coefficient. The platen's
    # height is the last unknown.
    idx = np.arange(n)
    level_col = np.full(n, 2 * n)
    cols = np.concatenate([np.column_stack([pa, pa + n, pb, pb + n]),
                           np.column_stack([idx, idx + n, idx, idx]), np.column_stack([idx, idx + n, idx, idx]),
                           np.column_stack([idx + n, idx, idx, idx]), np.column_stack([idx + n, level_col, idx, idx]),
                           np.column_stack([sa, sa + n, sb, sb + n]),
                           np.column_stack([top_rows + n, level_col[:n_top], top_rows, top_rows])])
    one, zero = np.ones(n), np.zeros(n)
    wall_vals = np.concatenate([np.column_stack([one, -slope * one, zero, zero]),
                                np.column_stack([-one, slope * one, zero, zero]),
                                np.column_stack([one, zero, zero, zero]),
                                np.column_stack([-one, one if level_free else zero, zero, zero])])
    top_vals = np.column_stack([-np.ones(n_top), np.ones(n_top), np.zeros(n_top), np.zeros(n_top)])
    weight = np.ones(n_var)
    # The platen's height costs (nearly) nothing to move: it follows the disks it holds.
    weight[2 * n] = 1e-6 if level_free else 1.0
    z = np.concatenate([start[:, 0], start[:, 1], [top + dv * scale]])
    dense_solve = n_var <= NEWTON_DENSE_UNKNOWNS
    worst_before = np.inf
    active = None
    for outer in range(NEWTON_OUTER + 1):
        x, y, level = z[:n], z[n:2 * n], z[2 * n]
        d_pair = np.stack([x[pb] - x[pa], y[pb] - y[pa]])
        dist = np.hypot(d_pair[0], d_pair[1])
        d_bar = np.stack([x[sb] - x[sa], y[sb] - y[sa]])
        length = np.hypot(d_bar[0], d_bar[1])
        lean = slope * (y - bottom)
        c = np.concatenate([dist - r_pair, x - left - lean - r, right + lean - x - r, y - bottom - r,
                            level - y - r, length - length0, level - y[at_top] - r[at_top]])
        hard = np.where(equality[:n_hard], np.abs(c[:n_hard]), np.maximum(-c[:n_hard], 0.0))
        worst = float(hard.max())
        if outer >= 1 and worst < NEWTON_ACCEPT_RADII:
            x, y = x / scale, y / scale
            new_top = z[2 * n] / scale if level_free else float(np.max(y + packing.r_m))
            return packing.moved(x, y, top=new_top, wall_slope=slope)
        if outer == NEWTON_OUTER or worst > NEWTON_CONVERGENCE * worst_before:
            return None
        worst_before = worst
        e_pair, e_bar = d_pair / dist, d_bar / length
        vals = np.concatenate([np.column_stack([-e_pair[0], -e_pair[1], e_pair[0], e_pair[1]]), wall_vals,
                               np.column_stack([-e_bar[0], -e_bar[1], e_bar[0], e_bar[1]]), top_vals])
        # Constraints far from active cannot become so within the moves allowed (at most
        # NEWTON_MOVE_RADII per disk): left out of this linearisation.
        near = equality | (c < 2 * NEWTON_MOVE_RADII)
        # The first linearisation finds the active set through the penalty's stages; later
        # ones start from the set the last one ended with, at the full penalty.
        solved = _penalty_newton(c[near], cols[near], vals[near], equality[near], penalty[near],
                                 near[:n_hard].sum(), weight, dense_solve,
                                 stages=None if active is None else NEWTON_CONTINUATION[-1:],
                                 active_start=None if active is None else active[near])
        if solved is None:
            return None
        step, active_near = solved
        active = np.zeros(len(c), dtype=bool)
        active[near] = active_near
        z = z + step
        if float(np.max(np.hypot(z[:n] - start[:, 0], z[n:2 * n] - start[:, 1]))) > NEWTON_MOVE_RADII:
            return None
    return None


def _penalty_newton(c, cols, vals, equality, penalty, n_hard, weight, dense_solve, stages=None, active_start=None):
    """Minimise ``dz W dz / 2 + sum(penalty v^2) / 2``, ``v`` the violations of the linear
    constraints ``c + J dz`` (= 0 for equalities, >= 0 otherwise; J's row ``i`` has
    ``vals[i]`` at ``cols[i]``; the first ``n_hard`` rows are the hard ones): a convex
    piecewise quadratic, by semismooth Newton steps (the active rows' quadratic minimised)
    with an exact line search (:func:`_exact_line_search`), the hard penalty raised through
    ``stages`` (fractions of it; default NEWTON_CONTINUATION). ``active_start``: the rows
    to take as active in the first step. Returns the step and the rows active at it, or None
    when the hard rows' violations cannot be made small (no solution) or a stage does not
    settle in NEWTON_INNER steps."""
    n_var = len(weight)
    m = len(c)
    # M = W + J_A^T diag(penalty) J_A from each row's 4 x 4 outer product, summed by bincount.
    pair_index = (cols[:, :, None] * n_var + cols[:, None, :]).reshape(m, 16)
    products = (vals[:, :, None] * vals[:, None, :]).reshape(m, 16)
    diagonal = np.arange(n_var) * (n_var + 1)
    if not dense_solve:
        matrix_rows, matrix_columns = np.divmod(pair_index.ravel(), n_var)

    def times(d):        # J d
        return np.einsum("ij,ij->i", vals, d[cols])

    def violations(linear):
        return np.where(equality, linear, np.minimum(linear, 0.0))

    dz = np.zeros(n_var)
    linear = c.copy()
    hard_row = np.arange(m) < n_hard
    stages = NEWTON_CONTINUATION if stages is None else stages
    # Continuation in the hard penalty: each stage starts from the last one's minimiser, whose
    # active set is nearly the next one's (with the full penalty at once, the Newton steps of
    # the loose test's placements past 10 % crossed so many kinks that the line search took
    # tiny steps for dozens of iterations: NEWTON_CONTINUATION).
    for stage, factor in enumerate(stages):
        penalty_now = np.where(hard_row, penalty * factor, penalty)
        last_stage = stage == len(stages) - 1
        for inner in range(NEWTON_INNER):
            active = equality | (linear < 0)
            if active_start is not None:
                # The active set the last linearisation ended with: nearly this one's.
                active, active_start = active_start | equality, None
            k = np.where(active, penalty_now, 0.0)
            gradient = weight * dz + np.bincount(cols.ravel(), (vals * (k * linear)[:, None]).ravel(),
                                                 minlength=n_var)
            weights = (products * k[:, None]).ravel()
            if dense_solve:
                matrix = np.bincount(pair_index.ravel(), weights, minlength=n_var * n_var)
                matrix[diagonal] += weight
                try:
                    factor_ = linalg.cho_factor(matrix.reshape(n_var, n_var), check_finite=False)
                except linalg.LinAlgError:
                    return None
                d = -linalg.cho_solve(factor_, gradient, check_finite=False)
            else:
                matrix = (sparse.csc_matrix((weights, (matrix_rows, matrix_columns)), shape=(n_var, n_var))
                          + sparse.diags(weight))
                d = -splinalg.spsolve(matrix.tocsc(), gradient)
            t = _exact_line_search(linear, times(d), equality, penalty_now, float(np.dot(weight * dz, d)),
                                   float(np.dot(weight * d, d)))
            dz = dz + t * d
            linear_new = c + times(dz)
            # Settled: the full step, whose active set holds after it (or a step too small to count).
            settled = ((t == 1.0 and np.array_equal(equality | (linear_new < 0), active))
                       or t * float(np.abs(d).max()) < 1e-14)
            linear = linear_new
            # The squared violations of the hard rows left by the step. Where their linearisation
            # has a solution, they fall to rounding within two steps (bench/RESULTS.md,
            # session 22); where it has none, they stay.
            if last_stage:
                hard = violations(linear)[:n_hard]
                if inner >= 1 and np.dot(hard, hard) > NEWTON_INFEASIBLE_RADII ** 2:
                    return None
            if settled:
                break
        else:
            return None
    return dz, equality | (linear < 0)


def _exact_line_search(linear, slope, equality, penalty, q0, q1):
    """The minimiser ``t`` of the convex piecewise quadratic
    ``phi(t) = q0 t + q1 t^2 / 2 + sum(penalty v(t)^2) / 2``, ``v`` the violations of the rows
    ``linear + t slope`` (equalities always, inequalities where negative), with 1 where
    the Newton step's own active set holds at 1. Its derivative is piecewise linear and
    increasing, with breaks where an inequality row crosses zero."""
    base_a = q0 + float(np.sum((penalty * slope * linear)[equality]))
    base_b = q1 + float(np.sum((penalty * slope * slope)[equality]))
    rows = ~equality & (slope != 0)
    lin, sl, pen = linear[rows], slope[rows], penalty[rows]
    # Active just after t = 0, and where each row changes.
    active0 = (lin < 0) | ((lin == 0) & (sl < 0))
    a = base_a + float(np.sum((pen * sl * lin)[active0]))
    b = base_b + float(np.sum((pen * sl * sl)[active0]))
    crossing = -lin / sl
    ahead = crossing > 0
    order = np.argsort(crossing[ahead])
    t_break = crossing[ahead][order]
    # A row with slope > 0 leaves the active set at its crossing; one with slope < 0 enters.
    sign = np.where(sl[ahead][order] > 0, -1.0, 1.0)
    da = sign * (pen * sl * lin)[ahead][order]
    db = sign * (pen * sl * sl)[ahead][order]
    # phi' on the interval before break k: a_k + b_k t; a_0, b_0 are a, b.
    a_k = a + np.concatenate([[0.0], np.cumsum(da)])
    b_k = b + np.concatenate([[0.0], np.cumsum(db)])
    ends = np.concatenate([t_break, [np.inf]])
    # The first interval whose end has phi' >= 0 holds the root.
    at_end = a_k[:-1] + b_k[:-1] * t_break
    k = int(np.argmax(np.concatenate([at_end >= 0, [True]])))
    t = -a_k[k] / b_k[k] if b_k[k] > 0 else ends[k]
    start = t_break[k - 1] if k > 0 else 0.0
    t = float(min(max(t, start), ends[k]))
    # Within rounding of the Newton step's own minimiser: that step.
    return 1.0 if abs(t - 1.0) <= 1e-6 else t


def _sweep_placement(packing, framework, platen_dx, u, dv, *, sweeps=300, wall_normals=False):
    """Sweeps of projection from the framework's linear step ``u`` (platen rise ``dv``):
    where :func:`_newton_placement` finds no positions that satisfy every constraint.

    Each sweep pushes overlapping disks apart, puts the stiff bars back to length and the
    disks inside the walls and under the platen (Jacobi steps, averaged per disk). After
    ``sweeps`` sweeps the stiff lengths are let go and only overlaps and walls are fixed;
    what is left after as many again must be under 3e-3 of a radius (the contact tolerance
    takes it).

    A disk is put back inside a turned side wall along the horizontal rollers, or with
    ``wall_normals`` along the wall's normal: the same change of its clearance, from the
    nearest point outside the wall. That is the placement's fallback (:func:`_place`):
    a disk squeezed into a bottom corner between the turned wall and a full row (the dense
    packing's rows of 12 span the box) is pushed up the wall by horizontal moves and its
    row's overlaps cannot close; along the normal it slides down the wall into the corner.
    """
    xy = np.column_stack([packing.x_m, packing.y_m]) + u
    r = packing.r_m
    left, right, bottom, top = packing.box
    a, b, stiff = framework["a"], framework["b"], framework["stiff"]
    pair_stiff = stiff & (b >= 0)
    sa, sb = a[pair_stiff], b[pair_stiff]
    before = np.column_stack([packing.x_m, packing.y_m])
    length0 = np.hypot(*(before[sb] - before[sa]).T)
    # The side walls turn about their bottom ends by the triangular displacement of the
    # increment (Fig. 4.1): their slope grows by platen_dx / H.
    slope = packing.wall_slope + platen_dx / (top - bottom)
    held_by = _framework_held(framework, len(r))
    n = len(r)
    at_top = held_by[WALL_CODES["top"]]
    level = top + dv
    # The projection moves disks by a small fraction of a radius: the pairs that can overlap
    # are found once.
    pa, pb = cKDTree(xy).query_pairs(2.1 * r.max(), output_type="ndarray").reshape(-1, 2).T
    r_pair = r[pa] + r[pb]
    r_mean = float(r.mean())
    sides = [(origin_x, sign, held_by[code]) for code, origin_x, sign in
             ((WALL_CODES["left"], left, -1.0), (WALL_CODES["right"], right, 1.0))]
    held_bottom = held_by[WALL_CODES["bottom"]]
    r_top = r[at_top]
    # The sweeps work on x and y stacked as the two rows of one array, with x and y its
    # views: each step of the pairs' and bars' arithmetic is one NumPy call for both
    # coordinates, element by element the same operations as on separate arrays (the calls,
    # not the arithmetic, are a sweep's cost at these sizes: bench/RESULTS.md, session 19).
    xy_rows = np.ascontiguousarray(xy.T)
    x, y = xy_rows[0], xy_rows[1]
    # Gathers from the flat view with both rows' indices at once (one call; indexing the
    # 2-D array by columns costs 4 x more).
    flat = xy_rows.ravel()
    pair_a, pair_b = np.concatenate([pa, pa + n]), np.concatenate([pb, pb + n])
    bar_a, bar_b = np.concatenate([sa, sa + n]), np.concatenate([sb, sb + n])
    on_bottom = bottom + r
    # Every sweep pushes along all near pairs and stiff bars at once, an overlap-free pair
    # with a zero push: adding zeros leaves each disk's sum as it was, term by term in the
    # same order (the pairs' ends, then the stiff bars'), so only the overlapping pairs count
    # in a disk's average. Masks and zeros in place of boolean selections: a fifth fewer
    # NumPy calls a sweep (bench/RESULTS.md, session 18), the same arithmetic.
    ends_with_bars = np.concatenate([pa, pb, sa, sb])
    ends_pairs = ends_with_bars[:2 * len(pa)]
    # One bincount for both coordinates: x's pushes in bins 0..n-1, y's in n..2n-1, each bin
    # adding its terms in the order the separate sums did.
    both_with_bars = np.concatenate([ends_with_bars, ends_with_bars + n])
    both_pairs = np.concatenate([ends_pairs, ends_pairs + n])
    bar_counts = np.ones(2 * len(sa))
    limit = PLACE_RTOL * r_mean
    count_for = [None, None, None]   # the overlapping pairs, whether with the bars, the counts
    for sweep in range(2 * sweeps):
        # A framework that is not quite a mechanism cannot keep every stiff bar at length: after
        # ``sweeps`` sweeps the stiff lengths are let go and only overlaps and walls are fixed.
        restore_lengths = sweep < sweeps
        # The largest correction of this sweep, by kind (the error message names them). Only
        # the break test and the last sweep's message read them, so once one kind is over the
        # limit the others are not measured in that sweep (they move nothing); the last sweep
        # measures them all.
        worst = {}
        skip_above = np.inf if sweep == 2 * sweeps - 1 else limit
        d = (flat[pair_b] - flat[pair_a]).reshape(2, -1)
        dist = np.hypot(d[0], d[1])
        overlap = r_pair - dist
        deep = overlap > 0
        # Each violated constraint pushes its two disks half-way each (Jacobi sweeps).
        half = np.where(deep, 0.5 * overlap, 0.0)
        push = half * d / dist
        deepest = float(overlap.max()) if len(overlap) else 0.0
        if deepest > 0:
            worst["overlap"] = deepest
        over = deepest >= skip_above
        pushes, counted = [-push, push], [deep, deep]
        if len(sa) and restore_lengths:
            d = (flat[bar_b] - flat[bar_a]).reshape(2, -1)
            dist = np.hypot(d[0], d[1])
            stretch = dist - length0
            half = 0.5 * stretch
            pull = half * d / dist
            pushes += [pull, -pull]
            counted.append(bar_counts)
            if not over:
                worst["stiff bar length"] = float(np.abs(stretch).max())
                over = worst["stiff bar length"] >= skip_above
            ends, both = ends_with_bars, both_with_bars
        else:
            ends, both = ends_pairs, both_pairs
        if len(ends):
            # Each disk's number of pushes changes only with the set of overlapping pairs (and
            # when the lengths are let go): from one sweep to the next it mostly does not.
            with_bars = ends is ends_with_bars
            if count_for[0] is None or count_for[1] != with_bars or not np.array_equal(count_for[0], deep):
                count_for[:] = [deep, with_bars, np.maximum(np.bincount(ends, np.concatenate(counted), minlength=n), 1)]
            count = count_for[2]
            # Plain averaged (Jacobi) steps: over-relaxing by 1.6 was faster on the dense
            # packing but bent the loose packing's rigid columns.
            sums = np.bincount(both, np.concatenate(pushes, axis=1).ravel(), minlength=2 * n)
            xy_rows += sums.reshape(2, n) / count
        # Walls: the turned side walls (along their horizontal rollers), the bottom and the
        # platen. A stiff link to a wall keeps its disk at the wall; any disk stays inside.
        side_worst = 0.0
        lean = slope * (y - bottom)     # the turned walls' offset at each disk (y is fixed here)
        for origin_x, sign, held in sides:
            # Along the horizontal rollers (contacts.wall_clearance): the clearance
            # sign (origin_x + lean - x) - r, with the sign's product written as the
            # subtraction it equals exactly (fl(a - b) = -fl(b - a)).
            wall_x = origin_x + lean
            inside = (x - wall_x if sign < 0 else wall_x - x) - r
            fix = np.where((inside < 0) | held, inside, 0.0)
            if wall_normals:
                # Along the wall's normal (1, -slope) (left; its mirror on the right), scaled
                # to change the horizontal clearance by the same amount.
                fix /= 1.0 + slope * slope
                if sign < 0:
                    x -= fix
                    y += slope * fix
                else:
                    x += fix
                    y -= slope * fix
            elif sign < 0:
                x -= fix
            else:
                x += fix
            if not over:
                side_worst = max(side_worst, float(np.abs(fix).max()))
        if not over:
            worst["side wall"] = side_worst
            over = side_worst >= skip_above
        low = (y < on_bottom) | held_bottom
        if not over:
            worst["bottom"] = float(np.abs(np.where(low, y - bottom - r, 0.0)).max())
            over = worst["bottom"] >= skip_above
        np.copyto(y, on_bottom, where=low)
        platen_worst = None
        if r_top.size and restore_lengths:
            # The rigid platen is flat: the disks it holds share one top height.
            tops = y[at_top] + r_top
            level = float(np.add.reduce(tops)) / len(r_top)   # np.mean's arithmetic
            if not over:
                platen_worst = float(np.abs(tops - level).max())
            y[at_top] = level - r_top
        # The loaded platen presses down any disk that would stick up through it.
        high = y + r > level
        if high.any():
            if not over:
                above = float((y[high] + r[high] - level).max())
                platen_worst = above if platen_worst is None else max(platen_worst, above)
            y[high] = level - r[high]
        if over:
            continue
        if platen_worst is not None:
            worst["platen"] = platen_worst
        moved = max(worst.values())
        if moved < limit:
            break
    xy = xy_rows.T
    if moved > 3e-3 * r_mean:
        # Below 3e-3 of a radius, what is left is inside the contact tolerance (0.2 % of the
        # sum of the radii, 4e-3 of a radius): the re-formed contacts take it, and the next
        # step starts afresh from the positions.
        worst.pop("stiff bar length", None)
        raise NumericalError(
            "the disks could not be placed consistently after a framework increment (left, in radii: "
            + ", ".join(f"{k} {v / r_mean:.2g}" for k, v in worst.items()) + "); use a smaller "
            "mechanism increment")
    # The platen stays where the disks it holds put it (no disk is above it).
    new_top = level if at_top.any() else float(np.max(xy[:, 1] + r))
    return packing.moved(xy[:, 0], xy[:, 1], top=new_top, wall_slope=slope)


#: Columns of the steps table (``steps.csv``), in order.
STEP_COLUMNS = (
    "step", "shear_strain", "phase", "mechanism", "constraint_ratio", "void_ratio", "volumetric_strain",
    "sxx_Pa", "syy_Pa", "txy_Pa", "s1_Pa", "s3_Pa", "psi_deg", "ratio_vertical", "ratio_horizontal",
    "sxx_core_Pa", "syy_core_Pa", "txy_core_Pa", "psi_deg_core", "ratio_vertical_core",
    "ratio_horizontal_core", "bottom_ratio", "bottom_ratio_middle", "max_contact_N", "shear_load_N",
    "disks_left_out", "rounding_floor_solves", "extended_precision_solves", "friction_unsettled_solves",
    "capped_area_updates",
    "wall_normal_placements", "newton_placements", "force_limit_refusals", "ratio_rise",
)


def steps_table(steps):
    """One row per step (:data:`STEP_COLUMNS`): the measures of 4.6 and 4.8 along the test."""
    rows = {c: [] for c in STEP_COLUMNS}
    for st in steps:
        values = dict(st.measures, step=st.step, shear_strain=st.shear_strain, phase=st.phase,
                      mechanism=int(st.mechanism), disks_left_out=len(st.floating))
        for c in STEP_COLUMNS:
            rows[c].append(values.get(c, np.nan))
    table = {c: np.asarray(v) for c, v in rows.items()}
    table["phase"] = np.asarray(rows["phase"], dtype=object)
    return table


def step_disk_table(step, initial):
    """``step, shear_strain, disk, x_m, y_m, r_m, ux_m, uy_m, in_lattice`` for one step.

    ``initial`` is the packing before shear; the displacements are measured from it (Fig. 4.19).
    """
    packing = step.packing
    n = len(packing)
    rows_of = {int(i): k for k, i in enumerate(initial.disk_id)}
    start = np.array([rows_of[int(i)] for i in packing.disk_id])
    return {"step": np.full(n, step.step), "shear_strain": np.full(n, step.shear_strain),
            "disk": packing.disk_id, "x_m": packing.x_m, "y_m": packing.y_m, "r_m": packing.r_m,
            "ux_m": packing.x_m - initial.x_m[start], "uy_m": packing.y_m - initial.y_m[start],
            "in_lattice": (~np.isin(packing.disk_id, step.floating)).astype(np.int64)}


def framework_table(framework):
    """``xa_m, ya_m, xb_m, yb_m, stiff`` of a mechanism framework's bars (walls: the foot point)."""
    return {"xa_m": framework["start_xy"][:, 0], "ya_m": framework["start_xy"][:, 1],
            "xb_m": framework["end_xy"][:, 0], "yb_m": framework["end_xy"][:, 1],
            "stiff": np.asarray(framework["stiff"]).astype(np.int64)}


def initial_shear_modulus(steps):
    """The initial shear modulus G0 = d tau_xy / d gamma over the first elastic increment, Pa.

    The shear stress is the whole assembly's Hill stress (eq. 4.7).
    """
    steps = list(steps)
    if len(steps) < 2:
        return float("nan")
    a, b = steps[0], steps[1]
    return float((b.measures["txy_Pa"] - a.measures["txy_Pa"]) / (b.shear_strain - a.shear_strain))
