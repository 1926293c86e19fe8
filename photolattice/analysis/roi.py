"""The ROI method of force measurement (seed Part II 4.1-4.2; de Josselin de Jong and Verruijt).

Near a contact the isochromatics of a disk are those of a point force on a half-plane
(Flamant): circles through the contact point, centred on the force's line of action,
with ``sigma_1 - sigma_2 = 2P / (pi t d)`` on the circle of diameter d, so that
``P = C N d`` with the P/Nd constant C (theory: pi f_sigma / 2). The seed places a
circle of diameter 0.1 D there and reads its order; circles between about 0.07 D and
0.14 D are free both of the distributed contact (closer) and of the curved boundary
and the other forces (farther) (section 4.1).

Automated here, per contact side:

1. direction: the circles through the contact, centred on a trial force line, on which
   the image is most nearly constant (least within-circle variance over the window of
   diameters) give the force direction (4.2.2);
2. order: along the window, the mean intensity of each circle against its diameter d is
   ``a + b cos(2 pi A / d)`` (light field, I ~ cos^2(pi N), N = A / d; dark field
   flips b's sign); the best A on a fine grid counts the fringes implicitly, fractional
   orders included, and ``A = N d`` gives ``P = C A``;
3. the reported ROI is the circle in the window nearest a fringe (a dark fringe in the
   light field: half orders), as the seed's "reduce or enlarge the ROI to meet the nearest
   fringe"; its order and diameter are in the table.

A contact whose largest order in the window stays below ``min_order`` or whose fit is
poor is reported as ``roi-unreadable`` with no force. The half-plane constant
underestimates P in a disk by about 5-9 % at 0.1 D (PHYSICS.md section 3).
"""

import functools

import numpy as np

from .._shared.periodic import cos_2pi
from .._shared.validation import choice, positive_number
from .fringes import count_fringe_order
from .preprocess import sample_bilinear

WINDOW = (0.07, 0.14)
N_DIAMETERS = 28
N_AROUND = 40
#: The direction scan scores every this-many-th circle size (the chosen direction then uses
#: all): the same directions and forces to 0.01 deg on the ROI benchmark, half the samples.
SCAN_DIAMETER_STEP = 2
#: Arc next to the contact point left out of each circle (radians either side).
EXCLUDED_ARC = np.deg2rad(55.0)


#: Angle around each circle measured from its centre, 0 = far side, the contact at +-pi; the
#: offsets along the force line (1 + cos) and across it (sin), in radii (made once: ROI
#: readings sample circles some ten times per contact).
_AROUND = np.linspace(-np.pi + EXCLUDED_ARC, np.pi - EXCLUDED_ARC, N_AROUND)
_AROUND_ALONG = 1 + np.cos(_AROUND)
_AROUND_ACROSS = np.sin(_AROUND)


def _circle_samples(image, px, py, ux, uy, diameters):
    """Intensity on circles through (px, py) centred along u: (n_diameters, n_around), or
    (n_directions, n_diameters, n_around) for arrays of directions ``ux, uy``."""
    half = 0.5 * np.asarray(diameters, dtype=np.float64)[:, None]
    ux, uy = np.broadcast_arrays(np.asarray(ux, dtype=np.float64), np.asarray(uy, dtype=np.float64))
    # Point = contact + (d/2) u + (d/2) (cos(phi) u + sin(phi) u_perp): every direction has the
    # same offsets along u and across it, one row of points per direction.
    along = (half * _AROUND_ALONG[None, :]).ravel()
    across = (half * _AROUND_ACROSS[None, :]).ravel()
    cu, su = ux.reshape(-1, 1), uy.reshape(-1, 1)
    qx = px + cu * along - su * across
    qy = py + su * along + cu * across
    samples = sample_bilinear(image, qy, qx)
    return samples.reshape(ux.shape + (len(half), len(_AROUND)))


