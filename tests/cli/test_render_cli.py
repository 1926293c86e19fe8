import json

import numpy as np
import pytest
from click.testing import CliRunner

from photolattice import __version__
from photolattice import io as plio
from photolattice.render import render_scene, scene_from_dict
from photolattice_cli import main


@pytest.fixture
def runner():
    return CliRunner()


def test_group_help_and_version(runner):
    result = runner.invoke(main, ["-h"])
    assert result.exit_code == 0 and "render" in result.output
    result = runner.invoke(main, ["--version"])
    assert result.exit_code == 0 and __version__ in result.output


@pytest.mark.parametrize("name", ["diametral", "four_forces", "chain3"])
@pytest.mark.parametrize("bit_depth, suffix, dtype", [("8", ".png", np.uint8), ("16", ".png", np.uint16),
                                                       ("16", ".tif", np.uint16)])
def test_render_writes_image_and_truth_tables(runner, fixtures_dir, tmp_path, name, bit_depth, suffix, dtype):
    scene_path = fixtures_dir / "scenes" / f"{name}.json"
    out = tmp_path / "out" / f"frame{suffix}"
    result = runner.invoke(main, ["render", str(scene_path), "-o", str(out), "--bit-depth", bit_depth])
    assert result.exit_code == 0, result.output
    spec = json.loads(scene_path.read_text())
    image = plio.read_image(out)
    assert image.shape == tuple(spec["shape"]) and image.dtype == dtype
    expected = render_scene(scene_from_dict(spec), bit_depth=int(bit_depth))
    np.testing.assert_array_equal(image, expected)
    disks = plio.read_table(out.parent / "disks.csv")
    contacts = plio.read_table(out.parent / "contacts.csv")
    assert list(disks["disk"]) == [d["disk"] for d in spec["disks"]]
    assert set(contacts["method"]) == {"truth"}
    for disk in disks["disk"]:
        rows = contacts["disk"] == disk
        assert abs(contacts["fx_N"][rows].sum()) < 1e-6 and abs(contacts["fy_N"][rows].sum()) < 1e-6
    summary = json.loads((out.parent / "summary.json").read_text())
    assert summary["photolattice_version"] == __version__ and str(scene_path) in summary["inputs"]


def test_render_options_blur_noise_rim_seed(runner, fixtures_dir, tmp_path):
    scene = str(fixtures_dir / "scenes" / "diametral.json")
    paths = []
    for k, seed in enumerate(["3", "3", "4"]):
        out = tmp_path / f"r{k}" / "f.png"
        result = runner.invoke(main, ["render", scene, "-o", str(out), "--blur-px", "1.5", "--noise", "0.02",
                                      "--rim-px", "3", "--seed", seed, "--field", "dark"])
        assert result.exit_code == 0, result.output
        paths.append(out)
    a, b, c = (plio.read_image(p) for p in paths)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def broken(tmp_path, fixtures_dir, mutate):
    spec = json.loads((fixtures_dir / "scenes" / "chain3.json").read_text())
    mutate(spec)
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(spec))
    return path


@pytest.mark.parametrize("mutate, needle", [
    (lambda s: s["contacts"][0].update(fx_N=40.0), "not in equilibrium"),
    (lambda s: s["contacts"][3].update(y_px=372.0), "off the rim"),
    (lambda s: s["disks"][0].update(r_px=-60), "scene.disks[0].r_px"),
    (lambda s: s.update(material="kryptonite"), "unknown material"),
    (lambda s: s.pop("disks"), "missing key 'disks'"),
])
def test_bad_scene_exits_2_with_one_line_and_writes_nothing(runner, fixtures_dir, tmp_path, mutate, needle):
    scene = broken(tmp_path, fixtures_dir, mutate)
    out = tmp_path / "out" / "frame.png"
    result = runner.invoke(main, ["render", str(scene), "-o", str(out)])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], result.output
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_malformed_json_and_missing_file(runner, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"shape": [10, 10],')
    result = runner.invoke(main, ["render", str(bad), "-o", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "not valid JSON" in result.output
    result = runner.invoke(main, ["render", str(tmp_path / "none.json"), "-o", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "cannot read" in result.output
    assert not (tmp_path / "x.png").exists()


def test_sixteen_bit_jpeg_is_refused(runner, fixtures_dir, tmp_path):
    result = runner.invoke(main, ["render", str(fixtures_dir / "scenes" / "diametral.json"),
                                  "-o", str(tmp_path / "x.jpg"), "--bit-depth", "16"])
    assert result.exit_code == 2 and "8 bits only" in result.output


def test_render_through_a_leaky_polariscope(runner, fixtures_dir, tmp_path):
    scene_path = fixtures_dir / "scenes" / "four_forces.json"
    out = tmp_path / "leaky.png"
    result = runner.invoke(main, ["render", str(scene_path), "-o", str(out), "--bit-depth", "16",
                                  "--polariscope-leak=-0.2,0.15"])
    assert result.exit_code == 0, result.output
    scene = scene_from_dict(json.loads(scene_path.read_text()))
    np.testing.assert_array_equal(plio.read_image(out), render_scene(scene, bit_depth=16, leak=(-0.2, 0.15)))
    assert not np.array_equal(plio.read_image(out), render_scene(scene, bit_depth=16))
    assert json.loads((tmp_path / "summary.json").read_text())["parameters"]["leak"] == [-0.2, 0.15]
    bad = runner.invoke(main, ["render", str(scene_path), "-o", str(tmp_path / "bad.png"),
                               "--polariscope-leak", "2,0"])
    assert bad.exit_code == 2 and "leak" in bad.output
