"""Bring any supported frame to a float image in [0, 1] without losing precision."""

import numpy as np

from .._shared.errors import InputError


def to_float_image(image):
    """A 2-D float64 copy of ``image`` scaled to [0, 1] by its dtype's range.

    uint8 is divided by 255, uint16 by 65535; float images are taken as they are
    (values outside [0, 1] are kept). Colour images must be reduced to one
    channel first (``io.select_channel``).
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise InputError(f"image: expected one channel (2-D), got shape {image.shape}; choose a channel")
    if image.size == 0:
        raise InputError("image: empty (no pixels)")
    if image.dtype == np.uint8:
        return image.astype(np.float64) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float64) / 65535.0
    if np.issubdtype(image.dtype, np.integer):
        info = np.iinfo(image.dtype)
        return (image.astype(np.float64) - info.min) / (info.max - info.min)
    if np.issubdtype(image.dtype, np.floating):
        out = image.astype(np.float64)
        if not np.all(np.isfinite(out)):
            raise InputError("image: contains NaN or infinity")
        return out
    raise InputError(f"image: unsupported pixel type {image.dtype}")
