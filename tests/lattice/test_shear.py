"""Simple shear (Part I 3.1.8, 3.2.2, 4.4-4.8): closed forms, equilibrium, bad input."""

import dataclasses
import itertools

import numpy as np
import pytest

from photolattice import InputError
from photolattice.lattice import (
    STEP_COLUMNS,
    WALL_CODES,
    DiskMaterial,
    ShearStepError,
    bar_shortenings,
    find_contacts,
    hill_stress,
    loose_packing,
    principal_stresses,
    simple_shear,
    solve_vertical_load,
    steps_table,
)
from photolattice.lattice import shear as shear_module
from photolattice.lattice.measures import stress_ratios

QUARTZ = DiskMaterial(5e10, 0.2, 0.5, 2.54e-3, "quartz")
LOAD = 268.0


@pytest.fixture(scope="module")
def loose_steps():
    # The elastic increments up to and past the first mechanism, and a few framework steps.
    return list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))


def test_step_zero_hill_stress_is_the_platen_pressure(loose_steps):
    # Closed form: the wall forces of the vertical load alone give sigma_yy = P / (W t) and no shear.
    p = loose_steps[0].packing
    m = loose_steps[0].measures
    assert m["syy_Pa"] == pytest.approx(LOAD / (p.width_m * QUARTZ.thickness_m), rel=1e-6)
    assert abs(m["txy_Pa"]) < 1e-9 * m["syy_Pa"]
    assert m["psi_deg"] == pytest.approx(0.0, abs=1e-6)


def test_every_step_is_in_equilibrium_with_the_vertical_load(loose_steps):
    for st in loose_steps:
        state = st.state
        c = state.lattice.contacts
        bottom = c.other == WALL_CODES["bottom"]
        assert state.normal_N[bottom, 0].sum() == pytest.approx(LOAD, rel=1e-6)
        # Each disk's contact forces add up to zero (force and torque about its centre).
        table = st.table
        ids = state.packing.disk_id
        for disk in ids[:: max(1, len(ids) // 12)]:
            rows = table["disk"] == disk
            assert abs(table["fx_N"][rows].sum()) < 1e-6 * LOAD
            assert abs(table["fy_N"][rows].sum()) < 1e-6 * LOAD


def test_shear_load_grows_then_a_mechanism_forms(loose_steps):
    loads = [st.measures["shear_load_N"] for st in loose_steps]
    assert loads[0] == pytest.approx(0.0, abs=1e-9)
    assert loads[1] > 0 and loads[2] > loads[1]
    assert any(st.mechanism for st in loose_steps)
    assert any(st.phase == "mechanism" for st in loose_steps)
    # Shear ratios never exceed mu at a bonded contact (3.1.7).
    for st in loose_steps:
        closed = st.table["state"] != "debonded"
        assert np.nanmax(st.table["shear_ratio"][closed]) <= 0.5 * (1 + 1e-3)


def test_steps_table_has_the_issue_columns(loose_steps):
    table = steps_table(loose_steps)
    required = ("step, shear_strain, mechanism, constraint_ratio, void_ratio, volumetric_strain, sxx_Pa, "
                "syy_Pa, txy_Pa, psi_deg, ratio_vertical, ratio_horizontal, ratio_vertical_core, "
                "ratio_horizontal_core, bottom_ratio, bottom_ratio_middle, max_contact_N").split(", ")
    assert set(required) <= set(STEP_COLUMNS)
    assert len(table["step"]) == len(loose_steps)
    assert set(np.unique(table["mechanism"])) <= {0, 1}
    assert np.all(np.diff(table["shear_strain"]) > 0)


def _column_framework(packing, keep):
    """Framework of a square packing whose columns hold and whose rows slide (Fig. 3.11b)."""
    c = find_contacts(packing, wall_gap_m=1e-7, keep=keep, keep_rtol=0.02)
    ids = packing.disk_id
    keep = {(min(ids[a], ids[b]), max(ids[a], ids[b])) if b >= 0 else (int(ids[a]), int(b))
            for a, b in zip(c.disk, c.other)}
    vertical = (c.other >= 0) & (np.abs(c.normal[:, 1]) > 0.7)
    return {"a": c.disk, "b": c.other, "normal": c.normal.copy(), "stiff": vertical | (c.other < 0)}, keep


def test_framework_tilts_the_columns_of_the_loose_packing_as_rigid_bodies():
    # Closed form: columns of n disks hinged at the base, turning with the side walls: height
    # 2r + (n - 1) d cos(theta), with tan(theta) = gamma H0 / H, so the volume falls with it.
    packing = loose_packing()
    h0, area0 = packing.height_m, packing.width_m * packing.height_m
    d, rows, step = 2 * packing.r_m[0], 8, 5e-3
    keep = None
    for _ in range(20):
        framework, keep = _column_framework(packing, keep)
        packing = shear_module._advance(packing, framework, step * h0)
    gamma = 20 * step
    theta = 0.0
    for _ in range(100):
        height = d + (rows - 1) * d * np.cos(theta)
        theta = np.arctan(gamma * h0 / height)
    measured = packing.width_m * packing.height_m / area0 - 1
    assert measured == pytest.approx(height / h0 - 1, rel=0.02)
    assert packing.wall_slope == pytest.approx(np.tan(theta), rel=0.02)


def test_hill_stress_of_a_uniform_boundary_traction_is_that_stress():
    # A square of side L under sxx (compression) on its sides and txy: forces at the side midpoints.
    side, t, sxx, syy, txy = 2.0, 0.5, 3.0, 5.0, 1.5
    volume = side * side * t
    f = side * t
    points = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=float)
    # Traction on a face with outward normal n: T = sigma n (tension positive), sigma = -[[sxx, -txy], ...].
    sigma = -np.array([[sxx, -txy], [-txy, syy]])
    forces = np.array([sigma @ n for n in points]) * f
    measured = hill_stress(points, forces, volume)
    assert measured == pytest.approx(sigma, rel=1e-12)
    ratios = stress_ratios(measured)
    assert ratios["sxx_Pa"] == pytest.approx(sxx) and ratios["syy_Pa"] == pytest.approx(syy)
    # Forward shear: the tension-positive off-diagonal term is positive, and so is txy.
    assert ratios["txy_Pa"] == pytest.approx(txy)


@pytest.mark.parametrize("sxx, syy, txy", [(1.0, 3.0, 0.0), (1.0, 3.0, 0.8), (2.0, 2.0, 1.0), (4.0, 1.0, -0.5)])
def test_principal_stresses_are_the_eigenvalues_and_psi_solves_eq_4_10(sxx, syy, txy):
    s1, s3, psi = principal_stresses(sxx, syy, txy)
    values = np.linalg.eigvalsh(np.array([[sxx, txy], [txy, syy]]))
    assert (s3, s1) == pytest.approx(tuple(values))
    if sxx != syy:
        assert np.tan(np.radians(2 * psi)) == pytest.approx(2 * txy / (syy - sxx))


@pytest.mark.parametrize("kwargs, message", [
    ({"shear_strain": -0.1}, "must be >= 0"),
    ({"shear_strain": 2.0}, "more than this model can take"),
    ({"shear_strain": 0.1, "elastic_increment": 1e-2, "mechanism_increment": 1e-3}, "0 < elastic < mechanism"),
    ({"shear_strain": 0.1, "mechanism_increment": 0.2}, "too coarse"),
    ({"shear_strain": 1e-6}, "smaller than one elastic increment"),
    ({"shear_strain": 0.1, "elastic_per_step": -1}, "whole number >= 0"),
    ({"shear_strain": 0.1, "elastic_per_step": 1.5}, "whole number >= 0"),
    ({"shear_strain": 0.1, "elastic_per_step": True}, "whole number >= 0"),
])
def test_bad_shear_input_is_refused_before_any_work(kwargs, message):
    strain = kwargs.pop("shear_strain")
    with pytest.raises(InputError, match=message):
        next(simple_shear(loose_packing(), QUARTZ, LOAD, strain, **kwargs))


def _framework_gains(steps, increment):
    """Strain each framework step gained, and how many elastic increments (1e-5) of it were
    not ``increment``; away from the end, where the last increment is what remains."""
    strains = np.array([st.shear_strain for st in steps])
    framework = np.array([st.phase == "mechanism" for st in steps])
    framework[0] = False
    rows = np.flatnonzero(framework & (strains < strains[-1] - 2e-3))
    gained = strains[rows] - strains[rows - 1]
    return gained, np.round((gained - increment) / 1e-5)


def test_the_framework_moves_mechanisms_only(loose_steps):
    # Fig. 3.13: a framework step whose state is not a mechanism is followed by elastic
    # increments (1e-5 each) until it is one again; a framework increment starts from one.
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.006, elastic_per_step=0))
    first = next(i for i, st in enumerate(steps) if st.phase == "mechanism")
    followed = 0
    for before, after in zip(steps[first - 1:], steps[first:]):
        if after.phase == "mechanism":
            assert before.mechanism
        if before.phase == "mechanism" and not before.mechanism:
            assert after.phase == "elastic" and after.shear_strain - before.shear_strain == pytest.approx(1e-5)
            followed += 1
    assert followed >= 1   # the case happens in this test


