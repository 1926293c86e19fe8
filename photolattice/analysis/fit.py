"""Full-field force inversion: fit the elastic disk solution to a disk's whole fringe pattern.

For one disk with K contacts the unknowns are the contact forces, restricted to the
balanced ones: ``f = B p`` with B an orthonormal basis of the null space of the three
equilibrium equations (force and torque), so every trial set balances by
construction and there are 2K - 3 unknowns. The model image is the Michell stress
(:func:`photolattice.elastic.isochromatic_unit_fields`) through the stress-optic law and the
polariscope, ``I = a + b cos^2(pi N)`` (light field; ``sin^2`` dark), with the disk's
intensity offset a and scale b solved linearly for each trial (variable projection); an
imperfect polariscope's first-order leak ``b sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta)``
is in the model when given (``leak``; the pipeline estimates it per frame), and so is a
camera's blur (``blur_px``: a Gaussian's average of the fringes over the locally quadratic
order field, which lowers their contrast, exp(-2 pi^2 sigma^2 |grad N|^2) where the order is
linear, and shifts them by about sigma^2 lap N / 2 where it curves).
The residual runs over the pixels inside the rim, leaving out a small neighbourhood of
each contact (where the point-force solution is singular and real contacts are
Hertzian). The initial guess comes from the ROI method; a scan of its overall magnitude
(12 % apart, and 1 % apart where the pattern reaches order 4) guards against the
neighbouring fringe-count minima, and a random search over the normal forces (``search``,
used by the pipeline for disks whose first fit stays poor) against starts in no useful basin.
The ideal image cannot tell a force set from its reverse (a leak can, weakly); the
compressive one is returned.
"""

import functools
from types import SimpleNamespace

import numpy as np
from scipy.fft import irfft2, next_fast_len, rfft2

from .._shared.periodic import cos_2pi, sin_2pi
from .._shared.validation import choice, positive_number
from ..elastic import (equilibrium_matrix, isochromatic_unit_fields, isochromatic_unit_gradients,
                       isochromatic_unit_hessians,
                       project_to_equilibrium)
from ..optics import leak_coefficients, quadratic_blur



#: The fit leaves out the disk's rim, this fraction of the radius (the dark rim of light-field
#: frames, the edge's anti-aliasing) and, where it models a camera's blur, BLUR_RIM_SIGMAS of the
#: blur more: what the blur carries in from the dark rim and the background. One disk blurred
#: by 0.8 px with a 2 px dark rim, its side forces: -0.06 % with the margin, +1.6 % without
#: (bench/RESULTS.md, session 46).
FIT_RIM = 0.05
BLUR_RIM_SIGMAS = 3.0

#: Fitted pixels lie this many radii apart (every 2nd pixel at R = 70 px, every 4th at 125 px):
#: the fringe pattern scales with the disk, so a spacing in radii resolves the same fringes at
#: any resolution, and every disk has ~3,000 fitted pixels.
FIT_PIXEL_SPACING = 1.0 / 35.0
#: A model image whose cos^2 varies by less than this (orders below ~0.02) has no fringes to
#: scale: its misfit is reported against the image's scatter.
FLAT_MODEL = 1e-3
#: Local fits started from the best sets of a random search (``search``).
SEARCH_STARTS = 3
#: The search scores its trials on every SEARCH_COARSE_STEP-th pixel of the fit, then the best
#: SEARCH_KEEP again on every SEARCH_PIXEL_STEP-th, in chunks of trials of about
#: SEARCH_CHUNK_VALUES values (trials x pixels). Chunks of 128 kB stay in the core's cache and
#: below the size at which glibc's malloc maps fresh pages for every temporary (a 25 x 3,500
#: stack of orders: 0.48 ms in chunks of 5 trials, 1.5 ms at once, timed alone; chunks of 250
#: trials were 580 kB). The same sums either way.
SEARCH_COARSE_STEP = 12
SEARCH_KEEP = 50
#: The overall scales at which each of the search's SEARCH_KEEP best sets is scored again (a
#: factor of 1.07 apart, within 0.6-1.6 of its drawn size), before the local fits start.
SEARCH_SCALES = np.geomspace(0.6, 1.6, 15)
SEARCH_PIXEL_STEP = 3
SEARCH_CHUNK_VALUES = 16384
#: The scan of a start's overall scale scores its trials on every SCAN_PIXEL_STEP-th fitted
#: pixel, then the best SCAN_KEEP again on all of them.
SCAN_PIXEL_STEP = 4
SCAN_KEEP = 4
#: The scan again at these scales, 1 % apart over the same range: at tens of fringes a basin is
#: a few per cent wide in the overall scale (session 40: a disk of the held-out frames at 8 x the
#: load, started 3 % off its truth by the fringe density, ended 3-5 % high at a negative
#: intensity scale from the coarse scan's best; from the fine scan's at the truth).
FINE_SCAN = np.geomspace(0.25, 6.0, 320)
#: ... where the start's largest fitted order at the coarse scan's best scale is at least this: a scale
#: error e moves the fringes at order N by e N, half a fringe when e = 1 / (2 N), which is the
#: coarse step (12 %) at N = 4. Below it the coarse best is inside its basin (and on PeGS Step09,
#: orders below 1, the fine scan everywhere moved the two sides' pooled agreement 0.213 -> 0.228).
FINE_SCAN_MIN_ORDER = 4.0
#: Tolerances of the local fits (MINPACK's ftol, xtol, gtol). A fit's cost at its optimum is
#: about n s^2 / 2 (n pixels, s the misfit per pixel) and the forces' own statistical spread
#: moves it by about m s^2 / 2 (m unknowns), a relative 1e-3 for 5 unknowns and 3,500 pixels:
#: 1e-4 stops well inside that. It took a fifth fewer evaluations than 1e-5 on the held-out
#: frames, with the same errors to 0.01 % and the same Step09 agreement to 0.001; 1e-8 had
#: taken ~20 % longer than 1e-5 for the same forces.
LOCAL_TOL = 1e-4
#: With ``push_only``, a contact's pull costs PUSH_WEIGHT x sqrt(pixels) x the image's spread per
#: starting force scale of it: a pull of 1e-3 of the forces then costs as much as the whole
#: image's misfit, a limit as near hard as the least-squares fit allows (at 100 x less, the
#: Step09 medians moved by 0.02 either way, within their noise; bench/RESULTS.md, session 33).
PUSH_WEIGHT = 1000.0


