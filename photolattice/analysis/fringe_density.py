"""A start for the fit of a disk loaded to many fringes, from the density of its fringes.

At orders of tens of fringes the intensity misfit of :func:`.fit.fit_disk_forces` has basins a
few per cent wide in the proportions of the forces. A random search seldom lands in one
(the held-out frames at 8 x their load: four disks of a chain along a wall, each at about
2,000 N against the frame's typical 165 N, every one ended in another minimum). Where the
fringes are fine, the density of fringes |grad N| is a smooth function of the forces, and the
image measures it without knowing which fringe is which. For a pattern that is locally a plane
wave, ``I = a + b/2 -+ (b/2) m cos(2 pi N)`` (m the blur's contrast,
:func:`..optics.blur_attenuation`), the squared gradient of :func:`.gradient.squared_gradient`
(central differences along the grid's four directions), averaged over a fringe, is

    G = (b^2 / 8) m^2 [ (sin^2(2 pi N_x) + sin^2(2 pi N_y)) / 2
                        + (sin^2(2 pi (N_x + N_y)) + sin^2(2 pi (N_x - N_y))) / 4 ]

(N_x, N_y the order's gradient in fringes per pixel; for fringes wider than a few pixels,
``pi^2 b^2 m^2 |grad N|^2 / 2``), plus a constant from the image's noise. The image's map is
smoothed by DENSITY_SMOOTH_PX to average over a fringe. Fitting the model's map to it, with
the gain b^2/8 and the constant solved at each trial, gives the forces to a few per cent (the
four disks above: their ~2,000 N contacts 2.6-4.6 % high, the others above 100 N within 15 %):
close enough for the intensity fit to take them into its basin. Not an answer: the model leaves
out the blur's own gradient and the smoothing's spread, and the fringes' phase.

The forces are balanced by construction, as in the fit (the same basis of balanced sets).
"""

from types import SimpleNamespace

import numpy as np
from scipy import ndimage, optimize

from .._shared.periodic import cos_2pi
from .._shared.validation import positive_number
from ..elastic import isochromatic_unit_fields, isochromatic_unit_gradients
from .fit import _balanced_basis, _batch_sum_of_squares, disk_pixels
from .gradient import squared_gradient

#: The image's squared gradient is smoothed by a Gaussian of this standard deviation, px: an
#: average over a fringe where the fringes are a few pixels apart (where they are wider the
#: map still oscillates, and the intensity fit that follows reads such fringes anyway).
DENSITY_SMOOTH_PX = 3.0
#: Pixels used: inside (1 - DENSITY_RIM) R and farther than DENSITY_EXCLUSION R from each
#: contact, and at least 3 DENSITY_SMOOTH_PX + 1 px from the rim and the contacts (the smoothing
#: would carry the rim's edge and the contacts' unresolved fringes in).
DENSITY_RIM = 0.15
DENSITY_EXCLUSION = 0.2
#: Random sets of normal forces tried (log-uniform over DENSITY_RANGE x the level given, a
#: fixed seed), and how many of the best go on to a local fit of the map.
DENSITY_SETS = 2000
DENSITY_RANGE = (0.1, 30.0)
DENSITY_STARTS = 2
#: A local fit of the map stops after DENSITY_EVALUATIONS x the unknowns evaluations (MINPACK's
#: own default; 20 x (unknowns + 1) gave the same errors on the held-out frames at 8 x their load).
DENSITY_EVALUATIONS = 100
#: Trials are scored on every DENSITY_SCORE_STEP-th pixel; the local fits use all of them.
DENSITY_SCORE_STEP = 2


