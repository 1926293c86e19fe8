"""Frames for the analysis: channel choice, multi-page TIFF, videos, folders of frames, and a
selection of them (``--frames START:STOP:STEP``).

Bit depth is kept: uint8 stays uint8, 16-bit stays uint16, float stays float.
"""

from pathlib import Path

import numpy as np

from .._shared.errors import InputError
from .images import IMAGE_SUFFIXES, read_image, read_tiff_pages_opencv
from .video import VIDEO_SUFFIXES, video_frame_count, video_frames

CHANNELS = ("red", "green", "blue", "gray")
_RGB_INDEX = {"red": 0, "green": 1, "blue": 2}


def select_channel(image, channel, *, name="channel"):
    """One channel of an RGB frame (``red``, ``green``, ``blue``) or its ``gray`` mean.

    A grey (2-D) frame is returned as it is for ``gray``; asking it for a colour
    channel is an error (the frame has none). ``gray`` of an RGB frame is the
    unweighted mean, for integer frames in float64 (so no precision is lost) and scaled
    by the type's range to [0, 1], the scale float frames are read in: the analysis takes a
    float frame as it is, and a mean of 8-bit values left at 0-255 reached it as if it were
    255 times brighter. So a grey frame stored as RGB (every video, many cameras' PNGs)
    gives exactly the grey frame's values, v / 255.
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
        mean = image[..., :3].mean(axis=2)
        if np.issubdtype(image.dtype, np.integer):
            info = np.iinfo(image.dtype)
            mean = (mean - info.min) / (info.max - info.min)
        return mean
    return image[..., _RGB_INDEX[channel]]


class FrameSelection:
    """Frames ``start:stop:step`` of a sequence: Python's slice rules on the frames' places
    (0-based, ``stop`` left out, None for no end). Frames are numbered in the whole sequence,
    so a selection keeps each frame's own number (the ``frame`` column of the tables).
    """

    def __init__(self, start=0, stop=None, step=1):
        for name, value in (("START", start), ("STOP", stop), ("STEP", step)):
            if value is not None and (not isinstance(value, (int, np.integer)) or value < 0):
                raise InputError(f"--frames: {name} must be a whole number >= 0, got {value!r}")
        if step < 1:
            raise InputError("--frames: STEP must be at least 1")
        if stop is not None and stop <= start:
            raise InputError(f"--frames: STOP ({stop}) must be past START ({start}); STOP is left out, as in Python")
        self.start, self.stop, self.step = int(start), None if stop is None else int(stop), int(step)

    @classmethod
    def parse(cls, text):
        """``"START:STOP:STEP"`` with any part left empty (``"100:"``, ``"::10"``), or one
        frame's number (``"7"``)."""
        parts = str(text).strip().split(":")
        if len(parts) > 3 or not "".join(parts).strip():
            raise InputError(f"--frames: expected START:STOP or START:STOP:STEP (e.g. 0:100:10), got {text!r}")
        try:
            numbers = [None if not p.strip() else int(p) for p in parts]
        except ValueError:
            raise InputError(f"--frames: expected whole numbers in START:STOP:STEP, got {text!r}") from None
        if len(numbers) == 1:
            if numbers[0] is None or numbers[0] < 0:
                raise InputError(f"--frames: a frame's number must be >= 0, got {text!r}")
            return cls(numbers[0], numbers[0] + 1)
        start, stop, step = (numbers + [None])[:3]
        return cls(0 if start is None else start, stop, 1 if step is None else step)

    def __contains__(self, k):
        return k >= self.start and (self.stop is None or k < self.stop) and (k - self.start) % self.step == 0

    def past(self, k):
        """Whether no frame from ``k`` on is selected."""
        return self.stop is not None and k >= self.stop

    def __str__(self):
        stop = "" if self.stop is None else str(self.stop)
        return f"{self.start}:{stop}" + (f":{self.step}" if self.step != 1 else "")


def _as_selection(frames):
    """``frames`` (None, a FrameSelection, or frame numbers) as ``(wanted(k), past(k))``."""
    if frames is None:
        return (lambda k: True), (lambda k: False)
    if isinstance(frames, FrameSelection):
        return frames.__contains__, frames.past
    chosen = {int(k) for k in frames}
    last = max(chosen, default=-1)
    return chosen.__contains__, (lambda k: k > last)