def _offset_and_scale(shape, values_centred, values_mean, fixed_scale=None):
    """Offset a and scale b of ``a + b shape`` nearest the values (closed-form least squares)
    for one model image (n,); stacks of trials are scored by :func:`_batch_sum_of_squares`.
    The values come centred, with their mean (the fit calls this for every trial). With
    ``fixed_scale`` b is given and only a is solved for. Returns floats (a, b)."""
    mean = shape.sum() / shape.size                 # np.mean's arithmetic, without its overhead
    if fixed_scale is not None:
        amplitude = float(fixed_scale)
        return float(values_mean - amplitude * mean), amplitude
    centred = shape - mean
    spread = float(centred @ centred)
    amplitude = float(centred @ values_centred) / spread if spread > 1e-300 else 0.0
    return float(values_mean - amplitude * mean), amplitude


def _levenberg_marquardt(residual, jacobian, x0, *, tol, max_nfev):
    """Minimise ``0.5 |residual(x)|^2`` from x0: Levenberg-Marquardt with Marquardt's diagonal
    scaling and Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, Algorithm 3.16).

    A disk's fit has 1-15 unknowns and thousands of residuals: the normal equations of that
    size cost microseconds, where scipy's trust-region solver spends about a millisecond per
    step on an SVD of the Jacobian and its bookkeeping, half the fit's time. Stops as
    MINPACK does: when a step lowers the cost by less than ``tol`` of it, moves the unknowns
    by less than ``tol`` of their size, or the scaled gradient is below ``tol``.
    Returns a namespace: ``x``, ``cost``, ``fun`` and ``jac`` (at x), ``success``, ``message``.
    """
    x = np.array(x0, dtype=np.float64)
    fun = residual(x)
    cost = 0.5 * float(fun @ fun)
    jac = jacobian(x)
    nfev, damping, growth = 1, 1e-3, 2.0
    message = "the evaluation budget ran out"
    normal = None                  # the normal equations at x, made again only when x moves
    while nfev < max_nfev:
        if normal is None:
            normal = jac.T @ jac
            gradient = jac.T @ fun
            diagonal = np.maximum(normal.diagonal(), 1e-12 * max(float(normal.diagonal().max()), 1e-300))
            if float(np.max(np.abs(gradient) / np.sqrt(diagonal))) <= tol * max(np.sqrt(2 * cost), 1e-300):
                message = "the scaled gradient is below the tolerance"
                break
        try:
            step = np.linalg.solve(normal + damping * np.diag(diagonal), -gradient)
        except np.linalg.LinAlgError:
            damping *= growth
            growth *= 2.0
            continue
        trial = x + step
        trial_fun = residual(trial)
        nfev += 1
        trial_cost = 0.5 * float(trial_fun @ trial_fun)
        predicted = -(float(gradient @ step) + 0.5 * float(step @ normal @ step))
        gain = (cost - trial_cost) / predicted if predicted > 0 else -1.0
        if gain > 0:
            decrease = cost - trial_cost
            x, fun, cost = trial, trial_fun, trial_cost
            jac = jacobian(x)
            normal = None
            damping *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            growth = 2.0
            if decrease <= tol * cost:
                message = "the cost changed by less than the tolerance"
                break
            if np.linalg.norm(step) <= tol * (tol + np.linalg.norm(x)):
                message = "the unknowns changed by less than the tolerance"
                break
        else:
            damping *= growth
            growth *= 2.0
            if np.linalg.norm(step) <= tol * (tol + np.linalg.norm(x)):
                message = "no step lowers the cost"
                break
    success = not message.startswith("the evaluation budget")
    return SimpleNamespace(x=x, cost=cost, fun=fun, jac=jac, success=success, message=message)


def _batch_sum_of_squares(shapes, values_centred, fixed_scale=None, nonnegative=False):
    """Sum of squared misfits ``a + b shape - values`` (a and b at their best; with
    ``nonnegative``, b >= 0) of each row of a stack of model images (m, n).

    With a at its best the misfit is ``b s_c - y_c`` (s_c, y_c the centred shape and values),
    so its sum of squares is ``b^2 |s_c|^2 - 2 b s_c.y_c + |y_c|^2``, and with b at its best
    too, ``|y_c|^2 - b s_c.y_c``: from the sums the scale already needs, without the misfit
    array (half the passes over a stack of trials). Image noise keeps the misfit's sum above
    ~1e-4 of ``|y_c|^2``, so the difference keeps about 12 digits: more than ranking trials needs."""
    mean = shapes.sum(axis=-1) / shapes.shape[-1]
    centred = shapes - mean[:, None]
    spread = np.einsum("ij,ij->i", centred, centred)
    cross = centred @ values_centred
    total = float(values_centred @ values_centred)
    if fixed_scale is not None:
        amplitude = float(fixed_scale)
        return np.maximum(amplitude * amplitude * spread - 2.0 * amplitude * cross + total, 0.0)
    amplitude = np.where(spread > 1e-300, cross / np.maximum(spread, 1e-300), 0.0)
    if nonnegative:
        amplitude = np.maximum(amplitude, 0.0)
    return np.maximum(total - amplitude * cross, 0.0)


def _leak_direction(difference, shear2, magnitude, leak):
    """The leak's isoclinic factor ``k1 cos 2 theta + k2 sin 2 theta = (k1 D + k2 T) / S`` per
    pixel (D = sxx - syy, T = 2 sxy, S = |(D, T)| floored away from zero: where the stress
    difference vanishes, so does the leak's sin(2 pi N))."""
    return (leak[0] * difference + leak[1] * shear2) / np.maximum(magnitude, 1e-300)


def _balanced_basis(center, points):
    """Orthonormal basis (2K, 2K-3) of the force sets on ``points`` in force and torque balance."""
    _, singular, vt = np.linalg.svd(equilibrium_matrix(center, points))
    rank = int(np.sum(singular > 1e-10 * singular.max()))
    return vt[rank:].T


@functools.lru_cache(maxsize=16)
def _lag_rings(shape):
    """Each cell's ring of lag (the rounded length of its cyclic lag) on an FFT grid of ``shape``:
    the same for every disk of a size, so made once (a sixth of the estimate's time)."""
    lag_y = np.fft.fftfreq(shape[0]) * shape[0]
    lag_x = np.fft.fftfreq(shape[1]) * shape[1]
    ring = np.rint(np.hypot(lag_y[:, None], lag_x[None, :])).astype(int)
    ring.flags.writeable = False
    return ring


