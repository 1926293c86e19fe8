"""Disk detection with sub-pixel centres and radii.

Two stages. (1) Candidates from OpenCV's gradient Hough transform over the
radius range: first with a strict accumulator threshold, then with the given one
only in windows where the disks found leave room for another (a dim disk).
(2) Each candidate is refined from radial intensity profiles:
the disk edge is the *outermost* strong edge near the candidate radius, which
is the rim's outer edge in a light-field frame with dark rims, and the
bright-to-dark step of a disk channel (PeGS red); fringes inside a disk lie
further in. Edge points are located to sub-pixel precision on each ray (within
3 px of the median edge, or 0.12 r where that leaves the circle poorly
supported: a disk seen obliquely) and a circle is fitted to them with a robust
loss; rays that meet a touching neighbour or a fringe are rejected as outliers.
Candidates come strongest first, and one lying on a disk already accepted is
not refined. Refined candidates are kept in order of edge support while they do
not overlap an accepted disk.
"""

import logging

import cv2
import numpy as np

from .._shared.errors import InputError
from .._shared.tables import empty_table
from .preprocess import frame_noise, frame_percentiles, gaussian_smooth, sample_bilinear, to_float_image

log = logging.getLogger(__name__)

DISK_TABLE_COLUMNS = ("disk", "x_px", "y_px", "r_px", "edge_support", "edge_residual_px")


#: Canny threshold of the Hough stage (8-bit, after a percentile stretch): 60 gave no
#: candidate for three unloaded, dim disks of the large PeGS2 frame.
HOUGH_EDGE_THRESHOLD = 40


#: The first Hough pass uses this multiple of the accumulator threshold: the Hough stage's
#: cost grows with the accumulator cells over the threshold (each gets a radius estimate over
#: the edge pixels), and at 2 x it took a quarter of the time and still gave a candidate on
#: every disk of the synthetic frames. The full threshold then runs only where the disks found
#: leave room for another (_uncovered_windows), which is where a dim disk can be missed.
FIRST_PASS_FACTOR = 2.0
#: Room for a missed disk: a point at least this fraction of the smallest radius from every
#: found disk (each widened by ROOM_MARGIN of its radius).
ROOM_FRACTION = 0.8
ROOM_MARGIN = 0.1


def _hough_image(image, rmin, stretch=None):
    """The 8-bit, percentile-stretched and blurred frame the Hough stage reads.

    ``stretch`` is the image's 0.5 and 99.5 percentiles, if already known."""
    lo, hi = np.percentile(image, [0.5, 99.5]) if stretch is None else stretch
    # clip((image - lo) / (hi - lo), 0, 1) * 255, rounded: in place, one frame-sized array
    # instead of four (18.4 -> 7.6 ms on an 817 x 817 frame, the same bytes).
    scaled = np.subtract(image, lo)
    scaled /= max(hi - lo, 1e-12)
    np.clip(scaled, 0, 1, out=scaled)
    scaled *= 255
    np.rint(scaled, out=scaled)
    return cv2.GaussianBlur(scaled.astype(np.uint8), (0, 0), max(1.0, rmin / 35.0))


def _candidates(img8, rmin, rmax, threshold, origin=(0, 0)):
    """Hough circles (x, y, r) of an 8-bit frame (or a window of it at ``origin`` = (x0, y0)),
    strongest first."""
    found = cv2.HoughCircles(img8, cv2.HOUGH_GRADIENT, dp=1, minDist=0.7 * rmin, param1=HOUGH_EDGE_THRESHOLD,
                             param2=threshold, minRadius=int(np.floor(rmin)), maxRadius=int(np.ceil(rmax)))
    if found is None:
        return np.zeros((0, 3))
    circles = found[0].astype(np.float64)
    circles[:, 0] += origin[0]
    circles[:, 1] += origin[1]
    return circles


