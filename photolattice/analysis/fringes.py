"""Fringe orders along a path, counted from a low-order reference (seed Part II 3.2, 4.2).

A monochrome circular polariscope shows ``I = cos^2(pi N)`` (light field) or
``sin^2(pi N)`` (dark field): the intensity alone gives N only modulo its period and
up to a sign. Walking from a point of known low order (N < 0.5, e.g. far from a
contact) towards the contact, N grows monotonically: each intensity extremum crossed
adds half an order, and between extrema the fraction comes from the intensity itself,
interpolated between the neighbouring extrema's levels.
"""

import numpy as np
from scipy import ndimage
from scipy.signal import find_peaks

from .._shared.validation import choice


def count_fringe_order(values, *, field="light", full_range=None, start_branch=0, smooth=1.5,
                       prominence=0.15):
    """Unwrapped fringe order along a path on which the order climbs.

    The path starts below order 0.5 (``start_branch`` 0), or on the half-order branch
    ``start_branch`` = floor(2 N) of a start order known otherwise.

    Parameters
    ----------
    values : (K,) array_like
        Intensities along the path, from the low-order end.
    field : {'light', 'dark'}
    start_branch : int
        floor(2 N) at the start (0: the start is below order 0.5).
    full_range : float, optional
        The intensity range of a whole fringe (dark to bright) in this image; default the
        path's own range.
    smooth : float
        Gaussian smoothing (samples) before extrema are looked for.
    prominence : float
        Smallest extremum prominence counted, as a fraction of the intensity range.

    Returns
    -------
    order : (K,) ndarray
        N along the path.
    ambiguous : bool
        True where the count cannot be trusted: the path spans less than 0.3 of a full
        fringe's intensity range (its fraction cannot be read), or extrema closer than
        3 samples (a fringe spacing near the sampling).
    """
    field = choice(field, "field", ("light", "dark"))
    y = ndimage.gaussian_filter1d(np.asarray(values, dtype=np.float64), smooth)
    lo, hi = float(y.min()), float(y.max())
    span = hi - lo
    if span <= 1e-12:
        return np.zeros_like(y), True
    # Extrema: in the light field a dark fringe (minimum) is a half order, a maximum an integer.
    maxima, _ = find_peaks(y, prominence=prominence * span)
    minima, _ = find_peaks(-y, prominence=prominence * span)
    extrema = np.sort(np.concatenate([maxima, minima]))
    full = span if full_range is None else max(float(full_range), span)
    ambiguous = bool(span < 0.3 * full) or bool(len(extrema) > 1 and np.min(np.diff(extrema)) < 3)
    # Levels relative to a whole fringe's range; with no extremum on the path, its own
    # brightest (light field) or darkest (dark field) end is taken as order 0.
    if full_range is not None and len(extrema) == 0:
        lo, span = (hi - full, full) if field == "light" else (lo, full)
    level = np.clip((y - lo) / span, 0.0, 1.0)
    # Folded order in [0, 0.5]: light field N = arccos(sqrt(I)) / pi; dark N = arcsin(sqrt(I)) / pi.
    folded = (np.arccos(np.sqrt(level)) if field == "light" else np.arcsin(np.sqrt(level))) / np.pi
    order = np.empty_like(folded)
    branch = int(start_branch)
    start = 0
    for stop in list(extrema) + [len(y)]:
        piece = folded[start:stop]
        # Even branches climb with the folded order, odd ones fall back: N = ceil(b/2) + (-1)^b f.
        order[start:stop] = (branch + 1) // 2 + (piece if branch % 2 == 0 else -piece)
        start = stop
        branch += 1
    return order, ambiguous
