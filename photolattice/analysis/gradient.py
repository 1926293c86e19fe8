"""The squared intensity gradient over each disk (G^2): a fit-free measure of its load.

A loaded photoelastic disk shows fringes, and the more load, the more and the steeper they
are: the mean squared gradient of the fringe intensity over the disk grows with the load on
it, monotonically over the range labs use it (Howell, Behringer and Veje, Phys. Rev. Lett. 82,
5241 (1999); calibrated against the disk's pressure in each set-up). It needs no contacts and
no model, so it serves frames with too many disks or too little light for a force fit, and as
a cross-check of the fitted forces.

The gradient is taken by central differences along the four directions of the pixel grid
(x, y and the two diagonals, each over its own step: 2 px and 2 sqrt(2) px). For an intensity
linear in x and y, ``a x + b y``, the four squared directional derivatives add to
``2 (a^2 + b^2)``, so half their sum is ``|grad I|^2`` exactly, whatever the direction of the
gradient (tested): the measure does not prefer the grid's axes.
"""

import numpy as np

from .._shared.errors import InputError

#: Pixels within this many radii of the centre count: the rim's own edge (the disk against the
#: background) is a gradient of the image, not of the load.
G2_INNER_RADII = 0.9


def squared_gradient(image):
    """``|grad I|^2`` at each pixel (px^-2 in the image's units squared), from the four grid
    directions' central differences; 0 on the outermost row and column (no neighbours).

    Parameters
    ----------
    image : (M, N) ndarray
        One channel, float (e.g. :func:`.preprocess.to_float_image`'s [0, 1]).

    Returns
    -------
    (M, N) float64 ndarray
    """
    image = np.asarray(image, dtype=np.float64)
    if image.ndim != 2:
        raise InputError(f"image: expected one channel (2-D), got shape {image.shape}")
    out = np.zeros_like(image)
    if min(image.shape) < 3:
        return out
    c = (slice(1, -1), slice(1, -1))
    dx = (image[1:-1, 2:] - image[1:-1, :-2]) / 2.0
    dy = (image[2:, 1:-1] - image[:-2, 1:-1]) / 2.0
    diagonal = (image[2:, 2:] - image[:-2, :-2]) / (2.0 * np.sqrt(2.0))
    anti = (image[2:, :-2] - image[:-2, 2:]) / (2.0 * np.sqrt(2.0))
    out[c] = 0.5 * (dx * dx + dy * dy + diagonal * diagonal + anti * anti)
    return out


def disk_gradient_squared(image, x_px, y_px, r_px, *, inner=G2_INNER_RADII):
    """G^2 of each disk: the mean of :func:`squared_gradient` over its pixels within
    ``inner`` of its radius (pixel centres; origin at the centre of pixel (0, 0), y down).

    Parameters
    ----------
    image : (M, N) ndarray
        The fringe channel, float.
    x_px, y_px, r_px : (K,) array_like
        The disks' centres and radii, px.
    inner : float
        Share of the radius that counts (0 < inner <= 1).

    Returns
    -------
    (K,) float64 ndarray
        Intensity units squared per px^2; NaN for a disk with no pixel inside the image.
    """
    if not 0 < inner <= 1:
        raise InputError(f"inner: must be a share of the radius in (0, 1], got {inner!r}")
    image = np.asarray(image)
    height, width = image.shape
    out = np.full(len(np.atleast_1d(x_px)), np.nan)
    for k, (x, y, r) in enumerate(zip(np.atleast_1d(x_px), np.atleast_1d(y_px), np.atleast_1d(r_px))):
        reach = inner * float(r)
        # The outermost row and column have no central difference: left out.
        x0, x1 = max(int(np.ceil(x - reach)), 1), min(int(np.floor(x + reach)), width - 2)
        y0, y1 = max(int(np.ceil(y - reach)), 1), min(int(np.floor(y + reach)), height - 2)
        if x1 < x0 or y1 < y0:
            continue
        # The disk's own patch with a pixel around it: a large frame (21 Mpx) is never copied whole.
        g2 = squared_gradient(image[y0 - 1:y1 + 2, x0 - 1:x1 + 2])[1:-1, 1:-1]
        yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
        inside = (xx - x) ** 2 + (yy - y) ** 2 <= reach * reach
        if inside.any():
            out[k] = float(g2[inside].mean())
    return out


def g2_pressure_rank_correlation(disks):
    """Spearman rank correlation of the disks' G^2 (``g2``) with their pressures from their forces
    (``pressure_Pa``, :func:`.stress.disk_stresses`), over the disks with both; None for fewer
    than three, or where either is the same for all.

    G^2 needs no model: a measured force set whose disks rank otherwise than their fringes'
    gradients do is one to look at again (PeGS2 Step09-0001..4 with the fit: 0.94-0.96).
    """
    from scipy.stats import spearmanr

    g2 = np.asarray(disks["g2"], dtype=float)
    pressure = np.asarray(disks["pressure_Pa"], dtype=float)
    use = np.isfinite(g2) & np.isfinite(pressure)
    if use.sum() < 3 or np.ptp(g2[use]) == 0 or np.ptp(pressure[use]) == 0:
        return None
    return float(spearmanr(g2[use], pressure[use]).statistic)
