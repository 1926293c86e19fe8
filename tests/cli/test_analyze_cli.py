"""``photolattice analyze``: files, columns, batches and bad input."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from photolattice import InputError
from photolattice import io as plio
from photolattice.analysis import ANALYSIS_CONTACT_COLUMNS, packing_box
from photolattice.render import render_scene, scene_from_dict, synthetic_scene
from photolattice_cli import main


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    spec = synthetic_scene(6, 90.0, mean_force_N=60.0, rng=21)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=21)
    path = tmp_path_factory.mktemp("frames") / "frame.png"
    plio.write_image(path, image)
    return path, spec


def _two_frames(path, tmp_path, second):
    """A folder of the frame (a.png) and ``second(image)`` (b.png)."""
    folder = tmp_path / "frames"
    folder.mkdir()
    image = plio.read_image(path)
    plio.write_image(folder / "a.png", image)
    plio.write_image(folder / "b.png", second(image))
    return folder


def _args(path, out, spec):
    return ["analyze", str(path), "--radius-range", "75", "140", "--px-per-m", str(spec["px_per_m"]),
            "--out", str(out), "-q"]


def test_analyze_writes_tables_overlay_and_summary(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    result = CliRunner().invoke(main, _args(path, out, spec))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["contacts.csv", "disks.csv", "forces.png", "network.csv",
                                                     "network.png", "overlay.png", "summary.json"]
    contacts = plio.read_table(out / "contacts.csv")
    assert tuple(contacts) == ANALYSIS_CONTACT_COLUMNS + ("particle", "other_particle")
    assert set(np.asarray(contacts["method"]).astype(str)) <= {"roi", "roi-unreadable", "unloaded"}
    disks = plio.read_table(out / "disks.csv")
    assert len(disks["disk"]) == len(spec["disks"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["pnd_source"] == "theoretical pi f_sigma / 2"
    assert summary["results"]["frames"][0]["disks"] == len(spec["disks"])
    # The contact network: one row for the frame. Every disk-disk contact has a row on either
    # side and a wall contact one, so the rows per disk are the geometric coordination number.
    network = plio.read_table(out / "network.csv")
    assert list(network["frame"]) == [0] and list(network["disks"]) == [len(spec["disks"])]
    assert network["geometric_coordination"][0] == pytest.approx(len(contacts["disk"]) / len(disks["disk"]))
    assert network["coordination"][0] <= network["geometric_coordination"][0]
    assert summary["results"]["frames"][0]["network"]["disks"] == len(spec["disks"])


def test_analyze_a_folder_reports_a_bad_frame_and_goes_on(frame, tmp_path):
    path, spec = frame
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "a.png").write_bytes(path.read_bytes())
    (folder / "b.png").write_bytes(b"not a png")
    out = tmp_path / "out"
    result = CliRunner().invoke(main, _args(folder, out, spec))
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["results"]["frames"]) == 1
    assert summary["results"]["failed_frames"][0]["label"] == "b.png"


def test_analyze_a_sequence_draws_each_frame_with_overlays_all(frame, tmp_path):
    # Two frames, the second the first mirrored (another state of the packing): one overlay each,
    # named by frame and file, beside the first frame's overlay.png; none by default.
    path, spec = frame
    folder = _two_frames(path, tmp_path, lambda image: image[:, ::-1].copy())
    out = tmp_path / "all"
    result = CliRunner().invoke(main, _args(folder, out, spec) + ["--overlays", "all"])
    assert result.exit_code == 0, result.output
    drawn = sorted(p.name for p in (out / "overlays").iterdir())
    assert drawn == ["frame_0000_a.png", "frame_0001_b.png"]
    first, second = (plio.read_image(out / "overlays" / name) for name in drawn)
    assert first.shape == second.shape and not np.array_equal(first, second)
    assert (out / "overlay.png").is_file() and not (out / "fits").exists()
    result = CliRunner().invoke(main, _args(folder, tmp_path / "first", spec))
    assert result.exit_code == 0 and not (tmp_path / "first" / "overlays").exists()
    # With the fit, each frame's re-rendered fringes too.
    out = tmp_path / "fits"
    result = CliRunner().invoke(main, _args(folder, out, spec) + ["--overlays", "all", "--method", "fit",
                                                                   "--box-auto"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (out / "fits").iterdir()) == drawn


def test_analyze_a_sequence_follows_each_disk_as_one_particle(frame, tmp_path):
    # The second frame is the first moved 6 px right (its disks numbered in whatever order the
    # detection finds them): each disk keeps its particle, and each contact row names both sides'
    # particles, a wall by its name.
    path, spec = frame
    folder = _two_frames(path, tmp_path, lambda image: np.roll(image, 6, axis=1))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, _args(folder, out, spec)[:-1] + ["--box-auto", "--method", "fit"])
    assert result.exit_code == 0, result.output
    assert f"particles: {len(spec['disks'])} disks followed through 2 frames" in result.output
    disks = plio.read_table(out / "disks.csv")
    assert list(disks)[:3] == ["frame", "disk", "particle"]
    first, second = (np.asarray(disks["frame"]) == f for f in (0, 1))
    for k in np.flatnonzero(second):
        nearest = np.argmin(np.hypot(disks["x_px"][first] - (disks["x_px"][k] - 6.0),
                                     disks["y_px"][first] - disks["y_px"][k]))
        assert disks["particle"][first][nearest] == disks["particle"][k]
    contacts = plio.read_table(out / "contacts.csv")
    particle_of = {(int(f), int(d)): int(p) for f, d, p in zip(disks["frame"], disks["disk"], disks["particle"])}
    walls = 0
    for f, d, o, p, q in zip(contacts["frame"], contacts["disk"], contacts["other"], contacts["particle"],
                             contacts["other_particle"]):
        assert int(p) == particle_of[(int(f), int(d))]
        if str(o).isdigit():
            assert int(q) == particle_of[(int(f), int(o))]
        else:
            assert str(q) == str(o)
            walls += 1
    assert walls > 0
    summary = json.loads((out / "summary.json").read_text())
    assert [r["linked"] for r in summary["results"]["particle_linking"]] == [0, len(spec["disks"])]
    # Each frame's force chains, from that frame's rows alone (compare.force_chains on the written
    # tables); the shifted copy has the same ones, disk by disk.
    from photolattice.compare import force_chains

    for f in (0, 1):
        d, c = np.asarray(disks["frame"]) == f, np.asarray(contacts["frame"]) == f
        expected = force_chains({k: np.asarray(v)[d] for k, v in disks.items()},
                                {k: np.asarray(v)[c] for k, v in contacts.items()})
        np.testing.assert_array_equal(np.asarray(disks["chain"])[d], expected)
    chain_of = {(int(f), int(p)): int(c) for f, p, c in zip(disks["frame"], disks["particle"], disks["chain"])}
    assert all(chain_of[(1, p)] == c for (f, p), c in chain_of.items() if f == 0)
    # The scene's true forces give one chain of three disks; the fitted ones too (in both frames).
    assert sorted(chain_of.values()).count(0) == 6 and max(chain_of.values()) == 0
    # The shifted copy is the same packing: the same contact network, no contact made or broken
    # between the frames, and the same rattlers, particle by particle.
    network = plio.read_table(out / "network.csv")
    assert list(network["frame"]) == [0, 1] and list(network["label"]) == ["a.png", "b.png"]
    assert network["contacts"][0] == network["contacts"][1]
    assert np.isnan(network["contacts_made"][0])
    assert (network["contacts_made"][1], network["contacts_broken"][1]) == (0, 0)
    rattler_of = {(int(f), int(p)): int(r) for f, p, r in zip(disks["frame"], disks["particle"], disks["rattler"])}
    assert all(rattler_of[(1, p)] == r for (f, p), r in rattler_of.items() if f == 0)
    assert sum(rattler_of.values()) == 2 * network["rattlers"][0]
    assert list(network["chains"]) == [1, 1] and list(network["longest_chain"]) == [3, 3]
    # A sequence also gets its frame-by-frame picture; one frame does not.
    assert (out / "sequence.png").is_file()
    assert not (tmp_path / "single").exists()
    result = CliRunner().invoke(main, _args(path, tmp_path / "single", spec))
    assert result.exit_code == 0 and not (tmp_path / "single" / "sequence.png").exists()


def test_a_sequence_is_read_a_frame_at_a_time_and_its_frames_analysed_in_parallel_alike(frame, tmp_path, monkeypatch):
    # Four frames and an unreadable one. Serially, each frame is analysed before the next but one
    # is read (a sequence of thousands must not be held in memory). With --jobs 2 the frames run
    # two at a time, each in its own process, with the same tables and the bad frame reported.
    from photolattice_cli import analyze as analyze_module

    path, spec = frame
    folder = tmp_path / "frames"
    folder.mkdir()
    image = plio.read_image(path)
    for k in range(4):
        plio.write_image(folder / f"f{k}.png", np.roll(image, 3 * k, axis=1))
    (folder / "f2b.png").write_bytes(b"not a png")
    real_iter, real_one, read, seen = plio.iter_indexed_frames, analyze_module._analyse_one, [0], []

    def counting(path, frames=None):
        for item in real_iter(path, frames):
            read[0] += 1
            yield item

    def watched(index, *args):
        seen.append((index, read[0]))
        return real_one(index, *args)

    monkeypatch.setattr(analyze_module.plio, "iter_indexed_frames", counting)
    monkeypatch.setattr(analyze_module, "_analyse_one", watched)
    serial = tmp_path / "serial"
    result = CliRunner().invoke(main, _args(folder, serial, spec))
    assert result.exit_code == 0, result.output
    assert [i for i, _ in seen] == [0, 1, 2, 4] and all(n <= i + 2 for i, n in seen)
    monkeypatch.undo()
    parallel = tmp_path / "parallel"
    result = CliRunner().invoke(main, _args(folder, parallel, spec)[:-1] + ["--jobs", "2"])
    assert result.exit_code == 0, result.output
    assert "frame 3 (f2b.png): skipped" in result.output
    for name in ("disks.csv", "contacts.csv"):
        assert (serial / name).read_bytes() == (parallel / name).read_bytes()
    summary = json.loads((parallel / "summary.json").read_text())
    assert [f["frame"] for f in summary["results"]["frames"]] == [0, 1, 2, 4]
    assert summary["results"]["failed_frames"][0]["label"] == "f2b.png"


@pytest.mark.parametrize("extra, message", [
    (["--disk-channel", "red"], "--disk-channel"),
    (["--radius-range", "50", "20"], "--radius-range"),
    (["--method", "fit", "--polariscope-leak", "0.1"], "--polariscope-leak"),
    (["--method", "fit", "--polariscope-leak", "0.1,x"], "--polariscope-leak"),
    (["--polariscope-leak", "0.1,0.1"], "--method fit"),
    (["--blur-px", "0.8"], "--method fit"),
    (["--method", "fit", "--blur-px", "-1"], "--blur-px"),
    (["--method", "fit", "--blur-px", "sharp"], "--blur-px"),
    (["--blur-px", "auto"], "--method fit"),
])
def test_analyze_usage_errors_exit_2_and_write_nothing(frame, tmp_path, extra, message):
    path, spec = frame
    out = tmp_path / "out"
    result = CliRunner().invoke(main, _args(path, out, spec) + extra)
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not out.exists()


def test_analyze_without_a_scale_names_the_options(frame, tmp_path):
    path, _ = frame
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["analyze", str(path), "--radius-range", "75", "140", "--out", str(out)])
    assert result.exit_code == 2
    assert "--px-per-m or --disk-diameter" in result.output
    assert not out.exists()


def test_analyze_an_unreadable_image_exits_2(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG garbage")
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["analyze", str(bad), "--radius-range", "10", "20", "--px-per-m", "1000",
                                       "--out", str(out)])
    assert result.exit_code == 2
    assert "bad.png" in result.output
    assert not out.exists()


def test_analyze_with_no_disks_in_range_warns_and_writes_empty_tables(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    args = ["analyze", str(path), "--radius-range", "300", "340", "--px-per-m", str(spec["px_per_m"]),
            "--out", str(out)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "no disks found" in result.output
    assert plio.read_table(out / "contacts.csv") == {} or len(plio.read_table(out / "contacts.csv")["disk"]) == 0


def test_analyze_with_the_fit_method_writes_the_re_rendered_frame(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    height, width = spec["shape"]
    result = CliRunner().invoke(main, _args(path, out, spec) + ["--method", "fit", "--box", "12", str(width - 12),
                                                                "12", str(height - 12)])
    assert result.exit_code == 0, result.output
    assert (out / "fit.png").exists()
    contacts = plio.read_table(out / "contacts.csv")
    methods = set(np.asarray(contacts["method"]).astype(str))
    assert methods <= {"fit", "fit-poor", "fit-failed", "unloaded"} and "fit" in methods
    raw = np.column_stack([contacts["fx_raw_N"], contacts["fy_raw_N"]]).astype(float)
    assert np.isfinite(raw[np.asarray(contacts["method"]).astype(str) == "fit"]).all()
    # The polariscope's leak: estimated by default, in the frame's report.
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["polariscope_leak"] == "auto"
    report = summary["results"]["frames"][0]
    assert "polariscope_leak_source" in report and "polariscope_leak_disks" in report


@pytest.mark.parametrize("leak, source", [("none", "none"), ("-0.1,0.05", "given")])
def test_analyze_takes_the_polariscope_leak_given(frame, tmp_path, leak, source):
    path, spec = frame
    out = tmp_path / "out"
    height, width = spec["shape"]
    result = CliRunner().invoke(main, _args(path, out, spec) + ["--method", "fit", "--box", "12", str(width - 12), "12",
                                                                str(height - 12), "--polariscope-leak", leak])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "summary.json").read_text())["results"]["frames"][0]
    assert report["polariscope_leak_source"].startswith(source)
    assert report["polariscope_leak"] == (None if leak == "none" else [-0.1, 0.05])


def test_analyze_fits_with_the_camera_blur_given_and_says_so(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    height, width = spec["shape"]
    result = CliRunner().invoke(main, _args(path, out, spec) + ["--method", "fit", "--box", "12", str(width - 12), "12",
                                                                str(height - 12), "--blur-px", "0.8"])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "summary.json").read_text())["parameters"]["blur_px"] == 0.8
    assert (out / "fit.png").stat().st_size > 0


def test_analyze_measures_the_camera_blur_with_auto_and_reports_it_per_frame(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    height, width = spec["shape"]
    args = _args(path, out, spec)
    args.remove("-q")
    result = CliRunner().invoke(main, args + ["--method", "fit", "--box", "12", str(width - 12), "12",
                                              str(height - 12), "--blur-px", "auto"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["blur_px"] == "auto"
    frame_report = summary["results"]["frames"][0]
    assert frame_report["blur_px"] == pytest.approx(0.8, abs=0.1)      # rendered with 0.8 px
    assert "disk edges" in frame_report["blur_px_source"]
    assert "camera blur 0." in result.output


def test_analyze_box_auto_puts_walls_along_the_disks_and_refuses_a_box_beside_it(frame, tmp_path):
    path, spec = frame
    out = tmp_path / "out"
    result = CliRunner().invoke(main, _args(path, out, spec) + ["--box-auto"])
    assert result.exit_code == 0, result.output
    contacts = plio.read_table(out / "contacts.csv")
    assert set(np.asarray(contacts["other"]).astype(str)) & {"left", "right", "top", "bottom"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["box_px"] == "auto"
    frame_report = summary["results"]["frames"][0]
    disks = plio.read_table(out / "disks.csv")
    x, y, r = (np.asarray(disks[k], float) for k in ("x_px", "y_px", "r_px"))
    # The box turned by the tilt found (the scene's is square to the frame: nearly none).
    tilt = frame_report["box_tilt_deg"]
    assert abs(tilt) < 0.1
    assert frame_report["box_px"] == pytest.approx(list(packing_box({"x_px": x, "y_px": y, "r_px": r}, tilt)))
    both = CliRunner().invoke(main, _args(path, tmp_path / "both", spec) + ["--box-auto", "--box", "0", "1", "0", "1"])
    assert both.exit_code == 2 and "--box-auto" in both.output
    assert not (tmp_path / "both").exists()
    lone_tilt = CliRunner().invoke(main, _args(path, tmp_path / "tilt", spec) + ["--box-tilt", "0.5"])
    assert lone_tilt.exit_code == 2 and "--box" in lone_tilt.output
    assert not (tmp_path / "tilt").exists()


def test_analyze_fit_without_walls_says_so(frame, tmp_path):
    path, spec = frame
    result = CliRunner().invoke(main, _args(path, tmp_path / "out", spec) + ["--method", "fit"])
    assert result.exit_code == 0, result.output
    assert "without walls" in result.output and "--box-auto" in result.output


def test_analyze_with_straight_walls_names_their_contacts_and_draws_them(tmp_path):
    from photolattice.render import rotated_scene

    spec, walls = rotated_scene(synthetic_scene(6, 90.0, mean_force_N=60.0, rng=21), 30.0)
    image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=21)
    path = tmp_path / "turned.tif"
    plio.write_image(path, image)
    out = tmp_path / "out"
    wall_args = [v for wall in walls for v in ["--wall", *(f"{x:.3f}" for x in wall)]]
    result = CliRunner().invoke(main, _args(path, out, spec) + ["--method", "fit"] + wall_args)
    assert result.exit_code == 0, result.output
    assert "without walls" not in result.output
    contacts = plio.read_table(out / "contacts.csv")
    other = set(np.asarray(contacts["other"]).astype(str))
    assert other & {"wall1", "wall2", "wall3", "wall4"} and not other & {"left", "right", "top", "bottom"}
    summary = json.loads((out / "summary.json").read_text())
    assert np.allclose(summary["parameters"]["walls_px"], walls, atol=1e-3)
    bad = CliRunner().invoke(main, _args(path, tmp_path / "bad", spec) + ["--wall", "10", "10", "10.5", "10"])
    assert bad.exit_code == 2 and "--wall" in bad.output and "wall1" in bad.output
    assert not (tmp_path / "bad").exists()


def test_the_misfit_map_removes_each_disks_offset_and_scale():
    from photolattice_cli.analyze import _misfit_map

    rng = np.random.default_rng(4)
    rendered = rng.uniform(0, 1, (60, 120))
    frame = rendered.copy()
    disks = {"x_px": np.array([30.0, 90.0]), "y_px": np.array([30.0, 30.0]), "r_px": np.array([20.0, 25.0])}
    yy, xx = np.mgrid[:60, :120]
    left = (xx - 30) ** 2 + (yy - 30) ** 2 <= 19 ** 2
    frame[left] = 0.2 + 0.5 * rendered[left]            # another offset and scale on one disk
    frame[20, 90] += 0.3                                 # and a misfit on the other
    misfit = _misfit_map(frame, rendered, disks)
    assert np.isnan(misfit[0, 0]) and np.isnan(misfit[30, 60])
    assert np.nanmax(np.abs(misfit[:, :60])) < 1e-12
    assert misfit[20, 90] == pytest.approx(0.3, rel=0.01)


def test_a_large_frame_is_re_rendered_on_every_step_th_pixel_where_the_misfit_stays_that_of_the_frame(monkeypatch):
    # A 3,300 px frame (display step 3) of a disk under four forces, rendered exactly from them:
    # fit.png renders the model on every third pixel, each at the centre of its block, beside
    # the same pixels of the frame, so the misfit is nil as at full size. With the model's pixels
    # not those of the frame (the shift to the block's centre left out of the coordinates) its
    # RMS is 5e-3.
    from photolattice.optics import load_material
    from photolattice.render import render_packing
    from photolattice_cli import analyze as analyze_module

    psm1 = load_material("psm1")
    size, r, px_per_m = 3300, 1200.0, 60000.0
    c = size / 2
    angles = np.radians([90.0, 270.0, 10.0, 190.0])
    points = np.column_stack([c + r * np.cos(angles), c - r * np.sin(angles)])
    inward = (np.array([c, c]) - points) / r
    forces = inward * np.array([120.0, 120.0, 60.0, 60.0])[:, None]
    disks = {"disk": np.array([0]), "x_px": np.array([c]), "y_px": np.array([c]), "r_px": np.array([r]),
             "x_m": np.array([c / px_per_m])}
    contacts = {"disk": np.zeros(4, int), "x_px": points[:, 0], "y_px": points[:, 1], "fx_raw_N": forces[:, 0],
                "fy_raw_N": forces[:, 1], "method": np.array(["fit"] * 4)}
    frame = render_packing((size, size), disks, {"disk": contacts["disk"], "x_px": points[:, 0], "y_px": points[:, 1],
                                                 "fx_N": forces[:, 0], "fy_N": forces[:, 1]},
                           px_per_m=px_per_m, thickness_m=psm1.thickness_m,
                           fringe_constant_N_per_m=psm1.fringe_constant_N_per_m, field="light")
    seen = {}
    real = analyze_module._misfit_map

    def spy(shown, rendered, shown_disks):
        seen["shape"], seen["misfit"] = shown.shape, real(shown, rendered, shown_disks)
        return seen["misfit"]

    monkeypatch.setattr(analyze_module, "_misfit_map", spy)
    analyze_module._refit_png(frame, disks, contacts, field="light", thickness=psm1.thickness_m,
                              fringe_constant=psm1.fringe_constant_N_per_m)
    assert seen["shape"] == (1100, 1100)
    # Away from the load points (where the point-force field is singular) the two agree.
    yy, xx = np.mgrid[:1100, :1100] * 3 + 1
    clear = np.min(np.hypot(xx[..., None] - points[:, 0], yy[..., None] - points[:, 1]), axis=-1) > 0.1 * r
    misfit = seen["misfit"][clear & np.isfinite(seen["misfit"])]
    assert misfit.size > 400000 and np.sqrt(np.mean(misfit ** 2)) < 1e-6


def test_a_weak_frame_in_a_batch_takes_the_leak_the_other_frames_estimated(tmp_path):
    leak = (-0.2, 0.15)
    folder = tmp_path / "frames"
    folder.mkdir()
    specs = []
    for name, force, seed in (("a.png", 60.0, 17), ("b.png", 2.0, 5)):
        spec = synthetic_scene(8 if force < 10 else 20, 70.0, mean_force_N=force, rng=seed)
        image = render_scene(scene_from_dict(spec), bit_depth=16, rim_px=3.0, blur_px=0.8, noise=0.01, rng=seed,
                             leak=leak)
        plio.write_image(folder / name, image)
        specs.append(spec)
    assert specs[0]["px_per_m"] == specs[1]["px_per_m"]
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["analyze", str(folder), "--radius-range", "60", "105", "--px-per-m",
                                       str(specs[0]["px_per_m"]), "--out", str(out), "-q", "--method", "fit",
                                       "--box-auto"])
    assert result.exit_code == 0, result.output
    strong, weak = json.loads((out / "summary.json").read_text())["results"]["frames"]
    assert strong["polariscope_leak_source"].endswith("applied")
    np.testing.assert_allclose(strong["polariscope_leak"], leak, atol=0.02)
    assert weak["polariscope_leak_source"].startswith("not estimated")
    assert weak["polariscope_leak_source"].endswith("the median of the 1 other frames")
    assert weak["polariscope_leak"] == strong["polariscope_leak"]


def test_frames_analysed_again_are_read_in_one_pass(tmp_path, monkeypatch):
    # The weak frames of a long sequence take the batch's leak: they are read again together, in
    # one pass over the folder, not the folder once per frame.
    from photolattice_cli import analyze as analyze_module

    for k in range(5):
        plio.write_image(tmp_path / f"f{k}.png", np.full((8, 9), 10 * k, np.uint8))
    passes = []
    real = plio.iter_indexed_frames

    def counting(path, frames=None):
        passes.append(path)
        return real(path, frames)

    monkeypatch.setattr(analyze_module.plio, "iter_indexed_frames", counting)
    frames = analyze_module._Frames(tmp_path)
    again = list(frames.again([3, 1, 7]))
    assert [(k, label, int(frame[0, 0])) for k, label, frame in again[:2]] == [(1, "f1.png", 10), (3, "f3.png", 30)]
    assert again[2][0] == 7 and isinstance(again[2][2], InputError)     # no such frame: said, not skipped
    assert len(passes) == 2            # the first look (frames 0 and 1) and the one pass again


def test_analyze_a_video_as_its_frames_and_a_selection_of_them(frame, tmp_path):
    # A lossless film of three states of the packing gives the tables a folder of the same
    # frames as grey PNGs gives (the video's RGB frames read as the grey ones, v / 255); with
    # --frames, only the frames chosen, each under its own number.
    import cv2

    path, spec = frame
    image = np.round(plio.read_image(path) / 257.0).astype(np.uint8)
    states = [np.roll(image, 4 * k, axis=1) for k in range(3)]
    folder = tmp_path / "pngs"
    folder.mkdir()
    film = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(film), cv2.VideoWriter_fourcc(*"FFV1"), 5.0, image.shape[::-1])
    if not writer.isOpened():
        pytest.skip("this OpenCV cannot write FFV1 video")
    for k, state in enumerate(states):
        plio.write_image(folder / f"f{k}.png", state)
        writer.write(cv2.cvtColor(state, cv2.COLOR_GRAY2BGR))
    writer.release()
    results = {}
    for name, source, extra in (("pngs", folder, []), ("video", film, []), ("some", film, ["--frames", "1:"])):
        out = tmp_path / name
        result = CliRunner().invoke(main, _args(source, out, spec) + extra)
        assert result.exit_code == 0, result.output
        results[name] = out
    for table in ("disks.csv", "contacts.csv"):
        assert (results["pngs"] / table).read_bytes() == (results["video"] / table).read_bytes()
    summary = json.loads((results["video"] / "summary.json").read_text())
    assert [f["label"] for f in summary["results"]["frames"]] == ["run.avi[0]", "run.avi[1]", "run.avi[2]"]
    some = plio.read_table(results["some"] / "contacts.csv")
    every = plio.read_table(results["video"] / "contacts.csv")
    assert sorted(set(np.asarray(some["frame"]).tolist())) == [1, 2]
    later = np.asarray(every["frame"]) >= 1
    np.testing.assert_array_equal(np.asarray(some["fx_N"], float), np.asarray(every["fx_N"], float)[later])
    summary = json.loads((results["some"] / "summary.json").read_text())
    assert summary["parameters"]["frames"] == "1:"
    network = plio.read_table(results["some"] / "network.csv")
    assert list(network["frame"]) == [1, 2]
    # Each frame's time from the film's own rate (5 per second); images have none unless given.
    assert summary["parameters"]["frame_rate_hz"] == pytest.approx(5.0)
    np.testing.assert_allclose(network["time_s"], [0.2, 0.4])
    assert [f["time_s"] for f in summary["results"]["frames"]] == pytest.approx([0.2, 0.4])
    assert "time_s" not in plio.read_table(results["pngs"] / "network.csv")
    out = tmp_path / "rated"
    result = CliRunner().invoke(main, _args(folder, out, spec) + ["--frames", "2", "--frame-rate", "1000"])
    assert result.exit_code == 0, result.output
    np.testing.assert_allclose(plio.read_table(out / "network.csv")["time_s"], [0.002])
    result = CliRunner().invoke(main, _args(folder, tmp_path / "norate", spec) + ["--frame-rate", "0"])
    assert result.exit_code == 2 and "--frame-rate" in result.output and not (tmp_path / "norate").exists()
    # A selection past the film's end, and one that is not a selection: exit 2, nothing written.
    for frames, message in (("5:", "selects none of the 3 frame(s)"), ("1-3", "whole numbers")):
        out = tmp_path / f"bad{frames}"
        result = CliRunner().invoke(main, _args(film, out, spec) + ["--frames", frames])
        assert result.exit_code == 2 and message in result.output and not out.exists()
