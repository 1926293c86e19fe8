"""``photolattice simulate``: files, tables, pictures and bad input."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from photolattice import io as plio
from photolattice._shared.tables import LATTICE_CONTACT_COLUMNS
from photolattice_cli import main


@pytest.fixture
def runner():
    return CliRunner()


def test_simulate_loose_writes_tables_pictures_and_summary(runner, tmp_path):
    out = tmp_path / "loose"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["bars.csv", "contacts.csv", "disks.csv", "force_distribution.png", "force_vectors.png",
                     "network.png", "normal_forces.png", "shear_ratios.png", "summary.json"]
    contacts = plio.read_table(out / "contacts.csv")
    assert tuple(contacts)[: len(LATTICE_CONTACT_COLUMNS)] == LATTICE_CONTACT_COLUMNS
    bottom = np.asarray(contacts["other"]).astype(str) == "bottom"
    assert np.sum(contacts["normal_N"][bottom]) == pytest.approx(268.0, rel=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    results = summary["results"]
    assert results["max_contact_force_N"] == pytest.approx(22.386, rel=0.05)
    assert results["bottom_over_applied"] == pytest.approx(1.0, abs=1e-6)
    for key in ("constraint_ratio", "area_iterations", "friction_passes", "max_relative_residual"):
        assert key in results
    assert summary["parameters"]["vertical_load_N"] == 268.0
    bars = plio.read_table(out / "bars.csv")
    assert len(bars["bar"]) == results["bars"]
    # The square packing's network: every disk has its four contacts (walls included), and the
    # 88 horizontal and 84 vertical pairs give R = diag(88, 84) / 172, so a = 2 (88 - 84) / 172.
    network = results["network"]
    assert network["coordination"] == 4.0 and network["rattlers"] == 0 and network["contacts"] == 172
    assert network["fabric_anisotropy"] == pytest.approx(8 / 172, rel=1e-9)
    assert network["fabric_angle_deg"] == pytest.approx(0.0, abs=1e-9)
    # Mirror-symmetric forces: the stress is upright.
    assert network["stress_angle_deg"] == pytest.approx(90.0, abs=1e-6)


def test_simulate_reads_a_disks_table_in_pixels_with_a_scale(runner, tmp_path):
    # A 3 x 2 square array in image coordinates (y down), 40 px radius.
    x, y = np.meshgrid(40.0 + 80.0 * np.arange(3), 40.0 + 80.0 * np.arange(2))
    table = {"disk": np.arange(6), "x_px": x.ravel(), "y_px": y.ravel(), "r_px": np.full(6, 40.0)}
    path = tmp_path / "disks.csv"
    plio.write_table(path, table)
    out = tmp_path / "sim"
    result = runner.invoke(main, ["simulate", "--packing", str(path), "--disk-diameter", "0.01",
                                  "--vertical-load", "30", "--no-plots", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    contacts = plio.read_table(out / "contacts.csv")
    bottom = np.asarray(contacts["other"]).astype(str) == "bottom"
    assert np.sum(contacts["normal_N"][bottom]) == pytest.approx(30.0, rel=1e-6)
    disks = plio.read_table(out / "disks.csv")
    assert disks["r_m"] == pytest.approx(np.full(6, 0.005))


@pytest.mark.parametrize("args, message", [
    (["--vertical-load", "0"], "--vertical-load"),
    (["--vertical-load", "-3"], "--vertical-load"),
    (["--material", "unobtainium"], "unobtainium"),
    (["--packing", "nowhere.csv"], "--packing"),
])
def test_simulate_bad_input_exits_2_and_writes_nothing(runner, tmp_path, args, message):
    out = tmp_path / "never"
    result = runner.invoke(main, ["simulate", *args, "--out", str(out), "-q"])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not out.exists()


def test_simulate_disks_table_without_scale_names_the_options(runner, tmp_path):
    path = tmp_path / "disks.csv"
    plio.write_table(path, {"x_px": np.array([10.0]), "y_px": np.array([10.0]), "r_px": np.array([10.0])})
    result = runner.invoke(main, ["simulate", "--packing", str(path), "--out", str(tmp_path / "o"), "-q"])
    assert result.exit_code == 2
    assert "--px-per-m or --disk-diameter" in result.output
    assert not (tmp_path / "o").exists()


def test_simulate_floating_disk_is_named_or_dropped(runner, tmp_path):
    # Two stacked pairs between floor and platen, and a disk on the floor alone between them.
    table = {"x_m": np.array([1.0, 1.0, 3.0, 5.0, 5.0]) * 0.01, "y_m": np.array([1.0, 2.0, 1.0, 1.0, 2.0]) * 0.01,
             "r_m": np.full(5, 0.005)}
    path = tmp_path / "disks.csv"
    plio.write_table(path, table)
    out = tmp_path / "o"
    result = runner.invoke(main, ["simulate", "--packing", str(path), "--no-plots", "--out", str(out), "-q"])
    assert result.exit_code == 2 and "not held by any load path" in result.output
    assert not out.exists()
    result = runner.invoke(main, ["simulate", "--packing", str(path), "--drop-floating", "--no-plots",
                                  "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "summary.json").read_text())["results"]["dropped_floating_disks"] == [2]


def test_simulate_shear_writes_every_step_and_the_steps_table(runner, tmp_path):
    out = tmp_path / "shear"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.002",
                                  "--picture-strains", "0.0001", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    steps = plio.read_table(out / "steps.csv")
    for column in ("step", "shear_strain", "mechanism", "constraint_ratio", "void_ratio", "volumetric_strain",
                   "sxx_Pa", "syy_Pa", "txy_Pa", "psi_deg", "ratio_vertical", "ratio_horizontal",
                   "ratio_vertical_core", "ratio_horizontal_core", "bottom_ratio", "bottom_ratio_middle",
                   "max_contact_N"):
        assert column in steps
    contacts = plio.read_table(out / "contacts.csv")
    assert sorted(np.unique(contacts["step"])) == list(steps["step"])
    assert steps["shear_strain"][-1] == pytest.approx(0.002, abs=1e-4)
    disks = plio.read_table(out / "disks.csv")
    assert {"ux_m", "uy_m", "step"} <= set(disks)
    names = {p.name for p in out.iterdir()}
    assert {"shear_ratios.png", "volume_change.png", "stresses.png", "force_vectors_0pct.png",
            "boundaries_0p01pct.png"} <= names
    assert any(n.startswith("framework_") for n in names)
    # The contact network of every step.
    network = plio.read_table(out / "network.csv")
    assert list(network["step"]) == list(steps["step"])
    assert np.isnan(network["contacts_made"][0]) and np.all(network["contacts_made"][1:] >= 0)
    assert set(np.unique(disks["rattler"])) <= {0, 1}
    assert np.allclose(network["shear_strain"], steps["shear_strain"])
    assert "network.png" in names
    summary = json.loads((out / "summary.json").read_text())["results"]
    assert summary["network_at_last_step"]["disks"] == 96
    assert summary["completed"] is True
    assert summary["first_mechanism_shear_strain"] is not None


def test_simulate_shear_passes_the_cap_on_elastic_increments(runner, tmp_path):
    out = tmp_path / "capped"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.004", "--no-plots",
                                  "--elastic-per-step", "0", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    steps = plio.read_table(out / "steps.csv")
    framework = np.asarray(steps["phase"]).astype(str) == "mechanism"
    gained = np.diff(steps["shear_strain"])[framework[1:]]
    # No elastic increment after any framework increment: each gains the 1e-3 (the last what remains).
    assert np.allclose(gained[:-1], 1e-3, atol=1e-12)
    assert json.loads((out / "summary.json").read_text())["parameters"]["elastic_per_step"] == 0
    bad = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.004",
                               "--elastic-per-step", "-1", "--out", str(tmp_path / "bad")])
    assert bad.exit_code == 2 and not (tmp_path / "bad").exists()


def _record_simple_shear(monkeypatch):
    """The keyword arguments the command passes to simple_shear (filled as it runs)."""
    from photolattice.lattice import shear as shear_module

    seen = {}
    real = shear_module.simple_shear

    def recording(*args, **kwargs):
        seen.update(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr("photolattice.lattice.simple_shear", recording)
    return seen


@pytest.mark.parametrize("flag, expected", [((), True), (("--no-mechanism-at-flow-load",), False),
                                            (("--mechanism-at-flow-load",), True)])
def test_simulate_shear_passes_the_flow_load_rule(runner, tmp_path, monkeypatch, flag, expected):
    seen = _record_simple_shear(monkeypatch)
    out = tmp_path / "flow"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.0002", "--no-plots",
                                  *flag, "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    assert seen["mechanism_at_flow_load"] is expected
    assert json.loads((out / "summary.json").read_text())["parameters"]["mechanism_at_flow_load"] is expected


@pytest.mark.parametrize("flag, expected", [((), "carried"), (("--elastic-phase", "total"), "total"),
                                            (("--elastic-phase", "carried"), "carried")])
def test_simulate_shear_passes_the_elastic_phase(runner, tmp_path, monkeypatch, flag, expected):
    seen = _record_simple_shear(monkeypatch)
    out = tmp_path / "phase"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00003", "--no-plots",
                                  *flag, "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    assert seen["elastic_phase"] == expected
    assert json.loads((out / "summary.json").read_text())["parameters"]["elastic_phase"] == expected
    bad = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00003",
                               "--elastic-phase", "whole", "--out", str(tmp_path / "bad")])
    assert bad.exit_code == 2 and "--elastic-phase" in bad.output and not (tmp_path / "bad").exists()


@pytest.mark.parametrize("strain, extra, message", [
    ("-0.1", [], "must be >= 0"), ("5", [], "more than this model can take"),
    ("0.5", ["--elastic-increment", "0.3"], "0 < elastic < mechanism"),
])
def test_simulate_shear_refuses_bad_strain_and_writes_nothing(runner, tmp_path, strain, extra, message):
    out = tmp_path / "bad"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", strain, "--out", str(out)] + extra)
    assert result.exit_code == 2
    assert message in result.output
    # Said before the test is announced or its progress bar drawn.
    assert "simple shear to" not in result.output and "simple shear" not in result.output.split("Error")[0]
    assert not out.exists()


def test_simulate_shear_failure_keeps_the_steps_so_far_and_exits_nonzero(runner, tmp_path, singular_after):
    singular_after(4)
    out = tmp_path / "partial"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.01", "--no-plots",
                                  "--out", str(out), "-q"])
    assert result.exit_code == 1
    assert "step 4 (shear strain 4e-05)" in result.output
    steps = plio.read_table(out / "steps.csv")
    assert list(steps["step"]) == [0, 1, 2, 3]
    assert json.loads((out / "summary.json").read_text())["results"]["completed"] is False


def test_simulate_says_when_solves_were_accepted_at_the_rounding_floor(runner, tmp_path, monkeypatch):
    # Planted: a 2-norm limit no solve meets, and every node taken as balanced, so each solve
    # is accepted at the floor (solver.TrussSolver.solve); the user is told, and summary.json counts them.
    from photolattice.lattice import solver

    monkeypatch.setattr(solver, "RESIDUAL_RTOL", 1e-300)
    monkeypatch.setattr(solver, "FLOOR_MIN_UNKNOWNS", 0)
    monkeypatch.setattr(solver, "_imbalance_over_load", lambda residual, loads: 0.0)
    out = tmp_path / "floor"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--no-plots", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    count = summary["results"]["rounding_floor_solves"]
    assert count > 0 and f"note: {count} solve(s) ended at the rounding floor" in result.output


def test_simulate_says_when_solves_were_refined_in_extended_precision(runner, tmp_path, monkeypatch):
    # Planted: platen bars 1e4 times stiffer than the standard ratio raise the float64 rounding
    # floor of the loose lattice over the 1e-6 limit (as 30,000 disks do at the standard one).
    # The analysis still ends, in equilibrium, with the solves refined in extended precision.
    from photolattice.lattice import model

    monkeypatch.setattr(model, "PLATEN_RATIO", 1e4 * model.PLATEN_RATIO)
    out = tmp_path / "extended"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--no-plots", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())["results"]
    count = summary["extended_precision_solves"]
    assert count > 0 and f"note: {count} solve(s) were over the float64 rounding floor" in result.output
    assert summary["max_relative_residual"] <= 1e-6
    assert summary["max_contact_force_N"] == pytest.approx(22.337, rel=1e-4)   # the seed's 22.386 within 0.2 %


def test_simulate_shear_counts_the_solves_refined_in_extended_precision(runner, tmp_path, monkeypatch):
    # The planted stiff platen of the test above, through a few shear steps: the vertical load's
    # solves (step 0) are over the float64 floor; steps.csv counts them per step (the later
    # steps, which start from carried forces, measured 0), summary.json in all.
    from photolattice.lattice import model

    monkeypatch.setattr(model, "PLATEN_RATIO", 1e4 * model.PLATEN_RATIO)
    out = tmp_path / "extended_shear"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00003", "--no-plots",
                                  "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    steps = plio.read_table(out / "steps.csv")
    counts = steps["extended_precision_solves"]
    assert counts[0] > 0 and np.all(counts >= 0)
    total = json.loads((out / "summary.json").read_text())["results"]["extended_precision_solves"]
    assert total == int(np.sum(counts))
    assert f"note: {total} solve(s) in {int(np.sum(counts > 0))} step(s) (first: step 0)" in result.output


def test_simulate_shear_says_when_increments_were_placed_along_the_walls_normals(runner, tmp_path, monkeypatch):
    # Planted: no framework increment can be placed by the first projection; the fallback
    # (disks moved out of the turned walls along their normals) places each one.
    from photolattice._shared.errors import NumericalError
    from photolattice.lattice import shear as shear_module

    real = shear_module._advance

    def first_fails(packing, framework, platen_dx, **kwargs):
        if platen_dx > 0 and not kwargs.get("wall_normals", False):
            raise NumericalError("the disks could not be placed consistently (planted)")
        return real(packing, framework, platen_dx, **kwargs)

    monkeypatch.setattr(shear_module, "_advance", first_fails)
    out = tmp_path / "fallback"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.0025", "--no-plots",
                                  "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    steps = plio.read_table(out / "steps.csv")
    counts = np.asarray(steps["wall_normal_placements"], dtype=int)
    phases = np.asarray(steps["phase"]).astype(str)
    assert np.all(counts[phases == "mechanism"] == 1) and np.all(counts[phases != "mechanism"] == 0)
    total = json.loads((out / "summary.json").read_text())["results"]["wall_normal_placements"]
    assert total == int(counts.sum()) >= 1
    assert f"note: {total} framework increment(s) in {total} step(s)" in result.output


class _Interrupted(Exception):
    pass


def test_simulate_checkpoint_continues_an_interrupted_run(runner, tmp_path, monkeypatch):
    from photolattice import lattice

    whole = tmp_path / "whole"
    args = ["simulate", "--packing", "random", "--n-disks", "200", "--seed", "3", "--no-plots", "-q"]
    assert runner.invoke(main, [*args, "--out", str(whole)]).exit_code == 0
    # The same run stopped after its third area iteration, as an interruption would: the
    # checkpoint holds the state after it, and nothing else is written.
    checkpoint = tmp_path / "run.npz"
    solve = lattice.solve_vertical_load

    def stopped(*a, **kw):
        save = kw["checkpoint"]

        def save_then_stop(data):
            save(data)
            if int(data["area_iteration"]) == 3:
                raise _Interrupted

        return solve(*a, **dict(kw, checkpoint=save_then_stop))

    monkeypatch.setattr(lattice, "solve_vertical_load", stopped)
    part = tmp_path / "part"
    result = runner.invoke(main, [*args, "--checkpoint", str(checkpoint), "--out", str(part)])
    assert isinstance(result.exception, _Interrupted)
    assert checkpoint.is_file() and not part.exists()
    monkeypatch.setattr(lattice, "solve_vertical_load", solve)
    result = runner.invoke(main, [*args[:-1], "--checkpoint", str(checkpoint), "--out", str(part)])
    assert result.exit_code == 0, result.output
    assert "continuing from" in result.output and "after area iteration 3" in result.output
    assert not checkpoint.exists()   # the outputs are written: nothing to continue
    a, b = plio.read_table(whole / "contacts.csv"), plio.read_table(part / "contacts.csv")
    for column in ("normal_N", "shear_N"):
        assert np.array_equal(a[column], b[column])
    summary = json.loads((part / "summary.json").read_text())["results"]
    assert summary["resumed_after_area_iteration"] == 3


def test_simulate_checkpoint_of_another_run_exits_2(runner, tmp_path):
    checkpoint = tmp_path / "other.npz"
    plio.write_checkpoint(checkpoint, {"version": np.int64(1), "fingerprint": np.str_("0" * 64),
                                       "weak": np.zeros(3, dtype=bool), "disk_area": np.zeros(3)})
    out = tmp_path / "o"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--checkpoint", str(checkpoint), "--out",
                                  str(out), "-q"])
    assert result.exit_code == 2, result.output
    assert "another packing" in result.output
    assert not out.exists() and checkpoint.exists()   # the user's file is not touched


def test_simulate_checkpoint_not_with_shear(runner, tmp_path):
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.001", "--checkpoint",
                                  str(tmp_path / "c.npz"), "--out", str(tmp_path / "o"), "-q"])
    assert result.exit_code == 2
    assert "--checkpoint" in result.output


def test_area_progress_speaks_at_least_every_half_minute():
    from photolattice_cli.simulate import AreaProgress

    now = [0.0]
    lines = []
    progress = AreaProgress(lines.append, every=10, seconds=30.0, clock=lambda: now[0])
    # Iterations 1-25 at 5 s each, then two slow ones (4 and 65 minutes).
    for iteration in range(1, 26):
        now[0] += 5.0
        progress("areas", iteration, 0.1)
    now[0] += 240.0
    progress("areas", 26, 0.01)
    now[0] += 3900.0
    progress("areas", 27, 0.001)
    said = [int(line.split("iteration ")[1].split(":")[0]) for line in lines]
    # The first, every 10th, and any 30 s or more after the last line.
    assert said == [1, 7, 10, 16, 20, 26, 27]
    assert lines[0].endswith("(5 s)")
    assert lines[-2].endswith("(6 min 05 s)") and lines[-1].endswith("(1 h 11 min)")


def _detected_dense_packing(folder, *, with_contacts=True):
    """The seed's dense packing as photolattice analyze would write it from a frame at 20,000
    px/m: its radii read 2 % short (detected rims inside the physical ones), so touching disks
    show gaps of about 1 px; with the analysis's contacts.csv beside it (the true contacts)."""
    from photolattice.lattice import WALL_CODES, dense_packing, find_contacts

    true = dense_packing()
    scale = 20000.0
    top = float(true.box[3])
    x_px, y_px, r_px = true.x_m * scale, (top - true.y_m) * scale, 0.98 * true.r_m * scale
    n = len(true)
    disks = {"frame": np.zeros(n, int), "disk": np.arange(n), "x_px": x_px, "y_px": y_px, "r_px": r_px,
             "x_m": x_px / scale, "y_m": y_px / scale, "r_m": r_px / scale}
    folder.mkdir()
    plio.write_table(folder / "disks.csv", disks)
    if with_contacts:
        found = find_contacts(true)
        wall_name = {code: name for name, code in WALL_CODES.items()}
        rows = []
        for a, b in zip(found.disk, found.other):
            rows += [(int(a), str(b) if b >= 0 else wall_name[int(b)])] + ([(int(b), str(a))] if b >= 0 else [])
        k = len(rows)
        top_rows = np.array([o == "top" for _, o in rows])
        plio.write_table(folder / "contacts.csv", {
            "frame": np.zeros(k, int), "disk": np.array([d for d, _ in rows]), "other": np.array([o for _, o in rows]),
            "fx_N": np.zeros(k), "fy_N": np.where(top_rows, 2.0, 1.0), "method": np.full(k, "fit"),
            "fx_raw_N": np.zeros(k), "fy_raw_N": np.zeros(k)})
    return folder / "disks.csv"


