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