def _uncovered_windows(shape, rows, rmin, rmax):
    """Windows (x0, y0, x1, y1) of the frame with room for a disk the found ``rows`` leave.

    Room: points at least ROOM_FRACTION rmin from every found disk (widened by ROOM_MARGIN);
    each connected patch of them, widened by rmax and the Hough blur, is one window.
    """
    free = np.ones(shape, dtype=np.uint8)
    for row in rows:
        cv2.circle(free, (int(round(row[0])), int(round(row[1]))), int(np.ceil((1 + ROOM_MARGIN) * row[2])), 0, -1)
    distance = cv2.distanceTransform(free, cv2.DIST_L2, 5)
    room = (distance >= ROOM_FRACTION * rmin).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(room, connectivity=8)
    reach = int(np.ceil(rmax + 3 * max(1.0, rmin / 35.0) + 2))
    windows = []
    for x, y, w, h, _ in stats[1:count]:
        windows.append((max(x - reach, 0), max(y - reach, 0), min(x + w + reach, shape[1]),
                        min(y + h + reach, shape[0])))
    return windows


#: Scale (px) of the soft-L1 loss of the circle fit: edge points farther off count less.
CIRCLE_LOSS_SCALE = 0.5


def _solve_symmetric_3x3(a, b, c, d, e, f, rhs):
    """Solution of [[a, b, c], [b, d, e], [c, e, f]] x = rhs by cofactors (None if singular):
    a general solver's call overhead was a sixth of the detection's time. The cofactors are
    taken in Python floats (the same IEEE products as NumPy's scalars, at a tenth of the cost)."""
    a, b, c, d, e, f = float(a), float(b), float(c), float(d), float(e), float(f)
    c01, c02, c12 = c * e - b * f, b * e - c * d, b * c - a * e
    c00 = d * f - e * e
    det = a * c00 + b * c01 + c * c02
    if not abs(det) > 1e-12 * max(abs(a * d * f), 1e-300):
        return None
    cof = np.array([[c00, c01, c02], [c01, a * f - c * c, c12], [c02, c12, a * d - b * b]])
    return cof @ rhs / det


def _fit_circle(points, x0, *, iterations=50, tol=1e-4):
    """Geometric circle fit with a soft-L1 loss, by iteratively reweighted Gauss-Newton.

    Minimises sum rho((d_i - r)^2 / s^2) with rho(z) = 2 (sqrt(1 + z) - 1), whose IRLS
    weights are 1 / sqrt(1 + z): the loss ``least_squares(loss="soft_l1")`` uses, in a
    few vectorised 3 x 3 solves instead of a general optimiser (detection calls it
    hundreds of times a frame). Stops when no parameter moves by more than ``tol`` px.
    """
    p = np.asarray(x0, dtype=np.float64).copy()
    px, py = points[:, 0], points[:, 1]
    for _ in range(iterations):
        dx, dy = px - p[0], py - p[1]
        dist = np.maximum(np.hypot(dx, dy), 1e-12)
        res = dist - p[2]
        weight = 1.0 / np.sqrt(1.0 + (res / CIRCLE_LOSS_SCALE) ** 2)
        # Jacobian rows (-cos, -sin, -1); the weighted normal equations by hand
        cos, sin = dx / dist, dy / dist
        wc, ws = weight * cos, weight * sin
        step = _solve_symmetric_3x3(wc @ cos, wc @ sin, wc.sum(), ws @ sin, ws.sum(), weight.sum(),
                                    np.array([wc @ res, ws @ res, weight @ res]))
        if step is None:
            break
        p += step
        if max(abs(float(v)) for v in step) < tol:
            break
    return p, np.hypot(px - p[0], py - p[1]) - p[2]


#: An outer edge is preferred to a better-supported inner one unless the inner one's support
#: exceeds it by more than this.
SUPPORT_MARGIN = 0.25


def _column_median(values):
    """``np.median(values, axis=0)``, the same numbers, by a sort along the columns (~4 x faster
    than numpy's partition across a strided axis, a fifth of a candidate's refinement); of a
    1-D array, its median, without np.median's call overhead."""
    ordered = np.sort(values, axis=0)
    n = len(ordered)
    return ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2


def _ray_gradient(profiles, step):
    """``np.gradient(profiles, step, axis=1)``, the same numbers: central differences inside,
    one-sided at the two ends."""
    out = np.empty_like(profiles)
    np.subtract(profiles[:, 2:], profiles[:, :-2], out=out[:, 1:-1])
    out[:, 1:-1] /= 2.0 * step
    out[:, 0] = (profiles[:, 1] - profiles[:, 0]) / step
    out[:, -1] = (profiles[:, -1] - profiles[:, -2]) / step
    return out


