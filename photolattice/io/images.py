"""Image encoding and writing, keeping the bit depth (PNG and TIFF: 8 or 16 bit)."""

import contextlib
from io import BytesIO
from pathlib import Path

import cv2
import numpy as np

from .._shared.errors import InputError
from .atomic import atomic_write_bytes

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp")


def encode_image(image, suffix):
    """Encode a 2-D uint8 or uint16 array in the format named by ``suffix``."""
    suffix = suffix.lower()
    image = np.asarray(image)
    if image.ndim != 2:
        raise InputError(f"image: expected a 2-D (grey) array, got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise InputError(f"image: expected uint8 or uint16, got {image.dtype}; choose a bit depth")
    if suffix in (".tif", ".tiff"):
        import tifffile  # shipped with scikit-image

        buffer = BytesIO()
        tifffile.imwrite(buffer, image, photometric="minisblack")
        return buffer.getvalue()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(f"image: unknown format {suffix!r}; use one of {', '.join(IMAGE_SUFFIXES)}")
    if image.dtype == np.uint16 and suffix != ".png":
        raise InputError(f"image: {suffix} holds 8 bits only; write 16-bit images as .png or .tif")
    ok, encoded = cv2.imencode(suffix, image)
    if not ok:
        raise InputError(f"image: OpenCV could not encode {suffix}")
    return encoded.tobytes()


def write_image(path, image):
    """Write an 8- or 16-bit grey image atomically; the suffix picks the format."""
    path = Path(path)
    atomic_write_bytes(path, encode_image(image, path.suffix))


def read_image(path):
    """Read one image file as an array, keeping its bit depth (uint8, uint16 or float).

    Colour images come back as (H, W, 3) in RGB order. For multi-page TIFF and
    folders use :func:`~photolattice.io.iter_frames`; for one channel,
    :func:`~photolattice.io.select_channel`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"image {path}: no such file")
    if path.suffix.lower() in (".tif", ".tiff"):
        import tifffile

        try:
            return tifffile.imread(path)
        except Exception as exc:  # tifffile raises several types; a codec it lacks among them
            pages = read_tiff_pages_opencv(path)
            if not pages:
                raise InputError(f"image {path}: not a readable TIFF ({exc})") from None
            return pages[0]
    with _opencv_quiet():
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(_unreadable(path))
    return _opencv_to_rgb(image)


#: The first bytes of the formats the readers take, for naming what a damaged file is.
_SIGNATURES = ((b"\x89PNG", "PNG"), (b"\xff\xd8", "JPEG"), (b"II*\x00", "TIFF"), (b"MM\x00*", "TIFF"),
               (b"BM", "BMP"))


def _unreadable(path):
    """Why OpenCV returned no image for ``path``, in words a user can act on."""
    size = path.stat().st_size
    with open(path, "rb") as handle:
        head = handle.read(8)
    kind = next((name for signature, name in _SIGNATURES if head.startswith(signature)), None)
    if kind is None:
        return (f"image {path}: not a PNG, TIFF, JPEG or BMP file ({size:,} bytes, none of their signatures); "
                "give one of those")
    return (f"image {path}: a {kind} file ({size:,} bytes) that cannot be decoded: it is truncated or "
            "damaged; copy it again from the camera, or leave it out")


@contextlib.contextmanager
def _opencv_quiet():
    """OpenCV's own log silenced for one read: a damaged file otherwise prints its decoder's
    warnings (libtiff's, libjpeg's) on stderr, before and apart from the error that names it."""
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is None:   # pragma: no cover - an OpenCV built without its logging module
        yield
        return
    level = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        logging.setLogLevel(level)


def _opencv_to_rgb(image):
    """An image as OpenCV reads it (colour in BGR or BGRA order) with colour in RGB order."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB if image.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    return image


def read_tiff_pages_opencv(path):
    """Every page of a TIFF through OpenCV's libtiff (colour pages in RGB order), or [] if it
    cannot read the file.

    The fallback for what tifffile reads only with the optional ``imagecodecs`` package, which
    this project does not install: LZW- and deflate-compressed TIFFs, the usual output of
    OpenCV, Fiji and many camera programs. OpenCV decodes them itself, keeping 16-bit and float.
    """
    with _opencv_quiet():
        ok, pages = cv2.imreadmulti(str(path), flags=cv2.IMREAD_UNCHANGED)
    if not ok:
        return []
    return [_opencv_to_rgb(page) for page in pages]
