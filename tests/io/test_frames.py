import numpy as np
import pytest
import tifffile

from photolattice import InputError
from photolattice import io as plio


def test_select_channel_keeps_depth_and_order():
    rgb = np.zeros((4, 5, 3), dtype=np.uint16)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 100, 2000, 30000
    assert plio.select_channel(rgb, "red").dtype == np.uint16
    assert plio.select_channel(rgb, "green")[0, 0] == 2000
    assert plio.select_channel(rgb, "blue")[0, 0] == 30000
    # The mean of an integer frame's channels in [0, 1], the scale a float frame is read in.
    assert plio.select_channel(rgb, "gray")[0, 0] == pytest.approx((100 + 2000 + 30000) / 3 / 65535)
    grey = np.ones((4, 5), dtype=np.uint8)
    assert plio.select_channel(grey, "gray") is grey
    # A grey frame stored as RGB (a video's, many cameras' PNGs): exactly the grey values / 255.
    values = np.arange(256, dtype=np.uint8).reshape(16, 16)
    as_rgb = plio.select_channel(np.dstack([values] * 3), "gray")
    assert as_rgb.dtype == np.float64 and np.array_equal(as_rgb, values.astype(np.float64) / 255.0)
    floats = np.full((2, 3, 3), 0.25)
    assert np.array_equal(plio.select_channel(floats, "gray"), np.full((2, 3), 0.25))
    with pytest.raises(InputError, match="--fringe-channel: the frame is grey"):
        plio.select_channel(grey, "green", name="--fringe-channel")
    with pytest.raises(InputError, match="one of red, green, blue, gray"):
        plio.select_channel(rgb, "infrared")


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_tiff_single_and_multi_page_keep_depth(tmp_path, dtype):
    pages = np.arange(3 * 6 * 7).reshape(3, 6, 7).astype(dtype)
    tifffile.imwrite(tmp_path / "stack.tif", pages, photometric="minisblack")
    tifffile.imwrite(tmp_path / "one.tif", pages[0])
    frames = list(plio.iter_frames(tmp_path / "stack.tif"))
    assert [label for label, _ in frames] == ["stack.tif[0]", "stack.tif[1]", "stack.tif[2]"]
    assert all(f.dtype == dtype for _, f in frames)
    np.testing.assert_array_equal(frames[2][1], pages[2])
    ((label, frame),) = plio.iter_frames(tmp_path / "one.tif")
    assert label == "one.tif" and frame.dtype == dtype


def _stack_counting_decodes(path, n_pages, monkeypatch):
    """A uint16 stack of ``n_pages`` pages at ``path``, its pages, and the list of the pages
    tifffile decodes from then on (in order)."""
    pages = np.arange(n_pages * 6 * 7).reshape(n_pages, 6, 7).astype(np.uint16)
    tifffile.imwrite(path, pages, photometric="minisblack")
    decoded = []
    real = tifffile.TiffPage.asarray

    def counting(page, *args, **kwargs):
        decoded.append(page.index)
        return real(page, *args, **kwargs)

    monkeypatch.setattr(tifffile.TiffPage, "asarray", counting)
    return pages, decoded


def test_a_tiff_stack_is_read_a_page_at_a_time(tmp_path, monkeypatch):
    # A camera's stack of thousands of pages must not be decoded at once: each page when asked.
    pages, decoded = _stack_counting_decodes(tmp_path / "stack.tif", 5, monkeypatch)
    frames = plio.iter_frames(tmp_path / "stack.tif")
    label, first = next(frames)
    assert label == "stack.tif[0]" and decoded == [0]
    np.testing.assert_array_equal(first, pages[0])
    assert [label for label, _ in frames] == [f"stack.tif[{k}]" for k in range(1, 5)] and decoded == list(range(5))


def test_folder_of_frames_reports_a_bad_frame_and_goes_on(tmp_path):
    image = (np.arange(20 * 30) % 251).reshape(20, 30).astype(np.uint8)
    plio.write_image(tmp_path / "a.png", image)
    (tmp_path / "b.png").write_bytes(b"not a png")
    plio.write_image(tmp_path / "c.png", image.astype(np.uint16) * 200)
    (tmp_path / "notes.txt").write_text("skip me")
    frames = list(plio.iter_frames(tmp_path))
    assert [label for label, _ in frames] == ["a.png", "b.png", "c.png"]
    assert isinstance(frames[1][1], InputError)
    np.testing.assert_array_equal(frames[0][1], image)
    assert frames[2][1].dtype == np.uint16


def test_a_truncated_frame_is_named_as_damaged_without_the_decoders_log(tmp_path, capfd):
    # A frame cut short in copying (a camera card pulled out). The PeGS2 frames are TIFFs named
    # .jpg: OpenCV reads them by content, and on a cut one libtiff logs four lines on stderr
    # before OpenCV returns no image. The error names the file's real format and what to do.
    import tifffile

    image = (np.arange(200 * 300) % 251).reshape(200, 300).astype(np.uint8)
    tifffile.imwrite(tmp_path / "whole.jpg", image)
    (tmp_path / "cut.jpg").write_bytes((tmp_path / "whole.jpg").read_bytes()[:5000])
    capfd.readouterr()
    with pytest.raises(InputError, match=r"cut\.jpg: a TIFF file \(5,000 bytes\) that cannot be decoded: it is "
                                         r"truncated or damaged"):
        plio.read_image(tmp_path / "cut.jpg")
    assert "TIFF" not in capfd.readouterr().err
    np.testing.assert_array_equal(plio.read_image(tmp_path / "whole.jpg"), image)
    (tmp_path / "notes.png").write_text("not an image")
    with pytest.raises(InputError, match="not a PNG, TIFF, JPEG or BMP file"):
        plio.read_image(tmp_path / "notes.png")