def test_after_many_elastic_increments_without_a_mechanism_the_framework_is_formed_anyway(monkeypatch):
    # The fallback: ELASTIC_RUN_AFTER_MECHANISM increments without a mechanism after the first
    # one (here 1).
    monkeypatch.setattr(shear_module, "ELASTIC_RUN_AFTER_MECHANISM", 1)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.006, elastic_per_step=0))
    first = next(i for i, st in enumerate(steps) if st.phase == "mechanism")
    pairs = list(zip(steps[first:], steps[first + 1:]))
    assert any(a.phase == "elastic" and not a.mechanism and b.phase == "mechanism" for a, b in pairs)


@pytest.mark.parametrize("per_step", [0, 1])
def test_elastic_increments_after_a_framework_increment_are_capped(per_step):
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.006, elastic_per_step=per_step))
    gained, extra = _framework_gains(steps, 1e-3)
    assert len(gained) >= 2
    assert np.allclose(gained, 1e-3 + extra * 1e-5, atol=1e-12)
    assert extra.min() >= 0 and extra.max() <= per_step


def test_a_step_that_fails_names_itself_and_keeps_the_steps_before(singular_after):
    singular_after(3)
    done = []
    with pytest.raises(ShearStepError, match=r"step 3 \(shear strain 3e-05\)") as info:
        for st in simple_shear(loose_packing(), QUARTZ, LOAD, 1e-3):
            done.append(st)
    assert [st.step for st in done] == [0, 1, 2]
    assert info.value.step == 3


def _advance_limited_to(monkeypatch, largest_dx_m=np.inf, *, fallback_places=False):
    """Make framework increments larger than ``largest_dx_m`` fail as overlaps do; count the
    tries (the first placements, not their fallbacks along the walls' normals, which fail too
    unless ``fallback_places``)."""
    from photolattice._shared.errors import NumericalError

    real = shear_module._advance
    tried = []

    def limited(packing, framework, platen_dx, **kwargs):
        fallback = kwargs.get("wall_normals", False)
        if not fallback:
            tried.append(platen_dx)
        if platen_dx > largest_dx_m and not (fallback and fallback_places):
            raise NumericalError("the disks could not be placed consistently (planted)")
        return real(packing, framework, platen_dx, **kwargs)

    monkeypatch.setattr(shear_module, "_advance", limited)
    return tried


def test_a_framework_increment_that_cannot_place_the_disks_is_halved(loose_steps, monkeypatch):
    # The same test as loose_steps (to 0.4 %), but only a quarter of the platen's 1e-3
    # increment can be placed: each framework step halves twice and goes on.
    height = loose_packing().height_m
    tried = _advance_limited_to(monkeypatch, 0.3e-3 * height)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    _assert_framework_steps_take(steps, loose_steps, 0.25e-3, at_least=5)
    assert np.allclose(np.array(tried[:3]) / height, [1e-3, 0.5e-3, 0.25e-3])


def _assert_framework_steps_take(steps, unhalved, increment, *, at_least):
    """Each framework step of ``steps`` gains ``increment`` plus its elastic increments (1e-5
    each), and the steps before the first are those of the ``unhalved`` test."""
    gained, extra = _framework_gains(steps, increment)
    assert len(gained) >= at_least
    assert np.allclose(gained, increment + extra * 1e-5, atol=1e-12) and np.all(extra >= 0)
    first = next(i for i, st in enumerate(steps) if st.phase == "mechanism")
    assert [st.shear_strain for st in steps[:first]] == [st.shear_strain for st in unhalved[:first]]


def _until_framework_steps(test, count):
    """The steps of a shear test (a generator) up to its ``count``-th framework step."""
    steps = []
    for st in test:
        steps.append(st)
        if sum(s.phase == "mechanism" for s in steps) == count:
            break
    return steps


def test_an_increment_that_fails_until_a_64th_of_it_is_taken_there(monkeypatch):
    # A framework increment that cannot be taken at all is halved up to
    # FAILED_INCREMENT_HALVINGS times before the test stops: planted, only 1/64 of 1e-3 places.
    height = loose_packing().height_m
    tried = _advance_limited_to(monkeypatch, 1.2e-3 / 64 * height)
    steps = _until_framework_steps(simple_shear(loose_packing(), QUARTZ, LOAD, 0.01), 3)
    strains = np.array([st.shear_strain for st in steps])
    framework = np.flatnonzero([st.phase == "mechanism" for st in steps])
    gained = strains[framework] - strains[framework - 1]
    extra = np.round((gained - 1e-3 / 64) / 1e-5)
    # Each gains a 64th of the increment plus its elastic increments (1e-5 each).
    assert np.allclose(gained, 1e-3 / 64 + extra * 1e-5, atol=1e-12) and np.all(extra >= 0)
    assert np.allclose(np.array(tried[:7]) / height, 1e-3 / 2.0 ** np.arange(7))


def test_an_increment_that_keeps_opening_contacts_is_taken_at_a_16th(monkeypatch):
    # The collapse rule halves at most INCREMENT_HALVINGS times, then takes the increment as
    # it is (planted: every framework increment "opens" the lattice).
    height = loose_packing().height_m
    tried = _advance_limited_to(monkeypatch)
    monkeypatch.setattr(shear_module, "_contacts_collapsed", lambda before, state: True)
    steps = _until_framework_steps(simple_shear(loose_packing(), QUARTZ, LOAD, 0.01, elastic_per_step=0), 1)
    assert steps[-1].shear_strain - steps[-2].shear_strain == pytest.approx(1e-3 / 16, abs=1e-12)
    assert np.allclose(np.array(tried) / height, 1e-3 / 2.0 ** np.arange(5))


