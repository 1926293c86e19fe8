"""The lattice type model under the vertical load: closed forms, balance, symmetry, seed figures."""

import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from photolattice import InputError
from photolattice._shared.tables import LATTICE_CONTACT_COLUMNS
from photolattice.elastic import diametral_expansion, diametral_shortening, hertz_half_width
from photolattice.lattice import (
    WALL_CODES,
    DiskMaterial,
    Packing,
    TrussSolver,
    constraint_ratio,
    contact_states,
    dense_packing,
    deposited_packing,
    lattice_contact_table,
    loose_packing,
    solve_vertical_load,
    wall_force_sums,
)
from photolattice.lattice import model as model_module
from photolattice.lattice import solver as solver_module
from photolattice.lattice.solver import TrussGeometry, matvec

E, NU, T, D = 50e9, 0.2, 2.54e-3, 2.54e-3
QUARTZ = DiskMaterial(E, NU, 0.5, T, "quartz")
LOAD = 268.0


@pytest.fixture(scope="module")
def loose():
    return solve_vertical_load(loose_packing(), QUARTZ, LOAD)


@pytest.fixture(scope="module")
def dense():
    return solve_vertical_load(dense_packing(), QUARTZ, LOAD)


@pytest.fixture(scope="module")
def deposited():
    # Sequential deposition: the platen rests on the highest disk, many disks hang on two contacts.
    return solve_vertical_load(deposited_packing(120, rng=3), QUARTZ, 50.0)


@pytest.fixture(scope="module")
def deposited_large():
    # 1,000 disks (4,476 unknowns): large enough that the tension passes take low-rank updates.
    state = solve_vertical_load(deposited_packing(1000, rng=0), QUARTZ, LOAD * np.sqrt(1000) / 12)
    assert state.report["low_rank_updates"] > 0
    return state


@pytest.fixture(scope="module")
def vacancies():
    # The dense packing with three disks taken out: no symmetry left to hide behind.
    packing = dense_packing()
    keep = np.ones(len(packing), dtype=bool)
    keep[[15, 40, 77]] = False
    return solve_vertical_load(packing.subset(keep), QUARTZ, LOAD)


def _one_disk(width):
    r = D / 2
    return Packing(np.array([width / 2]), np.array([r]), np.array([r]), (0.0, width, 0.0, D), "one disk")


def test_free_disk_between_floor_and_platen_shortens_as_the_hertz_closed_form():
    # Fig. 3.2: a disk under a diametral load, no lateral support (two bondless nodes).
    P = 40.0
    state = solve_vertical_load(_one_disk(3 * D), QUARTZ, P)
    walls = wall_force_sums(state)
    assert walls["bottom"] == pytest.approx(P, rel=1e-9)
    assert walls["top"] == pytest.approx(P, rel=1e-9)
    lat = state.lattice
    top = lat.contact_nodes[lat.contacts.other == -3, 0][0]
    shortening = -state.u[2 * top + 1]          # the bottom node is hinged
    a = hertz_half_width(P, T, (D / 2, np.inf), (E, E), (NU, NU))
    # The platen truss itself is 1e6 times stiffer: its own shortening is far below 1e-5.
    assert shortening == pytest.approx(diametral_shortening(P, D / 2, E, NU, T, a), rel=1e-5)


def test_laterally_restrained_disk_finds_the_elastic_lateral_reaction():
    # Part I Fig. 3.7: the lateral reaction R makes the horizontal diameter keep its length:
    # shortening under R (Hertz at the walls) = expansion under P.
    P = 100.0
    # The closed form is the fixed point of eq. 3.19. A change of 1e-6 between iterations
    # leaves the areas up to about 4e-6 of the largest from it (this iteration contracts
    # slowly), which moves R by 3e-5: iterate to 1e-8 to compare at 1e-5.
    state = solve_vertical_load(_one_disk(D), QUARTZ, P, area_rtol=1e-8)

    def mismatch(q):
        a = hertz_half_width(q, T, (D / 2, np.inf), (E, E), (NU, NU))
        return diametral_shortening(q, D / 2, E, NU, T, a) - diametral_expansion(P, E, NU, T)

    lateral = brentq(mismatch, 1e-3, P, xtol=1e-12)
    walls = wall_force_sums(state)
    assert walls["left"] == pytest.approx(lateral, rel=1e-5)
    assert walls["right"] == pytest.approx(lateral, rel=1e-5)
    assert state.report["areas_converged"]


@pytest.mark.parametrize("case", ["loose", "dense", "vacancies", "deposited", "deposited_large"])
def test_bottom_wall_carries_the_applied_load(case, request):
    state = request.getfixturevalue(case)
    assert wall_force_sums(state)["bottom"] == pytest.approx(state.vertical_load_N, rel=1e-6)


@pytest.mark.parametrize("case", ["loose", "dense", "vacancies", "deposited", "deposited_large"])
def test_every_disk_is_in_force_and_torque_balance(case, request):
    state = request.getfixturevalue(case)
    table = lattice_contact_table(state)
    p = state.packing
    index = {d: i for i, d in enumerate(p.disk_id)}
    rows = np.array([index[d] for d in table["disk"]])
    fx = np.bincount(rows, table["fx_N"], minlength=len(p))
    fy = np.bincount(rows, table["fy_N"], minlength=len(p))
    arm_x = table["x_m"] - p.x_m[rows]
    arm_y = table["y_m"] - p.y_m[rows]
    torque = np.bincount(rows, arm_x * table["fy_N"] - arm_y * table["fx_N"], minlength=len(p))
    load = state.vertical_load_N
    assert np.max(np.hypot(fx, fy)) < 1e-6 * load
    assert np.max(np.abs(torque)) < 1e-6 * load * p.r_m.max()


@pytest.mark.parametrize("case", ["loose", "dense", "vacancies", "deposited", "deposited_large"])
def test_newtons_third_law_at_every_disk_pair(case, request):
    state = request.getfixturevalue(case)
    pair = state.lattice.contacts.other >= 0
    load = state.vertical_load_N
    np.testing.assert_allclose(state.normal_N[pair, 1], state.normal_N[pair, 0], atol=1e-6 * load)
    # With t = (-n_y, n_x) on each side, the two sides' shear components are equal.
    np.testing.assert_allclose(state.shear_N[pair, 1], state.shear_N[pair, 0], atol=1e-6 * load)