def test_simulate_takes_the_contacts_of_the_analysis_that_wrote_the_disks_table(runner, tmp_path):
    # From the geometry alone the detected packing falls apart (every gap is beyond 0.2 %); with
    # the analysis's contacts beside it, the radii are grown so that those pairs touch, and the
    # lattice stands on them: the bottom wall carries the load. The command says how to load the
    # lattice as the frame was (its top wall's measured force).
    alone = _detected_dense_packing(tmp_path / "alone", with_contacts=False)
    result = runner.invoke(main, ["simulate", "--packing", str(alone), "--no-plots", "--out", str(tmp_path / "o1"), "-q"])
    assert result.exit_code == 2 and "not held by any load path" in result.output
    analysed = _detected_dense_packing(tmp_path / "analysed")
    out = tmp_path / "o2"
    result = runner.invoke(main, ["simulate", "--packing", str(analysed), "--no-plots", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "contacts from the analysis" in result.output and "--vertical-load 24" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["contacts_from_analysis"] is True
    assert summary["results"]["bottom_over_applied"] == pytest.approx(1.0, abs=1e-6)
    from photolattice.lattice import dense_packing, find_contacts
    assert summary["results"]["contacts"] == len(find_contacts(dense_packing()).disk)
    disks = plio.read_table(out / "disks.csv")
    assert np.asarray(disks["r_m"], float) == pytest.approx(np.full(len(disks["r_m"]), 0.00127), rel=2e-3)
    # And in shear: the later steps find the same contacts from the grown radii.
    result = runner.invoke(main, ["simulate", "--packing", str(analysed), "--shear-strain", "0.00003",
                                  "--no-plots", "--out", str(tmp_path / "o3"), "-q"])
    assert result.exit_code == 0, result.output
    # A straight wall of the analysis (--wall) has no counterpart among the lattice's boundaries.
    table = plio.read_table(analysed.with_name("contacts.csv"))
    plio.write_table(analysed.with_name("contacts.csv"),
                     {k: np.append(np.asarray(v), "wall1" if k == "other" else np.asarray(v)[0]) for k, v in table.items()})
    result = runner.invoke(main, ["simulate", "--packing", str(analysed), "--no-plots", "--out", str(tmp_path / "o4"), "-q"])
    assert result.exit_code == 0, result.output
    assert "warning: the analysis's contacts with wall1 are left out" in result.output


def test_simulate_shear_says_when_the_elastic_increment_is_coarse_by_the_seeds_rule(runner, tmp_path):
    # 3.2.1: the seed's 1e-5 keeps the rise of the shear ratios per increment below 0.2 mu. The
    # loose packing's first 1e-5 raises them by about 0.04 mu; 5e-4 takes its column contacts to mu.
    fine, coarse = tmp_path / "fine", tmp_path / "coarse"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.0002", "--no-plots",
                                  "--out", str(fine), "-q"])
    assert result.exit_code == 0, result.output
    assert "0.2 mu the seed chose" not in result.output
    rise = json.loads((fine / "summary.json").read_text())["results"]["first_increment_ratio_rise_mu"]
    assert 0.02 < rise < 0.2
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.001", "--no-plots",
                                  "--elastic-increment", "5e-4", "--mechanism-increment", "1e-3", "--out",
                                  str(coarse), "-q"])
    assert result.exit_code == 0, result.output
    assert "0.2 mu the seed chose its 1e-5 for (Part I 3.2.1)" in result.output
    results = json.loads((coarse / "summary.json").read_text())["results"]
    assert results["first_increment_ratio_rise_mu"] > 0.2
    assert "ratio_rise" in plio.read_table(coarse / "steps.csv")