@functools.lru_cache(maxsize=8)
def _amount_basis(shape_bytes, max_amount, n_grid):
    """The grid of A, its cosines ``cos(2 pi A s)``, their row means and centred squared norms
    (:func:`fit_fringe_amount`). They depend on the circle sizes only, the same for every contact
    of a disk: made once per disk instead of once per contact."""
    shape = np.frombuffer(shape_bytes, dtype=np.float64)
    grid = np.linspace(0.0, max_amount, n_grid)
    basis = cos_2pi(grid[:, None] * shape[None, :])
    basis_mean = basis.mean(axis=1)
    centred = basis - basis_mean[:, None]
    denom = np.einsum("ij,ij->i", centred, centred)
    for array in (grid, basis, basis_mean, denom):
        array.flags.writeable = False
    return grid, basis, basis_mean, denom


def fit_fringe_amount(values, shape, field, max_amount, n_grid=1200):
    """Best A in ``I = a + b cos(2 pi A s)`` over samples with known shape s (N = A s).

    Light field (I ~ cos^2(pi N)) needs b > 0, dark field b < 0. The grid over A runs from 0
    to ``max_amount``: the fringe count is read from the whole profile at once.

    Returns
    -------
    (A, r2)
    """
    shape = np.ascontiguousarray(shape, dtype=np.float64)
    grid, basis, basis_mean, denom = _amount_basis(shape.tobytes(), float(max_amount), int(n_grid))
    y = np.asarray(values, dtype=np.float64)
    y = y - y.mean()
    # c = basis - its row means; c @ y = basis @ y - mean * sum(y) (y is centred, sum(y) ~ 0).
    cy = basis @ y - basis_mean * y.sum()
    b = np.where(denom > 1e-12, cy / np.maximum(denom, 1e-12), 0.0)
    sign_ok = b > 0 if field == "light" else b < 0
    sse = np.where(sign_ok, np.dot(y, y) - b * cy, np.inf)
    k = int(np.argmin(sse))
    total = float(np.dot(y, y))
    return float(grid[k]), (1.0 - float(sse[k]) / total if total > 0 else 0.0)