@pytest.mark.parametrize("case", ["loose", "dense", "vacancies", "deposited", "deposited_large"])
def test_no_loaded_contact_exceeds_the_friction_limit_and_no_bar_pulls(case, request):
    state = request.getfixturevalue(case)
    normal, shear = state.normal_N[:, 0], state.shear_N[:, 0]
    loaded = contact_states(state) != "debonded"
    assert np.all(np.abs(shear[loaded]) <= 0.5 * normal[loaded] * (1 + 1e-4))
    disk_bar = state.lattice.bar_disk >= 0
    strong = disk_bar & ~state.weak
    assert np.min(state.bar_forces[strong]) >= -1e-9 * np.max(np.abs(state.bar_forces))


@pytest.mark.parametrize("case", ["loose", "dense"])
def test_symmetric_packings_give_mirror_symmetric_forces(case, request):
    state = request.getfixturevalue(case)
    c = state.lattice.contacts
    width = state.packing.box[1]
    mirror = np.column_stack([width - c.point[:, 0], c.point[:, 1]])
    key = {tuple(np.round(p / D, 6)): k for k, p in enumerate(c.point)}
    image = np.array([key[tuple(np.round(p / D, 6))] for p in mirror])
    scale = np.max(np.abs(state.normal_N[:, 0]))
    normal, shear = state.normal_N[:, 0], state.shear_N[:, 0]
    # Mirroring keeps N and flips the sign of S (t = (-n_y, n_x) turns the other way).
    assert np.max(np.abs(normal[image] - normal)) < 1e-6 * scale
    assert np.max(np.abs(shear[image] + shear)) < 1e-6 * scale


def test_loose_packing_maximum_force_is_within_5_percent_of_the_seed(loose):
    # Part I Fig. 4.9a: 22.386 N. The columns carry 268/12 = 22.33 N each.
    magnitude = np.hypot(loose.normal_N[:, 0], loose.shear_N[:, 0])
    assert magnitude.max() == pytest.approx(22.386, rel=0.05)


def test_dense_packing_maximum_force_is_within_5_percent_of_the_seed(dense):
    # Part I Fig. 4.14a: 24.038 N.
    magnitude = np.hypot(dense.normal_N[:, 0], dense.shear_N[:, 0])
    assert magnitude.max() == pytest.approx(24.038, rel=0.05)
    assert np.sum(contact_states(dense) == "sliding") > 0


def test_dense_packing_constraint_ratio_is_within_5_percent_of_the_seed(dense):
    # Part I 4.8.2: CR = 1.7 under the vertical load. We get 1.769 (+4.1 %), counting the
    # frictionless side-wall contacts as one constraint each (as sliding ones).
    assert constraint_ratio(dense) == pytest.approx(1.7, rel=0.05)


def test_constraint_ratio_counts_each_frictionless_wall_contact_as_one_constraint(dense):
    c = dense.lattice.contacts
    states = contact_states(dense)
    closed = states != "debonded"
    side = np.isin(c.other, (WALL_CODES["left"], WALL_CODES["right"]))
    sliding = (states == "sliding") | (closed & side)
    expected = (2 * closed.sum() - sliding.sum()) / (3 * len(dense.packing))
    assert constraint_ratio(dense) == pytest.approx(expected, rel=1e-12)
    assert side.sum() > 0


def test_contact_table_has_the_lattice_columns_and_one_row_per_disk_side(dense):
    table = lattice_contact_table(dense)
    assert tuple(table)[: len(LATTICE_CONTACT_COLUMNS)] == LATTICE_CONTACT_COLUMNS
    c = dense.lattice.contacts
    assert len(table["disk"]) == len(c) + int(np.sum(c.other >= 0))
    assert set(table["state"]) <= {"bonded", "sliding", "debonded"}
    assert set(table["other"]) >= {"top", "bottom", "left", "right"}
    assert np.all(table["step"] == 0) and np.all(table["shear_strain"] == 0)


