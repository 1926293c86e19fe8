"""Frames for the analysis: channel choice, multi-page TIFF and folders of frames.

Bit depth is kept: uint8 stays uint8, 16-bit stays uint16, float stays float.
"""

from pathlib import Path

import numpy as np

from .._shared.errors import InputError
from .images import IMAGE_SUFFIXES, read_image, read_tiff_pages_opencv

CHANNELS = ("red", "green", "blue", "gray")
_RGB_INDEX = {"red": 0, "green": 1, "blue": 2}


def select_channel(image, channel, *, name="channel"):
    """One channel of an RGB frame (``red``, ``green``, ``blue``) or its ``gray`` mean.

    A grey (2-D) frame is returned as it is for ``gray``; asking it for a colour
    channel is an error (the frame has none). ``gray`` of an RGB frame is the
    unweighted mean, in float64 for integer frames so no precision is lost.
    """
    if channel not in CHANNELS:
        raise InputError(f"{name}: must be one of {', '.join(CHANNELS)}; got {channel!r}")
    image = np.asarray(image)
    if image.ndim == 2:
        if channel != "gray":
            raise InputError(f"{name}: the frame is grey (one channel); use '{name} gray' or give a colour frame")
        return image
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"{name}: expected a grey (H, W) or RGB (H, W, 3) frame, got shape {image.shape}")
    if channel == "gray":
        return image[..., :3].mean(axis=2)
    return image[..., _RGB_INDEX[channel]]


def _tiff_frames(path):
    """``(label, page)`` of each page of a TIFF, read one at a time (a stack of thousands of
    camera frames is never in memory at once); through OpenCV, all at once, for what tifffile
    cannot decode (LZW, deflate without imagecodecs)."""
    import tifffile

    try:
        tif = tifffile.TiffFile(path)
    except Exception as exc:  # tifffile raises several types for corrupt files
        yield from _opencv_tiff_frames(path, exc)
        return
    with tif:
        count = len(tif.pages)
        for k, page in enumerate(tif.pages):
            label = path.name if count == 1 else f"{path.name}[{k}]"
            try:
                data = page.asarray()
            except Exception as exc:
                if k == 0:    # a codec it lacks: every page is in it
                    yield from _opencv_tiff_frames(path, exc)
                    return
                yield label, InputError(f"image {path}: page {k} is not readable ({exc})")
                continue
            yield label, data


def _opencv_tiff_frames(path, exc):
    pages = read_tiff_pages_opencv(path)
    if not pages:
        yield path.name, InputError(f"image {path}: not a readable TIFF ({exc})")
        return
    for k, page in enumerate(pages):
        yield (path.name if len(pages) == 1 else f"{path.name}[{k}]"), page


def iter_frames(path):
    """Yield ``(label, frame)`` for a single image, each page of a multi-page TIFF, or each image in a folder.

    Folders are read in sorted name order; files that are not images are
    skipped. A frame that cannot be read is yielded as ``(label, InputError)``
    so that a batch can report it and go on.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"frames {path}: the folder holds no images ({', '.join(IMAGE_SUFFIXES)})")
        for file in files:
            yield from _frames_of_file(file)
        return
    if not path.exists():
        raise InputError(f"frames {path}: no such file or folder")
    yield from _frames_of_file(path)


def _frames_of_file(path):
    if path.suffix.lower() in (".tif", ".tiff"):
        yield from _tiff_frames(path)
        return
    try:
        frame = read_image(path)
    except InputError as exc:
        yield path.name, exc
        return
    if frame.size == 0:
        yield path.name, InputError(f"image {path}: empty (no pixels)")
        return
    yield path.name, frame