def fit_contact_fringes(image, contact_px, inward, diameters, *, field="light", max_angle_deg=60.0,
                        max_order=12.0):
    """Force direction and ``A = N d`` from the fringe circles through a load point.

    The shared core of the ROI method and of the P/Nd calibration on a half-plane.

    Parameters
    ----------
    image : (M, N) ndarray
    contact_px : (2,) array_like
        Load point, px.
    inward : (2,) array_like
        Unit vector into the body (the normal at the load point).
    diameters : (K,) ndarray
        Circle diameters to use, px (the validity window).

    Returns
    -------
    dict
        ``ux, uy`` (force direction, into the body), ``angle_deg`` (from ``inward``),
        ``amount_px`` (A = N d, px), ``fit`` (R^2), ``residual`` (symmetry and
        constancy misfit of the circles, over their total spread).
    """
    field = choice(field, "field", ("light", "dark"))
    image = np.asarray(image, dtype=np.float64)
    px, py = (float(v) for v in contact_px)
    inward = np.asarray(inward, dtype=np.float64)
    inward = inward / np.hypot(*inward)
    diameters = np.asarray(diameters, dtype=np.float64)

    def spread(angle, sizes=diameters):
        """Symmetry score, circle samples and direction for trial angle(s) from ``inward``;
        an array of angles is sampled and scored in one pass."""
        c, s = np.cos(angle), np.sin(angle)
        ux, uy = c * inward[0] - s * inward[1], s * inward[0] + c * inward[1]
        samples = _circle_samples(image, px, py, ux, uy, sizes)
        # A point force's isochromatics are symmetric about its line of action: compare each
        # circle's two halves (phi and -phi), and ask each circle to be near-constant. All three
        # measures come from three sums per circle (of x, x^2 and x times its mirror image):
        # sum (x - x_mirror)^2 = 2 sum x^2 - 2 sum x x_mirror, variances as E[x^2] - E[x]^2.
        # The intensities are O(1) and their spread >> 1e-8, so the differences lose nothing
        # that matters, in a third of the passes over the samples.
        n_around = samples.shape[-1]
        sums = samples.sum(axis=-1)
        squares = np.einsum("...a,...a->...", samples, samples)
        mirrored = np.einsum("...a,...a->...", samples, samples[..., ::-1])
        n_all = n_around * samples.shape[-2]
        total = squares.sum(axis=-1) / n_all - (sums.sum(axis=-1) / n_all) ** 2 + 1e-18
        mirror = (squares - mirrored).sum(axis=-1) / n_all / total
        within = (squares / n_around - (sums / n_around) ** 2).mean(axis=-1) / total
        return mirror + 0.25 * within, samples, (ux, uy)

    angles = np.deg2rad(np.arange(-max_angle_deg, max_angle_deg + 1e-9, 2.0))
    sizes = diameters[::SCAN_DIAMETER_STEP]
    # Every second angle of the 2-degree grid first, then the two grid neighbours of the best:
    # the score is smooth over a few degrees, so the grid's lowest score lies next to the
    # coarse one (the same minimum as the full grid on every readable contact of the ten
    # held-out frames of bench/bench_fit.py), for half the samples. Both grid neighbours of the
    # lowest score are then scored too, for the parabola below.
    scores = np.full(len(angles), np.inf)
    coarse = np.arange(0, len(angles), 2)
    scores[coarse] = spread(angles[coarse], sizes)[0]
    k = int(coarse[np.argmin(scores[coarse])])
    near = np.array([j for j in (k - 1, k + 1) if 0 <= j < len(angles)])
    if len(near):
        scores[near] = spread(angles[near], sizes)[0]
    k = int(np.argmin(scores))
    best = angles[k]
    if 0 < k < len(angles) - 1:
        # Parabola through the three lowest scores refines the direction below the grid step.
        s0, s1, s2 = scores[k - 1], scores[k], scores[k + 1]
        curvature = s0 - 2 * s1 + s2
        if curvature > 0:
            best = angles[k] + 0.5 * (s0 - s2) / curvature * (angles[1] - angles[0])
    residual, samples, (ux, uy) = spread(best)
    residual = float(residual)
    means = samples.mean(axis=1)
    # N = A / d on the circle of diameter d (Flamant).
    amount, fit = fit_fringe_amount(means, 1.0 / diameters, field, max_order * diameters.min())
    return dict(ux=float(ux), uy=float(uy), angle_deg=float(np.rad2deg(best)), amount_px=amount, fit=fit,
                residual=residual)


