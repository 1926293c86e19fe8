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
    assert plio.select_channel(rgb, "gray")[0, 0] == pytest.approx((100 + 2000 + 30000) / 3)
    grey = np.ones((4, 5), dtype=np.uint8)
    assert plio.select_channel(grey, "gray") is grey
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


def test_a_tiff_stack_is_read_a_page_at_a_time(tmp_path, monkeypatch):
    # A camera's stack of thousands of pages must not be decoded at once: each page when asked.
    pages = np.arange(5 * 6 * 7).reshape(5, 6, 7).astype(np.uint16)
    tifffile.imwrite(tmp_path / "stack.tif", pages, photometric="minisblack")
    decoded = []
    real = tifffile.TiffPage.asarray

    def counting(page, *args, **kwargs):
        decoded.append(page.index)
        return real(page, *args, **kwargs)

    monkeypatch.setattr(tifffile.TiffPage, "asarray", counting)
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