def residual_correlation_area(xs, ys, residual, stride):
    """Sum of a disk's misfit autocorrelation over the lags, in fitted pixels (>= 1).

    The residual is put on its pixel grid (spacing ``stride``); its autocorrelation (by FFT,
    normalised by the mask's own, so the disk's outline does not count) is averaged over
    rings of lag and summed out to the first ring where it is no longer positive: beyond
    that the estimate is noise. White noise gives about 1; a misfit smooth over an area of
    A fitted pixels gives about A.
    """
    ix = np.rint((xs - xs.min()) / stride).astype(int)
    iy = np.rint((ys - ys.min()) / stride).astype(int)
    # Zero-padded to twice the extent (no wrap-around), rounded up to a size the FFT does fast.
    shape = (next_fast_len(2 * (int(iy.max()) + 1), real=True), next_fast_len(2 * (int(ix.max()) + 1), real=True))
    grid = np.zeros(shape)
    mask = np.zeros(shape)
    grid[iy, ix] = residual - np.mean(residual)
    mask[iy, ix] = 1.0
    spectrum, mask_spectrum = rfft2(grid), rfft2(mask)
    products = irfft2(spectrum * np.conj(spectrum), s=shape)
    overlaps = irfft2(mask_spectrum * np.conj(mask_spectrum), s=shape)
    if products[0, 0] <= 0:
        return 1.0
    # Lags with enough pixel pairs to estimate from (a quarter of the pixels at least).
    usable = overlaps > 0.25 * overlaps[0, 0]
    rho = np.where(usable, products / np.maximum(overlaps, 1.0), 0.0) / (products[0, 0] / overlaps[0, 0])
    ring = _lag_rings(shape)
    counts = np.bincount(ring[usable], minlength=ring.max() + 1)
    sums = np.bincount(ring[usable], rho[usable], minlength=ring.max() + 1)
    with np.errstate(invalid="ignore"):
        profile = sums / counts
    # Rings 1, 2, ... up to the first with no positive correlation left.
    ends = np.flatnonzero(~(profile[1:] > 0))
    last = int(ends[0]) if len(ends) else len(profile) - 1
    return float(max(1.0, 1.0 + np.sum(sums[1:last + 1])))


