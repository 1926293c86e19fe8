"""Image encoding and writing, keeping the bit depth (PNG and TIFF: 8 or 16 bit)."""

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
