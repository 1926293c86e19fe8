"""The PeGS2 Step09 loading sequence (four frames): disks followed through it, and G^2 against the
disks' pressures (the analysis's sequence outputs on real frames)."""

import numpy as np
import pytest

from photolattice import io as plio
from photolattice.analysis import g2_pressure_rank_correlation, link_disks

from .test_real_fit import fit_frame

FRAMES = [f"Step09-000{k}" for k in range(1, 5)]


@pytest.fixture(scope="module")
def sequence():
    from .conftest import SHARED_REAL

    folder = SHARED_REAL / "pegs2"
    if not (folder / "Step09-0001.jpg").exists():
        pytest.skip(f"no real frames at {SHARED_REAL} (a fresh clone without ../shared)")
    fitted, reference = [], []
    for k, name in enumerate(FRAMES):
        disks, _ = fit_frame(plio.read_image(folder / f"{name}.jpg"))
        fitted.append(dict(disks, frame=np.full(len(disks["disk"]), k)))
        # Another tool's circles of the same frame (x, y, r, edge; px): an independent detection.
        x, y, r, _ = np.loadtxt(folder / f"{name}_centers.txt", delimiter=",", unpack=True)
        reference.append({"frame": np.full(len(x), k), "disk": np.arange(len(x)), "x_px": x, "y_px": y, "r_px": r})
    return fitted, reference


def _stacked(tables):
    return {key: np.concatenate([t[key] for t in tables]) for key in ("frame", "disk", "x_px", "y_px", "r_px")}


def test_every_disk_is_followed_through_the_sequence_as_the_other_tools_circles_are(sequence):
    fitted, reference = sequence
    ours, report = link_disks(_stacked(fitted))
    theirs, _ = link_disks(_stacked(reference))
    assert [r["new"] for r in report] == [29, 0, 0, 0]        # 29 disks, none lost or started
    # Two detections followed independently name the same disk alike in every frame: our particle
    # p and their particle q, the nearest in frame 0, are each other's nearest in every frame.
    ours_xy = np.column_stack([_stacked(fitted)["x_px"], _stacked(fitted)["y_px"]])
    theirs_xy = np.column_stack([_stacked(reference)["x_px"], _stacked(reference)["y_px"]])
    frame_ours, frame_theirs = _stacked(fitted)["frame"], _stacked(reference)["frame"]
    pairings = []
    for k in range(len(FRAMES)):
        a, b = np.flatnonzero(frame_ours == k), np.flatnonzero(frame_theirs == k)
        distance = np.hypot(*(ours_xy[a, None, :] - theirs_xy[None, b, :]).transpose(2, 0, 1))
        nearest = np.argmin(distance, axis=1)
        # The two detections differ by up to ~5 px (edge fits against integer radii); a quarter of the
        # small disks' radius apart, the nearest circle is the same disk without doubt.
        assert np.max(distance[np.arange(len(a)), nearest]) < 0.25 * 50
        assert len(set(nearest.tolist())) == len(a)
        pairings.append(dict(zip(ours[a].tolist(), theirs[b][nearest].tolist())))
    assert all(p == pairings[0] for p in pairings[1:])


def test_g2_ranks_the_disks_as_their_fitted_pressures_do(sequence):
    fitted, _ = sequence
    rho = [g2_pressure_rank_correlation(disks) for disks in fitted]
    assert min(rho) > 0.9         # measured 0.94-0.96 (2026-12-24)