def test_simulate_shear_on_several_paths_writes_their_spread(runner, tmp_path):
    out = tmp_path / "paths"
    # Past the loose test's first mechanism (0.037 %), which every path reaches alike.
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.0004", "--paths", "3",
                                  "--jobs", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "path 1 (load x (1 + 1e-12))" in result.output and "path 2 (load x (1 + 2e-12))" in result.output
    assert "3 paths (3 to the end): first mechanism on 3 at 0.037 % (range 0.037-0.037)" in result.output
    paths = plio.read_table(out / "paths.csv")
    assert list(paths["path"]) == [0, 1, 2]
    assert list(paths["completed"]) == [1, 1, 1]
    steps = plio.read_table(out / "steps.csv")
    assert paths["step_count"][0] == len(steps["step"])
    for k in (1, 2):
        other = plio.read_table(out / "paths" / f"path_{k}_steps.csv")
        assert list(other["shear_strain"]) == pytest.approx(list(steps["shear_strain"]))
    assert (out / "paths.png").stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["paths"] == 3
    spread = summary["results"]["paths"]["spread"]
    assert spread["reached_shear_strain"]["paths"] == 3
    assert spread["initial_shear_modulus_Pa"]["min"] <= spread["initial_shear_modulus_Pa"]["max"]


def test_simulate_paths_need_a_shear_test_and_say_when_none_reaches_a_mechanism(runner, tmp_path):
    out = tmp_path / "never"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--paths", "2", "--out", str(out), "-q"])
    assert result.exit_code == 2, result.output
    assert "--paths" in result.output and "--shear-strain" in result.output
    assert not out.exists()
    bad = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00004", "--paths", "0",
                               "--out", str(out), "-q"])
    assert bad.exit_code == 2 and not out.exists()
    short = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00002", "--paths", "2",
                                 "--no-plots", "--out", str(out)])
    assert short.exit_code == 0, short.output
    assert "2 paths (2 to the end): no mechanism on any, largest force" in short.output