def _place_overlapping_above(monkeypatch, largest_dx_m):
    """Make framework placements of increments larger than ``largest_dx_m`` come back with two
    interior disks 5 % of their radii into each other (as a scratch variant of the dense test
    placed two, bench/RESULTS.md, session 49); count the tries."""
    real = shear_module._place
    tried = []

    def overlapping(packing, framework, platen_dx, newton=None):
        placed, fallback = real(packing, framework, platen_dx, newton)
        if framework["a"].size:   # a framework increment, not the platen brought down
            tried.append(platen_dx)
        if platen_dx > largest_dx_m:
            ids = list(placed.disk_id)
            a, b = ids.index(53), ids.index(54)
            x = placed.x_m.copy()
            x[b] = x[a] + 0.95 * (placed.r_m[a] + placed.r_m[b])
            placed = placed.moved(x, placed.y_m)
        return placed, fallback

    monkeypatch.setattr(shear_module, "_place", overlapping)
    return tried


def test_a_placement_that_leaves_disks_overlapping_halves_the_increment(loose_steps, monkeypatch):
    # Planted: the whole 1e-3 increment comes back with disks 53 and 54 overlapping, half of it
    # places cleanly. Without the check the re-formed lattice refused the positions as input
    # ("fix the disks table") and the test stopped; now each framework step takes the half.
    height = loose_packing().height_m
    tried = _place_overlapping_above(monkeypatch, 0.6e-3 * height)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    assert steps[-1].shear_strain >= 0.004 - 1e-9
    _assert_framework_steps_take(steps, loose_steps, 0.5e-3, at_least=3)
    assert np.allclose(np.array(tried[:2]) / height, [1e-3, 0.5e-3])


def test_placements_that_always_overlap_stop_the_test_naming_the_overlap(monkeypatch):
    _place_overlapping_above(monkeypatch, 0.0)
    done = []
    with pytest.raises(ShearStepError) as info:
        for st in simple_shear(loose_packing(), QUARTZ, LOAD, 0.004):
            done.append(st)
    assert isinstance(info.value, shear_module.PlacementOverlapError)
    message = str(info.value)
    assert "as placed" in message and "disks 53 and 54 overlap" in message
    assert "fix the disks table" not in message
    assert info.value.step == done[-1].step + 1


def test_steps_count_no_fallback_placements_where_every_first_placement_succeeds(loose_steps):
    assert all(st.measures["wall_normal_placements"] == 0 for st in loose_steps)


def test_a_framework_increment_placed_only_along_the_walls_normals_is_counted_and_not_halved(monkeypatch):
    # Planted: no framework increment can be placed with the walls' horizontal moves; every one
    # can with the fallback. Each framework step keeps its whole 1e-3 and counts one fallback.
    _advance_limited_to(monkeypatch, 0.0, fallback_places=True)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    framework = [i for i, st in enumerate(steps) if st.phase == "mechanism"]
    assert len(framework) >= 3
    assert all(steps[i].measures["wall_normal_placements"] == 1 for i in framework)
    assert all(st.measures["wall_normal_placements"] == 0 for st in steps if st.phase != "mechanism")
    for i in framework[:-1]:
        assert steps[i].shear_strain - steps[i - 1].shear_strain >= 1e-3 - 1e-12
    assert steps_table(steps)["wall_normal_placements"].sum() == len(framework)


def _corner_jam():
    """A bottom row of 12 disks spanning the box (as the dense packing's rows do); the corner disk
    0.22 r up the left wall, which has turned to a slope of 0.2; each pair of the row 0.0029 r
    into the next; and a disk resting on the corner disk, as where the dense test stopped."""
    from photolattice.lattice.packings import Packing
    from scipy.optimize import brentq

    r, slope, lift = 1.27e-3, 0.2, 0.22
    first_x = slope * (1 + lift) * r + r                 # touching the turned wall at its height
    span = (24 + slope) * r - r - first_x                  # to the last disk, touching the right wall
    overlap = brentq(lambda o: np.sqrt((2 - o) ** 2 - lift ** 2) + 10 * (2 - o) - span / r, 0, 0.1)
    x = [first_x, first_x + np.sqrt((2 - overlap) ** 2 - lift ** 2) * r]
    x += [x[1] + k * (2 - overlap) * r for k in range(1, 11)]
    y = [(1 + lift) * r] + [r] * 11
    x, y = np.array(x + [x[0] + 0.3 * r]), np.array(y + [y[0] + 1.95 * r])
    return Packing(x, y, np.full(len(x), r), (0.0, 24 * r, 0.0, 8 * r), wall_slope=slope)


_EMPTY_FRAMEWORK = {"a": np.zeros(0, dtype=np.int64), "b": np.zeros(0, dtype=np.int64),
                    "normal": np.zeros((0, 2)), "stiff": np.zeros(0, dtype=bool)}


def _assert_placed(placed, tolerance_radii):
    """No two disks of ``placed`` (the corner jam's equal disks) overlap and none is outside a
    turned side wall by more than ``tolerance_radii``."""
    r, slope, width = placed.r_m[0], placed.wall_slope, placed.box[1]
    xy = np.column_stack([placed.x_m, placed.y_m])
    gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) - 2 * r + np.eye(len(xy)) * 10 * r
    assert gaps.min() > -tolerance_radii * r
    lean = slope * placed.y_m
    assert np.min(placed.x_m - lean - r) > -tolerance_radii * r
    assert np.min(width + lean - placed.x_m - r) > -tolerance_radii * r


def test_a_disk_squeezed_into_a_corner_by_a_turned_wall_slides_down_it_along_the_walls_normal():
    """Moved out of the turned wall horizontally, the corner disk of ``_corner_jam`` is pushed
    up the wall by the sweeps and its row's overlaps stay; along the wall's normal the sweeps
    slide it down into the corner."""
    from photolattice._shared.errors import NumericalError

    packing = _corner_jam()
    r = packing.r_m[0]
    with pytest.raises(NumericalError, match="could not be placed"):
        shear_module._advance(packing, _EMPTY_FRAMEWORK, 0.0)
    placed = shear_module._advance(packing, _EMPTY_FRAMEWORK, 0.0, wall_normals=True)
    assert placed.y_m[0] < packing.y_m[0] - 0.03 * r
    assert np.hypot(placed.x_m - packing.x_m, placed.y_m - packing.y_m).max() < 0.15 * r
    _assert_placed(placed, 3e-3)


def test_the_newton_placement_moves_no_disk_further_than_its_limit(monkeypatch):
    """The corner jam's nearest placement slides the corner disk down too, but moves another
    disk by 0.13 r: beyond NEWTON_MOVE_RADII, so Newton refuses it (and the sweeps above place
    it); with the limit raised it is the placement."""
    packing = _corner_jam()
    r = packing.r_m[0]
    u, dv = np.zeros((len(packing), 2)), 0.0
    assert shear_module._newton_placement(packing, _EMPTY_FRAMEWORK, 0.0, u, dv) is None
    monkeypatch.setattr(shear_module, "NEWTON_MOVE_RADII", 0.2)
    placed = shear_module._newton_placement(packing, _EMPTY_FRAMEWORK, 0.0, u, dv)
    assert placed is not None
    moved = np.hypot(placed.x_m - packing.x_m, placed.y_m - packing.y_m)
    assert 0.05 * r < moved.max() < 0.2 * r
    assert placed.y_m[0] < packing.y_m[0] - 0.03 * r
    _assert_placed(placed, 1e-6)


