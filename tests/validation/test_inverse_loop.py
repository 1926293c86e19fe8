"""The inverse loop (seed Part I 5.1, recommendation 4) on a real PeGS frame: it runs end to end.

There is no target for the agreement (the model meets these data for the first time; the
numbers are in bench/RESULTS.md). What must hold: every detected disk that a load path holds
on the analysis's contacts is matched (a rattler, a disk with fewer than two, is left out of
the lattice and so unmatched), the prediction carries exactly the measured platen load and is
in equilibrium with it, and the metrics are numbers.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def test_inverse_loop_on_pegs_step09_runs_and_balances(real_data):
    done = subprocess.run([sys.executable, str(REPO / "bench" / "inverse_pegs.py"), "--frames", "1"],
                          capture_output=True, text=True, timeout=600, cwd=REPO)
    assert done.returncode == 0, done.stderr[-2000:]
    row = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(row["dropped_floating"]) <= 2
    assert row["matched_disks"] == 29 - len(row["dropped_floating"])
    assert row["unmatched_disks"] == len(row["dropped_floating"])
    walls = row["wall_loads"]
    assert walls["top"]["predicted_N"] == pytest.approx(row["measured_top_N"], rel=1e-6)
    assert walls["bottom"]["predicted_N"] == pytest.approx(walls["top"]["predicted_N"], rel=1e-6)
    for key in ("rank_correlation", "strong_chain_overlap", "magnitude_err_median", "angle_err_deg_median"):
        assert np.isfinite(row[key])