def _refine(smooth, grad_scale, cx, cy, r0, rmin, rmax, n_rays, min_support):
    """Refined (cx, cy, r, support, rms) of one candidate, or None."""
    height, width = smooth.shape
    angles = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    step = 0.25
    lo, hi = max(0.75 * r0, 0.8 * rmin), min(1.25 * r0, 1.1 * rmax)
    radii = np.arange(lo, hi, step)
    cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
    xs = cx + radii[None, :] * cos
    ys = cy + radii[None, :] * sin
    valid_ray = (xs.min(axis=1) >= 0) & (xs.max(axis=1) <= width - 1) & (ys.min(axis=1) >= 0) \
        & (ys.max(axis=1) <= height - 1)
    if valid_ray.mean() < 0.3:
        return None
    profiles = sample_bilinear(smooth, ys, xs)
    grad = _ray_gradient(profiles, step)
    median_grad = _column_median(grad[valid_ray])
    strength = np.abs(median_grad)
    if strength.max() < grad_scale:
        return None
    strong = np.flatnonzero(strength >= 0.5 * strength.max())
    peaks = [k for k in strong if 0 < k < len(radii) - 1
             and strength[k] >= strength[k - 1] and strength[k] >= strength[k + 1]]
    if not peaks:
        return None
    # The disk edge is the outermost well-supported edge: the rim's outer edge
    # in a light-field frame with dark rims (its inner edge and the fringes lie
    # further in), the bright-to-dark step of a disk channel. A neighbour's edge
    # inside the search window is told apart by its poor support on this circle.
    fits = []
    for k in peaks[::-1][:4]:
        fit = _fit_edge(grad, radii, median_grad, k, valid_ray, cos, sin, cx, cy, n_rays, step, EDGE_WINDOW_PX)
        if fit is None or fit[3] < WIDE_WINDOW_BELOW_SUPPORT:
            wide = _fit_edge(grad, radii, median_grad, k, valid_ray, cos, sin, cx, cy, n_rays, step,
                             EDGE_WINDOW_FRACTION * radii[k])
            if wide is not None and (fit is None or wide[3] >= min(fit[3], min_support)):
                fit = wide
        if fit is None:
            continue
        if not fits and fit[3] >= max(min_support, 1.0 - SUPPORT_MARGIN):
            # The outermost fit, and no inner one could beat it by SUPPORT_MARGIN (support <= 1):
            # the choice below would take it, so the inner fits need not be made.
            return fit
        fits.append(fit)
    if not fits:
        return None
    best_support = max(f[3] for f in fits)
    good = [f for f in fits if f[3] >= max(min_support, best_support - SUPPORT_MARGIN)]
    return good[0] if good else max(fits, key=lambda f: f[3])


#: Each ray takes its strongest edge (of the polarity found) within EDGE_WINDOW_PX of the
#: edge radius of the ray median. Where that leaves the circle supported by fewer than
#: WIDE_WINDOW_BELOW_SUPPORT of the rays, the window widens to EDGE_WINDOW_FRACTION x radius,
#: and the wide circle is kept if it is acceptable (min_support) or no worse supported: a real
#: disk seen obliquely shows its side wall as a bright band, thick on one side and gone on the
#: other, so its outer edge wanders by ~10 px about the median at r ~ 125 px (PeGS2 large
#: frame). Not always wide: on small sharp disks the wide window lets rays reach a touching
#: neighbour's rim, which biased the radius outwards (0.150 -> 0.167 px on the synthetic
#: frames, enough to close a 0.8 px gap). Rays that catch something else are rejected by
#: the trimmed robust fit.
EDGE_WINDOW_PX = 3.0
EDGE_WINDOW_FRACTION = 0.12
WIDE_WINDOW_BELOW_SUPPORT = 0.75
#: An edge point supports a circle within max(px, fraction x radius): sub-pixel for the
#: small disks of the synthetic frames, ~2 px for r ~ 125 px disks seen through a lens.
INLIER_PX = 1.0
INLIER_FRACTION = 0.015