def roi_force(image, center_px, radius_px, contact_px, *, field="light", pnd_N_per_m, px_per_m,
              window=WINDOW, max_angle_deg=60.0, min_order=0.5, min_fit=0.6, max_order=12.0):
    """Force at one contact of one disk by the ROI method.

    Parameters
    ----------
    image : (M, N) ndarray
        Fringe channel as floats (any scale).
    center_px, contact_px : (2,) array_like
        Disk centre and contact point, px (image coordinates, y down).
    radius_px : float
    field : {'light', 'dark'}
    pnd_N_per_m : float
        The P/Nd constant C, N/m per fringe.
    px_per_m : float
        Image scale.
    window : (float, float)
        Range of ROI diameters as fractions of the disk diameter.

    Returns
    -------
    dict
        ``fx_N, fy_N`` (force on the disk, image axes), ``magnitude_N``,
        ``direction_deg`` (angle of the force from the inward normal, positive from the
        x axis towards the y axis: clockwise on screen, y down), ``fringe_order`` and
        ``roi_d_px`` of the reported ROI, ``fit`` (R^2 of the order fit), ``residual``
        (misfit of the circles, over their total spread), ``order_counted`` (the ROI's
        order counted fringe by fringe along the force line through the window,
        :mod:`.fringes`), ``ambiguous`` (the count could not be made, or disagrees with the
        fit by more than half an order over the window or 0.35 at the ROI), ``method`` (``roi`` or ``roi-unreadable``; then the force
        entries are NaN).
    """
    field = choice(field, "field", ("light", "dark"))
    pnd = positive_number(pnd_N_per_m, "pnd_N_per_m")
    scale = positive_number(px_per_m, "px_per_m")
    cx, cy = (float(v) for v in center_px)
    px, py = (float(v) for v in contact_px)
    diameter = 2.0 * float(radius_px)
    diameters = np.linspace(window[0], window[1], N_DIAMETERS) * diameter
    found = fit_contact_fringes(image, (px, py), (cx - px, cy - py), diameters, field=field,
                                max_angle_deg=max_angle_deg, max_order=max_order)
    amount, fit, ux, uy = found["amount_px"], found["fit"], found["ux"], found["uy"]
    top_order = amount / diameters.min()
    result = dict(direction_deg=found["angle_deg"], fit=fit, residual=found["residual"])
    if top_order < min_order or fit < min_fit:
        result.update(fx_N=np.nan, fy_N=np.nan, magnitude_N=np.nan, fringe_order=top_order,
                      roi_d_px=0.1 * diameter, method="roi-unreadable", order_counted=np.nan, ambiguous=True)
        return result
    # The ROI in the window nearest a fringe (light: dark fringes at half orders 0.5, 1.5, ...;
    # dark field: 1, 2, ...); without one in the window, the 0.1 D circle, interpolated.
    offset = 0.5 if field == "light" else 0.0
    orders = amount / diameters
    fringe = np.maximum(np.round(orders - offset), 0 if field == "light" else 1) + offset
    distance = np.abs(orders - fringe)
    if np.min(distance) < 0.25:
        j = int(np.argmin(distance + 1e-3 * np.abs(diameters / diameter - 0.1)))
    else:
        j = int(np.argmin(np.abs(diameters / diameter - 0.1)))
    magnitude = pnd * amount / scale       # P = C N d with N d = A (px) / px_per_m
    counted, ambiguous = _counted_order(image, (px, py), (ux, uy), amount, diameter, float(diameters[j]), field)
    result.update(fx_N=magnitude * ux, fy_N=magnitude * uy, magnitude_N=magnitude,
                  fringe_order=float(orders[j]), roi_d_px=float(diameters[j]), method="roi",
                  order_counted=counted,
                  ambiguous=bool(ambiguous or abs(counted - orders[j]) > 0.35))
    return result


def _counted_order(image, contact, direction, amount, disk_diameter, roi_d, field):
    """The fringes crossed along the force line through the window, counted (a cross-check).

    Walking in along the force line from the window's outer end (0.14 D) to its inner end
    (0.07 D), each intensity extremum is a half order crossed (:mod:`.fringes`). The fit
    predicts how many: the half orders between A / 0.14 D and A / 0.07 D. The ROI's order is
    then the outer end's fitted order plus the counted climb to d. Far from a contact the
    other forces add to the order, so the count starts here rather than at an unloaded
    region; it checks the fringe density that fixes A.

    Returns (order at the ROI from the count, ambiguous).
    """
    outer, inner = 0.14 * disk_diameter, 0.07 * disk_diameter
    r = np.linspace(outer, inner, 200)
    x = contact[0] + r * direction[0]
    y = contact[1] + r * direction[1]
    values = sample_bilinear(image, y, x)
    window = _circle_samples(image, contact[0], contact[1], direction[0], direction[1],
                             np.linspace(0.07, 0.14, 8) * disk_diameter)
    low, high = np.percentile(window, [2, 98])
    full = float(high - low)
    start = amount / outer
    # The reference: the fitted order at the window's outer end fixes the branch to count from.
    order, ambiguous = count_fringe_order(values, field=field, full_range=full,
                                          start_branch=int(np.floor(2 * start)))
    k = int(np.argmin(np.abs(r - roi_d)))
    disagree = abs(order[-1] - amount / inner) > 0.5
    return float(order[k]), bool(ambiguous or disagree)
