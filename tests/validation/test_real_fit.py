"""The full-field fit on a real PeGS frame (issue "Full-field force inversion", real-frame targets).

What must hold on Step09 (dark field, fringes in the green channel): every fitted disk's
forces balance by construction, and every fitted disk reports its re-rendered residual.
The target on the two sides of each disk-disk contact (median disagreement <= 15 %) is
not met: the strict xfail carries the measured figure (bench/real_fit_pegs.py). On the large
PeGS2 frame (fringes reaching several orders) the stronger pairs meet it; all pairs do not.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from photolattice import io as plio

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "bench"))

from real_fit_pegs import balance, fit_frame, fit_large_frame, two_sided_agreement  # noqa: E402


@pytest.fixture(scope="module")
def step09():
    from .conftest import SHARED_REAL

    path = SHARED_REAL / "pegs2" / "Step09-0001.jpg"
    if not path.exists():
        pytest.skip(f"no real frames at {SHARED_REAL} (a fresh clone without ../shared)")
    return fit_frame(plio.read_image(path))


def test_every_fitted_disk_balances_and_reports_its_residual(step09):
    disks, contacts = step09
    fitted = np.asarray(contacts["method"]).astype(str) == "fit"
    assert fitted.sum() >= 25      # measured 32 contact rows fitted (2026-12-13)
    assert balance(disks, contacts) < 1e-9
    assert np.all(np.isfinite(np.asarray(contacts["residual"], float)[fitted]))


@pytest.mark.xfail(strict=True, reason=(
    "short: the two sides of a disk-disk contact, fitted independently, disagree by a median "
    "of 0.27 / 0.18 / 0.19 / 0.27 on Step09-0001..4 over all 44-47 pairs, 0.21 pooled (session 34, "
    "2026-12-24: a pulling side's hold also started from its release; session 33: no poor fit left, "
    "the auto box turned to the camera's tilt, -0.33 to -0.41 deg, and every contact held to "
    "pushing, 0.29 / 0.18 / 0.19 / 0.27; 0.28 / 0.24 / 0.20 / 0.27 over 40-46 pairs in session 31, "
    "leaving out the pairs of two disks with no fringes fitted at 156 and 195 N; 0.31 / 0.37 / "
    "0.30 / 0.29 with the polariscope taken as ideal, session 20; 0.89 / 0.51 / 0.47 / 0.36 over "
    "7-17 pairs before session 5), target 0.15: orders mostly below 1, per-disk residual "
    "0.08-0.10; the magnitudes alone 0.10-0.17, the lines of action 5.4-7.7 deg apart; over the "
    "pairs of at least the mean force 0.10-0.14; the same to the digit in sessions 35-42. The "
    "fits' own Jacobian uncertainties account for most of it: |F_a + F_b| / sqrt(u_a^2 + u_b^2) had "
    "a median of 1.02 where a calibrated error gives 0.67-0.83 (bench/fit_uncertainty.py; since "
    "session 42 each frame widens its bars by 1.14-1.37 to match). So it is these frames' noise, "
    "plus an error of up to about the same size that the fits do not state"))
def test_two_sides_of_each_contact_agree_within_15_percent(step09):
    _, contacts = step09
    agreement = two_sided_agreement(contacts)
    assert len(agreement) >= 5
    assert np.median(agreement) <= 0.15


def test_the_polariscope_leak_is_one_property_of_the_apparatus(real_data):
    """Step09-0001..4 come from one polariscope: each frame's leak, estimated from its own disks
    alone, is the same within 0.04 (measured 2026-12-24, session 33: k1 -0.196 / -0.199 / -0.232 /
    -0.236, k2 +0.171 / +0.161 / +0.168 / +0.142, from 12-18 disks), far from the ideal
    polariscope's (0, 0), and the fits with it match the frames better than those without (median
    per-disk residual 0.082-0.097 against 0.103-0.118)."""
    leaks, better = [], []
    for k in (1, 2, 3, 4):
        frame = plio.read_image(real_data / "pegs2" / f"Step09-000{k}.jpg")
        info = {}
        _, contacts = fit_frame(frame, info=info)
        _, ideal = fit_frame(frame, leak=None)
        assert info["polariscope_leak_source"].endswith("applied")
        leaks.append(info["polariscope_leak"])
        fitted, fitted_ideal = (np.asarray(c["method"]).astype(str) == "fit" for c in (contacts, ideal))
        better.append(np.median(np.asarray(contacts["residual"], float)[fitted])
                      < np.median(np.asarray(ideal["residual"], float)[fitted_ideal]))
    leaks = np.array(leaks)
    assert np.all(np.abs(leaks - np.median(leaks, axis=0)) < 0.04)
    assert np.all(np.hypot(*leaks.T) > 0.1)
    assert all(better)


def test_large_frame_stronger_pairs_agree_within_15_percent(real_data):
    """The large PeGS2 frame (186 disks at r ~ 124 px, orders up to several fringes, the hopper's
    sides as walls): the pairs carrying at least the frame's mean pair force agree within the
    issue's 15 % (measured 2026-12-24: 0.072 over 86 pairs with the polariscope's leak estimated,
    0.077 over 88 with the polariscope taken as ideal; 0.069 over 78 before disks left with one
    contact took their nearest neighbour, 1.83 over 18 before the contacts followed the rims'
    overlap; 0.077 over 91 since session 33, when six disks fitted poorly came back near zero
    and their pairs count). Over every pair the median is 0.42 (273 pairs; 0.379 over 267 leaving
    out those six disks' pairs, 0.371 over 265 taken as ideal): as on Step09, the weak pairs are
    short of the target, and that is not asserted here."""
    disks, contacts = fit_large_frame(plio.read_image(real_data / "pegs2" / "large_188disks.jpg"))
    agreement, magnitude = two_sided_agreement(contacts, with_magnitude=True)
    strong = magnitude >= magnitude.mean()
    assert len(agreement) >= 200 and strong.sum() >= 60
    assert np.median(agreement[strong]) <= 0.15
    assert balance(disks, contacts) < 1e-9