def _two_pressed_disks():
    """Two disks of radius 1.27 mm on the floor of a 12 r x 8 r box, one pressed 1e-3 r into the other."""
    from photolattice.lattice.packings import Packing

    r = 1.27e-3
    return Packing(np.array([5 * r, 7 * r - 1e-3 * r]), np.array([r, r]), np.full(2, r), (0.0, 12 * r, 0.0, 8 * r))


def test_the_newton_placement_is_the_nearest_one_to_first_order():
    """One disk pressed 1e-3 r into another on the floor, nothing else near: the nearest
    placement moves each by half the overlap along the line of centres, and no further."""
    packing = _two_pressed_disks()
    r = packing.r_m[0]
    placed = shear_module._newton_placement(packing, _EMPTY_FRAMEWORK, 0.0, np.zeros((2, 2)), 0.0)
    assert placed is not None
    assert placed.x_m[0] == pytest.approx(5 * r - 0.5e-3 * r, abs=1e-9 * r)
    assert placed.x_m[1] == pytest.approx(7 * r - 0.5e-3 * r, abs=1e-9 * r)
    assert np.allclose(placed.y_m, r, atol=1e-9 * r)


def test_the_newton_placement_refuses_what_has_no_solution():
    """Three disks in a row between upright walls 5.9 r apart, on the floor and under a platen
    at 2 r: they cannot fit, so there is no placement; the sweeps are left to place what they can."""
    from photolattice.lattice.packings import Packing

    r = 1.27e-3
    packing = Packing(np.array([r, 2.95 * r, 4.9 * r]), np.full(3, r), np.full(3, r), (0.0, 5.9 * r, 0.0, 2 * r))
    assert shear_module._newton_placement(packing, _EMPTY_FRAMEWORK, 0.0, np.zeros((3, 2)), 0.0) is None


def test_the_platen_lowered_onto_a_corner_jam_is_placed_by_the_fallback_and_says_so():
    packing = _corner_jam()
    placed, fallback = shear_module._lower_platen(packing, packing.box[3])
    assert fallback and placed.y_m[0] < packing.y_m[0]
    # Once placed, the first placement places it again: no fallback.
    assert shear_module._lower_platen(placed, placed.box[3])[1] is False


def test_a_framework_increment_that_opens_too_many_contacts_is_halved(monkeypatch):
    # Planted: increments above a quarter of the platen's 1e-3 "open" the lattice. Each
    # framework step is retried at half, then a quarter, and goes on from there.
    height = loose_packing().height_m
    tried = _advance_limited_to(monkeypatch)
    monkeypatch.setattr(shear_module, "_contacts_collapsed", lambda before, state: tried[-1] > 0.3e-3 * height)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    gained, extra = _framework_gains(steps, 0.25e-3)
    assert len(gained) >= 5
    assert np.allclose(gained, 0.25e-3 + extra * 1e-5, atol=1e-12) and np.all(extra >= 0)
    assert np.allclose(np.array(tried[:3]) / height, [1e-3, 0.5e-3, 0.25e-3])


def test_an_elastic_increment_that_pulls_the_packing_apart_is_dropped_and_the_state_is_a_mechanism(monkeypatch):
    # Planted: after each framework increment (whose own check passes) every elastic reload
    # increment "opens" the lattice. Each is dropped: the framework step ends on the state the
    # framework left, as a mechanism, having gained its 1e-3 and no elastic increment, and the
    # next step is a framework step again.
    tried = _advance_limited_to(monkeypatch)
    checks = {"since_advance": 0, "dropped": 0}
    real_advance = shear_module._advance

    def counting_advance(*args, **kwargs):
        checks["since_advance"] = 0
        return real_advance(*args, **kwargs)

    def collapsed(before, state):
        checks["since_advance"] += 1
        if checks["since_advance"] == 1:
            return False          # the framework increment's own check
        checks["dropped"] += 1
        return True               # any reload increment after it

    monkeypatch.setattr(shear_module, "_advance", counting_advance)
    monkeypatch.setattr(shear_module, "_contacts_collapsed", collapsed)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    framework = [i for i, st in enumerate(steps) if st.phase == "mechanism"]
    assert len(framework) >= 3 and checks["dropped"] > 0 and tried
    for i in framework:
        assert steps[i].mechanism
        gain = steps[i].shear_strain - steps[i - 1].shear_strain
        if i < len(steps) - 1:    # the last one ends at the requested strain
            assert gain == pytest.approx(1e-3, abs=1e-12)
        else:
            assert 0 < gain <= 1e-3 + 1e-12 and steps[i].shear_strain == pytest.approx(0.004)
    # Once the framework runs, it runs on: no elastic step follows a dropped increment.
    assert all(st.phase == "mechanism" for st in steps[framework[0]:])


def _top_row_left_out(held, dropped):
    """``remove_floating``'s answer with the top row of the held disks left out as well."""
    top_row = held.y_m + held.r_m > float(np.max(held.y_m + held.r_m)) - 0.5 * float(np.min(held.r_m))
    return held.subset(~top_row), dropped + held.disk_id[top_row].tolist()


def _platen_lost_after_advance(monkeypatch, lost):
    """Plant a lost platen: after each framework increment, the solves for which
    ``lost(increment_m, solve_index)`` holds (index -1: the framework increment's own solve,
    0 the next) see the top row of disks left out as floating, so no held disk reaches the platen."""
    real_advance, real_remove = shear_module._advance, shear_module.remove_floating
    seen = {"dx": None, "solves": -1, "planted": 0}

    def advance(packing, framework, platen_dx, **kwargs):
        seen["dx"], seen["solves"] = platen_dx, -1
        return real_advance(packing, framework, platen_dx, **kwargs)

    def remove(packing, **kwargs):
        held, dropped = real_remove(packing, **kwargs)
        if seen["dx"] is None or not lost(seen["dx"], seen["solves"]):
            return held, dropped
        seen["planted"] += 1
        return _top_row_left_out(held, dropped)

    real_solve = shear_module.solve_vertical_load

    def counting_solve(*args, **kwargs):
        # A step's solve asks remove_floating first: there, -1 is the framework increment's own.
        seen["solves"] += 1
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(shear_module, "_advance", advance)
    monkeypatch.setattr(shear_module, "remove_floating", remove)
    monkeypatch.setattr(shear_module, "solve_vertical_load", counting_solve)
    _every_solve_asks_remove_floating(monkeypatch)
    return seen


def _every_solve_asks_remove_floating(monkeypatch):
    """A solve of the positions and kept contacts of the last one reuses what that one found
    (simple_shear's ``solved``) without asking ``remove_floating``, where these tests plant
    their faults: kept-contact keys that compare unequal to any others make every solve ask."""
    real_keys = shear_module._closed_keys
    monkeypatch.setattr(shear_module, "_closed_keys", lambda state: _NeverEqual(real_keys(state)))


class _NeverEqual(set):
    """A set of contact keys equal to no other (not even to itself): defeats the reuse test."""

    def __eq__(self, other):
        return False

    __hash__ = None


