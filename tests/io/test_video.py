"""Videos as frames: a lossless film read back pixel for pixel, selections, damaged files."""

import cv2
import numpy as np
import pytest

from photolattice import InputError
from photolattice import io as plio


def _film(path, frames, codec="FFV1"):
    """Write RGB ``frames`` (uint8) to ``path``; skip where this OpenCV cannot write the codec."""
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), 10.0, (width, height))
    if not writer.isOpened():
        pytest.skip(f"this OpenCV cannot write {codec} video")
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


@pytest.fixture
def frames():
    rng = np.random.default_rng(5)
    return [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(7)]


@pytest.mark.parametrize("suffix", [".avi", ".mkv"])
def test_a_lossless_video_is_read_back_pixel_for_pixel_in_rgb_order(tmp_path, frames, suffix):
    path = _film(tmp_path / f"run{suffix}", frames)
    got = list(plio.iter_indexed_frames(path))
    assert [(k, label) for k, label, _ in got] == [(k, f"run{suffix}[{k}]") for k in range(7)]
    for (_, _, frame), written in zip(got, frames):
        assert frame.dtype == np.uint8 and np.array_equal(frame, written)
    assert plio.count_frames(path) == 7
    assert plio.video_frame_rate(path) == pytest.approx(10.0)
    assert np.array_equal(plio.select_channel(got[2][2], "red"), frames[2][..., 0])


def test_a_selection_of_a_video_keeps_the_frames_numbers(tmp_path, frames):
    path = _film(tmp_path / "run.avi", frames)
    got = list(plio.iter_indexed_frames(path, plio.FrameSelection.parse("1::3")))
    assert [k for k, _, _ in got] == [1, 4]
    assert all(np.array_equal(frame, frames[k]) for k, _, frame in got)
    assert [k for k, _, _ in plio.iter_indexed_frames(path, [6, 2])] == [2, 6]
    assert list(plio.iter_indexed_frames(path, plio.FrameSelection.parse("10:"))) == []


def test_a_lossy_video_is_read_too(tmp_path, frames):
    # MPEG-4 changes the pixels (the README says to film losslessly): the frames still come.
    smooth = [np.full((48, 64, 3), 20 * k, np.uint8) for k in range(5)]
    path = _film(tmp_path / "run.mp4", smooth, codec="mp4v")
    got = list(plio.iter_frames(path))
    assert len(got) == 5 and all(f.shape == (48, 64, 3) for _, f in got)
    assert abs(float(got[3][1].mean()) - 60.0) < 3.0


def test_a_truncated_video_gives_its_frames_and_then_says_it_is_cut(tmp_path, frames, capfd):
    path = _film(tmp_path / "whole.avi", frames * 3)
    cut = tmp_path / "cut.avi"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    capfd.readouterr()
    got = list(plio.iter_indexed_frames(cut))
    errors = [(k, f) for k, _, f in got if isinstance(f, Exception)]
    assert len(errors) == 1 and errors[0][0] == len(got) - 1
    assert 0 < errors[0][0] < 21
    assert "truncated or damaged" in str(errors[0][1]) and "of the 21 its header lists" in str(errors[0][1])
    # The frames before the cut are read; only the last of them may be the one the cut went through.
    assert all(np.array_equal(f, (frames * 3)[k]) for k, _, f in got[:-2])
    # A selection that stops before the cut reads clean.
    assert not any(isinstance(f, Exception) for _, _, f in plio.iter_indexed_frames(cut, plio.FrameSelection(0, 3)))
    assert "ffv1" not in capfd.readouterr().err.lower()


def test_a_file_that_is_no_video_is_named_with_what_to_do(tmp_path, capfd):
    junk = tmp_path / "run.mp4"
    junk.write_bytes(b"not a film " * 200)
    capfd.readouterr()
    ((label, error),) = plio.iter_frames(junk)
    assert label == "run.mp4" and isinstance(error, InputError)
    assert "cannot open it (2,200 bytes)" in str(error) and "ffmpeg -i run.mp4 frame_%05d.png" in str(error)
    assert "moov" not in capfd.readouterr().err