def force_uncertainties(forces_N, covariance_N2):
    """One standard deviation of each contact force's magnitude and direction.

    ``covariance_N2`` (2K, 2K) is the forces' covariance in the order F_1x, F_1y, F_2x, ...
    (:func:`fit_disk_forces`), or (K, 2, 2) each force's own block. To first order a force F's
    magnitude varies along its unit vector n and its direction along the unit normal t:
    sd(|F|) = sqrt(n^T C n) and sd(angle) = sqrt(t^T C t) / |F|, with C the contact's 2 x 2
    block (so they hold while the bars are small against |F|). Returns
    ``(magnitude_N, direction_deg)``, each (K,); NaN where the covariance is not finite, and the
    direction NaN for a zero force.
    """
    forces = np.asarray(forces_N, dtype=np.float64).reshape(-1, 2)
    covariance = np.asarray(covariance_N2, dtype=np.float64)
    k = len(forces)
    if covariance.shape == (k, 2, 2):
        blocks = np.stack([covariance[:, 0, 0], covariance[:, 0, 1], covariance[:, 1, 1]], axis=1)
    elif covariance.shape == (2 * k, 2 * k):
        blocks = np.stack([covariance[0::2, 0::2].diagonal(), covariance[0::2, 1::2].diagonal(),
                           covariance[1::2, 1::2].diagonal()], axis=1)   # (K, 3): var x, cov xy, var y
    else:
        raise ValueError(f"covariance_N2 must be ({2 * k}, {2 * k}) or ({k}, 2, 2) for {k} forces, "
                         f"got {covariance.shape}")
    magnitude = np.hypot(forces[:, 0], forces[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        n = forces / magnitude[:, None]
        along = n[:, 0] ** 2 * blocks[:, 0] + 2 * n[:, 0] * n[:, 1] * blocks[:, 1] + n[:, 1] ** 2 * blocks[:, 2]
        across = n[:, 1] ** 2 * blocks[:, 0] - 2 * n[:, 0] * n[:, 1] * blocks[:, 1] + n[:, 0] ** 2 * blocks[:, 2]
        direction = np.degrees(np.sqrt(np.maximum(across, 0.0)) / magnitude)
    # A zero force has no direction, and |F| is not linear about it: its sd is the vector's,
    # sqrt(var x + var y), as uncertainty_N gives it.
    zero = magnitude == 0
    along = np.where(zero, blocks[:, 0] + blocks[:, 2], along)
    return np.sqrt(np.maximum(along, 0.0)), np.where(zero, np.nan, direction)


def disk_pixels(shape, center_px, radius_px, contact_px, *, rim=FIT_RIM, exclusion=0.08, stride=1):
    """Pixel centres used in a disk's fit: inside ``(1 - rim) R``, away from every contact."""
    cx, cy = center_px
    r = float(radius_px)
    y0, y1 = max(int(cy - r), 0), min(int(cy + r) + 1, shape[0])
    x0, x1 = max(int(cx - r), 0), min(int(cx + r) + 1, shape[1])
    yy, xx = np.mgrid[y0:y1:stride, x0:x1:stride]
    keep = (xx - cx) ** 2 + (yy - cy) ** 2 <= ((1 - rim) * r) ** 2
    for px, py in np.asarray(contact_px, dtype=np.float64).reshape(-1, 2):
        keep &= (xx - px) ** 2 + (yy - py) ** 2 > (exclusion * r) ** 2
    return xx[keep].astype(np.float64), yy[keep].astype(np.float64)


def fit_disk_forces(image, center_px, radius_px, contact_px, initial_forces_N, *, field="light",
                    fringe_constant_N_per_m, thickness_m, px_per_m, stride=None, restarts=(1.0,),
                    uncertain=None, search=0, accept_residual=None, fixed_scale=None, leak=None,
                    with_leak_jacobian=False, push_only=False, blur_px=0.0):
    """Contact forces of one disk fitted to its fringe pattern.

    Parameters
    ----------
    image : (M, N) ndarray
        Fringe channel, floats.
    center_px : (2,)
    radius_px : float
    contact_px : (K, 2) array_like
        Contact points on the rim, px (image axes, y down). K >= 2.
    initial_forces_N : (K, 2) array_like
        Starting forces (N, on the disk); projected onto the balanced ones.
    stride : int, optional
        Use every ``stride``-th pixel in each direction. By default the spacing follows the
        disk's size (``FIT_PIXEL_SPACING``), so a disk costs the same at any resolution.
    restarts : sequence of float
        Local fits start from these multiples of the best overall scale of the start (one
        by default: further multiples changed no result on the held-out frames once the
        search existed, and cost a local fit each).
    uncertain : (K,) bool array_like, optional
        Contacts whose starting magnitude is a guess (unreadable by the ROI method, or
        washed out): each is first scanned alone along its normal over a wide range.
    search : int
        If > 0, this many random sets of normal forces (log-uniform, 0.1-10 x the largest
        starting magnitude, a fixed seed) are tried too, and the local fits also start from
        the best few of them (those first): a global search for disks whose start is in no
        useful basin.
    accept_residual : float, optional
        Stop trying further starts once a local fit's relative residual is at most this.
    fixed_scale : float, optional
        The intensity scale b, given instead of fitted (the offset is still solved for): for a
        disk whose own fit cannot fix it (the pipeline's scale check, ``_check_scales``).
    leak : (float, float), optional
        The polariscope's first-order leak ``(k1, k2)``, relative to b: the model image is
        then ``a + b [sin^2(pi N) + sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta)]`` (dark
        field; ``cos^2`` light), theta the isoclinic angle (:func:`..optics.intensity`). A frame
        property, which the pipeline estimates (``analyze_frame(..., leak="auto")``); None for
        an ideal polariscope.
    blur_px : float
        The camera's blur, the standard deviation of a Gaussian in pixels (0: ideal pixels).
        The model's fringes are then the Gaussian's average of ``cos(2 pi N)`` over the order
        field expanded to second order about each pixel (its gradient and Hessian from
        :func:`..elastic.isochromatic_unit_gradients` and
        :func:`..elastic.isochromatic_unit_hessians`; :func:`..optics.quadratic_blur`): they lose
        contrast where they are fine, ``exp(-2 pi^2 sigma^2 |grad N|^2)`` where the order is
        linear (:func:`..optics.blur_attenuation`), so that near a strong contact, where the
        image shows grey, the model no longer draws fringes; and they shift where the order
        curves. The rim left out grows by BLUR_RIM_SIGMAS sigma. One disk blurred by 0.8 px:
        its forces within 0.06 %, against 0.38-9.8 % low fitted as sharp pixels and 0.07-1.0 %
        with the contrast alone (``tests/analysis/test_fit.py``).
    push_only : bool
        Hold every contact to pushing: a residual row per contact against a normal force that
        pulls (signed so that the disk's contacts push overall, the sign the fit takes anyway),
        weighted as a near-hard limit (PUSH_WEIGHT). The misfit, the residual and the
        uncertainty stay the image's alone.

    Returns
    -------
    dict
        ``forces_N`` (K, 2), ``uncertainty_N`` (K,) (one standard deviation of the force
        vector, from the Jacobian at the optimum, the misfit's variance scaled by its
        correlation area: :func:`residual_correlation_area`), ``covariance_N2`` (2K, 2K) (the
        forces' covariance behind it, in the order F_1x, F_1y, F_2x, ...), ``residual`` (RMS
        intensity misfit over the disk's intensity scale), ``scale`` and ``offset`` (b and a), ``unloaded_level``
        (the model's intensity at order 0: a + b in light field, a in dark), ``success``,
        ``message``, ``pixels``, ``max_order`` (the largest fitted fringe order over the
        fitted pixels); with ``with_leak_jacobian`` also ``fun`` (the misfit at the optimum),
        ``jacobian`` (its Jacobian in the balanced coordinates), ``leak_jacobian`` (in the
        leak (k1, k2), the forces held) and ``coordinates`` (the optimum's coordinates).
    """
    field = choice(field, "field", ("light", "dark"))
    leak = None if leak is None else leak_coefficients(leak)
    blur = positive_number(blur_px, "blur_px", allow_zero=True)
    fsig = positive_number(fringe_constant_N_per_m, "fringe_constant_N_per_m")
    t = positive_number(thickness_m, "thickness_m")
    scale = positive_number(px_per_m, "px_per_m")
    points_px = np.asarray(contact_px, dtype=np.float64).reshape(-1, 2)
    k = len(points_px)
    if k < 2:
        return dict(forces_N=np.full((k, 2), np.nan), uncertainty_N=np.full(k, np.nan),
                    covariance_N2=np.full((2 * k, 2 * k), np.nan), residual=np.nan,
                    scale=np.nan, offset=np.nan, unloaded_level=np.nan, success=False,
                    message="fewer than two contacts", pixels=0, max_order=np.nan)
    center_m = np.asarray(center_px, dtype=np.float64) / scale
    radius_m = float(radius_px) / scale
    points_m = points_px / scale
    offsets = points_m - center_m
    points_m = center_m + offsets * (radius_m / np.hypot(offsets[:, 0], offsets[:, 1]))[:, None]
    if stride is None:
        stride = max(1, int(round(FIT_PIXEL_SPACING * float(radius_px))))
    xs, ys = disk_pixels(image.shape, center_px, radius_px, points_px, stride=stride,
                         rim=FIT_RIM + BLUR_RIM_SIGMAS * blur / float(radius_px))
    values = np.asarray(image, dtype=np.float64)[ys.astype(int), xs.astype(int)]
    x_m, y_m = xs / scale, ys / scale
    basis = _balanced_basis(center_m, points_m)

    # The stress is linear in the forces: the fields of each balanced basis set, once, make
    # every trial a weighted sum and the Jacobian analytic. The isochromatic order sees
    # sxx - syy and 2 sxy only (principal_stress_difference), so each trial needs two weighted
    # sums, of the basis sets' fields, themselves sums of the unit forces' fields.
    unit_difference, unit_shear = isochromatic_unit_fields(x_m, y_m, center=center_m, radius=radius_m,
                                                           thickness=t, contact_points=points_m)
    diff_fields = basis.T @ unit_difference                      # (m, n)
    shear_fields = basis.T @ unit_shear
    to_order = t / fsig
    blur_variance = (blur / scale) ** 2              # the blur's variance, m^2
    # The blur's exponent per squared order gradient (per metre): -2 pi^2 sigma^2, sigma in m.
    blur_rate = -2.0 * np.pi ** 2 * blur_variance
    if blur > 0:
        # dD/dx, dD/dy, dT/dx, dT/dy of each basis set (4, m, n), and the second derivatives
        # D_xx, D_xy, D_yy, T_xx, T_xy, T_yy (6, m, n).
        gradient_fields = np.stack([basis.T @ g for g in isochromatic_unit_gradients(
            x_m, y_m, center=center_m, radius=radius_m, thickness=t, contact_points=points_m)])
        hessian_fields = np.stack([basis.T @ h for h in isochromatic_unit_hessians(
            x_m, y_m, center=center_m, radius=radius_m, thickness=t, contact_points=points_m)])

    def order_of(difference, shear2):
        return to_order * np.sqrt(difference * difference + shear2 * shear2)

    def stress_gradient(difference, shear2, gradients):
        """dS/dx and dS/dy of S = |(D, T)| from D, T and their gradients (4, ...), S floored."""
        magnitude = np.sqrt(difference * difference + shear2 * shear2)
        magnitude = np.maximum(magnitude, 1e-6 * max(float(np.max(magnitude)), 1e-300))
        return ((difference * gradients[0] + shear2 * gradients[2]) / magnitude,
                (difference * gradients[1] + shear2 * gradients[3]) / magnitude, magnitude)

    def contrast_from(stress_slope):
        """The blur's contrast factor per pixel from ``stress_gradient``'s (dS/dx, dS/dy, S)."""
        sx, sy, _ = stress_slope
        return np.exp(blur_rate * to_order * to_order * (sx * sx + sy * sy))

    def attenuation_of(difference, shear2, gradients):
        """The blur's contrast factor per pixel for a locally linear order (None without
        blur): what the scans and the search rank their trials by."""
        return None if blur == 0 else contrast_from(stress_gradient(difference, shear2, gradients))

    def curvature_of(difference, shear2, gradients, hessians):
        """A Gaussian blur's effect on the fringes where the order is locally quadratic
        (:func:`..optics.quadratic_blur`, the exact Gaussian average of exp(2 pi i N) over the
        order expanded to second order about each pixel), from D, T and their first and second
        derivatives. Returns quadratic_blur's terms with S (rounded, below) and its gradient
        (``sx, sy``) and Hessian (``sxx, sxy, syy``), which the Jacobian needs.
        """
        dx, dy, tx, ty = gradients
        dxx, dxy, dyy, txx, txy, tyy = hessians
        # S's curvature grows as 1 / S towards an isotropic point (D = T = 0, the tip of a cone
        # of N), where no quadratic expansion holds over the blur's width: S is taken there as
        # sqrt(S^2 + eps^2), eps = sigma |grad (D, T)| (the cone's tip rounded over one sigma),
        # which changes nothing where S >> eps and keeps the curvature finite.
        spread = blur_variance * (dx * dx + dy * dy + tx * tx + ty * ty)
        magnitude = np.sqrt(difference * difference + shear2 * shear2 + spread)
        magnitude = np.maximum(magnitude, 1e-300)
        sx = (difference * dx + shear2 * tx) / magnitude
        sy = (difference * dy + shear2 * ty) / magnitude
        sxx = (difference * dxx + shear2 * txx + dx * dx + tx * tx - sx * sx) / magnitude
        sxy = (difference * dxy + shear2 * txy + dx * dy + tx * ty - sx * sy) / magnitude
        syy = (difference * dyy + shear2 * tyy + dy * dy + ty * ty - sy * sy) / magnitude
        terms = quadratic_blur((to_order * sx, to_order * sy), (to_order * sxx, to_order * sxy, to_order * syy),
                               blur_variance)
        terms.update(magnitude=magnitude, sx=sx, sy=sy, sxx=sxx, sxy=sxy, syy=syy)
        return terms

    last = {}

    def orders(p):
        # The local fit asks for the residual and then the Jacobian at the same point: the
        # second call reuses the first's sums (the same arrays, not a recomputation).
        if last.get("p") is not None and np.array_equal(last["p"], p):
            return last["orders"]
        difference, shear2 = p @ diff_fields, p @ shear_fields
        result = difference, shear2, order_of(difference, shear2)
        last["p"], last["orders"] = np.array(p, copy=True), result
        if blur > 0:
            # The gradients and the Hessians, and the blur's terms, kept for the Jacobian at
            # the same point.
            last["gradients"] = gradient_fields.transpose(0, 2, 1) @ p     # (4, n)
            last["hessians"] = hessian_fields.transpose(0, 2, 1) @ p       # (6, n)
            last["curvature"] = curvature_of(difference, shear2, last["gradients"], last["hessians"])
            last["attenuation"] = last["curvature"]["contrast"]
        return result

    def attenuation(p):
        orders(p)
        return last.get("attenuation")

    def shifted(p):
        """The order the blurred fringes show at p: N plus the blur's phase shift (N without
        blur)."""
        order = orders(p)[2]
        return order if blur == 0 else order + last["curvature"]["shift"]

    def plane_contrast(p):
        """The plane-wave contrast at p (the scans' and the search's model of the blur)."""
        difference, shear2, _ = orders(p)
        return attenuation_of(difference, shear2, last.get("gradients"))

    def wave_of(order, direction=None):
        # cos^2(pi N) = (1 + cos 2 pi N) / 2 (light), sin^2(pi N) = (1 - cos 2 pi N) / 2 (dark):
        # the part +-cos(2 pi N) / 2 about the mean grey; with a leak, plus sin(2 pi N) times
        # its isoclinic factor ``direction`` (k1 cos 2 theta + k2 sin 2 theta, _leak_direction).
        wave = cos_2pi(order)
        wave *= 0.5 if field == "light" else -0.5
        if direction is not None:
            wave += sin_2pi(order) * direction
        return wave

    def shape_of(order, direction=None, contrast=None):
        # The model image: the mean grey plus the wave, its contrast lowered by a blur.
        wave = wave_of(order, direction)
        if contrast is not None:
            wave *= contrast
        wave += 0.5
        return wave

    def direction_of(difference, shear2, order):
        return None if leak is None else _leak_direction(difference, shear2, order / to_order, leak)

    def model_shape(p):
        difference, shear2, order = orders(p)
        if last.get("shape_for") is not order:   # the image of the orders in hand, once
            last["shape_for"], last["shape"] = order, shape_of(shifted(p),
                                                               direction_of(difference, shear2, order),
                                                               attenuation(p))
        return last["shape"]

    values_mean = float(np.mean(values))
    values_centred = values - values_mean

    def solve_linear(shape):
        return _offset_and_scale(shape, values_centred, values_mean, fixed_scale)

    def residual(p):
        shape = model_shape(p)
        offset, amplitude = solve_linear(shape)
        fun = offset + amplitude * shape - values            # the misfit, a and b at their best
        # The Jacobian at the same point (the local fit asks for it next) reuses a, b and r.
        last["misfit_for"], last["misfit"] = shape, (offset, amplitude, fun)
        return fun

    def state_at(p):
        """At p: D, T, the orders, S (floored), the model shape, b and the misfit (reusing the
        residual's, which the local fit asks for first)."""
        difference, shear2, order = orders(p)
        shape = model_shape(p)
        if last.get("misfit_for") is not shape:
            residual(p)
        amplitude, fun = last["misfit"][1:]
        return difference, shear2, order, np.maximum(order / to_order, 1e-300), shape, amplitude, fun

    def jacobian(p):
        # The variable-projection Jacobian (Golub & Pereyra 1973) of the misfit r = a + b s - y,
        # with a and b re-solved at every p: dr/dp_j = P (b ds_j) - (ds_j . r) s_c / |s_c|^2,
        # P the projection off the constant and the shape s (s_c its centred part), and
        # ds_j = dcos^2(pi N)/dN dN/dp_j, dN/dp_j = (t/f) (D dD_j + T dT_j) / S (D = sxx - syy,
        # T = 2 sxy). With b given (fixed_scale) only the constant is re-solved: P is the
        # projection off it and the second term is absent. The first term alone, not projected
        # (used until session 14), was 6-71 % off a central difference, and most fits took twice
        # the iterations (about 10 residual evaluations instead of 5) and stopped short.
        # The per-pixel factors (ds/dN (t/f) D / S and its T twin) are folded into two (n,)
        # weights first, so the (m, n) arrays are touched a few times in place: a third of the
        # time of forming d_order and d_shapes one product at a time.
        difference, shear2, order, magnitude, shape, amplitude, fun = state_at(p)
        if blur > 0:
            return projected_columns(blurred_shape_derivatives(difference, shear2, order, magnitude), shape,
                                     amplitude, fun)
        weight = sin_2pi(order)
        weight *= (-np.pi if field == "light" else np.pi) * to_order
        weight /= magnitude
        along_difference, along_shear = weight * difference, weight * shear2
        if leak is not None:
            # d/dD and d/dT of sin(2 pi N) g, g = (k1 D + k2 T) / S the leak's isoclinic factor:
            # cos(2 pi N) 2 pi (t/f) (D/S) g + sin(2 pi N) (k1 - g D/S) / S, and its T twin.
            g = _leak_direction(difference, shear2, magnitude, leak)
            turn = 2.0 * np.pi * to_order * cos_2pi(order) * g / magnitude
            wave_over = sin_2pi(order) / magnitude
            along_difference += turn * difference + wave_over * (leak[0] - g * difference / magnitude)
            along_shear += turn * shear2 + wave_over * (leak[1] - g * shear2 / magnitude)
        d_shapes = np.multiply(diff_fields, along_difference)     # ds_j, (m, n)
        d_shapes += shear_fields * along_shear
        return projected_columns(d_shapes, shape, amplitude, fun)

    def blurred_shape_derivatives(difference, shear2, order, magnitude):
        """ds_j (m, n) of the blurred model s = 1/2 + m W(N + psi / 2 pi) (curvature_of).

        ds = m W' (dN + dpsi / 2 pi) + W m dlog m (+ m sin(2 pi N') dg with a leak, g its
        isoclinic factor), and log m and psi depend on P, tau, delta and W, themselves on
        grad S and S's Hessian (k = 2 pi (t/f) grad S, H = 2 pi (t/f) Hess S). The per-pixel
        factors of d grad S and d Hess S are carried back to those of dD_j, dT_j and their
        first and second derivatives' fields (d grad S and d Hess S by the product rule of
        grad S = (D grad D + T grad T) / S and S_ab = (D D_ab + T T_ab + D_a D_b + T_a T_b -
        S_a S_b) / S, with curvature_of's S = sqrt(D^2 + T^2 + sigma^2 |grad (D, T)|^2)).
        """
        c = last["curvature"]
        m = c["contrast"]
        shifted_order = order + c["shift"]
        cos_e, sin_e = cos_2pi(shifted_order), sin_2pi(shifted_order)
        half = 0.5 if field == "light" else -0.5
        wave = half * cos_e
        slope = -2.0 * np.pi * half * sin_e                  # dW / dN
        g = None
        if leak is not None:
            g = _leak_direction(difference, shear2, magnitude, leak)
            wave = wave + sin_e * g
            slope = slope + 2.0 * np.pi * cos_e * g
        s2 = blur_variance
        p_, tau, w_, u, d_, a_, b_ = (c[key] for key in ("p", "tau", "w", "u", "d", "a", "b"))
        k1, k2, hxx, hxy, hyy = (c[key] for key in ("k1", "k2", "hxx", "hxy", "hyy"))
        # log m and psi's partial derivatives in P, W, tau and delta (optics.quadratic_blur's formulas).
        log_m_parts = (-0.5 * s2 * u / d_, -0.5 * s2 * s2 * tau / d_,
                       -tau / (2.0 * d_) - 0.5 * s2 * (s2 * w_ - 2.0 * tau * a_ / d_) / d_,
                       u / (2.0 * d_) - 0.5 * s2 * (-p_ + 2.0 * u * a_ / d_) / d_)
        psi_parts = (-0.5 * s2 * tau / d_, 0.5 * s2 * s2 * u / d_,
                     u / (2.0 * d_) - 0.5 * s2 * (p_ - 2.0 * tau * b_ / d_) / d_,
                     tau / (2.0 * d_) - 0.5 * s2 * (s2 * w_ + 2.0 * u * b_ / d_) / d_)

        def in_k_and_h(x_p, x_w, x_tau, x_delta):
            # d x = a1 dk1 + a2 dk2 + bxx dHxx + bxy dHxy + byy dHyy
            return (x_p * 2.0 * k1 + x_w * (2.0 * k1 * hyy - 2.0 * k2 * hxy),
                    x_p * 2.0 * k2 + x_w * (2.0 * k2 * hxx - 2.0 * k1 * hxy),
                    x_tau * s2 + x_delta * s2 * s2 * hyy + x_w * k2 * k2,
                    -2.0 * x_delta * s2 * s2 * hxy - 2.0 * x_w * k1 * k2,
                    x_tau * s2 + x_delta * s2 * s2 * hxx + x_w * k1 * k1)

        to_phase = 2.0 * np.pi * to_order
        c_sx, c_sy, c_sxx, c_sxy, c_syy = (m * to_phase * (slope * of_psi / (2.0 * np.pi) + wave * of_log_m)
                                           for of_log_m, of_psi in zip(in_k_and_h(*log_m_parts),
                                                                       in_k_and_h(*psi_parts)))
        floored = c["magnitude"]
        sx, sy, sxx, sxy, syy = (c[key] for key in ("sx", "sy", "sxx", "sxy", "syy"))
        dx, dy, tx, ty = last["gradients"]
        dxx, dxy, dyy, txx, txy, tyy = last["hessians"]
        # Back through S's Hessian, then its gradient, then S (the rounded S of curvature_of).
        c_s = np.zeros_like(m)
        on_d, on_t = np.zeros_like(m), np.zeros_like(m)
        on_grad = [np.zeros_like(m) for _ in range(4)]       # dD_x, dD_y, dT_x, dT_y
        on_hess = [c_sxx * difference / floored, c_sxy * difference / floored, c_syy * difference / floored,
                   c_sxx * shear2 / floored, c_sxy * shear2 / floored, c_syy * shear2 / floored]
        on_d += (c_sxx * dxx + c_sxy * dxy + c_syy * dyy) / floored
        on_t += (c_sxx * txx + c_sxy * txy + c_syy * tyy) / floored
        on_grad[0] += (2.0 * c_sxx * dx + c_sxy * dy) / floored
        on_grad[1] += (2.0 * c_syy * dy + c_sxy * dx) / floored
        on_grad[2] += (2.0 * c_sxx * tx + c_sxy * ty) / floored
        on_grad[3] += (2.0 * c_syy * ty + c_sxy * tx) / floored
        c_sx = c_sx - (2.0 * c_sxx * sx + c_sxy * sy) / floored
        c_sy = c_sy - (2.0 * c_syy * sy + c_sxy * sx) / floored
        c_s -= (c_sxx * sxx + c_sxy * sxy + c_syy * syy) / floored
        on_d += (c_sx * dx + c_sy * dy) / floored
        on_t += (c_sx * tx + c_sy * ty) / floored
        on_grad[0] += c_sx * difference / floored
        on_grad[1] += c_sy * difference / floored
        on_grad[2] += c_sx * shear2 / floored
        on_grad[3] += c_sy * shear2 / floored
        c_s -= (c_sx * sx + c_sy * sy) / floored
        on_d += c_s * difference / floored
        on_t += c_s * shear2 / floored
        for i, gradient in enumerate(last["gradients"]):      # S's eps^2 = sigma^2 |grad (D, T)|^2
            on_grad[i] += c_s * blur_variance * gradient / floored
        # The order itself, dN = (t/f) (D dD + T dT) / S (unfloored S, as without blur).
        along = m * slope * to_order / magnitude
        on_d += along * difference
        on_t += along * shear2
        if g is not None:
            on_d += m * sin_e * (leak[0] - g * difference / magnitude) / magnitude
            on_t += m * sin_e * (leak[1] - g * shear2 / magnitude) / magnitude
        d_shapes = np.multiply(diff_fields, on_d)
        d_shapes += shear_fields * on_t
        for fields, weights in ((gradient_fields, on_grad), (hessian_fields, on_hess)):
            for field_of, weight_of in zip(fields, weights):
                d_shapes += field_of * weight_of
        return d_shapes

    def projected_columns(d_shapes, shape, amplitude, fun):
        """The variable-projection Jacobian columns (n, m) of shape derivatives ``d_shapes``
        (m, n; overwritten), at the shape, scale and misfit in hand."""
        projecting = False
        if fixed_scale is None:
            centred = shape - shape.sum() / shape.size
            spread = float(centred @ centred)
            if spread > 1e-300:
                projecting = True
                shape_term = d_shapes @ fun                            # ds_j . r, r the misfit at p
        columns = d_shapes                                           # b ds_j, then projected
        columns *= amplitude
        means = columns.sum(axis=1) / columns.shape[1]
        if projecting:
            projected = columns @ centred - means * centred.sum()   # (b ds_j - mean) . s_c
            columns -= np.outer((projected + shape_term) / spread, centred)
        columns -= means[:, None]
        return columns.T

    def leak_jacobian(p):
        """d misfit / d (k1, k2) at p (n, 2), a and b re-solved: the leak's shapes
        ``sin(2 pi N) cos 2 theta`` and ``sin(2 pi N) sin 2 theta``, projected as the forces' are."""
        difference, shear2, order, magnitude, shape, amplitude, fun = state_at(p)
        wave = sin_2pi(shifted(p))
        if blur > 0:
            wave *= attenuation(p)
        return projected_columns(np.vstack([wave * difference / magnitude, wave * shear2 / magnitude]), shape,
                                 amplitude, fun)

    def search_costs(candidates, step):
        """Sum of squared misfits of many trial coordinate sets at once, on every step-th pixel
        (the same sums as ``residual`` gives one set at a time)."""
        sub = slice(None, None, step)
        sub_centred = values[sub] - float(np.mean(values[sub]))
        costs = np.empty(len(candidates))
        chunk = max(1, SEARCH_CHUNK_VALUES // len(sub_centred))
        for first in range(0, len(candidates), chunk):
            trial = candidates[first:first + chunk]
            difference, shear2 = trial @ diff_fields[:, sub], trial @ shear_fields[:, sub]
            order = order_of(difference, shear2)
            contrast = None
            if blur > 0:
                contrast = attenuation_of(difference, shear2, [trial @ g[:, sub] for g in gradient_fields])
            shape = shape_of(order, direction_of(difference, shear2, order), contrast)
            costs[first:first + chunk] = _batch_sum_of_squares(shape, sub_centred, fixed_scale)
        return costs

    start = np.asarray(initial_forces_N, dtype=np.float64).reshape(-1, 2).copy()
    inward = -offsets / np.hypot(offsets[:, 0], offsets[:, 1])[:, None]
    if uncertain is not None and np.any(uncertain):
        # One contact at a time, the others held: the magnitude along the inward normal that
        # matches the image best, over two and a half decades. B^T f (the coordinates of f's
        # balanced projection, see the search below) is linear in f: the 25 trials of a contact
        # are the others' part plus a multiple of its own.
        level = max(float(np.max(np.hypot(*start.T))), 1e-6)
        magnitudes = np.geomspace(0.02, 8.0, 25) * level
        for j in np.flatnonzero(uncertain):
            others, own = start.copy(), np.zeros_like(start)
            others[j], own[j] = 0.0, inward[j]
            trials = (basis.T @ others.reshape(-1))[None, :] + magnitudes[:, None] * (basis.T @ own.reshape(-1))
            start[j] = magnitudes[int(np.argmin(search_costs(trials, 1)))] * inward[j]
    start = project_to_equilibrium(center_m, points_m, start)
    p0 = basis.T @ start.reshape(-1)
    # The fringe count is what a local fit cannot change: scan the overall magnitude of the
    # starting pattern first (cheap, one image per trial) and refine from the best scales.
    # The order is linear in an overall scale of the forces: one order image serves every trial.
    # The trials are scored on every SCAN_PIXEL_STEP-th pixel first, and the best SCAN_KEEP of
    # them again on every pixel.
    # A leak's isoclinic factor does not change with a positive overall scale either.
    trials = np.geomspace(0.25, 6.0, 29)
    difference0, shear0, order0 = orders(p0)
    direction0 = direction_of(difference0, shear0, order0)
    sub = slice(None, None, SCAN_PIXEL_STEP)
    sub_order, sub_values = order0[sub], values[sub]
    sub_direction = None if direction0 is None else direction0[sub]
    sub_centred = sub_values - float(np.mean(sub_values))
    # A blur's contrast at the scale s is m0^(s^2) (the gradient scales with the forces), for the
    # plane-wave part of the blur's model that the scan ranks its trials by.
    contrast0 = plane_contrast(p0)
    log_contrast0 = None if contrast0 is None else np.log(np.maximum(contrast0, 1e-300))

    def scaled_contrast(factors, where):
        return None if log_contrast0 is None else np.exp(factors[:, None] ** 2 * log_contrast0[None, where])

    def best_of(trials):
        coarse = _batch_sum_of_squares(shape_of(trials[:, None] * sub_order[None, :], sub_direction,
                                                scaled_contrast(trials, sub)), sub_centred, fixed_scale)
        kept = np.argsort(coarse)[:SCAN_KEEP]
        costs = _batch_sum_of_squares(shape_of(trials[kept, None] * order0[None, :], direction0,
                                               scaled_contrast(trials[kept], slice(None))), values_centred,
                                      fixed_scale)
        return float(trials[kept[int(np.argmin(costs))]])

    best_scale = best_of(trials)
    # The trials are 12 % apart; at tens of fringes a basin is a few per cent wide in the
    # overall scale, and the trials can miss it whole. Where the pattern reaches
    # FINE_SCAN_MIN_ORDER the scan is made again over the same range 1 % apart.
    if best_scale * float(np.max(order0, initial=0.0)) >= FINE_SCAN_MIN_ORDER:
        best_scale = best_of(FINE_SCAN)
    starts = [factor * p0 for factor in best_scale * np.asarray(restarts)]
    if search > 0:
        level = max(float(np.max(np.hypot(*start.T))), 1e-6)
        rng = np.random.default_rng(0)
        magnitudes = level * np.exp(rng.uniform(np.log(0.1), np.log(10.0), size=(search, k)))
        # The basis is orthonormal and spans the balanced sets, so B^T f is the coordinates of
        # f's balanced projection. The trials are scored together on a sparse subset of the
        # pixels, the best SEARCH_KEEP of them again on a denser one (the local fits that
        # follow use every pixel).
        candidates = (magnitudes[:, :, None] * inward[None]).reshape(search, -1) @ basis
        costs = search_costs(candidates, SEARCH_COARSE_STEP)
        if SEARCH_KEEP < search:
            kept = np.argsort(costs)[:SEARCH_KEEP]
            candidates, costs = candidates[kept], search_costs(candidates[kept], SEARCH_PIXEL_STEP)
        # Each kept set at its best overall scale (SEARCH_SCALES): at orders of several fringes
        # a set of the right proportions is in its basin only within a few per cent of the
        # right size, which the random magnitudes seldom hit (the 2 x 2 square at 134 N a
        # column: every disk ended flat or poor without this, every one within 0.05 % with it
        # and the blur given).
        scaled = (candidates[:, None, :] * SEARCH_SCALES[None, :, None]).reshape(-1, candidates.shape[1])
        scaled_costs = search_costs(scaled, SEARCH_PIXEL_STEP).reshape(len(candidates), len(SEARCH_SCALES))
        at_best = np.argmin(scaled_costs, axis=1)
        candidates = candidates * SEARCH_SCALES[at_best][:, None]
        costs = scaled_costs[np.arange(len(candidates)), at_best]
        starts = [candidates[j] for j in np.argsort(costs)[:SEARCH_STARTS]] + starts
    fit_residual, fit_jacobian = residual, jacobian
    if push_only:
        # N_k = along_k . p: the inward normal force of contact k in the balanced coordinates.
        along = (inward[:, :, None] * basis.reshape(k, 2, -1)).sum(axis=1)
        weight = (PUSH_WEIGHT * np.sqrt(len(values)) * max(float(np.std(values)), 1e-12)
                  / max(float(np.max(np.hypot(*start.T))), 1e-6))

        def pushes(p):
            normal = along @ p
            sign = 1.0 if normal.sum() >= 0 else -1.0     # the fit's own sign (see below)
            return sign, sign * normal

        def held_residual(p):
            _, normal = pushes(p)
            return np.concatenate([residual(p), weight * np.minimum(normal, 0.0)])

        def held_jacobian(p):
            sign, normal = pushes(p)
            return np.vstack([jacobian(p), (weight * sign) * along * (normal < 0)[:, None]])

        fit_residual, fit_jacobian = held_residual, held_jacobian

    best = None
    for p_start in starts:
        result = _levenberg_marquardt(fit_residual, fit_jacobian, p_start, tol=LOCAL_TOL, max_nfev=200)
        if push_only:   # the image's misfit alone from here on (residual, uncertainty, scale)
            result.fun, result.jac = result.fun[:len(values)], result.jac[:len(values)]
            result.cost = 0.5 * float(result.fun @ result.fun)
        if best is None or result.cost < best.cost:
            best = result
        if accept_residual is not None:
            amplitude = abs(solve_linear(model_shape(best.x))[1])
            if np.sqrt(2 * best.cost / len(values)) <= accept_residual * amplitude:
                break
    shape = model_shape(best.x)
    offset, amplitude = solve_linear(shape)
    max_order = float(np.max(orders(best.x)[2]))
    # An unloaded pixel's intensity: a + b in light field (cos^2 = 1 at order 0), a in dark.
    unloaded = offset + amplitude if field == "light" else offset
    if np.std(shape) < FLAT_MODEL:
        # No fringes in the model (every force ~0): the scale is undetermined, and the misfit
        # is measured against the image's own scatter instead (about 1 for a fringed disk).
        offset, amplitude = float(np.mean(values)), max(float(np.std(values)), 1e-12)
        unloaded = offset
    forces = (basis @ best.x).reshape(-1, 2)
    # The isochromatics do not change when every force reverses (they see |sigma_1 - sigma_2|);
    # contacts push, so take the sign that makes the disk's contacts compressive overall.
    if np.sum((forces * inward).sum(axis=1)) < 0:
        forces = -forces
    dof = max(len(values) - len(best.x) - 2, 1)
    # The misfit is not white noise: blur and the model's own errors (radii, the contacts'
    # neighbourhoods) make it smooth over many pixels. For residuals correlated over an area
    # of kappa fitted pixels the least-squares covariance is kappa times the white-noise one
    # (the sum of the residual's autocorrelation over the lags; 1 for white noise).
    sigma2 = 2 * best.cost / dof * residual_correlation_area(xs, ys, best.fun, stride)
    try:
        cov_p = np.linalg.inv(best.jac.T @ best.jac) * sigma2
        cov_f = basis @ cov_p @ basis.T
        uncertainty = np.sqrt(np.maximum(cov_f[0::2, 0::2].diagonal() + cov_f[1::2, 1::2].diagonal(), 0.0))
    except np.linalg.LinAlgError:
        uncertainty = np.full(k, np.nan)
        cov_f = np.full((2 * k, 2 * k), np.nan)
    rms = float(np.sqrt(2 * best.cost / len(values)))
    result = dict(forces_N=forces, uncertainty_N=uncertainty, residual=rms / max(abs(float(amplitude)), 1e-12),
                  covariance_N2=cov_f, scale=float(amplitude), offset=float(offset),
                  unloaded_level=float(unloaded), success=bool(best.success), message=str(best.message),
                  pixels=int(len(values)), max_order=max_order)
    if with_leak_jacobian:
        # For a frame-level estimate of the leak (pipeline._estimate_leak): the misfit and its
        # Jacobians in the forces' coordinates and in the leak at the optimum.
        result.update(fun=best.fun, jacobian=best.jac, leak_jacobian=leak_jacobian(best.x), coordinates=best.x)
    return result