def _fit_edge(grad, radii, median_grad, k_edge, valid_ray, cos, sin, cx, cy, n_rays, step, half_window):
    polarity = np.sign(median_grad[k_edge])
    r_edge = radii[k_edge]
    window = np.abs(radii - r_edge) <= max(EDGE_WINDOW_PX, half_window)
    idx = np.flatnonzero(window)
    signed = polarity * grad[:, idx]
    best = np.argmax(signed, axis=1)
    k = idx[best]
    rows = np.arange(n_rays)
    ok = valid_ray & (best > 0) & (best < len(idx) - 1) & (signed[rows, best] > 0.3 * polarity * median_grad[k_edge])
    # sub-pixel: parabola through the gradient peak and its neighbours
    g0 = polarity * grad[rows, np.clip(k - 1, 0, len(radii) - 1)]
    g1 = polarity * grad[rows, k]
    g2 = polarity * grad[rows, np.clip(k + 1, 0, len(radii) - 1)]
    denom = g0 - 2 * g1 + g2
    shift = np.where(np.abs(denom) > 1e-12, 0.5 * (g0 - g2) / np.where(denom == 0, 1, denom), 0.0)
    r_ray = radii[k] + np.clip(shift, -1, 1) * step
    if ok.sum() < 0.25 * n_rays:
        return None
    points = np.column_stack([cx + r_ray[ok] * cos[ok, 0], cy + r_ray[ok] * sin[ok, 0]])
    params, res = _fit_circle(points, np.array([cx, cy, r_edge]))
    kept = None
    for _ in range(3):
        keep = np.abs(res) < max(1.0, 2.5 * _column_median(np.abs(res)))
        if keep.sum() < 0.25 * n_rays:
            return None
        if kept is not None and np.array_equal(keep, kept):
            break       # the same points again: the same circle
        kept = keep
        params, _ = _fit_circle(points[keep], params)
        res = np.hypot(points[:, 0] - params[0], points[:, 1] - params[1]) - params[2]
    inliers = np.abs(res) < max(INLIER_PX, INLIER_FRACTION * params[2])
    support = inliers.sum() / valid_ray.sum()
    rms = float(np.sqrt(np.mean(res[inliers] ** 2))) if inliers.any() else np.inf
    return params[0], params[1], params[2], support, rms


#: A candidate is refined, and a failed one retried, only if it is at least this many radii
#: from every accepted disk (an interstice between touching disks is 1.15 radii from their
#: centres; a missed disk, 2).
RETRY_CLEARANCE = 1.5
#: Seeds (in units of the candidate's radius) for a candidate whose refinement failed.
SEED_OFFSETS = [(dx, dy) for dy in (0.0, -0.2, 0.2) for dx in (0.0, -0.2, 0.2) if dx or dy]


def _refine_twice(smooth, grad_scale, cx, cy, r0, rmin, rmax, n_rays, min_support):
    """:func:`_refine`, then once more from its circle.

    From an off-centre Hough guess the rays see the outer edge smeared over a few pixels,
    and a sharper inner edge can win; the second pass starts centred.
    """
    refined = _refine(smooth, grad_scale, cx, cy, r0, rmin, rmax, n_rays, min_support)
    if refined is None:
        return None
    again = _refine(smooth, grad_scale, refined[0], refined[1], refined[2], rmin, rmax, n_rays, min_support)
    return refined if again is None else again