def test_an_elastic_increment_that_loses_the_platen_is_dropped_and_the_state_is_a_mechanism(monkeypatch):
    # Planted: every solve after a framework increment's own (the reload increments, and the
    # elastic steps of a framework step that ended as no mechanism) loses the platen. Each such
    # increment is dropped: every framework step gains its 1e-3 and no elastic increment, and
    # the framework runs on, as with a planted collapse.
    seen = _platen_lost_after_advance(monkeypatch, lambda dx, solves: solves >= 0)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    framework = [i for i, st in enumerate(steps) if st.phase == "mechanism"]
    assert len(framework) >= 3 and seen["planted"] > 0
    for i in framework:
        assert steps[i].mechanism
        gain = steps[i].shear_strain - steps[i - 1].shear_strain
        if i < len(steps) - 1:
            assert gain == pytest.approx(1e-3, abs=1e-12)
    assert all(st.phase == "mechanism" for st in steps[framework[0]:])


def _planted_after_advance(monkeypatch, when, plant):
    """After each framework increment, the solves for which ``when(increment_m, solve_index)``
    holds (-1: the framework increment's own solve, 0 the next) return ``plant(real_solve,
    args, kwargs)`` instead of solving (``seen["planted"]`` counts them)."""
    real_advance, real_solve = shear_module._advance, shear_module.solve_vertical_load
    seen = {"dx": None, "solves": -1, "planted": 0}

    def advance(packing, framework, platen_dx, **kwargs):
        seen["dx"], seen["solves"] = platen_dx, -1
        return real_advance(packing, framework, platen_dx, **kwargs)

    def solve(*args, **kwargs):
        planted = seen["dx"] is not None and when(seen["dx"], seen["solves"])
        seen["solves"] += 1
        if not planted:
            return real_solve(*args, **kwargs)
        seen["planted"] += 1
        return plant(real_solve, args, kwargs)

    monkeypatch.setattr(shear_module, "_advance", advance)
    monkeypatch.setattr(shear_module, "solve_vertical_load", solve)
    return seen


def _friction_unsettled_after_advance(monkeypatch, unsettled):
    """Plant friction passes that do not settle (what the pass limit raises), after framework
    increments as :func:`_planted_after_advance` says."""
    from photolattice.lattice.model import FrictionUnsettledError

    def plant(real_solve, args, kwargs):
        raise FrictionUnsettledError("the friction redistribution (Part I 3.1.7) left contacts above mu "
                                     "after 5000 passes (planted)")

    return _planted_after_advance(monkeypatch, unsettled, plant)


def _self_stress_after_advance(monkeypatch, stressed, factor=1e3):
    """Plant a near-mechanism's self-stress (every contact force ``factor`` times larger), after
    framework increments as :func:`_planted_after_advance` says."""
    def plant(real_solve, args, kwargs):
        state = real_solve(*args, **kwargs)
        return dataclasses.replace(state, normal_N=state.normal_N * factor, shear_N=state.shear_N * factor)

    return _planted_after_advance(monkeypatch, stressed, plant)


@pytest.mark.parametrize("plant", ["platen lost", "friction unsettled"])
def test_a_framework_increment_whose_solve_fails_is_halved(monkeypatch, plant):
    # Planted: above a quarter of the platen's 1e-3, the framework increment's own solve
    # leaves no held disk under the platen, or cannot settle its friction passes. Each
    # framework step is retried at half, then a quarter, and goes on.
    height = loose_packing().height_m
    tried = _advance_limited_to(monkeypatch)
    planter = _platen_lost_after_advance if plant == "platen lost" else _friction_unsettled_after_advance
    seen = planter(monkeypatch, lambda dx, solves: solves < 0 and dx > 0.3e-3 * height)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    gained, extra = _framework_gains(steps, 0.25e-3)
    assert len(gained) >= 5 and seen["planted"] > 0
    assert np.allclose(gained, 0.25e-3 + extra * 1e-5, atol=1e-12) and np.all(extra >= 0)
    assert np.allclose(np.array(tried[:3]) / height, [1e-3, 0.5e-3, 0.25e-3])


def test_an_elastic_increment_whose_friction_does_not_settle_is_dropped_and_the_state_is_a_mechanism(
        monkeypatch):
    # Planted: no solve after a framework increment's own settles. Each such increment is
    # dropped, the state before it cannot carry more load: a mechanism, the framework runs on.
    seen = _friction_unsettled_after_advance(monkeypatch, lambda dx, solves: solves >= 0)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    framework = [i for i, st in enumerate(steps) if st.phase == "mechanism"]
    assert len(framework) >= 3 and seen["planted"] > 0
    for i in framework[:-1]:
        assert steps[i].mechanism
        assert steps[i].shear_strain - steps[i - 1].shear_strain == pytest.approx(1e-3, abs=1e-12)
    assert all(st.phase == "mechanism" for st in steps[framework[0]:])


def test_a_framework_increment_whose_forces_pass_the_limit_is_halved_and_counted(monkeypatch):
    # Planted: above a quarter of the platen's 1e-3, the framework increment's own solve
    # carries contact forces 1e3 times the real ones (over FORCE_LIMIT_LOADS platen loads).
    # Each framework step is retried at half, then a quarter, and goes on; each refusal counts.
    height = loose_packing().height_m
    seen = _self_stress_after_advance(monkeypatch, lambda dx, solves: solves < 0 and dx > 0.3e-3 * height)
    steps = list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.004))
    gained, extra = _framework_gains(steps, 0.25e-3)
    assert len(gained) >= 5 and seen["planted"] > 0
    assert np.allclose(gained, 0.25e-3 + extra * 1e-5, atol=1e-12) and np.all(extra >= 0)
    refusals = steps_table(steps)["force_limit_refusals"]
    assert refusals.sum() == seen["planted"] and refusals[0] == 0
    assert max(st.measures["max_contact_N"] for st in steps) < shear_module.FORCE_LIMIT_LOADS * LOAD


def test_forces_over_the_limit_before_any_mechanism_stop_the_test(monkeypatch):
    real_solve, calls = shear_module.solve_vertical_load, itertools.count()

    def solve(*args, **kwargs):
        state = real_solve(*args, **kwargs)
        if next(calls) >= 3:
            return dataclasses.replace(state, normal_N=state.normal_N * 1e3)
        return state

    monkeypatch.setattr(shear_module, "solve_vertical_load", solve)
    with pytest.raises(shear_module.ForcesUnboundedStepError,
                       match=r"step 3 \(shear strain 3e-05\).*times the platen load"):
        list(simple_shear(loose_packing(), QUARTZ, LOAD, 1e-3))


def test_friction_that_does_not_settle_before_any_mechanism_still_stops_the_test(monkeypatch):
    from photolattice.lattice.model import FrictionUnsettledError

    real_solve, calls = shear_module.solve_vertical_load, itertools.count()

    def solve(*args, **kwargs):
        if next(calls) >= 3:
            raise FrictionUnsettledError("left contacts above mu after 5000 passes (planted)")
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(shear_module, "solve_vertical_load", solve)
    with pytest.raises(shear_module.FrictionUnsettledStepError, match=r"step 3 \(shear strain 3e-05\).*above mu"):
        list(simple_shear(loose_packing(), QUARTZ, LOAD, 1e-3))


