"""``photolattice demo``: the closed loop on the seed's Part II dense packing (issue targets)."""

import json

from click.testing import CliRunner

from photolattice_cli import main


def test_demo_closes_the_loop_on_the_dense_packing(tmp_path):
    out = tmp_path / "demo"
    result = CliRunner().invoke(main, ["demo", "--packing", "dense", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("frame.png", "predicted/contacts.csv", "measured_fit/contacts.csv", "measured_roi/contacts.csv",
                 "compare_fit/report.html", "compare_roi/metrics.json"):
        assert (out / "dense" / name).is_file(), name
    fit = json.loads((out / "dense" / "compare_fit" / "metrics.json").read_text())
    # Issue targets with the fit method: median magnitude error <= 3 %, strong-chain overlap >= 95 %.
    # Every disk found: a hexagonal packing with thin rims, where a disk's outline shows only
    # towards its six interstices (edge support ~0.3 with a 3 px edge window, 0.67 with the
    # wide one; a change of the window lost disk 36 once, 2026-12-13).
    assert fit["matched_disks"] == 45, fit["unmatched_predicted_disks"]
    assert fit["magnitude_err_median"] <= 0.03
    assert fit["strong_chain_overlap"] >= 0.95
    summary = json.loads((out / "summary.json").read_text())
    assert summary["results"]["dense"]["roi"]["matched_contacts"] > 0
    # The fit modelled the camera's blur it measured on the frame's disk edges (rendered: 0.8 px),
    # and says so in the analysis's summary.
    measured = json.loads((out / "dense" / "measured_fit" / "summary.json").read_text())
    assert measured["parameters"]["blur_px"] == "auto"
    assert abs(measured["results"]["blur_px"] - 0.8) < 0.1, measured["results"]
    assert "measured" in measured["results"]["blur_px_source"]
    assert abs(summary["results"]["dense"]["fit"]["blur_px"] - measured["results"]["blur_px"]) < 1e-12


def test_demo_refuses_a_fit_blur_that_is_not_a_number_of_pixels(tmp_path):
    result = CliRunner().invoke(main, ["demo", "--packing", "dense", "--fit-blur-px", "soft", "--out",
                                       str(tmp_path / "demo")])
    assert result.exit_code == 2
    assert "--fit-blur-px: expected a number of pixels >= 0 or auto, got 'soft'" in result.output
    assert not (tmp_path / "demo").exists()