def test_missing_and_empty_inputs(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        list(plio.iter_frames(tmp_path / "none.png"))
    with pytest.raises(InputError, match="holds no images"):
        list(plio.iter_frames(tmp_path))


def test_lzw_compressed_tiffs_are_read_without_imagecodecs(tmp_path):
    # OpenCV (like Fiji and many camera programs) writes LZW-compressed TIFFs, which tifffile
    # reads only with the optional imagecodecs package: read through OpenCV then, 16 bits kept,
    # every page, colour in RGB order.
    import cv2

    rng = np.random.default_rng(3)
    grey = rng.integers(0, 65535, (40, 50), dtype=np.uint16)
    single = tmp_path / "lzw.tif"
    assert cv2.imwrite(str(single), grey)
    try:
        tifffile.imread(single)
        compressed_only_with_imagecodecs = False
    except Exception:
        compressed_only_with_imagecodecs = True
    image = plio.read_image(single)
    assert image.dtype == np.uint16 and np.array_equal(image, grey)
    pages = tmp_path / "pages.tif"
    assert cv2.imwritemulti(str(pages), [grey, grey[::-1].copy()])
    frames = list(plio.iter_frames(pages))
    assert [label for label, _ in frames] == ["pages.tif[0]", "pages.tif[1]"]
    assert np.array_equal(frames[1][1], grey[::-1])
    rgb = rng.integers(0, 255, (30, 20, 3), dtype=np.uint8)
    colour = tmp_path / "colour.tif"
    assert cv2.imwrite(str(colour), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert np.array_equal(plio.read_image(colour), rgb)
    # What this test is about: the files are ones tifffile alone cannot read here.
    assert compressed_only_with_imagecodecs


def test_a_selection_keeps_each_frames_number_and_decodes_no_other(tmp_path, monkeypatch):
    pages, decoded = _stack_counting_decodes(tmp_path / "stack.tif", 6, monkeypatch)
    chosen = list(plio.iter_indexed_frames(tmp_path / "stack.tif", plio.FrameSelection.parse("1:6:2")))
    assert [(k, label) for k, label, _ in chosen] == [(1, "stack.tif[1]"), (3, "stack.tif[3]"), (5, "stack.tif[5]")]
    assert decoded == [1, 3, 5]
    np.testing.assert_array_equal(chosen[1][2], pages[3])
    assert plio.count_frames(tmp_path / "stack.tif") == 6 and decoded == [1, 3, 5]
    # Frame numbers run on across a folder's files; a file outside the selection is not opened,
    # and reading stops after the last frame selected.
    folder = tmp_path / "folder"
    folder.mkdir()
    for k in range(4):
        plio.write_image(folder / f"f{k}.png", np.full((3, 4), k, np.uint8))
    opened = []
    from photolattice.io import frames as frames_module

    real_read = frames_module.read_image
    monkeypatch.setattr(frames_module, "read_image", lambda path: opened.append(path.name) or real_read(path))
    got = list(plio.iter_indexed_frames(folder, plio.FrameSelection.parse("1:3")))
    assert [(k, label, int(f[0, 0])) for k, label, f in got] == [(1, "f1.png", 1), (2, "f2.png", 2)]
    assert opened == ["f1.png", "f2.png"]
    assert [k for k, _, _ in plio.iter_indexed_frames(folder, [3, 0])] == [0, 3]
    assert [label for label, _ in plio.iter_frames(folder, plio.FrameSelection.parse("2"))] == ["f2.png"]


@pytest.mark.parametrize("text, start, stop, step", [
    ("0:100:10", 0, 100, 10), ("500:", 500, None, 1), ("::5", 0, None, 5), (":3", 0, 3, 1), ("7", 7, 8, 1),
])
def test_frame_selections_read_as_python_slices(text, start, stop, step):
    selection = plio.FrameSelection.parse(text)
    assert (selection.start, selection.stop, selection.step) == (start, stop, step)
    upto = 30 if stop is None else stop + 5
    assert [k for k in range(upto + 600) if k in selection] == list(range(upto + 600))[slice(start, stop, step)]
    assert plio.FrameSelection.parse(str(selection)).__dict__ == selection.__dict__


@pytest.mark.parametrize("text, message", [
    ("a:b", "whole numbers"), ("1:2:3:4", "START:STOP"), ("", "START:STOP"), ("5:5", "must be past START"),
    ("::0", "STEP must be at least 1"), ("-3:", ">= 0"), ("-1", ">= 0"),
])
def test_bad_frame_selections_say_what_is_expected(text, message):
    with pytest.raises(InputError, match=message):
        plio.FrameSelection.parse(text)