def _tiff_frames(path, first_index, wanted):
    """``(label, page)`` of each page of a TIFF, read one at a time (a stack of thousands of
    camera frames is never in memory at once), a page not ``wanted`` as None without decoding
    it; through OpenCV, all at once, for what tifffile cannot decode (LZW, deflate without
    imagecodecs)."""
    import tifffile

    try:
        tif = tifffile.TiffFile(path)
    except Exception as exc:  # tifffile raises several types for corrupt files
        yield from _opencv_tiff_frames(path, exc, first_index, wanted)
        return
    with tif:
        count = len(tif.pages)
        decoded_one = False
        for k, page in enumerate(tif.pages):
            label = path.name if count == 1 else f"{path.name}[{k}]"
            if not wanted(first_index + k):
                yield label, None
                continue
            try:
                data = page.asarray()
            except Exception as exc:
                if not decoded_one:    # a codec it lacks: every page is in it
                    yield from _opencv_tiff_frames(path, exc, first_index, wanted, skip=k)
                    return
                yield label, InputError(f"image {path}: page {k} is not readable ({exc})")
                continue
            decoded_one = True
            yield label, data


def _opencv_tiff_frames(path, exc, first_index, wanted, skip=0):
    """The pages of a TIFF through OpenCV (which decodes them all at once), from page ``skip``
    on (the pages before are the caller's, passed over), a page not ``wanted`` as None."""
    pages = read_tiff_pages_opencv(path)
    if not pages:
        yield path.name, InputError(f"image {path}: not a readable TIFF ({exc})")
        return
    for k in range(skip, len(pages)):
        label = path.name if len(pages) == 1 else f"{path.name}[{k}]"
        yield label, pages[k] if wanted(first_index + k) else None


def iter_frames(path, frames=None):
    """Yield ``(label, frame)`` for a single image, each page of a multi-page TIFF, each frame
    of a video, or each image in a folder.

    Folders are read in sorted name order; files that are not images are
    skipped. A frame that cannot be read is yielded as ``(label, InputError)``
    so that a batch can report it and go on. ``frames`` (a :class:`FrameSelection` or frame
    numbers) keeps only those frames; :func:`iter_indexed_frames` also gives each its number.
    """
    for _, label, frame in iter_indexed_frames(path, frames):
        yield label, frame


def iter_indexed_frames(path, frames=None):
    """Yield ``(index, label, frame)`` for the frames of ``path`` (as :func:`iter_frames`),
    ``index`` each frame's number in the whole sequence.

    Frames left out by ``frames`` are passed over without being decoded (a TIFF page is not
    read, a video frame not converted, a folder's file not opened), and reading stops after the
    last selected frame.
    """
    wanted, past = _as_selection(frames)
    index = 0
    for file in _files(Path(path)):
        for label, frame in _frames_of_file(file, index, wanted):
            if past(index):
                return
            if frame is not None:
                yield index, label, frame
            index += 1


def count_frames(path):
    """How many frames :func:`iter_frames` gives for ``path`` (for a video, as many as its
    header lists), without decoding any."""
    total = 0
    for file in _files(Path(path)):
        suffix = file.suffix.lower()
        if suffix in (".tif", ".tiff"):
            total += sum(1 for _ in _tiff_frames(file, 0, lambda k: False))
        elif suffix in VIDEO_SUFFIXES:
            try:
                total += video_frame_count(file)
            except InputError:
                total += 1    # reported as one unreadable frame
        else:
            total += 1
    return total


def _files(path):
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"frames {path}: the folder holds no images ({', '.join(IMAGE_SUFFIXES)})")
        return files
    if not path.exists():
        raise InputError(f"frames {path}: no such file or folder")
    return [path]


def _frames_of_file(path, first_index, wanted):
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        yield from _tiff_frames(path, first_index, wanted)
        return
    if suffix in VIDEO_SUFFIXES:
        yield from video_frames(path, first_index, wanted)
        return
    if not wanted(first_index):
        yield path.name, None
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