def test_a_lost_platen_before_any_mechanism_still_stops_the_test(monkeypatch):
    # Before the first mechanism there is no state to fall back on: the error names the step.
    real_remove = shear_module.remove_floating
    calls = itertools.count()

    def remove(packing, **kwargs):
        held, dropped = real_remove(packing, **kwargs)
        return (held, dropped) if next(calls) < 3 else _top_row_left_out(held, dropped)

    monkeypatch.setattr(shear_module, "remove_floating", remove)
    _every_solve_asks_remove_floating(monkeypatch)
    with pytest.raises(shear_module.PlatenLostError, match=r"step \d+ \(shear strain .*no disk held by a load path"):
        list(simple_shear(loose_packing(), QUARTZ, LOAD, 1e-3))


def test_the_collapse_test_counts_closed_contacts(loose_steps):
    state = loose_steps[-1].state
    closed = int(np.sum(shear_module.contact_states(state) != "debonded"))
    assert not shear_module._contacts_collapsed(closed, state)
    assert not shear_module._contacts_collapsed(int(closed / (1 - shear_module.COLLAPSE_FRACTION)) - 1, state)
    assert shear_module._contacts_collapsed(int(closed / (1 - shear_module.COLLAPSE_FRACTION)) + 2, state)


def test_a_framework_increment_that_stays_unplaceable_stops_the_test_naming_the_step(monkeypatch):
    _advance_limited_to(monkeypatch, 0.0)
    done = []
    with pytest.raises(ShearStepError, match=r"halved 6 times\): the disks could not be placed") as info:
        for st in simple_shear(loose_packing(), QUARTZ, LOAD, 0.004):
            done.append(st)
    assert info.value.step == len(done)
    assert done[-1].mechanism


def _leave_out(monkeypatch, ids):
    """Make remove_floating also leave out the disks ``ids`` (as a singular lattice would)."""
    real = shear_module.remove_floating

    def leaving(packing, **kwargs):
        held, gone = real(packing, **kwargs)
        out = np.isin(held.disk_id, ids)
        return held.subset(~out), gone + held.disk_id[out].tolist()

    monkeypatch.setattr(shear_module, "remove_floating", leaving)


def test_platen_does_not_come_down_through_disks_left_out(monkeypatch):
    # The whole top row left out: the held disks are a diameter below the platen, and the
    # test stops naming the step and the disks instead of pushing the row into the one below.
    packing = loose_packing(columns=4, rows=3)
    top_row = packing.disk_id[packing.y_m > packing.y_m.max() - 1e-9].tolist()
    _leave_out(monkeypatch, top_row)
    done = []
    with pytest.raises(ShearStepError, match=r"step 1 .*2 radii below it, under disks \[(\d+, ){3}\d+\]") as info:
        for st in simple_shear(packing, QUARTZ, LOAD / 3, 1e-4):
            done.append(st)
    assert [st.step for st in done] == [0]
    assert info.value.step == 1
    assert sorted(map(int, info.value.args[0].split("[")[1].split("]")[0].split(", "))) == sorted(top_row)


def test_contacts_from_pairs_rebuilds_the_geometric_contacts():
    from photolattice.lattice import WALL_CODES as codes
    from photolattice.lattice.contacts import WALL_NAMES, contacts_from_pairs

    packing = loose_packing(columns=4, rows=3)
    found = find_contacts(packing)
    ids = packing.disk_id
    pairs = [(ids[a], WALL_NAMES[b] if b < 0 else ids[b]) for a, b in zip(found.disk, found.other)]
    rebuilt = contacts_from_pairs(packing, pairs + pairs[:3])  # duplicates are listed once
    assert len(rebuilt) == len(found)
    order_a = np.lexsort((found.other, found.disk))
    order_b = np.lexsort((rebuilt.other, rebuilt.disk))
    assert np.array_equal(found.disk[order_a], rebuilt.disk[order_b])
    assert np.allclose(found.point[order_a], rebuilt.point[order_b])
    assert np.allclose(found.normal[order_a], rebuilt.normal[order_b])
    assert np.sum(rebuilt.other == codes["top"]) == 4


def test_solve_held_disks_leaves_out_a_disk_that_hangs_by_one_contact():
    from photolattice.lattice import Packing, solve_held_disks, solve_vertical_load

    base = loose_packing(columns=3, rows=3)
    # A small disk resting in the gap above the middle of the top row would float: instead
    # take the 3 x 3 array and cut the top-middle disk loose from its neighbours by shrinking it.
    r = base.r_m.copy()
    r[7] *= 0.9
    packing = Packing(base.x_m, base.y_m - np.where(np.arange(9) == 7, 0.1 * base.r_m[7], 0.0), r, base.box)
    state, dropped = solve_held_disks(packing, QUARTZ, 30.0)
    assert dropped == [7]
    assert len(state.packing) == 8
    with pytest.raises(InputError):
        solve_vertical_load(packing, QUARTZ, 30.0)


def _reloads(steps):
    """Elastic steps after the first mechanism at or above the last mechanism's shear load,
    as (step, mechanism) pairs."""
    first = next(i for i, st in enumerate(steps) if st.mechanism)
    flow = steps[first].measures["shear_load_N"]
    found = []
    for st in steps[first + 1:]:
        load = st.measures["shear_load_N"]
        if st.phase == "elastic" and load >= flow:
            found.append((st.step, st.mechanism))
        if st.mechanism:
            flow = load
    return found


def test_with_the_flow_load_rule_reloading_stops_at_the_last_mechanisms_load(monkeypatch):
    # mechanism_at_flow_load (the default): after the first mechanism, an elastic increment that
    # brings the shear load back to the last mechanism's load is a mechanism (no increase in stress).
    # Both rules of 3.2.2 are switched off after the first mechanism here, so that only the
    # flow-load rule can end a reloading.
    real, real_sliding = shear_module._is_mechanism, shear_module._sliding_rule
    seen = []

    def first_only(state, increment, first_increment):
        found = not seen and real(state, increment, first_increment)
        if found:
            seen.append(True)
        return found

    monkeypatch.setattr(shear_module, "_is_mechanism", first_only)
    monkeypatch.setattr(shear_module, "_sliding_rule", lambda state: not seen and real_sliding(state))
    with_rule = _reloads(list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.006, elastic_per_step=0)))
    assert with_rule and all(mechanism for _, mechanism in with_rule)
    seen.clear()
    without = _reloads(list(simple_shear(loose_packing(), QUARTZ, LOAD, 0.006, elastic_per_step=0,
                                         mechanism_at_flow_load=False)))
    assert any(not mechanism for _, mechanism in without)


def test_solves_of_the_same_positions_reuse_what_they_found_and_change_nothing(monkeypatch):
    # The elastic increments before the first mechanism solve the same positions again and
    # reuse the held disks, contacts and lattice tables found there; the path is the same to
    # the bit as with every solve finding them anew.
    def path():
        steps = list(simple_shear(loose_packing(columns=6, rows=4), QUARTZ, LOAD / 2, 2e-3))
        return [np.concatenate([st.state.bar_forces, st.packing.x_m, st.packing.y_m]) for st in steps]

    built = []
    real_tables = shear_module.LatticeTables

    def counting_tables(*args):
        built.append(1)
        return real_tables(*args)

    monkeypatch.setattr(shear_module, "LatticeTables", counting_tables)
    reused = path()
    reusing_builds = len(built)
    with monkeypatch.context() as m:
        _every_solve_asks_remove_floating(m)
        built.clear()
        anew = path()
        fresh_builds = len(built)
    assert reusing_builds < fresh_builds
    assert len(reused) == len(anew)
    for a, b in zip(reused, anew):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("seed", range(6))