def test_stiffness_is_the_sum_of_eq_3_7_element_matrices_and_positive_definite(loose):
    solver = TrussSolver(loose.lattice, loose.areas, E)
    length, direction = loose.lattice.bar_geometry()
    n = 2 * loose.lattice.n_nodes
    expected = np.zeros((n, n))
    for b in range(loose.lattice.n_bars):
        c, s = direction[b]
        k = loose.areas[b] * E / length[b] * np.array(
            [[c * c, c * s, -c * c, -c * s], [c * s, s * s, -c * s, -s * s],
             [-c * c, -c * s, c * c, c * s], [-c * s, -s * s, c * s, s * s]])
        i, j = loose.lattice.bar_nodes[b]
        dofs = [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
        expected[np.ix_(dofs, dofs)] += k
    np.testing.assert_allclose(solver.K.toarray(), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
    reduced = solver.K_red.toarray()
    np.testing.assert_allclose(reduced, reduced.T, rtol=0, atol=1e-12 * np.abs(reduced).max())
    np.linalg.cholesky(reduced)


@pytest.mark.parametrize("load", [0.0, -5.0, float("nan")])
def test_zero_negative_or_nan_load_is_refused(load):
    with pytest.raises(InputError, match="vertical_load_N"):
        solve_vertical_load(loose_packing(), QUARTZ, load)


def test_packing_that_does_not_reach_the_platen_is_refused():
    p = loose_packing()
    lower = Packing(p.x_m, p.y_m, p.r_m, (p.box[0], p.box[1], p.box[2], p.box[3] + 0.5 * D))
    with pytest.raises(InputError, match="no disk touches the top platen"):
        solve_vertical_load(lower, QUARTZ, LOAD)


@pytest.mark.parametrize("case, rtol", [("loose", 1e-5), ("dense", 1e-3)])
def test_mixing_areas_or_log_areas_settles_on_the_same_forces(case, rtol, request):
    # The mixing only accelerates eq. 3.19's fixed point. The dense packing's friction states
    # are not unique (another path ends with other bars weak): there the two agree to
    # 3.4e-4 of the largest force, with the same CR; the loose packing has no friction to do.
    state = request.getfixturevalue(case)
    packing = loose_packing() if case == "loose" else dense_packing()
    other = solve_vertical_load(packing, QUARTZ, LOAD, area_mixing="log-areas")
    scale = np.max(np.abs(state.normal_N[:, 0]))
    assert np.max(np.abs(other.normal_N[:, 0] - state.normal_N[:, 0])) < rtol * scale
    assert np.max(np.abs(other.shear_N[:, 0] - state.shear_N[:, 0])) < rtol * scale
    assert constraint_ratio(other) == constraint_ratio(state)


def test_unknown_area_mixing_is_refused():
    with pytest.raises(InputError, match="area_mixing"):
        solve_vertical_load(loose_packing(), QUARTZ, LOAD, area_mixing="lin")


def test_unsettled_area_iteration_warns_and_reports_it():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        state = solve_vertical_load(loose_packing(), QUARTZ, LOAD, max_area_iterations=3)
    messages = [str(w.message) for w in caught if "did not settle" in str(w.message)]
    assert len(messages) == 1
    report = state.report
    assert report["areas_converged"] is False
    # The criterion is the larger of its two parts, and the warning gives each as reported.
    assert report["area_iteration_change"] == max(report["largest_area_change"], report["contact_force_change"])
    assert report["area_iteration_change"] > 1e-6
    assert f"largest area changed by {report['largest_area_change']:.2g}" in messages[0]
    assert f"contact forces by up to {report['contact_force_change']:.2g} of the largest" in messages[0]


def test_eq_3_19_areas_stay_under_the_cap_where_the_chord_barely_shortens():
    # In this 60-disk packing eq. 3.19 asks more than MAX_AREA_RATIO d t of a few bars (chords
    # that the elastic disk barely shortens) on the way: the cap holds them there.
    packing = deposited_packing(60, rng=5)
    load = LOAD * np.sqrt(60) / 12
    state = solve_vertical_load(packing, QUARTZ, load)
    assert state.report["capped_area_updates"] >= 1
    assert state.report["areas_converged"]
    disk_bar = ~state.lattice.is_platen_bar
    cap = model_module.MAX_AREA_RATIO * 2 * packing.r_m[state.lattice.bar_disk[disk_bar]] * T
    assert np.all(state.areas[disk_bar] <= cap)
    # The platen, 1e6 x the largest disk bar, is bounded with it.
    assert np.max(state.areas[~disk_bar]) <= model_module.PLATEN_RATIO * np.max(cap)
    assert wall_force_sums(state)["bottom"] == pytest.approx(load, rel=1e-3)


def test_a_cap_no_bar_reaches_changes_nothing(monkeypatch):
    # The seed's packings converge with every bar under 0.15 d t: the cap is never met, and
    # the analysis is the same to the bit with it raised out of reach.
    capped = solve_vertical_load(dense_packing(), QUARTZ, LOAD)
    monkeypatch.setattr(model_module, "MAX_AREA_RATIO", np.inf)
    free = solve_vertical_load(dense_packing(), QUARTZ, LOAD)
    assert capped.report["capped_area_updates"] == 0
    assert np.array_equal(capped.bar_forces, free.bar_forces)
    assert np.array_equal(capped.areas, free.areas)


def test_friction_passes_at_their_limit_raise_or_keep_the_last_pass_within_the_fallback():
    """The dense packing's friction passes cut off after two: by default that is an error that
    says how far over mu the ratios are. With a fallback wider than that, the last pass's state
    is kept, counted, and still an exact equilibrium; with a narrower one it raises again."""
    from photolattice.lattice.model import FrictionUnsettledError

    kwargs = dict(max_friction_iterations=2, max_area_iterations=4, warn=False)
    with pytest.raises(FrictionUnsettledError, match=r"after 2 passes \(shear ratios up to [0-9.]+ mu\)") as raised:
        solve_vertical_load(dense_packing(), QUARTZ, LOAD, **kwargs)
    over = float(str(raised.value).split("up to ")[1].split(" mu")[0])
    assert over > 1.0
    state = solve_vertical_load(dense_packing(), QUARTZ, LOAD, friction_fallback_rtol=2 * over, **kwargs)
    report = state.report
    assert report["friction_unsettled_solves"] >= 1 and 1.0 < report["friction_unsettled_max_ratio"] <= 1 + 2 * over
    assert wall_force_sums(state)["bottom"] == pytest.approx(LOAD, rel=1e-6)
    closed = state.held & np.isfinite(state.shear_ratio)
    ratios = state.shear_ratio[closed] / QUARTZ.friction_coefficient
    assert ratios.max() <= report["friction_unsettled_max_ratio"] * (1 + 1e-9)
    with pytest.raises(FrictionUnsettledError):
        solve_vertical_load(dense_packing(), QUARTZ, LOAD, friction_fallback_rtol=0.5 * (over - 1.0), **kwargs)


def test_prescribed_support_displacement_moves_a_free_column_rigidly():
    # Part I 3.1.3, second load type. The platen is free vertically and unloaded, so lifting
    # the hinged bottom support by delta lifts everything by delta and stresses nothing.
    state = solve_vertical_load(_one_disk(3 * D), QUARTZ, 10.0)
    lattice = state.lattice
    solver = TrussSolver(lattice, state.areas, E)
    bottom = lattice.contact_nodes[lattice.contacts.other == -1, 0][0]
    offsets = np.zeros(2 * lattice.n_nodes)
    offsets[2 * bottom + 1] = 1e-6
    u, forces = solver.solve(np.zeros(2 * lattice.n_nodes), offsets=offsets)
    top = lattice.contact_nodes[lattice.contacts.other == -3, 0][0]
    assert u[2 * top + 1] == pytest.approx(1e-6, rel=1e-6)
    assert np.max(np.abs(forces)) < 1e-6 * np.max(np.abs(state.bar_forces))


def test_lean_matvec_is_bit_for_bit_the_sparse_product(loose):
    # The solver's matvec skips SciPy's dispatch; the product must be the very same numbers,
    # or the path-sensitive iterations would drift with it.
    solver = TrussSolver(loose.lattice, loose.areas, E)
    rng = np.random.default_rng(3)
    for matrix in (solver.G, solver.T, solver.T_t, solver.G_red_t, solver.K_red):
        x = rng.normal(size=matrix.shape[1])
        assert np.array_equal(matvec(matrix, x), matrix @ x)


def test_a_shared_geometry_gives_the_same_solve_as_a_fresh_one(loose):
    geometry = TrussGeometry(loose.lattice)
    loads = _platen_loads(loose.lattice, 1.0)
    fresh = TrussSolver(loose.lattice, loose.areas, E).solve(loads)
    shared = TrussSolver(loose.lattice, loose.areas, E, geometry=geometry)
    # Twice: the second solve reuses the kept load part of the right-hand side.
    for _ in range(2):
        again = shared.solve(loads)
        assert all(np.array_equal(a, b) for a, b in zip(fresh, again))
    # A changed load is not served from the kept part.
    changed = shared.solve(2 * loads)
    np.testing.assert_allclose(changed[1], 2 * fresh[1], rtol=1e-9, atol=1e-9 * np.abs(fresh[1]).max())


def test_kept_load_parts_follow_the_loads_read_only_by_identity_writeable_by_value(loose):
    solver = TrussSolver(loose.lattice, loose.areas, E)
    loads = _platen_loads(loose.lattice, 1.0)
    fresh = TrussSolver(loose.lattice, loose.areas, E).solve(loads)
    # A writeable array changed in place between solves: the kept part is a copy, compared.
    writeable = loads.copy()
    solver.solve(writeable)
    writeable *= 2
    np.testing.assert_allclose(solver.solve(writeable)[1], 2 * fresh[1], rtol=1e-9, atol=1e-9 * np.abs(fresh[1]).max())
    # A read-only array (as the analyses pass theirs) is kept as itself, and serves again.
    frozen = loads.copy()
    frozen.flags.writeable = False
    first = solver.solve(frozen)
    assert solver._loads_part[0] is frozen
    assert all(np.array_equal(a, b) for a, b in zip(first, fresh))
    assert all(np.array_equal(a, b) for a, b in zip(solver.solve(frozen), fresh))
    # A read-only view of a writeable array can still change through its base: compared by value.
    base = loads.copy()
    view = base[:]
    view.flags.writeable = False
    solver.solve(view)
    base *= 3
    # (Not a power of two: the solve rounds otherwise, within 1e-8; a stale part would be 3 x off.)
    np.testing.assert_allclose(solver.solve(view)[1], 3 * fresh[1], rtol=1e-6, atol=1e-6 * np.abs(fresh[1]).max())


def _platen_loads(lattice, per_node):
    """Nodal loads pressing each platen chord node down by ``per_node`` N."""
    loads = np.zeros(2 * lattice.n_nodes)
    loads[2 * lattice.top_chord + 1] = -per_node
    return loads


def _weakened(areas, bars):
    out = np.array(areas, dtype=np.float64)
    out[bars] *= 1e-8
    return out


def test_a_low_rank_update_solves_as_a_new_factorisation_does(loose, monkeypatch):
    # Woodbury on the factorisation in hand (TrussSolver.with_areas) against factorising anew,
    # for bars turned weak as a tension pass does, in two steps that share the kept columns.
    monkeypatch.setattr(solver_module, "UPDATE_MIN_UNKNOWNS", 0)
    lattice, areas = loose.lattice, loose.areas
    loads = _platen_loads(lattice, LOAD / len(lattice.top_chord))
    factorised = TrussSolver(lattice, areas, E)
    solver = factorised
    disk_bars = np.flatnonzero(lattice.bar_slots[:, 0] >= 0)
    first, second = disk_bars[[3, 50, 200]], disk_bars[[3, 50, 200, 420, 561]]
    for bars in (first, second):
        weak = _weakened(areas, bars)
        updated = solver.with_areas(weak, E)
        assert updated.low_rank and updated.factorised is factorised
        u, forces = updated.solve(loads)
        u_new, forces_new = TrussSolver(lattice, weak, E).solve(loads)
        # 1e-7 of the largest, ten times under the equilibrium target (1e-6): two exact solves
        # of this lattice (areas spanning 14 decades) agree only to its rounding floor, which
        # the BLAS kernels set. The direct solve moves by 4e-9 of the largest force under further
        # refinement with Haswell kernels; with SkylakeX kernels (session 13) the update and the
        # new factorisation differ by 1.1e-8 of it, both with residuals within RESIDUAL_RTOL, and
        # three direct solves of the second lattice (band Cholesky, SuperLU with MMD and with
        # COLAMD orderings) differ from each other by 0.7-1.3e-8 of it.
        scale = np.abs(forces_new).max()
        np.testing.assert_allclose(forces, forces_new, rtol=0, atol=1e-7 * scale)
        np.testing.assert_allclose(u, u_new, rtol=0, atol=1e-7 * np.abs(u_new).max())
        assert updated.last_residual <= solver_module.RESIDUAL_RTOL
        solver = updated   # the next update starts from the same factorisation
    assert len(factorised._update_columns) == len(second)


def test_too_many_changed_bars_or_a_small_lattice_factorise_anew(loose, monkeypatch):
    lattice, areas = loose.lattice, loose.areas
    base = TrussSolver(lattice, areas, E)
    few = _weakened(areas, [3, 50])
    # Below UPDATE_MIN_UNKNOWNS (the seed packings) the lattice is always factorised anew.
    assert not base.with_areas(few, E).low_rank
    monkeypatch.setattr(solver_module, "UPDATE_MIN_UNKNOWNS", 0)
    assert base.with_areas(few, E).low_rank
    many = _weakened(areas, np.arange(solver_module.UPDATE_MAX_RANK + 1))
    fresh = base.with_areas(many, E)
    assert not fresh.low_rank and fresh.factorised is fresh


def test_an_update_whose_solve_misses_the_residual_is_factorised_anew(loose, monkeypatch):
    monkeypatch.setattr(solver_module, "UPDATE_MIN_UNKNOWNS", 0)
    lattice, areas = loose.lattice, loose.areas
    loads = _platen_loads(lattice, 1.0)
    weak = _weakened(areas, [3, 50])
    updated = TrussSolver(lattice, areas, E).with_areas(weak, E)
    # Plant a wrong capacitance: the Woodbury solve is then far off and must not be returned.
    updated._capacitance = (updated._capacitance[0] * 3.0, updated._capacitance[1])
    u, forces = updated.solve(loads)
    assert not updated.low_rank
    _, forces_new = TrussSolver(lattice, weak, E).solve(loads)
    np.testing.assert_allclose(forces, forces_new, rtol=0, atol=1e-8 * np.abs(forces_new).max())


def test_the_vertical_load_analysis_with_low_rank_updates_meets_the_same_checks(loose, monkeypatch):
    # The seed packings are below UPDATE_MIN_UNKNOWNS; forced on, the updates serve the tension
    # passes of the loose packing and the state is still an equilibrium within the targets.
    monkeypatch.setattr(solver_module, "UPDATE_MIN_UNKNOWNS", 0)
    state = solve_vertical_load(loose_packing(), QUARTZ, LOAD)
    assert state.report["low_rank_updates"] > 0
    assert state.report["max_relative_residual"] <= 1e-6
    assert wall_force_sums(state)["bottom"] == pytest.approx(LOAD, rel=1e-3)
    force = np.hypot(state.normal_N[:, 0], state.shear_N[:, 0])
    direct = np.hypot(loose.normal_N[:, 0], loose.shear_N[:, 0])
    assert np.nanmax(force) == pytest.approx(22.386, rel=0.05)
    # The iterations follow the last digits of the solves; here the two paths end within
    # 5e-7 of the largest force of each other (measured), far inside the 5 % target.
    assert np.nanmax(np.abs(force - direct)) <= 1e-4 * np.nanmax(direct)


def test_the_friction_transfer_updated_for_changed_bars_equals_a_rebuilt_one(deposited):
    # A tension pass changes a few bars; the transfer keeps the other nodes' inverses. They
    # must be the very numbers a rebuild gives (the friction path follows the last bits).
    from photolattice.lattice.model import _ShearTransfer, _slot_tables

    lattice = deposited.lattice
    length, direction = lattice.bar_geometry()
    slot_of, _, slot_normal, _ = _slot_tables(lattice, deposited.packing)
    stiffness = deposited.areas * E / length
    transfer = _ShearTransfer(lattice, stiffness, direction, slot_normal, slot_of)
    changed = stiffness.copy()
    disk_bars = np.flatnonzero(~lattice.is_platen_bar)
    changed[disk_bars[[2, 40, 41, 300]]] *= 1e-8
    updated = transfer.with_stiffness(changed)
    rebuilt = _ShearTransfer(lattice, changed, direction, slot_normal, slot_of)
    assert np.array_equal(updated.inverse, rebuilt.inverse)
    assert not np.array_equal(updated.inverse, transfer.inverse)
    assert (updated.to_bars != rebuilt.to_bars).nnz == 0
    rows = np.flatnonzero(slot_of[:, 0] >= 0)[:25]
    amount = np.linspace(-1.0, 1.0, len(rows))
    assert np.array_equal(updated.initial_forces(rows, amount), rebuilt.initial_forces(rows, amount))


def test_the_floppy_node_test_recomputed_at_changed_bars_equals_a_full_one(deposited):
    from photolattice.lattice.eigen2x2 import eigenvalues_2x2
    from photolattice.lattice.model import _FloppySlots, _node_stiffness

    lattice = deposited.lattice
    _, direction = lattice.bar_geometry()
    kept = _FloppySlots(lattice, direction)
    areas = deposited.areas.copy()
    kept(areas)
    disk_bars = np.flatnonzero(lattice.bar_disk >= 0)
    # Weaken every bar at one node but one: that node is left floppy.
    slot = lattice.bar_slots[disk_bars[0], 0]
    at_slot = disk_bars[(lattice.bar_slots[disk_bars] == slot).any(axis=1)]
    areas[at_slot[1:]] *= 1e-8
    again = kept(areas)
    fresh = _FloppySlots(lattice, direction)(areas)
    assert kept._values is not None and np.array_equal(again, fresh)
    full = _node_stiffness(lattice, areas, direction, np.flatnonzero(kept._strong))
    assert np.array_equal(kept._values, eigenvalues_2x2(full))
    assert again[slot]


def test_the_closed_form_2x2_eigenvalues_agree_with_lapack(deposited):
    # The floppy-node test reads the ratio of a node's two eigenvalues against 1e-6: the
    # closed form must hold the smaller one to about eps of the larger, as LAPACK does,
    # also where the node hangs by one direction (the smaller near 0).
    from photolattice.lattice.eigen2x2 import eigenvalues_2x2
    from photolattice.lattice.model import _node_stiffness

    lattice = deposited.lattice
    _, direction = lattice.bar_geometry()
    disk_bars = np.flatnonzero(lattice.bar_disk >= 0)
    areas = deposited.areas.copy()
    rng = np.random.default_rng(3)
    areas[disk_bars] *= np.where(rng.random(len(disk_bars)) < 0.4, 1e-8, 1.0)
    local = _node_stiffness(lattice, areas, direction, disk_bars)
    local = local[lattice.disk_nodes.ravel() >= 0]
    ours, lapack = eigenvalues_2x2(local), np.linalg.eigvalsh(local)
    scale = lapack[:, 1:2]
    assert np.all(np.abs(ours - lapack) <= 1e-14 * scale)
    near_one_direction = lapack[:, 0] < 1e-6 * lapack[:, 1]
    assert near_one_direction.any() and (~near_one_direction).any()
    assert np.array_equal(ours[:, 0] <= 1e-6 * ours[:, 1], near_one_direction)
    # A bar along x alone, and the zero matrix of an unused slot.
    single = np.array([[[2.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
    assert np.array_equal(eigenvalues_2x2(single), [[0.0, 2.0], [0.0, 0.0]])


def test_a_solve_that_misses_the_residual_by_rounding_says_so(loose, monkeypatch):
    # A residual just over the limit is the last digits of a large system, not a floating
    # part: the message must not send the user hunting for rattlers.
    from photolattice.lattice import SingularLatticeError

    solver = TrussSolver(loose.lattice, loose.areas, E)
    loads = _platen_loads(loose.lattice, 1.0)
    monkeypatch.setattr(solver_module, "RESIDUAL_RTOL", 1e-30)
    with pytest.raises(SingularLatticeError, match="lost its last digits") as caught:
        solver.solve(loads)
    assert "rattlers" not in str(caught.value)


class _PlantedFactors:
    """Factors whose solves are off: by relative noise, or by a fixed free mode."""

    def __init__(self, lu, noise=0.0, mode=None):
        self.lu, self.noise, self.mode, self.calls = lu, noise, mode, 0
        self.rng = np.random.default_rng(1)

    def solve(self, rhs):
        self.calls += 1
        x = self.lu.solve(rhs) * (1 + self.noise * self.rng.uniform(-1, 1, rhs.shape))
        return x if self.mode is None else x + self.mode


def _noisy_solver(lattice, areas, noise):
    solver = TrussSolver(lattice, areas, E)
    solver.lu = _PlantedFactors(solver.lu, noise=noise)
    return solver


def test_a_solve_one_refinement_leaves_over_the_limit_is_refined_further(loose, monkeypatch):
    # Factors that lost more digits than one refinement step wins back. Planted here: solves
    # off by 2e-6 relative, so one step leaves a relative residual of 2.2e-5, and some node
    # unbalanced by more than 1e-6 of the load.
    from photolattice.lattice import SingularLatticeError

    loads = _platen_loads(loose.lattice, 1.0)
    _, exact = TrussSolver(loose.lattice, loose.areas, E).solve(loads)
    # Only the float64 steps under test: the extended-precision ones (tested below) would
    # rescue the first solve too.
    monkeypatch.setattr(solver_module, "EXTENDED_REFINEMENTS", 0)
    monkeypatch.setattr(solver_module, "EXTRA_REFINEMENTS", 0)
    with pytest.raises(SingularLatticeError, match="lost its last digits"):
        _noisy_solver(loose.lattice, loose.areas, 2e-6).solve(loads)
    monkeypatch.setattr(solver_module, "EXTRA_REFINEMENTS", 3)
    solver = _noisy_solver(loose.lattice, loose.areas, 2e-6)
    _, forces = solver.solve(loads)
    assert solver.last_residual <= solver_module.RESIDUAL_RTOL and not solver.at_rounding_floor
    # The same solution to the equilibrium target (1e-6 of the largest force), which is what a
    # solve within RESIDUAL_RTOL promises. Measured: 0.9e-8 with OpenBLAS's Haswell kernels,
    # 1.7e-8 with its Nehalem and SandyBridge ones (a 1e-8 bound failed there).
    np.testing.assert_allclose(forces, exact, rtol=0, atol=solver_module.RESIDUAL_RTOL * np.abs(exact).max())


def test_a_solve_at_the_rounding_floor_is_accepted_when_every_node_balances(loose, monkeypatch):
    # The 2-norm over the limit after refinement (planted: solves off by 1e-6, no further
    # steps: 5.6e-6), but every unknown balanced within 1e-6 of the applied load, the
    # equilibrium target: accepted, flagged, and the 2-norm figure kept.
    from photolattice.lattice import SingularLatticeError

    loads = _platen_loads(loose.lattice, 1.0)
    exact_solver = TrussSolver(loose.lattice, loose.areas, E)
    _, exact = exact_solver.solve(loads)
    assert not exact_solver.at_rounding_floor
    monkeypatch.setattr(solver_module, "EXTRA_REFINEMENTS", 0)
    monkeypatch.setattr(solver_module, "EXTENDED_REFINEMENTS", 0)   # the float64 rule alone
    # With a lattice-size gate (before session 12: 2,000 unknowns) this small one (384) is not
    # accepted; without it, it is.
    monkeypatch.setattr(solver_module, "FLOOR_MIN_UNKNOWNS", 2000)
    with pytest.raises(SingularLatticeError, match="lost its last digits"):
        _noisy_solver(loose.lattice, loose.areas, 1e-6).solve(loads)
    monkeypatch.setattr(solver_module, "FLOOR_MIN_UNKNOWNS", 0)
    solver = _noisy_solver(loose.lattice, loose.areas, 1e-6)
    u, forces = solver.solve(loads)
    assert solver.at_rounding_floor and solver.last_residual > solver_module.RESIDUAL_RTOL
    # The nodal imbalance of the accepted solve, from the full stiffness (not the solver's own
    # residual): every node within 1e-6 of the total load.
    imbalance = solver.T_t @ (solver.K @ u - loads)
    assert np.max(np.abs(imbalance)) <= 1e-6 * np.sum(np.abs(loads))
    np.testing.assert_allclose(forces, exact, rtol=0, atol=1e-4 * np.abs(exact).max())


def test_a_solve_over_the_float64_floor_is_refined_in_extended_precision(loose, monkeypatch):
    # Planted: platen bars 1e4 times stiffer than PLATEN_RATIO makes them. That raises the
    # float64 floor to 2.5e-5 relative on the loose lattice (measured), over the equilibrium
    # target, as 30,000 disks do at the standard ratio (bench/RESULTS.md).
    from photolattice.lattice import SingularLatticeError

    lattice = loose.lattice
    areas = loose.areas.copy()
    areas[lattice.is_platen_bar] *= 1e4
    loads = _platen_loads(lattice, 1.0)
    monkeypatch.setattr(solver_module, "EXTENDED_REFINEMENTS", 0)   # evaluated, never stepped
    with pytest.raises(SingularLatticeError, match="lost its last digits"):
        TrussSolver(lattice, areas, E).solve(loads)
    monkeypatch.setattr(solver_module, "RESIDUAL_RTOL", 1e-3)
    _, float64_forces = TrussSolver(lattice, areas, E).solve(loads)
    monkeypatch.undo()

    solver = TrussSolver(lattice, areas, E)
    u, forces = solver.solve(loads)
    assert solver.extended_precision and not solver.at_rounding_floor
    assert solver.last_residual <= solver_module.RESIDUAL_RTOL
    assert u.dtype == forces.dtype == np.float64
    # Independently of the solver's residual: every unknown's force imbalance, from the
    # returned (float64) bar forces alone, within 1e-6 of the load.
    unbalanced = solver.T_t @ (loads + solver.G.T @ forces)
    assert np.max(np.abs(unbalanced)) <= solver_module.RESIDUAL_RTOL * np.sum(np.abs(loads))
    # And the float64 solve's forces to its own accuracy (a residual of 2.5e-5).
    np.testing.assert_allclose(forces, float64_forces, rtol=0, atol=1e-4 * np.abs(forces).max())
    # A solve that passes in float64 never takes the extended path.
    plain = TrussSolver(lattice, loose.areas, E)
    plain.solve(loads)
    assert not plain.extended_precision


@pytest.mark.parametrize("stiffer", [1e5, 1e6])
def test_a_nearly_singular_solve_is_refined_in_extended_precision(loose, stiffer):
    # Platen bars 1e5 and 1e6 times stiffer than PLATEN_RATIO makes them leave float64 residuals
    # of 2.5e-4 and 1.5e-3 (measured), over ROUNDING_RESIDUAL: the condition number nears 1 / eps,
    # as on the dense shear test's lattices at 18 % and 46 % (bench/RESULTS.md, session 23).
    # Such solves were reported singular until session 22; refinement wins them back.
    lattice = loose.lattice
    areas = loose.areas.copy()
    areas[lattice.is_platen_bar] *= stiffer
    loads = _platen_loads(lattice, 1.0)
    solver = TrussSolver(lattice, areas, E)
    q = solver.lu.solve(solver.T_t @ loads)
    first = np.linalg.norm(solver.K_red @ q - solver.T_t @ loads) / np.linalg.norm(solver.T_t @ loads)
    assert solver_module.ROUNDING_RESIDUAL < first < solver_module.EXTENDED_MAX_RESIDUAL
    u, forces = solver.solve(loads)
    assert solver.extended_precision and solver.last_residual <= solver_module.RESIDUAL_RTOL
    # From the returned float64 bar forces alone: every unknown balanced within 1e-6 of the load.
    unbalanced = solver.T_t @ (loads + solver.G.T @ forces)
    assert np.max(np.abs(unbalanced)) <= solver_module.RESIDUAL_RTOL * np.sum(np.abs(loads))
    assert np.isfinite(u).all() and u.dtype == np.float64


def test_a_solve_past_the_extended_limit_is_still_reported_singular(loose):
    # 1e7 times stiffer: a float64 residual of 1.6e-2 (measured), over EXTENDED_MAX_RESIDUAL.
    from photolattice.lattice import SingularLatticeError

    areas = loose.areas.copy()
    areas[loose.lattice.is_platen_bar] *= 1e7
    with pytest.raises(SingularLatticeError, match="singular or nearly so"):
        TrussSolver(loose.lattice, areas, E).solve(_platen_loads(loose.lattice, 1.0))


def test_a_first_solve_at_the_rounding_floor_is_not_refined_and_one_over_it_is(loose):
    # Refinement cannot go below the rounding floor: a first solve within REFINE_ABOVE is kept
    # (one back-substitution), one off by 1e-7 relative is refined (the second one).
    loads = _platen_loads(loose.lattice, 1.0)
    exact = TrussSolver(loose.lattice, loose.areas, E)
    exact.lu = _PlantedFactors(exact.lu)
    _, forces = exact.solve(loads)
    assert exact.lu.calls == 1 and exact.last_residual <= solver_module.REFINE_ABOVE
    noisy = _noisy_solver(loose.lattice, loose.areas, 1e-7)
    _, noisy_forces = noisy.solve(loads)
    assert noisy.lu.calls == 2 and noisy.last_residual <= solver_module.RESIDUAL_RTOL
    np.testing.assert_allclose(noisy_forces, forces, rtol=0, atol=1e-6 * np.abs(forces).max())


def test_a_solve_that_does_not_refine_is_still_reported_singular(loose):
    # A free part does not refine away: a step that does not halve the residual ends the
    # refinement (one trial step, not EXTRA_REFINEMENTS of them) and the error names rattlers.
    from photolattice.lattice import SingularLatticeError

    solver = TrussSolver(loose.lattice, loose.areas, E)
    mode = np.random.default_rng(2).standard_normal(solver.n_unknowns) * 1e-3
    solver.lu = _PlantedFactors(solver.lu, mode=mode)
    with pytest.raises(SingularLatticeError, match="rattlers"):
        solver.solve(_platen_loads(loose.lattice, 1.0))
    assert solver.lu.calls == 3   # the solve, its refinement, one further trial


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_solve_with_non_finite_displacements_is_reported_never_returned(loose, bad):
    # The solve tells a non-finite q from its residual's norm: one bad entry makes it
    # non-finite. Planted: factors whose every solve has one NaN or inf entry.
    from photolattice.lattice import SingularLatticeError

    solver = TrussSolver(loose.lattice, loose.areas, E)
    mode = np.zeros(solver.n_unknowns)
    mode[solver.n_unknowns // 2] = bad
    solver.lu = _PlantedFactors(solver.lu, mode=mode)
    with pytest.raises(SingularLatticeError, match="singular or nearly so"):
        solver.solve(_platen_loads(loose.lattice, 1.0))


def test_an_exactly_singular_stiffness_names_the_disk_that_is_free(deposited):
    # A factorisation that fails outright says nothing of where; the probe of a shifted
    # stiffness finds it. Here one disk's bars all lose their stiffness: its bondless nodes
    # are then held by nothing (Part I Fig. 3.15), and the error must name that disk.
    from photolattice.lattice import SingularLatticeError

    lattice = deposited.lattice
    contact_nodes = set(lattice.contact_nodes.ravel().tolist())
    with_bondless = [d for d in range(lattice.disk_nodes.shape[0])
                     if any(n >= 0 and n not in contact_nodes for n in lattice.disk_nodes[d])]
    assert with_bondless, "the fixture should have a disk with a bondless node"
    free = with_bondless[len(with_bondless) // 2]
    areas = deposited.areas.copy()
    areas[lattice.bar_disk == free] = 0.0
    with pytest.raises(SingularLatticeError, match="singular") as caught:
        TrussSolver(lattice, areas, E)
    assert caught.value.disks == [free]


@pytest.mark.parametrize("name", ["dense", "deposited"])
def test_the_contact_force_map_gives_the_slot_sums_at_each_contact(name, request):
    # The friction passes read each contact's normal and shear force through one sparse map
    # (model._ContactForces); it must be the slots' force sums (eqs. 3.12-3.13) resolved on
    # the contact's normal, on both sides of every contact.
    from photolattice.lattice import model as model_module

    state = request.getfixturevalue(name)
    lattice = state.lattice
    length, direction = lattice.bar_geometry()
    slot_of, _, slot_normal, _ = model_module._slot_tables(lattice, state.packing)
    slot_forces = model_module._SlotForces(lattice, direction, lattice.disk_nodes.size)(state.bar_forces)
    for side in (0, 1):
        slots = slot_of[slot_of[:, side] >= 0, side]
        normal, shear = model_module._ContactForces(lattice, direction, slot_normal, slots)(state.bar_forces)
        expected_normal, expected_shear = model_module._normal_shear(slot_forces, slot_normal, slots)
        scale = np.abs(expected_normal).max()
        np.testing.assert_allclose(normal, expected_normal, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(shear, expected_shear, rtol=0, atol=1e-12 * scale)
    # And what the analysis reports on the first side is that reading.
    normal, shear = model_module._ContactForces(lattice, direction, slot_normal, slot_of[:, 0])(state.bar_forces)
    scale = np.abs(normal).max()
    np.testing.assert_allclose(state.normal_N[:, 0], normal, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(state.shear_N[:, 0], shear, rtol=0, atol=1e-12 * scale)


def test_the_reduced_stiffness_is_the_sum_of_the_bar_matrices(dense):
    # Eq. 3.2 through the bond map: T^T (sum_b k_b g_b g_b^T) T, here from the assembled full
    # stiffness, against the geometry's precomputed map from bar stiffnesses to entries.
    lattice = dense.lattice
    geometry = TrussGeometry(lattice)
    stiffness = np.random.default_rng(4).uniform(0.5, 2.0, lattice.n_bars) * 1e6
    full = geometry.G.T @ (stiffness[:, None] * geometry.G.toarray())
    expected = geometry.T.T @ full @ geometry.T
    reduced = geometry.reduced_stiffness(stiffness)
    assert reduced.format == "csc" and reduced.has_sorted_indices
    np.testing.assert_allclose(reduced.toarray(), expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_banded_and_superlu_factorisations_give_the_same_solution(dense, monkeypatch):
    # Below BANDED_MAX_UNKNOWNS the stiffness is factorised as a band; SuperLU must agree.
    loads = _platen_loads(dense.lattice, LOAD / len(dense.lattice.top_chord))
    banded = TrussSolver(dense.lattice, dense.areas, E)
    assert isinstance(banded.lu, solver_module._BandedCholesky)
    u, forces = banded.solve(loads)
    monkeypatch.setattr(solver_module, "BANDED_MAX_UNKNOWNS", 0)
    sparse_lu = TrussSolver(dense.lattice, dense.areas, E)
    assert not isinstance(sparse_lu.lu, solver_module._BandedCholesky)
    u_lu, forces_lu = sparse_lu.solve(loads)
    # 1e-8 of the largest, as for the low-rank updates: with areas spanning 14 decades the
    # solution of a solve at the rounding floor is known to about that (measured: 4e-9).
    np.testing.assert_allclose(forces, forces_lu, rtol=0, atol=1e-8 * np.abs(forces_lu).max())
    np.testing.assert_allclose(u, u_lu, rtol=0, atol=1e-8 * np.abs(u_lu).max())


def test_a_stiffness_that_is_not_positive_definite_goes_to_superlu(dense):
    # One bar with a negative stiffness makes the matrix indefinite: the band Cholesky fails,
    # and SuperLU (which factorises indefinite matrices) takes over; its solve balances.
    areas = dense.areas.copy()
    disk_bar = np.flatnonzero(dense.lattice.bar_slots[:, 0] >= 0)[10]
    areas[disk_bar] = -50 * areas.max()
    solver = TrussSolver(dense.lattice, areas, E)
    assert not isinstance(solver.lu, solver_module._BandedCholesky)
    solver.solve(_platen_loads(dense.lattice, 1.0))
    assert solver.last_residual <= solver_module.RESIDUAL_RTOL


def test_an_analysis_with_kept_lattice_tables_is_the_same_to_the_bit():
    # The tables depend on the geometry alone: a second analysis of the same objects that
    # reuses them gives exactly the numbers of one that builds its own.
    from photolattice.lattice.contacts import find_contacts
    from photolattice.lattice.model import LatticeTables

    packing = dense_packing()
    contacts = find_contacts(packing)
    tables = LatticeTables(packing, contacts, QUARTZ)
    first = solve_vertical_load(packing, QUARTZ, LOAD, contacts=contacts, tables=tables, warn=False)
    again = solve_vertical_load(packing, QUARTZ, LOAD * 1.1, contacts=contacts, tables=tables, warn=False)
    fresh = solve_vertical_load(packing, QUARTZ, LOAD * 1.1, contacts=contacts, warn=False)
    assert first.lattice is again.lattice
    for name in ("bar_forces", "areas", "normal_N", "shear_N", "u"):
        assert np.array_equal(getattr(again, name), getattr(fresh, name), equal_nan=True), name


def test_lattice_tables_of_other_objects_are_refused():
    from photolattice.lattice.contacts import find_contacts
    from photolattice.lattice.model import LatticeTables

    packing = loose_packing()
    tables = LatticeTables(packing, find_contacts(packing), QUARTZ)
    with pytest.raises(ValueError, match="another packing, contacts or material"):
        solve_vertical_load(packing, QUARTZ, LOAD, contacts=find_contacts(packing), tables=tables)


def test_the_same_forces_with_one_or_two_blas_threads(two_blas_threads):
    # OpenBLAS's split of its work over threads changes the last digits, and the area and
    # friction iterations follow them: before the analysis ran with one thread, this packing
    # took 10 area iterations either way to other forces (bench/RESULTS.md, session 29).
    from photolattice._shared import blas

    packing = deposited_packing(100, rng=1)
    load = LOAD * np.sqrt(100) / 12
    with blas.single_blas_thread():      # the caller at one thread
        one = solve_vertical_load(packing, QUARTZ, load)
    two = solve_vertical_load(packing, QUARTZ, load)
    for name in ("bar_forces", "areas", "normal_N", "shear_N", "u"):
        assert np.array_equal(getattr(one, name), getattr(two, name), equal_nan=True), name
    # The analysis restores the caller's thread count.
    assert set(blas.blas_thread_counts()) == {2}


def test_an_analysis_runs_with_one_blas_thread_and_gives_the_caller_back_its_own(two_blas_threads):
    from photolattice._shared import blas

    seen = []
    solve_vertical_load(loose_packing(), QUARTZ, LOAD, progress=lambda *_: seen.append(set(blas.blas_thread_counts())))
    assert seen and all(s == {1} for s in seen)
    assert set(blas.blas_thread_counts()) == {2}


@pytest.mark.parametrize("name", ["loose", "dense", "vacancies"])
def test_the_disks_stresses_add_up_to_the_walls_hill_stress(name, request):
    # Inside the box every contact force acts on two disks, equal and opposite at one point,
    # and each disk balances: so sum over disks of pi R^2 t sigma_disk (each about its own
    # centre) is the moment of the wall forces alone, sum x (x) F (Part I eq. 4.7).
    from photolattice.lattice import lattice_disk_table

    state = request.getfixturevalue(name)
    disks, table = lattice_disk_table(state), lattice_contact_table(state)
    volume = np.pi * disks["r_m"] ** 2 * QUARTZ.thickness_m
    summed = np.array([[np.sum(volume * disks["sxx_Pa"]), np.sum(volume * disks["sxy_Pa"])],
                       [np.sum(volume * disks["sxy_Pa"]), np.sum(volume * disks["syy_Pa"])]])
    walls = np.isin(np.asarray(table["other"]).astype(str), ["top", "bottom", "left", "right"])
    moment = np.column_stack([table["x_m"], table["y_m"]])[walls].T @ np.column_stack(
        [table["fx_N"], table["fy_N"]])[walls]
    np.testing.assert_allclose(summed, 0.5 * (moment + moment.T), rtol=0, atol=1e-9 * np.abs(moment).max())
    # Under the vertical load every disk is compressed.
    assert np.all(disks["pressure_Pa"][disks["contacts"] > 0] > 0)