def gradient_energy_response(order_x, order_y, blur_px=0.0, *, fast=False):
    """The module's G over b^2 / 2: the fringe-averaged :func:`.gradient.squared_gradient` of
    fringes ``b m cos(2 pi N) / 2`` that are locally plane, their order's gradient (order_x,
    order_y) in fringes per pixel, m the contrast a Gaussian blur of ``blur_px`` leaves. For
    fringes wider than a few pixels and no blur, ``pi^2 |grad N|^2``.

    The four directions' sum in the module's formula is ``1 - cos^2(2 pi N_x) cos^2(2 pi N_y)``
    (sin^2 u = (1 - cos 2u) / 2, and cos(2a + 2b) + cos(2a - 2b) = 2 cos 2a cos 2b), which takes
    two cosines where the formula takes four sines. ``fast`` takes them by
    :func:`.._shared.periodic.cos_2pi` (to 1e-6; enough to rank trials), else in float64: the
    local fit stops on relative changes of its misfit near 1e-8, which 1e-6 noise would swamp."""
    if fast:
        cos_x, cos_y = cos_2pi(order_x), cos_2pi(order_y)
    else:
        cos_x, cos_y = np.cos(2.0 * np.pi * order_x), np.cos(2.0 * np.pi * order_y)
    response = 1.0 - (cos_x * cos_x) * (cos_y * cos_y)
    if blur_px > 0:
        response *= np.exp(-4.0 * np.pi ** 2 * blur_px ** 2 * (order_x * order_x + order_y * order_y))
    return response / 4.0


def density_pixels(shape, center_px, radius_px, contact_px, stride):
    """Pixel centres where the density map is fitted (see DENSITY_RIM, DENSITY_EXCLUSION)."""
    r = float(radius_px)
    margin = 3.0 * DENSITY_SMOOTH_PX + 1.0
    if margin >= r:
        return np.empty(0, dtype=int), np.empty(0, dtype=int)
    xs, ys = disk_pixels(shape, center_px, r, contact_px, rim=max(DENSITY_RIM, margin / r),
                         exclusion=max(DENSITY_EXCLUSION, margin / r), stride=stride)
    return xs.astype(int), ys.astype(int)


def smoothed_gradient_energy(image, center_px, radius_px):
    """The image's squared gradient, smoothed by DENSITY_SMOOTH_PX, over a box round the disk:
    ``(map, (x0, y0))``, the map's origin in the image."""
    image = np.asarray(image, dtype=np.float64)
    cx, cy = center_px
    reach = float(radius_px) + 4.0 * DENSITY_SMOOTH_PX + 2.0
    y0, y1 = max(int(cy - reach), 0), min(int(cy + reach) + 2, image.shape[0])
    x0, x1 = max(int(cx - reach), 0), min(int(cx + reach) + 2, image.shape[1])
    energy = ndimage.gaussian_filter(squared_gradient(image[y0:y1, x0:x1]), DENSITY_SMOOTH_PX, mode="nearest")
    return energy, (x0, y0)


def mean_gradient_energy(image, center_px, radius_px, contact_px, stride=2):
    """The disk's smoothed squared gradient averaged over the pixels the density fit uses (NaN
    where there are none): how busy its image is. An unloaded disk shows the image noise's
    alone (3/4 of the noise's variance, white noise through :func:`.gradient.squared_gradient`),
    a disk of tens of fringes 50-100 x that even where its fringes are greyed by a blur."""
    xs, ys = density_pixels(np.shape(image), center_px, radius_px, contact_px, stride)
    if len(xs) == 0:
        return float("nan")
    energy, (x0, y0) = smoothed_gradient_energy(image, center_px, radius_px)
    return float(np.mean(energy[ys - y0, xs - x0]))


