"""Several paths of one shear test (lattice/paths.py): their loads, figures, tables, and that a
process pool gives each path exactly as a run of its own."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice.lattice import (
    PATH_LOAD_STEP,
    DiskMaterial,
    dense_packing,
    loose_packing,
    path_figures,
    path_load,
    paths_spread,
    paths_table,
    shear_paths,
    simple_shear,
    steps_table,
)

QUARTZ = DiskMaterial(50e9, 0.2, 0.5, 2.54e-3, "quartz")


def _same_table(a, b):
    assert list(a) == list(b)
    for column in a:
        x, y = np.asarray(a[column]), np.asarray(b[column])
        if x.dtype == object:
            assert list(x) == list(y), column
        else:
            np.testing.assert_array_equal(x, y, err_msg=column)   # NaN equal to NaN, bit for bit otherwise


def test_path_loads_step_by_a_part_in_1e12():
    assert path_load(268.0, 0) == 268.0
    for k in (1, 2, 7):
        assert path_load(268.0, k) / 268.0 - 1 == pytest.approx(k * PATH_LOAD_STEP, rel=1e-3)
    assert path_load(268.0, 1) != 268.0


def _table(**columns):
    n = len(columns["shear_strain"])
    base = {"step": np.arange(n), "mechanism": np.zeros(n, dtype=int), "psi_deg": np.zeros(n),
            "ratio_vertical": np.zeros(n), "ratio_vertical_core": np.zeros(n),
            "ratio_horizontal_core": np.ones(n), "max_contact_N": np.ones(n), "txy_Pa": np.zeros(n),
            "void_ratio": np.full(n, 0.2)}
    base.update({k: np.asarray(v) for k, v in columns.items()})
    return base


def test_path_figures_read_the_first_mechanism_peak_modulus_and_strains_off_the_table():
    table = _table(shear_strain=[0.0, 1e-5, 2e-5, 4e-4, 0.1, 0.2],
                   mechanism=[0, 0, 0, 1, 1, 0],
                   psi_deg=[0, 1, 2, 29.5, 31, 33],
                   ratio_vertical=[0, 0.3, 0.6, 1.3, 1.4, 1.1],
                   ratio_vertical_core=[0, 0, 0, 1.5, 0, 0],
                   ratio_horizontal_core=[1, 1, 1, 0.5, 1, 1],
                   max_contact_N=[24, 25, 26, 50, 54, 60],
                   txy_Pa=[0.0, 2870.0, 5000.0, 0, 0, 0],
                   void_ratio=[0.165, 0.165, 0.165, 0.166, 0.21, 0.24])
    f = path_figures(table, strains=(2e-5, 4e-4, 0.1, 0.3))
    assert f["step_count"] == 6 and f["reached_shear_strain"] == 0.2
    assert f["first_mechanism_shear_strain"] == 4e-4
    assert f["psi_deg_at_first_mechanism"] == 29.5
    assert f["ratio_vertical_at_first_mechanism"] == 1.3
    assert f["core_ratio_at_first_mechanism"] == pytest.approx(3.0)
    assert f["max_contact_N_at_first_mechanism"] == 50
    assert f["peak_ratio_vertical"] == 1.4 and f["peak_ratio_vertical_shear_strain"] == 0.1
    # G0 over the first increment: 2870 Pa / 1e-5.
    assert f["initial_shear_modulus_Pa"] == pytest.approx(287e6)
    assert f["max_contact_N_at_0p002pct"] == 26 and f["void_ratio_at_0p04pct"] == 0.166
    assert f["max_contact_N_at_10pct"] == 54 and f["void_ratio_at_10pct"] == 0.21
    # Beyond the path's end: no figure.
    assert np.isnan(f["max_contact_N_at_30pct"]) and np.isnan(f["void_ratio_at_30pct"])
    assert f["final_void_ratio"] == 0.24 and f["largest_contact_N"] == 60


def test_path_figures_without_a_mechanism_leave_its_figures_out():
    f = path_figures(_table(shear_strain=[0.0, 1e-5], txy_Pa=[0.0, 1.0]))
    assert np.isnan(f["first_mechanism_shear_strain"]) and np.isnan(f["psi_deg_at_first_mechanism"])
    assert f["initial_shear_modulus_Pa"] == pytest.approx(1e5)


def test_paths_table_keeps_a_failed_path_as_a_row_and_the_spread_counts_the_others():
    ok = _table(shear_strain=[0.0, 1e-5, 2e-5], mechanism=[0, 0, 1], psi_deg=[0, 0, 20.0], txy_Pa=[0, 1, 2])
    other = _table(shear_strain=[0.0, 1e-5, 3e-5], mechanism=[0, 0, 1], psi_deg=[0, 0, 30.0], txy_Pa=[0, 1, 2])
    results = [{"path": 0, "load_N": 268.0, "steps": ok, "failure": None, "seconds": 1.0},
               {"path": 1, "load_N": path_load(268.0, 1), "steps": None, "failure": "planted", "seconds": 0.5},
               {"path": 2, "load_N": path_load(268.0, 2), "steps": other, "failure": "step 9 failed", "seconds": 2.0}]
    table = paths_table(results)
    assert list(table["path"]) == [0, 1, 2]
    assert list(table["completed"]) == [1, 0, 0]
    assert list(table["failure"]) == ["", "planted", "step 9 failed"]
    assert table["load_change"][2] == pytest.approx(2e-12)
    assert np.isnan(table["psi_deg_at_first_mechanism"][1])
    spread = paths_spread(table)
    assert spread["psi_deg_at_first_mechanism"] == {"median": 25.0, "min": 20.0, "max": 30.0, "paths": 2}
    assert spread["first_mechanism_shear_strain"]["min"] == 2e-5
    assert spread["first_mechanism_shear_strain"]["max"] == 3e-5


def test_path_zero_is_the_test_itself_and_a_pool_gives_every_path_as_run_alone():
    strain = 4e-5
    alone = steps_table(list(simple_shear(loose_packing(), QUARTZ, 268.0, strain)))
    serial = shear_paths(loose_packing(), QUARTZ, 268.0, strain, 2)
    pooled = shear_paths(loose_packing(), QUARTZ, 268.0, strain, 2, jobs=2)
    _same_table(serial[0]["steps"], alone)
    for a, b in zip(serial, pooled):
        assert a["path"] == b["path"] and a["load_N"] == b["load_N"] and a["failure"] is b["failure"] is None
        _same_table(a["steps"], b["steps"])
    # Path 1 is loaded otherwise: its forces differ from path 0's, within the area iterations'
    # convergence (1e-6: the loose test settles its areas to 2e-8 apart for loads 1e-12 apart).
    f0, f1 = serial[0]["steps"]["max_contact_N"], serial[1]["steps"]["max_contact_N"]
    assert np.any(f0 != f1)
    assert np.max(np.abs(f1 / f0 - 1)) < 1e-6
    # Paths 1 .. n - 1 alone (a caller that runs path 0 itself).
    later = shear_paths(loose_packing(), QUARTZ, 268.0, strain, 2, first=1)
    assert [r["path"] for r in later] == [1]
    _same_table(later[0]["steps"], serial[1]["steps"])


def test_a_path_that_fails_keeps_its_steps_and_says_why(singular_after):
    singular_after(3)
    (result,) = shear_paths(dense_packing(), QUARTZ, 268.0, 1e-4, 1)
    assert "planted singular lattice" in result["failure"]
    assert list(result["steps"]["step"]) == [0, 1, 2]


@pytest.mark.parametrize("keywords", [{"n_paths": 0}, {"n_paths": 2, "jobs": 0}, {"n_paths": True},
                                      {"n_paths": 2.0}, {"n_paths": 2, "first": -1}])
def test_bad_path_counts_are_refused(keywords):
    n_paths = keywords.pop("n_paths")
    with pytest.raises(InputError):
        shear_paths(loose_packing(), QUARTZ, 268.0, 1e-5, n_paths, **keywords)
