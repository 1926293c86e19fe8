"""A vertical-load analysis interrupted and resumed from its checkpoint gives the same result."""

import copy

import numpy as np
import pytest

from photolattice import io as plio
from photolattice import lattice as L
from photolattice._shared.errors import InputError

QUARTZ = L.DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")


@pytest.fixture(scope="module")
def case():
    packing = L.deposited_packing(300, rng=1)
    load = 268.0 * np.sqrt(300) / 12
    saved = {}

    def keep(data):
        saved[int(data["area_iteration"])] = copy.deepcopy(data)

    full = L.solve_vertical_load(packing, QUARTZ, load, checkpoint=keep)
    return packing, load, full, saved


def _same_state(a, b):
    return all(np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)
               for name in ("areas", "weak", "bar_forces", "initial_forces", "slot_forces", "normal_N", "shear_N", "u",
                                 "held"))


def test_a_checkpoint_after_every_iteration_but_the_last(case):
    _, _, full, saved = case
    n = full.report["area_iterations"]
    assert n > 5   # the iterations the resumes below cut into
    assert sorted(saved) == list(range(1, n))
    assert full.report["resumed_after_area_iteration"] == 0


@pytest.mark.parametrize("after", [1, 2, 5, -1])
def test_resumed_analysis_is_the_uninterrupted_one_bit_for_bit(case, after):
    packing, load, full, saved = case
    after = after if after > 0 else max(saved)
    resumed = L.solve_vertical_load(packing, QUARTZ, load, resume=saved[after])
    assert _same_state(full, resumed)
    for key in ("area_iterations", "factorisations", "low_rank_updates", "tension_passes", "friction_passes",
                "max_relative_residual", "weak_bars"):
        assert resumed.report[key] == full.report[key], key
    assert resumed.report["resumed_after_area_iteration"] == after
    assert resumed.report["seconds_before_resume"] == pytest.approx(float(saved[after]["elapsed_s"]), abs=1e-3)


def test_checkpoint_survives_the_file_round_trip(case, tmp_path):
    packing, load, full, saved = case
    path = tmp_path / "run.npz"
    plio.write_checkpoint(path, saved[3])
    assert not [p for p in tmp_path.iterdir() if p.name != "run.npz"]   # no temporary file left
    resumed = L.solve_vertical_load(packing, QUARTZ, load, resume=plio.read_checkpoint(path))
    assert _same_state(full, resumed)


@pytest.mark.parametrize("change", ["load", "material", "packing", "setting"])
def test_checkpoint_of_another_analysis_is_refused(case, change):
    packing, load, _, saved = case
    kwargs = {}
    material = QUARTZ
    if change == "load":
        load = load * (1 + 1e-12)
    elif change == "material":
        material = L.DiskMaterial(50e9, 0.2, 0.6, 2.54e-3, "quartz")
    elif change == "packing":
        packing = L.deposited_packing(300, rng=2)
    else:
        kwargs["area_rtol"] = 1e-5
    with pytest.raises(L.CheckpointMismatchError, match="another packing, load, material or setting"):
        L.solve_vertical_load(packing, material, load, resume=saved[2], **kwargs)


def test_not_a_checkpoint_is_refused_clearly(case, tmp_path):
    packing, load, _, saved = case
    with pytest.raises(L.CheckpointMismatchError, match="not a checkpoint"):
        L.solve_vertical_load(packing, QUARTZ, load, resume={"weak": saved[2]["weak"]})
    older = dict(saved[2], version=np.int64(0))
    with pytest.raises(L.CheckpointMismatchError, match="version 0"):
        L.solve_vertical_load(packing, QUARTZ, load, resume=older)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(InputError, match="not a checkpoint file"):
        plio.read_checkpoint(bad)
    with pytest.raises(InputError, match="no such file"):
        plio.read_checkpoint(tmp_path / "missing.npz")


def test_no_checkpoint_for_a_continued_step():
    with pytest.raises(InputError, match="not with start_areas"):
        L.solve_vertical_load(L.loose_packing(), QUARTZ, 268.0, checkpoint=lambda data: None,
                              start_areas=lambda lattice: np.full(lattice.n_bars, np.nan))


def test_resume_past_the_iteration_limit_says_so(case):
    packing, load, _, saved = case
    with pytest.raises(InputError, match="after area iteration 5, and max_area_iterations is 5"):
        L.solve_vertical_load(packing, QUARTZ, load, resume=saved[5], max_area_iterations=5)