def test_the_exact_line_search_finds_the_minimiser_of_the_piecewise_quadratic(seed):
    """Against a fine grid: phi(t) = q0 t + q1 t^2 / 2 + sum(p v(t)^2) / 2, v the violations of
    rows l + t s (equalities always; inequalities where negative)."""
    rng = np.random.default_rng(seed)
    m = 40
    linear, slope = rng.normal(size=m), rng.normal(size=m)
    equality = rng.random(m) < 0.2
    penalty = 10.0 ** rng.uniform(0, 3, m)
    q1 = rng.uniform(0.1, 2.0)
    # A descent direction at 0 (as a Newton step is): phi'(0) < 0.
    phi_prime0 = np.sum((penalty * slope * np.where(equality | (linear < 0), linear, 0.0)))
    q0 = -abs(phi_prime0) - 1.0 - phi_prime0

    def phi(t):
        v = linear + t * slope
        v = np.where(equality, v, np.minimum(v, 0.0))
        return q0 * t + 0.5 * q1 * t * t + 0.5 * np.dot(penalty * v, v)

    t = shear_module._exact_line_search(linear, slope, equality, penalty, q0, q1)
    grid = np.linspace(0.0, 20.0, 200001)
    values = np.array([phi(x) for x in grid])
    assert t > 0
    assert phi(t) <= values.min() + 1e-9 * max(1.0, abs(values.min()))
    assert t == pytest.approx(grid[np.argmin(values)], abs=2e-4)


def test_the_newton_switch_stays_on_until_the_first_failure_and_counts():
    switch = shear_module.NewtonSwitch()
    pattern = []
    for placed in (True, True, False, True):
        ready = switch.ready()
        pattern.append(ready)
        if ready:
            switch.record(placed)
    assert pattern == [True, True, True, False]
    assert (switch.tried, switch.placed, switch.failed) == (3, 2, True)


def test_after_newton_first_fails_the_sweeps_place_every_increment(monkeypatch):
    """Planted: Newton fails once; from then on _advance does not call it, and the sweeps place."""
    calls = {"newton": 0, "sweeps": 0}
    real_sweeps = shear_module._sweep_placement

    def failing_newton(*args):
        calls["newton"] += 1
        return None

    def counted_sweeps(*args, **kwargs):
        calls["sweeps"] += 1
        return real_sweeps(*args, **kwargs)

    monkeypatch.setattr(shear_module, "_newton_placement", failing_newton)
    monkeypatch.setattr(shear_module, "_sweep_placement", counted_sweeps)
    packing = _two_pressed_disks()
    r = packing.r_m[0]
    switch = shear_module.NewtonSwitch()
    for _ in range(3):
        placed = shear_module._advance(packing, _EMPTY_FRAMEWORK, 0.0, newton=switch)
        assert placed.x_m[1] - placed.x_m[0] > 2 * r - 3e-3 * r
    assert calls == {"newton": 1, "sweeps": 3}


def test_the_loose_tests_framework_increments_are_placed_by_newton_within_its_tolerance(loose_steps):
    framework = [st for st in loose_steps if st.phase == "mechanism"]
    assert framework and all(st.measures["newton_placements"] >= 1 for st in framework)
    assert all(st.measures["newton_placements"] == 0 for st in loose_steps if st.phase != "mechanism")
    assert steps_table(loose_steps)["newton_placements"].sum() == sum(st.measures["newton_placements"]
                                                                       for st in loose_steps)
    for st in framework:
        p = st.packing
        xy = np.column_stack([p.x_m, p.y_m])
        gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) - p.r_m[:, None] - p.r_m[None]
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() > -shear_module.NEWTON_ACCEPT_RADII * p.r_m.mean() * 1.0001
        lean = p.wall_slope * (p.y_m - p.box[2])
        assert np.min(p.x_m - p.box[0] - lean - p.r_m) > -1e-6 * p.r_m.mean()
        assert np.min(p.box[1] + lean - p.x_m - p.r_m) > -1e-6 * p.r_m.mean()


def test_the_steps_run_with_one_blas_thread_and_the_caller_between_them_with_its_own(two_blas_threads):
    # The path must not depend on the cores (photolattice._shared.blas): the dense test took
    # 793 steps to 50 % with OpenBLAS's two threads on a two-core machine and 1,021 with one.
    from photolattice._shared import blas

    inside, between = [], []
    for _ in simple_shear(loose_packing(), QUARTZ, LOAD, 3e-5,
                          progress=lambda *_: inside.append(set(blas.blas_thread_counts()))):
        between.append(set(blas.blas_thread_counts()))
    assert len(inside) == len(between) == 4     # step 0 and three elastic increments
    assert all(s == {1} for s in inside) and all(s == {2} for s in between)


def _ratio_state(disk, other, normal, shear, mu=0.5):
    """A stand-in for a solved state: contacts ``disk``-``other`` (row numbers; a wall by its
    code) with normal and shear forces on their first side."""
    from types import SimpleNamespace

    n = len(normal)
    return SimpleNamespace(
        lattice=SimpleNamespace(contacts=SimpleNamespace(disk=np.asarray(disk), other=np.asarray(other))),
        packing=SimpleNamespace(disk_id=np.arange(10, 20)),
        normal_N=np.column_stack([normal, np.full(n, np.nan)]),
        shear_N=np.column_stack([shear, np.full(n, np.nan)]),
        material=SimpleNamespace(friction_coefficient=mu))


def test_largest_ratio_rise_closed_forms():
    rise = shear_module.largest_ratio_rise
    disk, other = [0, 1, 2, 3], [1, 2, 3, WALL_CODES["bottom"]]
    before = _ratio_state(disk, other, [10.0, 10.0, 0.1, 10.0], [1.0, 4.0, 0.0, 0.0])
    # |S| / N: 0.1 -> 0.3 on the first contact, 0.4 -> 0.2 on the second; the third carries 1 %
    # of the largest force, so its jump to 0.5 is not counted; the wall contact stays at 0.
    after = _ratio_state(disk, other, [10.0, 10.0, 0.1, 10.0], [3.0, 2.0, 0.05, 0.0])
    assert rise(before, after) == pytest.approx(0.2, rel=1e-12)
    # Nothing rose: 0, not negative.
    relaxed = _ratio_state(disk, other, [10.0, 10.0, 0.1, 10.0], [0.5, 2.0, 0.0, 0.0])
    assert rise(before, relaxed) == 0.0
    # The first contact lets go (no compression left): it has in effect reached mu, 0.5 - 0.1.
    opened = _ratio_state(disk, other, [0.0, 10.0, 0.1, 10.0], [0.0, 4.0, 0.0, 0.0])
    assert rise(before, opened) == pytest.approx(0.4, rel=1e-12)
    # A ratio above mu (a contact below the critical force, exempt from friction) counts as mu.
    exempt = _ratio_state(disk, other, [10.0, 10.0, 0.1, 0.2], [1.0, 4.0, 0.0, 0.16])
    assert rise(before, exempt) == pytest.approx(0.5, rel=1e-12)
    # Contacts are matched by disk ids, not by their rows: the same pair listed the other way
    # round and in another order gives the same rise.
    swapped = _ratio_state([3, 2, 1, 0], [WALL_CODES["bottom"], 3, 2, 1], [10.0, 0.1, 10.0, 10.0],
                           [0.0, 0.05, 2.0, 3.0])
    assert rise(before, swapped) == pytest.approx(0.2, rel=1e-12)


