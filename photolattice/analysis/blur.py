"""The camera's blur, measured from the disks' outer edges (the edge spread function).

The full-field fit models a camera's blur as a Gaussian of standard deviation sigma px
(:func:`.fit.fit_disk_forces`, ``blur_px``): fine fringes lose contrast as
exp(-2 pi^2 sigma^2 |grad N|^2). The misfit of that fit cannot measure sigma (on PeGS Step09 a
larger blur lowers every disk's misfit while its pairs agree less: the blur takes up what else
the point-force model misses). The frame's own edges can: where a disk's edge meets the
background, away from its neighbours, the image across the edge is a step blurred by the
camera, ``I(d) = A + C Phi((R_e - d) / sigma)`` along the distance d from the disk's centre
(Phi the normal distribution function). Pixels that integrate over their area add a box's
variance, 1/12 px^2; the fringes inside pass through the same pixels, so the edge's sigma is
the one their contrast sees.

Each disk's edge is fitted in angular sectors (a disk detected a little off its true centre
still has a sharp edge in each sector; fitted as one ring, the offset would read as blur),
with the step's two levels solved linearly for each (R_e, sigma) and those two by
Levenberg-Marquardt. A dark rim just inside the edge (a disk's bevel or its refraction) is a
second, inner step: it is in the model too (``I = A + C Phi((R_e - d)/sigma) + D Phi((R_i -
d)/sigma)``, the same sigma), so that the rim's inner edge does not read as a wider outer one.
The frame's estimate is the median over every sector that shows a clear step.
"""

import numpy as np
from scipy.optimize import least_squares
from scipy.special import ndtr
from scipy.spatial import cKDTree

from .._shared.errors import InputError
from .._shared.validation import as_float_array

#: The band across each disk's edge, px from the detected radius: INNER_PX inside to OUTER_PX
#: outside (a rim of up to ~5 px and a detected radius up to ~2 px off both fit in it).
INNER_PX = 7.0
OUTER_PX = 6.0
#: Angular sectors per disk; a sector is fitted only where its whole band is clear of the other
#: disks (beyond CLEAR_PX of their detected edges) and inside the image.
SECTORS = 32
CLEAR_PX = 4.0
#: A sector's step must be at least MIN_CONTRAST times the scatter of its fit's residual, and
#: MIN_STEP of the image's range (its 1st to 99th percentile), to count; and its edge within
#: MAX_SHIFT_PX of the detected radius (else the fit took the rim's inner edge, or a fringe).
MIN_CONTRAST = 8.0
MIN_STEP = 0.05
MAX_SHIFT_PX = 2.0
#: Estimates outside this range (px) are not camera blurs: the sector's fit found no edge.
SIGMA_RANGE = (0.05, 5.0)
#: Each sector's fit starts from these (edge shift px, rim width px, sigma px), keeping the best.
STARTS = ((0.0, 3.0, 1.0),)
#: Fewer clear sectors than this over the frame: no estimate. At most MAX_SECTORS are fitted,
#: spread evenly over the frame's clear sectors (the median settles long before: 0.834 px from
#: 391 sectors of a 0.8 px frame, and from 48).
MIN_SECTORS = 6
MAX_SECTORS = 48


def _edge_model(d, r_edge, r_inner, sigma):
    """The columns of the two-step edge model at distances ``d``: 1, Phi((R_e - d)/s), Phi((R_i - d)/s)."""
    return np.column_stack([np.ones_like(d), ndtr((r_edge - d) / sigma), ndtr((r_inner - d) / sigma)])


def _fit_sector(d, values, radius):
    """One sector's profile: (sigma, contrast over residual scatter, edge shift, rim width,
    the linear coefficients (A, C, D)), or None."""
    def residual(p):
        columns = _edge_model(d, radius + p[0], radius + p[0] - abs(p[1]), abs(p[2]))
        coef, *_ = np.linalg.lstsq(columns, values, rcond=None)
        return columns @ coef - values

    best = None
    for start in STARTS:
        try:
            sol = least_squares(residual, x0=start, method="lm", max_nfev=200)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        return None
    shift, rim, sigma = best.x[0], abs(best.x[1]), abs(best.x[2])
    columns = _edge_model(d, radius + shift, radius + shift - rim, sigma)
    coef, *_ = np.linalg.lstsq(columns, values, rcond=None)
    scatter = np.sqrt(2.0 * best.cost / max(len(d) - 6, 1))
    return sigma, abs(coef[1]) / max(scatter, 1e-12), shift, rim, coef


