"""Bring any supported frame to a float image in [0, 1] without losing precision, and sample it."""

import functools

import cv2
import numpy as np
from scipy import ndimage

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


def frame_percentiles(image, percents):
    """``np.percentile(to_float_image(image), percents)`` (linear interpolation), the same
    numbers; for an 8- or 16-bit frame from a histogram of its integer values.

    The percentiles of a whole frame (contrast, stretch) cost a partition of its floats: 11.7 ms
    on an 817 x 817 frame, against 3.9 ms for the histogram, whose order statistics are the same
    pixel values, interpolated as NumPy does.
    """
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16) or image.ndim != 2 or image.size == 0:
        return np.percentile(to_float_image(image), percents)
    return _integer_percentiles(image, percents, 255.0 if image.dtype == np.uint8 else 65535.0)


def _integer_percentiles(values, percents, scale):
    """Percentiles of non-negative integers divided by ``scale``, as np.percentile gives them
    for ``values / scale``: the order statistics from cumulative counts, then NumPy's lerp."""
    cumulative = np.cumsum(np.bincount(values.ravel()))
    n = int(cumulative[-1])
    virtual = (n - 1) * (np.asarray(percents, dtype=np.float64) / 100)
    below = np.floor(virtual)
    above = np.minimum(below + 1, n - 1)
    # The value of rank k (from 0) is the first whose cumulative count exceeds k.
    low = np.searchsorted(cumulative, below, side="right").astype(np.float64) / scale
    high = np.searchsorted(cumulative, above, side="right").astype(np.float64) / scale
    gamma = virtual - below
    # numpy's _lerp: a + (b - a) t, and b - (b - a) (1 - t) where t >= 0.5.
    difference = high - low
    return np.where(gamma >= 0.5, high - difference * (1 - gamma), low + difference * gamma)


def frame_noise(image, float_image):
    """Pixel noise of a frame: 1.4826 x the median absolute difference of horizontal neighbours
    over sqrt(2) (robust to edges), in the units of ``float_image`` (the frame by
    :func:`to_float_image`). For an 8- or 16-bit frame the median comes from a histogram of
    the integer differences (equal to the float one to ~1e-14 of it; 3.5 ms instead of 17.4 ms
    on an 817 x 817 16-bit frame)."""
    image = np.asarray(image)
    if image.dtype in (np.uint8, np.uint16) and image.ndim == 2 and image.shape[1] > 1:
        steps = np.abs(np.diff(image.astype(np.int32), axis=1))
        median = float(_integer_percentiles(steps, [50.0], 255.0 if image.dtype == np.uint8 else 65535.0)[0])
    else:
        median = float(np.median(np.abs(np.diff(float_image, axis=1))))
    return 1.4826 * median / np.sqrt(2)


#: cv2.remap takes at most this many map columns (SHRT_MAX - 1): longer point lists are
#: folded into rows.
_REMAP_COLUMNS = 32766


@functools.lru_cache(maxsize=1)
def _remap_is_exact():
    """Whether cv2.remap interpolates at the float coordinates given (OpenCV 5), or at
    coordinates rounded to 1/32 px (OpenCV 4.10: 0.019 of the range off on white noise)."""
    ramp = np.array([[0.0, 1.0], [0.0, 1.0]], dtype=np.float32)
    at = np.full((1, 1), 0.01, dtype=np.float32)
    value = float(cv2.remap(ramp, at, np.zeros_like(at), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[0, 0])
    return abs(value - 0.01) < 1e-6


def sample_bilinear(image, ys, xs):
    """Bilinear samples of ``image`` at the points (ys, xs), outside points clamped to the edge.

    What ``scipy.ndimage.map_coordinates(image, [ys, xs], order=1, mode="nearest")`` gives,
    to float32 precision, about ten times faster. The samples differ by the float32 rounding
    of the coordinates (~1e-5 px) times the image's gradient: under 2e-5 of the range on white
    noise, ~1e-7 on a smooth ramp. Speed matters here: detection and the ROI method sample tens of thousands of points per disk, and
    map_coordinates was a quarter of a frame's analysis. Only the window around the points is
    converted to float32 (cv2.remap's interpolating type), so a whole frame is never copied
    per call. Where cv2.remap rounds the coordinates (OpenCV 4), map_coordinates is used.
    """
    image = np.asarray(image)
    ys = np.asarray(ys, dtype=np.float64)
    xs = np.asarray(xs, dtype=np.float64)
    if ys.shape == xs.shape:
        shape = ys.shape
        ys, xs = ys.ravel(), xs.ravel()
    else:
        shape = np.broadcast(ys, xs).shape
        ys, xs = np.broadcast_to(ys, shape).ravel(), np.broadcast_to(xs, shape).ravel()
    if ys.size == 0:
        return np.zeros(shape)
    if not _remap_is_exact():
        return ndimage.map_coordinates(image, [ys, xs], order=1, mode="nearest").reshape(shape)
    height, width = image.shape
    # The window spans the points' cells, cut to the image. Points beyond an edge of the image
    # lie beyond the same edge of the window, where BORDER_REPLICATE repeats the edge pixels:
    # the clamping of mode="nearest".
    y0 = min(max(int(np.floor(ys.min())), 0), height - 1)
    x0 = min(max(int(np.floor(xs.min())), 0), width - 1)
    y1 = min(max(int(np.floor(ys.max())) + 2, y0 + 1), height)
    x1 = min(max(int(np.floor(xs.max())) + 2, x0 + 1), width)
    window = np.ascontiguousarray(image[y0:y1, x0:x1], dtype=np.float32)
    n = ys.size
    # As few rows as the column limit allows, filled evenly: rows of the limit would leave up to
    # a row of padding points, which cv2.remap interpolates too.
    rows = -(-n // _REMAP_COLUMNS)
    columns = -(-n // rows)
    map_x = np.zeros(rows * columns, dtype=np.float32)
    map_y = np.zeros(rows * columns, dtype=np.float32)
    np.subtract(xs, x0, out=map_x[:n], casting="same_kind")
    np.subtract(ys, y0, out=map_y[:n], casting="same_kind")
    out = cv2.remap(window, map_x.reshape(rows, columns), map_y.reshape(rows, columns), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n].astype(np.float64).reshape(shape)


def gaussian_smooth(image, sigma):
    """``scipy.ndimage.gaussian_filter(image, sigma)`` (mode "reflect", truncated at 4 sigma),
    by OpenCV's separable filter with the same sampled kernel: equal to 1e-15, 2-3 x faster
    on a megapixel frame, which detection and the contact search each smooth once."""
    image = np.asarray(image, dtype=np.float64)
    sigma = float(sigma)
    if sigma <= 0:
        return image.copy()
    radius = int(4.0 * sigma + 0.5)
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (offsets / sigma) ** 2)
    kernel /= kernel.sum()
    # scipy's "reflect" (d c b a | a b c d) is OpenCV's BORDER_REFLECT.
    return cv2.sepFilter2D(image, cv2.CV_64F, kernel, kernel, borderType=cv2.BORDER_REFLECT)