def test_simulate_a_failed_path_is_said_in_its_row_and_the_others_go_on(runner, tmp_path, monkeypatch):
    from photolattice.lattice import SingularLatticeError
    from photolattice.lattice import shear as shear_module

    real = shear_module.solve_vertical_load

    def failing_off_the_load(packing, material, load, *args, **kwargs):
        if load != 268.0:
            raise SingularLatticeError("planted singular lattice", [])
        return real(packing, material, load, *args, **kwargs)

    monkeypatch.setattr(shear_module, "solve_vertical_load", failing_off_the_load)
    out = tmp_path / "paths"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00003", "--paths", "2",
                                  "--no-plots", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "path 1 (load x (1 + 1e-12)): failed" in result.output and "planted singular lattice" in result.output
    paths = plio.read_table(out / "paths.csv")
    assert list(paths["completed"]) == [1, 0]
    assert "planted singular lattice" in str(paths["failure"][1])
    assert not (out / "paths" / "path_1_steps.csv").exists()
    assert json.loads((out / "summary.json").read_text())["results"]["paths"]["completed"] == 1


def test_simulate_a_path_that_raises_is_a_row_with_its_reason(runner, tmp_path, monkeypatch):
    from photolattice.lattice import paths as paths_module

    def broken(*args, **kwargs):
        raise RuntimeError("planted: this path's process broke")

    # Paths 1 .. N - 1 only (path 0 is the command's own run of lattice.simple_shear).
    monkeypatch.setattr(paths_module, "simple_shear", broken)
    out = tmp_path / "paths"
    result = runner.invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.00002", "--paths", "3",
                                  "--no-plots", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "path 2 (load x (1 + 2e-12)): running (2 of 2)" in result.output
    paths = plio.read_table(out / "paths.csv")
    assert list(paths["completed"]) == [1, 0, 0]
    assert all("RuntimeError: planted" in str(f) for f in paths["failure"][1:])
    assert "3 paths (1 to the end)" in result.output