def test_the_contact_ratios_are_a_loop_over_the_contacts(loose_steps):
    # _contact_ratios works on arrays (and keeps them on the state); it must give, key for key
    # and bit for bit, what the plain loop over the contacts in Python floats gives.
    def looped(state, loaded_rtol):
        contacts, ids = state.lattice.contacts, state.packing.disk_id
        normal, shear = state.normal_N[:, 0], state.shear_N[:, 0]
        mu = state.material.friction_coefficient
        largest = float(np.nanmax(normal, initial=0.0))
        ratios = {}
        for c in np.flatnonzero(normal > loaded_rtol * largest).tolist():
            a, b = int(ids[contacts.disk[c]]), int(contacts.other[c])
            key = (min(a, int(ids[b])), max(a, int(ids[b]))) if b >= 0 else (a, b)
            ratios[key] = min(mu, abs(float(shear[c])) / float(normal[c]))
        return ratios

    for step in loose_steps[:6] + loose_steps[-2:]:
        for rtol in (0.0, shear_module.OPEN_RTOL_AT_CR1):
            ours = shear_module._contact_ratios(step.state, rtol)
            assert ours == looped(step.state, rtol) and len(ours) > 0


def test_each_elastic_step_records_the_rise_of_its_shear_ratios(loose_steps):
    table = steps_table(loose_steps)
    assert "ratio_rise" in STEP_COLUMNS
    assert np.isnan(table["ratio_rise"][0])     # the vertical load: no increment
    first = loose_steps[1]
    assert first.phase == "elastic"
    assert first.measures["ratio_rise"] == shear_module.largest_ratio_rise(loose_steps[0].state, first.state)
    # The loose packing's first 1e-5 turns its column contacts by about 1.2 deg (bench/RESULTS.md,
    # session 20): a rise of about 0.022, a fifth of the 0.2 mu (0.1) the seed chose 1e-5 for (3.2.1).
    assert 0.01 < first.measures["ratio_rise"] < shear_module.SEED_RATIO_RISE * QUARTZ.friction_coefficient
    elastic = table["phase"] == "elastic"
    assert np.all(table["ratio_rise"][elastic] >= 0)


def _chord_shortenings(state, disk):
    """One disk's bars: their shortenings (m) in the truss and as chords of the elastic disk
    (:func:`bar_shortenings`), and whether each is strong (not AWBAR)."""
    bars, truss, elastic = bar_shortenings(state)
    mine = state.lattice.bar_disk[bars] == disk
    return truss[mine], elastic[mine], ~state.weak[bars[mine]]


def test_settled_areas_make_the_truss_shorten_as_the_elastic_disks_under_the_vertical_load():
    # Eq. 3.19's fixed point, A = F L / (E delta): each strong bar shortens by F L / (E A) = delta,
    # its elastic disk's chord under the disk's forces (the loose packing: no contact at mu, so
    # no bar carries an initial force from the friction redistribution).
    state = solve_vertical_load(loose_packing(), QUARTZ, LOAD)
    assert state.report["areas_converged"] and not np.any(state.initial_forces)
    bars, truss, elastic = bar_shortenings(state)
    strong = ~state.weak[bars]
    assert strong.sum() > 0.7 * len(bars)
    assert np.max(np.abs(truss[strong] - elastic[strong])) < 1e-4 * np.max(np.abs(elastic[strong]))
    # The weak bars are chords the elastic disk lengthens (the loose disks' tension chords,
    # 3.1.6), which eq. 3.19 cannot size: their length is the truss's geometry's.
    assert np.all(elastic[~strong] < 1e-3 * np.max(np.abs(elastic)))


@pytest.mark.parametrize("disk", [53, 65])
def test_solved_whole_an_elastic_increment_deforms_each_disk_as_the_elastic_disk(disk):
    # Eq. 3.19 sizes each bar so that it shortens as the elastic disk's chord does under the
    # forces the truss carries. Solved whole ("total"), every step's truss meets that under all
    # its forces, so the change of its strong bars' lengths over an increment is the elastic
    # disk's change under the change of its forces. Carried, the increment meets the truss at
    # the areas sized for the vertical load: the interior disks' bars change 9 x as much
    # (bench/seed_onset.py: an interior disk's truss is that much softer in pure shear).
    total = [s.state for s in simple_shear(loose_packing(), QUARTZ, LOAD, 1e-5, elastic_phase="total")]
    carried = [s.state for s in simple_shear(loose_packing(), QUARTZ, LOAD, 1e-5)]
    assert total[1].report["areas_converged"]
    truss0, elastic0, strong0 = _chord_shortenings(total[0], disk)
    truss1, elastic1, strong1 = _chord_shortenings(total[1], disk)
    both = strong0 & strong1
    assert both.sum() >= 5        # the four rim chords and the column's diameter
    change = (elastic1 - elastic0)[both]
    assert np.linalg.norm(change) > 1e-3 * np.linalg.norm(elastic1[both])     # the shear changed them
    assert np.linalg.norm((truss1 - truss0)[both] - change) < 0.02 * np.linalg.norm(change)
    # Carried, state.u of the increment is the change itself (from the carried bar forces).
    carried_truss, carried_elastic1, strong = _chord_shortenings(carried[1], disk)
    carried_change = (carried_elastic1 - _chord_shortenings(carried[0], disk)[1])[strong]
    assert np.linalg.norm(carried_truss[strong]) > 4 * np.linalg.norm(carried_change)


def test_solved_whole_the_loose_columns_slide_on_their_vertical_planes_within_the_seeds_strains():
    # Seed Fig. 4.9b: at 0.002 % the vertical-plane contact forces of the loose packing lean at
    # atan 0.5 = 26.6 deg (sliding). With the elastic disks' stiffness ("total") they lean at
    # 19 deg at 0.002 % and slide by 0.004 %; carried, 2.5 deg (bench/RESULTS.md, session 47).
    def obliquity(step):
        t = step.table
        disks = np.array([str(o).isdigit() for o in t["other"]])
        across = disks & (np.abs(t["fx_N"]) > np.abs(t["fy_N"]))
        return np.degrees(np.median(np.arctan2(np.abs(t["fy_N"][across]), np.abs(t["fx_N"][across]))))

    total = list(simple_shear(loose_packing(), QUARTZ, LOAD, 4e-5, elastic_phase="total"))
    carried = list(simple_shear(loose_packing(), QUARTZ, LOAD, 2e-5))
    assert 15.0 < obliquity(total[2]) < 26.6
    assert obliquity(total[4]) == pytest.approx(np.degrees(np.arctan(0.5)), abs=0.5)
    assert obliquity(carried[2]) < 5.0
    # Both are exact equilibria of the same load: the bottom wall carries the platen's.
    for step in total:
        bottom = step.state.lattice.contacts.other == WALL_CODES["bottom"]
        assert step.state.normal_N[bottom, 0].sum() == pytest.approx(LOAD, rel=1e-6)


def test_an_unknown_elastic_phase_is_refused_before_any_work():
    with pytest.raises(InputError, match="elastic_phase: must be one of carried, total"):
        next(simple_shear(loose_packing(), QUARTZ, LOAD, 0.1, elastic_phase="whole"))
