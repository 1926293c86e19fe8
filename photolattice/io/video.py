"""Video files (AVI, MP4, MOV, MKV, ...) as frames, read one at a time through OpenCV's FFmpeg.

A polariscope filmed with a video camera gives a video, not a stack of images. Its frames are
8-bit, and most codecs are lossy: H.264 and MPEG-4 smooth the fine fringes near a contact
that the fit and the ROI method read. A lossless codec (FFV1, or uncompressed AVI) keeps every
pixel; the README says so where it lists the formats.
"""

import os
from pathlib import Path

import cv2

from .._shared.errors import InputError
from .images import _opencv_quiet, _opencv_to_rgb

#: The suffixes read as videos (any container OpenCV's FFmpeg opens would do; these are the
#: ones cameras and lab software write).
VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv", ".webm")


# FFmpeg's own log (a damaged file's "moov atom not found", "slice pointer chain broken") goes
# to stderr before and apart from the error that names the file; OpenCV's FFmpeg backend reads
# its level from here when it starts. A level the user set is kept.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")   # AV_LOG_QUIET


def _backend():
    """FFmpeg where this OpenCV has it (every opencv-python wheel does), else OpenCV's choice."""
    registry = getattr(cv2, "videoio_registry", None)
    if registry is not None and registry.hasBackend(cv2.CAP_FFMPEG):
        return cv2.CAP_FFMPEG
    return cv2.CAP_ANY   # pragma: no cover - an OpenCV built without FFmpeg


def _open(path):
    with _opencv_quiet():
        capture = cv2.VideoCapture(str(path), _backend())
    if not capture.isOpened():
        capture.release()
        raise InputError(
            f"video {path}: OpenCV's FFmpeg cannot open it ({path.stat().st_size:,} bytes): it is damaged, "
            f"or in a codec this OpenCV lacks; convert it to a TIFF stack or to PNG frames "
            f"(ffmpeg -i {path.name} frame_%05d.png) and analyse those")
    return capture


def _header(path, prop):
    """One property of the video's header (``cv2.CAP_PROP_*``), as OpenCV reads it."""
    capture = _open(Path(path))
    try:
        return float(capture.get(prop))
    finally:
        capture.release()


def video_frame_count(path):
    """The number of frames the video's header lists (0 where it lists none)."""
    return max(int(_header(path, cv2.CAP_PROP_FRAME_COUNT)), 0)


def video_frame_rate(path):
    """Frames per second as the video's header gives it, or None where it gives none."""
    rate = _header(path, cv2.CAP_PROP_FPS)
    return rate if rate > 0 and rate == rate and rate < 1e7 else None


def video_frames(path, first_index, wanted):
    """``(label, frame)`` of every frame of the video at ``path``, in order.

    ``frame`` is the frame as an RGB uint8 array where ``wanted(first_index + k)`` (k its place
    in the video), None otherwise: such a frame is passed over without being converted
    (``grab``), so a selection of every tenth frame of a long film converts a tenth of it. A
    video that cannot be opened gives one ``(label, InputError)``; frames the header lists but
    that cannot be decoded (a truncated file) give one more, at the first of them.
    """
    path = Path(path)
    try:
        capture = _open(path)
    except InputError as exc:
        yield path.name, exc
        return
    try:
        listed = max(int(capture.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
        k = 0
        while True:
            label = f"{path.name}[{k}]"
            if wanted(first_index + k):
                with _opencv_quiet():
                    ok, frame = capture.read()
                if not ok:
                    break
                yield label, _opencv_to_rgb(frame)
            else:
                with _opencv_quiet():
                    ok = capture.grab()
                if not ok:
                    break
                yield label, None
            k += 1
    finally:
        capture.release()
    if k == 0 and listed == 0:
        yield path.name, InputError(f"video {path}: holds no frames")
    elif k < listed:
        # The header's count is the container's own (frames x rate for some); a film cut
        # short in copying stops decoding early. Said once, at the first frame lost.
        lost = any(wanted(first_index + j) for j in range(k, listed))
        if lost:
            yield f"{path.name}[{k}]", InputError(
                f"video {path}: frames {k} to {listed - 1} of the {listed} its header lists cannot be decoded: "
                "the file is truncated or damaged; copy it again, or analyse the frames before them (--frames)")