def test_simulate_paths_are_the_same_whatever_the_jobs(runner, tmp_path):
    # With --jobs 2 this process, done with path 0, also takes the paths its worker has not
    # started; every path must come out as it does run one after the other.
    tables = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}"
        result = runner.invoke(main, ["simulate", "--packing", "dense", "--shear-strain", "0.0002", "--paths", "4",
                                      "--jobs", jobs, "--no-plots", "--out", str(out)])
        assert result.exit_code == 0, result.output
        tables[jobs] = plio.read_table(out / "paths.csv")
    assert list(tables["1"]["path"]) == [0, 1, 2, 3]
    for column in tables["1"]:
        if column != "seconds":
            assert list(map(str, tables["1"][column])) == list(map(str, tables["2"][column])), column


def test_simulate_paths_of_an_analysed_packing_take_its_contacts_into_their_processes(runner, tmp_path):
    # The analysis's contacts go to the workers with the packing (pickled): every path stands.
    analysed = _detected_dense_packing(tmp_path / "analysed")
    out = tmp_path / "paths"
    result = runner.invoke(main, ["simulate", "--packing", str(analysed), "--shear-strain", "0.00003", "--paths", "3",
                                  "--jobs", "2", "--no-plots", "--out", str(out)])
    assert result.exit_code == 0, result.output
    paths = plio.read_table(out / "paths.csv")
    assert list(paths["completed"]) == [1, 1, 1]
    assert list(paths["step_count"]) == [4, 4, 4]
