import json

import numpy as np
import pytest

from photolattice import InputError
from photolattice.optics import (
    fringe_order,
    intensity,
    list_materials,
    load_material,
    material_from_dict,
    stress_difference_from_order,
    theoretical_pnd,
)


def test_stress_optic_law_round_trip():
    diff = np.array([0.0, 1e5, 2.5e6])
    order = fringe_order(diff, 0.00635, 16111.7)
    np.testing.assert_allclose(order, diff * 0.00635 / 16111.7)
    np.testing.assert_allclose(stress_difference_from_order(order, 0.00635, 16111.7), diff)


def test_light_and_dark_field_intensity():
    orders = np.array([0.0, 0.25, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(intensity(orders, "light"), [1, 0.5, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(intensity(orders, "dark", peak=2.0), [0, 1, 2, 0, 2], atol=1e-15)
    with pytest.raises(InputError, match="field"):
        intensity(orders, "grey")


def test_presets_in_si_units():
    assert {"psm1", "quartz"} <= set(list_materials())
    psm1 = load_material("psm1")
    # seed Part II Table 1, converted: 92.0 psi-in, 148 lb/in-fringe, 0.25 in, 3.60e5 psi
    assert psm1.fringe_constant_N_per_m == pytest.approx(92.0 * 6894.757 * 0.0254, rel=1e-5)
    assert psm1.pnd_N_per_m == pytest.approx(148.0 * 4.448222 / 0.0254, rel=1e-5)
    assert psm1.thickness_m == pytest.approx(0.00635)
    assert psm1.youngs_modulus_Pa == pytest.approx(3.60e5 * 6894.757, rel=1e-5)
    quartz = load_material("quartz")
    assert quartz.youngs_modulus_Pa == 50e9 and quartz.poisson_ratio == 0.2
    assert quartz.friction_coefficient == 0.5


def test_theoretical_pnd_beside_calibrated():
    psm1 = load_material("psm1")
    assert theoretical_pnd(psm1.fringe_constant_N_per_m) == pytest.approx(np.pi / 2 * 16111.7)
    report = psm1.pnd_report()
    # PHYSICS.md section 3: theory 25,309 N/m, 2.4 % below the calibrated 148 lb/in
    assert "25,919" in report and "25,308" in report and "-2.4%" in report


def test_unknown_material_names_the_presets():
    with pytest.raises(InputError, match="unknown material 'unobtainium'.*psm1"):
        load_material("unobtainium")


def test_material_file_by_path_and_bad_records(tmp_path, fixtures_dir):
    record = json.loads((fixtures_dir / "materials" / "psm1.json").read_text())
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({**record, "name": "mine"}))
    assert load_material(str(path)).name == "mine"
    with pytest.raises(InputError, match="missing key 'mu'"):
        material_from_dict({k: v for k, v in record.items() if k != "mu"})
    with pytest.raises(InputError, match="E_Pa"):
        material_from_dict({**record, "E_Pa": -1})
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_material(str(bad))