def edge_profiles(image, x_px, y_px, r_px, *, sectors=SECTORS):
    """Yield (disk index, sector, distances, values) for each clear sector of each disk."""
    image = np.asarray(image, dtype=np.float64)
    height, width = image.shape
    centres = np.column_stack([x_px, y_px])
    tree = cKDTree(centres)
    reach = float(np.max(r_px)) + OUTER_PX + CLEAR_PX
    for k, (cx, cy, r) in enumerate(zip(x_px, y_px, r_px)):
        outer = r + OUTER_PX
        x0, x1 = int(np.floor(cx - outer)), int(np.ceil(cx + outer))
        y0, y1 = int(np.floor(cy - outer)), int(np.ceil(cy + outer))
        ys, xs = np.mgrid[max(y0, 0):min(y1, height - 1) + 1, max(x0, 0):min(x1, width - 1) + 1]
        dist = np.hypot(xs - cx, ys - cy)
        band = (dist >= r - INNER_PX) & (dist <= outer)
        xs, ys, dist = xs[band], ys[band], dist[band]
        angle = np.arctan2(ys - cy, xs - cx)
        sector = np.minimum(((angle + np.pi) / (2 * np.pi) * sectors).astype(int), sectors - 1)
        # The sectors that reach past the image or near another disk are left out whole.
        blocked = np.zeros(sectors, dtype=bool)
        span = np.linspace(-np.pi, np.pi, 8 * sectors, endpoint=False) + np.pi / (8 * sectors)
        rim_x, rim_y = cx + outer * np.cos(span), cy + outer * np.sin(span)
        outside = (rim_x < 0) | (rim_x > width - 1) | (rim_y < 0) | (rim_y > height - 1)
        blocked[np.minimum(((span[outside] + np.pi) / (2 * np.pi) * sectors).astype(int), sectors - 1)] = True
        for j in tree.query_ball_point((cx, cy), r + reach):
            if j == k:
                continue
            near = np.hypot(xs - x_px[j], ys - y_px[j]) < r_px[j] + CLEAR_PX
            blocked[np.unique(sector[near])] = True
        values = image[ys, xs]
        for s in np.flatnonzero(~blocked):
            rows = sector == s
            yield k, s, dist[rows], values[rows]


def estimate_blur_px(image, x_px, y_px, r_px, *, info=None):
    """The camera's blur (a Gaussian's standard deviation, px) from the disks' outer edges.

    Parameters
    ----------
    image : (M, N) ndarray
        The channel the disks show in (any dtype; scaled to its range).
    x_px, y_px, r_px : array_like
        The detected disks (:func:`.disks.detect_disks`).
    info : dict, optional
        Filled with ``blur_sectors`` (sectors that showed a clear step), ``blur_disks`` (disks
        they belong to) and ``blur_spread_px`` (the sectors' interquartile range).

    Returns
    -------
    float

    Raises
    ------
    InputError
        Where fewer than MIN_SECTORS sectors show a clear step: a dark-field frame whose disks
        are as dark as the background, or a packing with no free edge. Give the blur then.
    """
    x_px = as_float_array(x_px, "x_px", ndim=1)
    y_px = as_float_array(y_px, "y_px", ndim=1)
    r_px = as_float_array(r_px, "r_px", ndim=1)
    image = np.asarray(image)
    if image.ndim != 2:
        raise InputError(f"image: expected one channel (M, N), got shape {image.shape}")
    if not (len(x_px) == len(y_px) == len(r_px)):
        raise InputError(f"x_px, y_px, r_px: expected one value per disk, got {len(x_px)}, {len(y_px)}, {len(r_px)}")
    if len(x_px) == 0:
        raise InputError("cannot measure the camera's blur: no disks (give the blur in px, --blur-px SIGMA)")
    image = image.astype(np.float64)
    low, high = np.percentile(image, [1, 99])
    profiles = [p for p in edge_profiles(image, x_px, y_px, r_px) if len(p[2]) >= 20]
    if len(profiles) > MAX_SECTORS:
        profiles = [profiles[i] for i in np.linspace(0, len(profiles) - 1, MAX_SECTORS).round().astype(int)]
    sigmas, disks = [], set()
    for k, _, d, values in profiles:
        fit = _fit_sector(d, values, r_px[k])
        if fit is None:
            continue
        sigma, contrast, shift, step = fit[0], fit[1], fit[2], abs(fit[4][1])
        if (contrast >= MIN_CONTRAST and step >= MIN_STEP * (high - low) and abs(shift) <= MAX_SHIFT_PX
                and SIGMA_RANGE[0] <= sigma <= SIGMA_RANGE[1]):
            sigmas.append(sigma)
            disks.add(k)
    if len(sigmas) < MIN_SECTORS:
        raise InputError(f"cannot measure the camera's blur: {len(sigmas)} stretches of disk edge show a clear "
                         f"step against the background (need {MIN_SECTORS}; a dark-field frame's disks can be as "
                         "dark as its background); give the blur in px (--blur-px SIGMA) or leave it at 0")
    sigmas = np.asarray(sigmas)
    if info is not None:
        q1, q3 = np.percentile(sigmas, [25, 75])
        info.update(blur_sectors=len(sigmas), blur_disks=len(disks), blur_spread_px=float(q3 - q1))
    return float(np.median(sigmas))