def detect_disks(image, radius_range, *, min_support=0.35, sensitivity=22, n_rays=180):
    """Find disks in a one-channel frame.

    Parameters
    ----------
    image : (M, N) ndarray
        One channel, any of uint8, uint16, float (``io.select_channel`` for colour).
    radius_range : (float, float)
        Smallest and largest disk radius to look for, px.
    min_support : float
        Fraction of rays whose edge point lies on the fitted circle (within
        ``max(INLIER_PX, INLIER_FRACTION * r)``) for a disk to be accepted. In a
        dense packing the rays towards ~6 touching neighbours find no edge, so a
        well-found real disk can have as little as 0.4.
    sensitivity : int
        Accumulator threshold of the Hough candidate stage (lower finds more candidates).
    n_rays : int
        Radial profiles per candidate.

    Returns
    -------
    dict of arrays
        ``disk`` (0, 1, ... in raster order of the centres), ``x_px``, ``y_px``
        (origin at the centre of pixel (0, 0), y down), ``r_px``,
        ``edge_support`` (fraction of rays on the fitted circle), and
        ``edge_residual_px`` (rms distance of those edge points). Empty
        columns where no disk is found (a warning is logged).
    """
    rmin, rmax = (float(v) for v in radius_range)
    if not 0 < rmin <= rmax:
        raise InputError(f"radius_range: expected 0 < MIN <= MAX px, got ({rmin:g}, {rmax:g})")
    raw = image
    image = to_float_image(image)
    if min(image.shape) < 2 * rmin:
        raise InputError(f"radius_range: MIN = {rmin:g} px does not fit in an image of shape {image.shape}")
    # pixel noise from the median absolute difference of neighbours (robust to edges)
    noise = frame_noise(raw, image)
    # The contrast (1 to 99 %) and the Hough stretch (0.5 to 99.5 %) at once.
    p05, p1, p99, p995 = frame_percentiles(raw, [0.5, 1, 99, 99.5])
    contrast = p99 - p1
    # smooth more only where noise is heavy: smoothing biases the edge of a thin dark rim
    sigma = 1.0 + 2.0 * float(np.clip((noise / max(contrast, 1e-12) - 0.05) / 0.1, 0.0, 1.0))
    smooth = gaussian_smooth(image, sigma)
    # the ray-median gradient of pure noise stays below this (per px)
    grad_scale = 5.0 * noise / (sigma**1.5 * np.sqrt(n_rays))
    rows = []

    def clear_of_rows(cx, cy, r0):
        return all(np.hypot(cx - row[0], cy - row[1]) >= RETRY_CLEARANCE * max(r0, row[2]) for row in rows)

    def accept(refined):
        return refined is not None and refined[3] >= min_support and 0.95 * rmin <= refined[2] <= 1.05 * rmax

    failed = []

    def refine_candidates(candidates):
        # Hough candidates come strongest first. One that lies on a disk already accepted is
        # that disk again (or a fringe inside it) and is not refined: a low edge threshold finds
        # dim disks and also many such candidates (105 for the 29 disks of PeGS2 Step09).
        for cx, cy, r0 in candidates:
            if not clear_of_rows(cx, cy, r0):
                continue
            refined = _refine_twice(smooth, grad_scale, cx, cy, r0, rmin, rmax, n_rays, min_support)
            if accept(refined):
                rows.append(refined)
            else:
                failed.append((cx, cy, r0))

    img8 = _hough_image(image, rmin, (p05, p995))
    refine_candidates(_candidates(img8, rmin, rmax, FIRST_PASS_FACTOR * sensitivity))
    # The full threshold where the disks found leave room for more.
    for x0, y0, x1, y1 in _uncovered_windows(image.shape, rows, rmin, rmax):
        refine_candidates(_candidates(img8[y0:y1, x0:x1], rmin, rmax, sensitivity, origin=(x0, y0)))
    # A Hough centre far off (a disk full of fringes, or heavy noise, pulls it) can lock the
    # rays onto a fringe inside the disk. Candidates that failed where no accepted disk is
    # (not in the gaps between found disks) are tried again from seeds around them.
    for cx, cy, r0 in failed:
        if not clear_of_rows(cx, cy, r0):
            continue
        for dx, dy in SEED_OFFSETS:
            retry = _refine_twice(smooth, grad_scale, cx + dx * r0, cy + dy * r0, r0, rmin, rmax, n_rays,
                                  min_support)
            if accept(retry):
                rows.append(retry)
                break
    rows.sort(key=lambda row: -row[3])
    accepted = []
    for row in rows:
        x, y, r = row[:3]
        if all(np.hypot(x - a[0], y - a[1]) > a[2] + r - 0.2 * min(r, a[2]) for a in accepted):
            accepted.append(row)
    if not accepted:
        log.warning("no disks found with radius in [%g, %g] px", rmin, rmax)
        return empty_table(DISK_TABLE_COLUMNS)
    accepted.sort(key=lambda row: (round(row[1] / rmin), row[0]))
    arr = np.array(accepted)
    return {
        "disk": np.arange(len(arr)),
        "x_px": arr[:, 0],
        "y_px": arr[:, 1],
        "r_px": arr[:, 2],
        "edge_support": arr[:, 3],
        "edge_residual_px": arr[:, 4],
    }


def cut_by_border(x_px, y_px, r_px, shape):
    """Which disks reach past the image border (a pixel centre's half-pixel included): their
    contacts beyond the frame are unknown, so neither their load nor their contact count is
    measured. (N,) bool."""
    height, width = shape[:2]
    x, y, r = (np.asarray(v, dtype=float) for v in (x_px, y_px, r_px))
    return (np.minimum(x - r, y - r) < -0.5) | (x + r > width - 0.5) | (y + r > height - 0.5)