def density_forces(image, center_px, radius_px, contact_px, level_N, *, fringe_constant_N_per_m, thickness_m,
                   px_per_m, blur_px=0.0, stride=2, sets=DENSITY_SETS):
    """Contact forces of one disk from the density of its fringes (a start for the intensity fit).

    Parameters
    ----------
    image : (M, N) ndarray
        Fringe channel, floats (light or dark field alike: the density does not see which).
    center_px, radius_px, contact_px
        As :func:`.fit.fit_disk_forces` (K >= 2 contacts).
    level_N : float
        The forces' expected scale: random normal forces are drawn over DENSITY_RANGE x it.
    blur_px : float
        The camera's blur (a Gaussian's standard deviation, px), when known.

    Returns
    -------
    dict or None
        ``forces_N`` (K, 2), balanced and compressive overall, ``cost`` (the map's sum of
        squared misfits over its sum of squares about its mean) and ``pixels``; None where the
        disk has too few pixels clear of its rim and contacts, or fewer than two contacts.
    """
    problem = _density_map(image, center_px, radius_px, contact_px, fringe_constant_N_per_m=fringe_constant_N_per_m,
                           thickness_m=thickness_m, px_per_m=px_per_m, blur_px=blur_px, stride=stride)
    if problem is None:
        return None
    level = positive_number(level_N, "level_N")
    k = len(problem.inward)
    rng = np.random.default_rng(0)
    magnitudes = level * np.exp(rng.uniform(*np.log(DENSITY_RANGE), size=(int(sets), k)))
    candidates = (magnitudes[:, :, None] * problem.inward[None]).reshape(len(magnitudes), -1) @ problem.basis
    scored = slice(None, None, DENSITY_SCORE_STEP)
    values = problem.values[scored]
    values = values - values.mean()
    chunk = max(1, 32768 // max(len(values), 1))
    # The gain b^2 / 8 held >= 0: a map anticorrelated with the image's is no density at all.
    costs = np.concatenate([_batch_sum_of_squares(problem.model(candidates[i:i + chunk], scored, fast=True), values,
                                                  nonnegative=True) for i in range(0, len(candidates), chunk)])
    best = None
    for j in np.argsort(costs)[:DENSITY_STARTS]:
        fitted = optimize.least_squares(problem.misfit, candidates[j], jac=problem.jacobian, method="lm",
                                        x_scale="jac", max_nfev=DENSITY_EVALUATIONS * len(candidates[j]))
        if best is None or fitted.cost < best.cost:
            best = fitted
    forces = (problem.basis @ best.x).reshape(-1, 2)
    if np.sum(forces * problem.inward) < 0:        # the density does not see the forces' sign either
        forces = -forces
    return dict(forces_N=forces, cost=float(2.0 * best.cost), pixels=len(problem.values))


def _density_map(image, center_px, radius_px, contact_px, *, fringe_constant_N_per_m, thickness_m, px_per_m,
                 blur_px=0.0, stride=2):
    """The density fit of one disk: its map's pixels and values, the balanced basis, the
    contacts' inward normals, the model (many coordinate sets at once), and the misfit and its
    Jacobian in the basis coordinates (one set); None where density_forces returns None."""
    fsig = positive_number(fringe_constant_N_per_m, "fringe_constant_N_per_m")
    t = positive_number(thickness_m, "thickness_m")
    scale = positive_number(px_per_m, "px_per_m")
    blur = positive_number(blur_px, "blur_px", allow_zero=True)
    points_px = np.asarray(contact_px, dtype=np.float64).reshape(-1, 2)
    k = len(points_px)
    center = np.asarray(center_px, dtype=np.float64)
    xs, ys = density_pixels(np.shape(image), center, radius_px, points_px, stride)
    if k < 2 or len(xs) < 8 * (2 * k - 3):
        return None
    energy, (x0, y0) = smoothed_gradient_energy(image, center, radius_px)
    values = energy[ys - y0, xs - x0]
    values_centred = values - values.mean()
    spread = float(values_centred @ values_centred)
    if spread <= 0:
        return None

    # Metres about the disk's centre, as in the fit; the fields of the balanced basis sets once.
    x_m, y_m = (xs - center[0]) / scale, (ys - center[1]) / scale
    radius_m = float(radius_px) / scale
    offsets = (points_px - center) / scale
    # On the rim, as the fit puts them (a detected contact lies a fraction of a pixel off it).
    points_m = offsets * (radius_m / np.hypot(offsets[:, 0], offsets[:, 1]))[:, None]
    basis = _balanced_basis(np.zeros(2), points_m)
    geometry = dict(center=(0.0, 0.0), radius=radius_m, thickness=t, contact_points=points_m)
    unit_difference, unit_shear = isochromatic_unit_fields(x_m, y_m, **geometry)
    # D = sxx - syy, T = 2 sxy and their x and y gradients, per basis set (m, n) each.
    fields = [basis.T @ unit_difference, basis.T @ unit_shear]
    fields += [basis.T @ g for g in isochromatic_unit_gradients(x_m, y_m, **geometry)]
    per_px = t / fsig / scale       # fringes per pixel per (stress gradient per metre)
    blur_rate = 4.0 * np.pi ** 2 * blur ** 2

    def orders(coordinates, columns=slice(None)):
        d, s, ddx, ddy, dsx, dsy = (coordinates @ f[:, columns] for f in fields)
        magnitude = np.maximum(np.hypot(d, s), 1e-300)
        return d, s, ddx, ddy, dsx, dsy, magnitude, (per_px * (d * ddx + s * dsx) / magnitude,
                                                       per_px * (d * ddy + s * dsy) / magnitude)

    def model(coordinates, columns=slice(None), fast=False):
        return gradient_energy_response(*orders(coordinates, columns)[-1], blur, fast=fast)

    last = {}

    def fitted(coordinates):
        """At one coordinate set: its orders' terms, the model map, centred, its |.|^2 and the
        gain (>= 0), kept for the Jacobian that the local fit asks for at the same point."""
        if last.get("at") is None or not np.array_equal(last["at"], coordinates):
            terms = orders(coordinates[None])
            shape = gradient_energy_response(*terms[-1], blur)[0]
            centred = shape - shape.mean()
            cross, norm = float(centred @ values_centred), max(float(centred @ centred), 1e-300)
            last.update(at=np.array(coordinates, copy=True), state=(terms, shape, centred, norm, max(cross, 0.0) / norm))
        return last["state"]

    def misfit(coordinates):
        _, _, centred, _, gain = fitted(coordinates)
        return (gain * centred - values_centred) / np.sqrt(spread)

    def jacobian(coordinates):
        # The variable-projection Jacobian, as the fit's (fit.fit_disk_forces): with the gain g
        # and the constant re-solved, d r / d p_j = P (g dG_j) - (dG_j . r) G_c / |G_c|^2, P the
        # projection off the constant and G. dG_j = dR/dN_x dN_x/dp_j + dR/dN_y dN_y/dp_j, with
        # R = m^2 (1 - cx^2 cy^2) / 4 (cx = cos 2 pi N_x), so dR/dN_x = pi m^2 cx sx cy^2
        # - 2 blur_rate N_x R, and N_x = k (D D_x + T T_x) / S, S = |(D, T)|.
        (d, s, ddx, ddy, dsx, dsy, magnitude, (order_x, order_y)), response, centred, norm, gain = fitted(coordinates)
        if gain == 0.0:
            return np.zeros((len(values), len(coordinates)))
        cx, sx = np.cos(2 * np.pi * order_x), np.sin(2 * np.pi * order_x)
        cy, sy = np.cos(2 * np.pi * order_y), np.sin(2 * np.pi * order_y)
        contrast = np.exp(-blur_rate * (order_x * order_x + order_y * order_y)) if blur > 0 else 1.0
        along_x = np.pi * contrast * cx * sx * cy * cy - 2.0 * blur_rate * order_x * response
        along_y = np.pi * contrast * cy * sy * cx * cx - 2.0 * blur_rate * order_y * response
        D, T, DX, DY, TX, TY = fields
        d_magnitude = (d * D + s * T) / magnitude                      # (m, n)
        u_x, u_y = d * ddx + s * dsx, d * ddy + s * dsy
        d_order_x = per_px * ((D * ddx + d * DX + T * dsx + s * TX) - u_x * d_magnitude / magnitude) / magnitude
        d_order_y = per_px * ((D * ddy + d * DY + T * dsy + s * TY) - u_y * d_magnitude / magnitude) / magnitude
        d_shape = along_x * d_order_x + along_y * d_order_y          # (m, n)
        d_centred = d_shape - d_shape.mean(axis=1, keepdims=True)
        residual = gain * centred - values_centred
        projected = gain * (d_centred - np.outer(d_centred @ centred / norm, centred))
        columns = projected - np.outer(d_centred @ residual / norm, centred)
        return columns.T / np.sqrt(spread)

    inward = center - points_px
    inward /= np.hypot(inward[:, 0], inward[:, 1])[:, None]
    return SimpleNamespace(values=values, basis=basis, inward=inward, model=model, misfit=misfit, jacobian=jacobian)
