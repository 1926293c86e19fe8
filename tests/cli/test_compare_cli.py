"""``photolattice compare`` and the report: files, metrics, bad input, and the page in a browser."""

import json
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

from photolattice import io as plio
from photolattice_cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A simulate output (loose packing) and a measured folder made from it in image pixels."""
    root = tmp_path_factory.mktemp("compare")
    predicted = root / "predicted"
    result = CliRunner().invoke(main, ["simulate", "--packing", "loose", "--no-plots", "--out", str(predicted), "-q"])
    assert result.exit_code == 0, result.output
    disks = plio.read_table(predicted / "disks.csv")
    contacts = plio.read_table(predicted / "contacts.csv")
    s, top = 8000.0, float(np.max(disks["y_m"] + disks["r_m"]))
    measured = root / "measured"
    measured.mkdir()
    plio.write_table(measured / "disks.csv", {"frame": np.zeros(len(disks["disk"]), int), "disk": disks["disk"],
                                              "x_px": disks["x_m"] * s + 20, "y_px": (top - disks["y_m"]) * s + 20,
                                              "r_px": disks["r_m"] * s})
    factor = 1.0 + 0.02 * np.cos(np.arange(len(contacts["disk"])))  # a few per cent of "measurement" error
    plio.write_table(measured / "contacts.csv", {
        "frame": np.zeros(len(contacts["disk"]), int), "disk": contacts["disk"], "other": contacts["other"],
        "x_px": contacts["x_m"] * s + 20, "y_px": (top - contacts["y_m"]) * s + 20,
        "fx_N": contacts["fx_N"] * factor, "fy_N": -contacts["fy_N"] * factor, "method": ["fit"] * len(factor)})
    return measured, predicted


def test_compare_writes_report_metrics_and_table(folders, tmp_path):
    measured, predicted = folders
    out = tmp_path / "cmp"
    result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--out", str(out)])
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("matched_disks", "unmatched_disks", "matched_contacts", "magnitude_err_median", "magnitude_err_p90",
                "angle_err_deg_median", "rank_correlation", "strong_chain_overlap"):
        assert key in metrics
    assert metrics["matched_disks"] == 96 and metrics["unmatched_disks"] == 0
    assert 0.005 < metrics["magnitude_err_median"] < 0.02
    assert metrics["angle_err_deg_median"] < 1e-6
    # The square packing's contact network on both sides: four contacts a disk.
    assert metrics["network"]["measured"]["coordination"] == metrics["network"]["predicted"]["coordination"] == 4.0
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page
    assert "http://" not in page and "https://" not in page
    assert "The contact network" in page
    table = plio.read_table(out / "contacts.csv")
    assert len(table["disk"]) == metrics["matched_contacts"]


def test_compare_says_where_the_frames_side_walls_carry_another_share_of_the_load(folders, tmp_path):
    measured, predicted = folders
    # As predicted (a few per cent off): no note.
    result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--out", str(tmp_path / "same")])
    assert result.exit_code == 0 and "note:" not in result.output
    assert json.loads((tmp_path / "same" / "metrics.json").read_text())["boundaries_differ"] is False
    # The side walls pressing five times as hard as the lattice's (a frame loaded from the sides too).
    pressed = tmp_path / "pressed"
    pressed.mkdir()
    shutil.copy(measured / "disks.csv", pressed / "disks.csv")
    contacts = plio.read_table(measured / "contacts.csv")
    side = np.isin(np.asarray(contacts["other"]).astype(str), ("left", "right"))
    contacts["fx_N"] = np.where(side, 5.0, 1.0) * contacts["fx_N"]
    plio.write_table(pressed / "contacts.csv", contacts)
    out = tmp_path / "cmp"
    result = CliRunner().invoke(main, ["compare", str(pressed), str(predicted), "--out", str(out)])
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["boundaries_differ"] is True
    assert metrics["lateral_share_measured"] == pytest.approx(5 * metrics["lateral_share_predicted"], rel=0.05)
    assert "note: the frame's side walls carry" in result.output
    assert "Note: the frame&#x27;s side walls carry" in (out / "report.html").read_text()


@pytest.mark.parametrize("extra, message", [(["--step", "7"], "has no step 7"),
                                            (["--shear-strain", "0.3"], "no step at shear strain 0.3")])
def test_compare_refuses_a_missing_step_and_writes_nothing(folders, tmp_path, extra, message):
    measured, predicted = folders
    out = tmp_path / "none"
    result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--out", str(out), *extra])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()


def test_compare_refuses_a_folder_that_is_not_an_output(folders, tmp_path):
    _, predicted = folders
    empty = tmp_path / "empty"
    empty.mkdir()
    result = CliRunner().invoke(main, ["compare", str(empty), str(predicted), "--out", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "no disks.csv" in result.output


def _browser_log(page, tmp_path):
    """Open ``page`` in headless Chromium; its DOM and its log (console and network messages)."""
    args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
            "--virtual-time-budget=3000", "--dump-dom", page.as_uri()]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    return done.stdout, done.stderr


def _problems(log):
    return [line for line in log.splitlines()
            if "CONSOLE" in line or "Failed to load resource" in line or "net::ERR_" in line]


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (.ci/run installs Debian's chromium)")
def test_the_report_renders_in_headless_chromium_with_no_missing_resource_or_console_error(folders, tmp_path):
    measured, predicted = folders
    out = tmp_path / "cmp"
    assert CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--out", str(out)]).exit_code == 0
    dom, log = _browser_log(out / "report.html", tmp_path)
    assert "photolattice comparison" in dom
    assert dom.count("<img") >= 2 and "<table" in dom
    assert _problems(log) == []
    # The check sees what it is for: a page with a missing image and a console error fails it.
    bad = tmp_path / "bad.html"
    bad.write_text('<html><body><img src="missing.png"><script>console.error("planted")</script></body></html>')
    _, bad_log = _browser_log(bad, tmp_path)
    assert _problems(bad_log)


@pytest.mark.parametrize("change, message", [("no_forces", "carry no force"), ("other_packing", "same packing")])
def test_compare_refuses_bad_measurements_with_exit_2_and_no_report(folders, tmp_path, change, message):
    measured, predicted = folders
    bad = tmp_path / "bad"
    bad.mkdir()
    disks = plio.read_table(measured / "disks.csv")
    contacts = plio.read_table(measured / "contacts.csv")
    if change == "no_forces":
        contacts["fx_N"] = np.full(len(contacts["fx_N"]), np.nan)
        contacts["fy_N"] = np.full(len(contacts["fy_N"]), np.nan)
    else:
        rng = np.random.default_rng(0)
        disks["x_px"] = rng.uniform(0, 5000, len(disks["x_px"]))
        disks["y_px"] = rng.uniform(0, 5000, len(disks["y_px"]))
    plio.write_table(bad / "disks.csv", disks)
    plio.write_table(bad / "contacts.csv", contacts)
    out = tmp_path / "cmp"
    result = CliRunner().invoke(main, ["compare", str(bad), str(predicted), "--out", str(out)])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()


def test_compare_takes_the_chosen_frame_of_a_sequence_and_the_analysis_fringe_channel(folders, tmp_path, monkeypatch):
    # A measured sequence of two frames: frame 1 is frame 0 with its disks shifted by 7 px (the
    # same packing filmed again). --frame 1 compares it, with frame 1 of the analysed images and
    # the channel the analysis read its fringes from (green here), not the channels' mean.
    import cv2

    from photolattice_cli import compare as compare_module

    measured, predicted = folders
    disks = plio.read_table(measured / "disks.csv")
    contacts = plio.read_table(measured / "contacts.csv")
    sequence = tmp_path / "sequence"
    sequence.mkdir()

    def two(table):
        moved = {k: np.asarray(v) for k, v in table.items()}
        later = dict(moved, frame=np.ones(len(moved["frame"]), int), x_px=moved["x_px"] + 7.0)
        return {k: np.concatenate([moved[k], later[k]]) for k in moved}

    plio.write_table(sequence / "disks.csv", two(disks))
    plio.write_table(sequence / "contacts.csv", two(contacts))
    frames = tmp_path / "frames"
    frames.mkdir()
    height, width = int(np.max(disks["y_px"] + disks["r_px"])) + 30, int(np.max(disks["x_px"] + disks["r_px"])) + 30
    for k in range(2):
        rgb = np.zeros((height, width, 3), np.uint8)
        rgb[..., 1] = 100 + 50 * k          # the green channel tells the frames apart
        cv2.imwrite(str(frames / f"f{k}.png"), rgb)      # green is channel 1 in BGR too
    (sequence / "summary.json").write_text(json.dumps({"parameters": {"image": str(frames), "fringe_channel": "green"}}))
    seen = {}
    real = compare_module.build_report

    def spy(*args, image=None, **kwargs):
        seen["image"] = image
        return real(*args, image=image, **kwargs)

    monkeypatch.setattr(compare_module, "build_report", spy)
    out = tmp_path / "cmp1"
    result = CliRunner().invoke(main, ["compare", str(sequence), str(predicted), "--frame", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert seen["image"].ndim == 2 and np.all(seen["image"] == 150)
    table = plio.read_table(out / "contacts.csv")
    assert json.loads((out / "metrics.json").read_text())["matched_disks"] == 96
    assert json.loads((out / "summary.json").read_text())["parameters"]["frame"] == 1
    assert len(table["disk"]) > 0
    # The folder of frames given as --image, as the analysis took it.
    seen.clear()
    result = CliRunner().invoke(main, ["compare", str(sequence), str(predicted), "--frame", "1", "--image", str(frames),
                                       "--out", str(tmp_path / "cmp1b")])
    assert result.exit_code == 0, result.output
    assert np.all(seen["image"] == 150)
    # A lossless film of the same two frames: frame 1 of it alone is read.
    film = tmp_path / "run.mkv"
    writer = cv2.VideoWriter(str(film), cv2.VideoWriter_fourcc(*"FFV1"), 5.0, (width, height))
    if writer.isOpened():
        for k in range(2):
            writer.write(cv2.imread(str(frames / f"f{k}.png")))
        writer.release()
        seen.clear()
        result = CliRunner().invoke(main, ["compare", str(sequence), str(predicted), "--frame", "1", "--image",
                                           str(film), "--out", str(tmp_path / "cmp1c")])
        assert result.exit_code == 0, result.output
        assert np.all(seen["image"] == 150)
        film.write_bytes(b"not a film")
        result = CliRunner().invoke(main, ["compare", str(sequence), str(predicted), "--frame", "1", "--image",
                                           str(film), "--out", str(tmp_path / "cmp1d")])
        assert result.exit_code == 2 and "cannot read frame 1" in result.output and "cannot open it" in result.output
        assert not (tmp_path / "cmp1d").exists()
    result = CliRunner().invoke(main, ["compare", str(sequence), str(predicted), "--frame", "4", "--out",
                                       str(tmp_path / "cmp4")])
    assert result.exit_code == 2 and "has frames 0, 1" in result.output
    assert not (tmp_path / "cmp4").exists()


def _measured_sequence(predicted, steps, folder, scale=8000.0):
    """Frames 0, 1, ... made from the predicted ``steps`` in image pixels (y down), as an
    analysis of a filmed test would give them."""
    disks = plio.read_table(predicted / "disks.csv")
    contacts = plio.read_table(predicted / "contacts.csv")
    top = float(np.max(disks["y_m"] + disks["r_m"]))
    tables = {"disks": [], "contacts": []}
    for frame, step in enumerate(steps):
        d_rows = np.asarray(disks["step"]) == step
        c_rows = np.asarray(contacts["step"]) == step
        d = {k: np.asarray(v)[d_rows] for k, v in disks.items()}
        c = {k: np.asarray(v)[c_rows] for k, v in contacts.items()}
        tables["disks"].append({"frame": np.full(len(d["disk"]), frame), "disk": d["disk"],
                                "x_px": d["x_m"] * scale + 20, "y_px": (top - d["y_m"]) * scale + 20,
                                "r_px": d["r_m"] * scale})
        tables["contacts"].append({"frame": np.full(len(c["disk"]), frame), "disk": c["disk"], "other": c["other"],
                                   "x_px": c["x_m"] * scale + 20, "y_px": (top - c["y_m"]) * scale + 20,
                                   "fx_N": c["fx_N"], "fy_N": -np.asarray(c["fy_N"], float),
                                   "method": ["fit"] * len(c["disk"])})
    folder.mkdir()
    for name, parts in tables.items():
        plio.write_table(folder / f"{name}.csv", {k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
    return folder


def test_compare_a_sequence_frame_by_frame_against_the_steps_at_their_strains(sheared_loose, tmp_path):
    # A "filmed" shear test made from the predicted steps 0, 10, 20, 30 in pixels (one frame per
    # 1e-4 of strain), and a fifth frame past the prediction's end: each of the four is matched
    # with the step at its strain and agrees with it exactly; the fifth is said and skipped.
    predicted = sheared_loose
    measured = _measured_sequence(predicted, [0, 10, 20, 30, 30], tmp_path / "measured")
    out = tmp_path / "sequence"
    result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--sequence", "0", "1e-4",
                                       "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "4 of 5 frames compared" in result.output and "skipped: frame 4" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "sequence.csv", "sequence.png", "summary.json"]
    table = plio.read_table(out / "sequence.csv")
    assert list(table["frame"]) == [0, 1, 2, 3, 4] and list(table["step"]) == [0, 10, 20, 30, -1]
    np.testing.assert_allclose(table["step_shear_strain"][:4], [0.0, 1e-4, 2e-4, 3e-4], atol=1e-12)
    assert "beyond the prediction" in str(table["error"][4])
    assert list(table["matched_disks"][:4]) == [96] * 4
    np.testing.assert_allclose(table["magnitude_err_median"][:4], 0.0, atol=1e-9)
    for name in ("mean_force_N", "backbone_coordination", "fabric_anisotropy", "force_anisotropy", "stress_ratio"):
        np.testing.assert_allclose(table[f"measured_{name}"][:4], table[f"predicted_{name}"][:4], rtol=1e-9, atol=1e-12)
    # The sheared steps differ from the unsheared one: the comparison follows the test.
    assert table["predicted_mean_force_N"][3] != table["predicted_mean_force_N"][0]
    # Options that name one frame or step do not go with --sequence; nor a strain per frame <= 0.
    for extra, message in ((["--frame", "1"], "leave out --frame"), (["--step", "2"], "leave out --step")):
        bad = tmp_path / "bad"
        result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--sequence", "0", "1e-4",
                                           "--out", str(bad)] + extra)
        assert result.exit_code == 2 and message in result.output and not bad.exists()
    result = CliRunner().invoke(main, ["compare", str(measured), str(predicted), "--sequence", "0", "0",
                                       "--out", str(tmp_path / "bad0")])
    assert result.exit_code == 2 and "DGAMMA > 0" in result.output


@pytest.fixture(scope="module")
def sheared_loose(tmp_path_factory):
    """A simulate output of the loose packing sheared to 0.03 % (31 steps)."""
    out = tmp_path_factory.mktemp("shear") / "predicted"
    result = CliRunner().invoke(main, ["simulate", "--packing", "loose", "--shear-strain", "0.0003", "--no-plots",
                                       "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    return out
