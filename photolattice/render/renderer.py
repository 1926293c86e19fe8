"""Render a packing's isochromatic fringe image (circular polariscope, monochromatic).

Each disk's stress comes from the Michell superposition of its rim forces
(``elastic.disk_stress``), the fringe order from the stress-optic law and the
intensity from the polariscope law (``optics``). The work is vectorised over
the pixels of each disk's bounding box; the only Python loop is over disks.
"""

import numpy as np
from scipy import ndimage

from .._shared.errors import InputError
from .._shared.validation import as_float_array, choice, positive_number
from ..elastic import disk_stress, principal_stress_difference
from ..optics import FIELDS, fringe_order, intensity, leak_coefficients

BIT_DEPTHS = (8, 16)


def _subpixel_offsets(supersample):
    step = 1.0 / supersample
    return (np.arange(supersample) + 0.5) * step - 0.5


def render_packing(shape, disks, contacts, *, px_per_m, thickness_m, fringe_constant_N_per_m,
                   field="light", bit_depth=None, background=None, peak=1.0, blur_px=0.0,
                   noise=0.0, rim_px=0.0, vignetting=0.0, supersample=1, rng=None, leak=None,
                   black_level=0.0):
    """Synthetic circular-polariscope image of disks under rim point forces.

    Parameters
    ----------
    shape : (int, int)
        Image height and width, px.
    disks : dict of arrays
        ``disk, x_px, y_px, r_px``: centres (origin at the centre of pixel
        (0, 0), y down) and radii.
    contacts : dict of arrays
        ``disk, x_px, y_px, fx_N, fy_N``: the force on ``disk`` at a rim point.
        Each disk's set must balance (``elastic.check_equilibrium``).
    px_per_m, thickness_m, fringe_constant_N_per_m : float
        Pixel scale, disk thickness and material fringe constant.
    field : {'light', 'dark'}
        Polariscope arrangement: light field ``cos^2(pi N)``, dark ``sin^2(pi N)``.
    bit_depth : {None, 8, 16}
        None returns float64 in [0, 1]; 8 or 16 returns uint8 / uint16 at full scale.
    background : float, optional
        Level outside the disks, in units of ``peak``; by default that of an
        empty polariscope: ``peak`` in light field, 0 in dark field.
    peak : float
        Intensity of a bright fringe, as a fraction of full scale.
    blur_px : float
        Standard deviation of a Gaussian optical blur, px (0: none).
    noise : float
        Standard deviation of additive Gaussian noise, fraction of full scale.
    black_level : float
        A camera's dark offset, fraction of full scale, added to every pixel before the noise
        (0: none). The image is clipped to [0, 1] after the noise. Without an offset, the noise
        on a dark pixel is cut at 0: half of it is lost, and what is left sits on a bias of
        noise / sqrt(2 pi). A dark-field frame then looks cleaner than a camera's, and its
        weakest fringes sit on that bias (bench/RESULTS.md, session 42).
    rim_px : float
        Width of a dark band just inside each disk's edge, px (0: none).
    vignetting : float
        Lens fall-off: the image is multiplied by ``1 - vignetting (rho / rho_corner)^2``,
        rho the distance from the image centre (0: none; must be < 1).
    supersample : int
        Sub-samples per pixel side averaged into each pixel (1: pixel centres).
    rng : None, int or numpy.random.Generator
        Source of the noise.
    leak : (float, float), optional
        An imperfect polariscope's first-order leak ``(k1, k2)`` (:func:`..optics.intensity`):
        the isoclinic angle's term ``peak sin(2 pi N) (k1 cos 2 theta + k2 sin 2 theta)``, theta
        in image axes (x right, y down). None: an ideal polariscope.

    Returns
    -------
    image : (H, W) ndarray
        float64, uint8 or uint16 (``bit_depth``).
    """
    height, width = (int(s) for s in shape)
    if height <= 0 or width <= 0:
        raise InputError(f"shape: expected two positive integers, got {shape!r}")
    choice(field, "field", FIELDS)
    if bit_depth is not None:
        choice(bit_depth, "bit_depth", BIT_DEPTHS)
    px_per_m = positive_number(px_per_m, "px_per_m")
    thickness_m = positive_number(thickness_m, "thickness_m")
    fringe_constant_N_per_m = positive_number(fringe_constant_N_per_m, "fringe_constant_N_per_m")
    peak = positive_number(peak, "peak")
    blur_px = positive_number(blur_px, "blur_px", allow_zero=True)
    noise = positive_number(noise, "noise", allow_zero=True)
    black_level = positive_number(black_level, "black_level", allow_zero=True)
    if black_level >= 1:
        raise InputError(f"black_level: must be in [0, 1), got {black_level!r}")
    rim_px = positive_number(rim_px, "rim_px", allow_zero=True)
    vignetting = positive_number(vignetting, "vignetting", allow_zero=True)
    if vignetting >= 1:
        raise InputError(f"vignetting: must be in [0, 1), got {vignetting!r}")
    if isinstance(supersample, bool) or int(supersample) != supersample or supersample < 1:
        raise InputError(f"supersample: expected an integer >= 1, got {supersample!r}")
    supersample = int(supersample)
    if leak is not None:
        leak = leak_coefficients(leak)
    if background is None:
        background = peak if field == "light" else 0.0
    background = positive_number(background, "background", allow_zero=True)

    cx_all = as_float_array(disks["x_px"], "disks.x_px", ndim=1)
    cy_all = as_float_array(disks["y_px"], "disks.y_px", ndim=1)
    r_all = as_float_array(disks["r_px"], "disks.r_px", ndim=1)
    if np.any(r_all <= 0):
        raise InputError("disks.r_px: every radius must be > 0 px")
    contact_disk = np.asarray(contacts["disk"])
    contact_xy = np.column_stack([as_float_array(contacts["x_px"], "contacts.x_px", ndim=1),
                                  as_float_array(contacts["y_px"], "contacts.y_px", ndim=1)])
    contact_f = np.column_stack([as_float_array(contacts["fx_N"], "contacts.fx_N", ndim=1),
                                 as_float_array(contacts["fy_N"], "contacts.fy_N", ndim=1)])

    image = np.full((height, width), background, dtype=np.float64)
    offsets = _subpixel_offsets(supersample)
    for disk, cx, cy, r in zip(np.asarray(disks["disk"]), cx_all, cy_all, r_all):
        x0, x1 = max(int(np.floor(cx - r - 1)), 0), min(int(np.ceil(cx + r + 1)), width - 1)
        y0, y1 = max(int(np.floor(cy - r - 1)), 0), min(int(np.ceil(cy + r + 1)), height - 1)
        if x0 > x1 or y0 > y1:
            continue  # entirely outside the image
        ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1].astype(np.float64)
        dist = np.hypot(xs - cx, ys - cy)
        # Area coverage of the disk edge, linear over one pixel (anti-aliasing).
        coverage = np.clip(r - dist + 0.5, 0.0, 1.0)
        inside = coverage > 0
        rows = contact_disk == disk
        points_m = (contact_xy[rows] - (cx, cy)) / px_per_m
        forces = contact_f[rows]
        xs_in, ys_in = xs[inside], ys[inside]
        level = np.zeros(xs_in.shape)
        for dy in offsets:
            for dx in offsets:
                sx = (xs_in + dx - cx) / px_per_m
                sy = (ys_in + dy - cy) / px_per_m
                isoclinic = {}
                if len(forces):
                    sxx, syy, sxy = disk_stress(sx, sy, center=(0.0, 0.0), radius=r / px_per_m,
                                                thickness=thickness_m, contact_points=points_m,
                                                forces=forces)
                    difference = principal_stress_difference(sxx, syy, sxy)
                    order = fringe_order(difference, thickness_m, fringe_constant_N_per_m)
                    if leak is not None:
                        # The isoclinic angle: tan 2 theta = 2 sxy / (sxx - syy); where the stress
                        # difference vanishes so does the leak's sin(2 pi N), whatever theta.
                        safe = np.where(difference > 0, difference, 1.0)
                        isoclinic = dict(cos_2theta=np.where(difference > 0, (sxx - syy) / safe, 1.0),
                                         sin_2theta=np.where(difference > 0, 2.0 * sxy / safe, 0.0))
                else:
                    order = np.zeros(sx.shape)
                    isoclinic = dict(cos_2theta=np.ones(sx.shape), sin_2theta=np.zeros(sx.shape))
                level += intensity(order, field, peak=peak, leak=leak, **isoclinic)
        level /= supersample * supersample
        if rim_px > 0:
            rim_alpha = np.clip(dist[inside] - (r - rim_px) + 0.5, 0.0, 1.0)
            level *= 1.0 - rim_alpha
        patch = image[y0:y1 + 1, x0:x1 + 1]
        a = coverage[inside]
        patch[inside] = patch[inside] * (1.0 - a) + level * a

    if blur_px > 0:
        image = ndimage.gaussian_filter(image, sigma=blur_px, mode="nearest")
    if vignetting > 0:
        yy, xx = np.ogrid[:height, :width]
        rho2 = ((xx - (width - 1) / 2) ** 2 + (yy - (height - 1) / 2) ** 2) / (((width - 1) / 2) ** 2
                                                                              + ((height - 1) / 2) ** 2 + 1e-12)
        image = image * (1.0 - vignetting * rho2)
    if black_level > 0:
        image = image + black_level
    if noise > 0:
        image = image + np.random.default_rng(rng).normal(0.0, noise, size=image.shape)
    image = np.clip(image, 0.0, 1.0)
    if bit_depth is None:
        return image
    full = (1 << bit_depth) - 1
    dtype = np.uint8 if bit_depth == 8 else np.uint16
    return np.rint(image * full).astype(dtype)


def render_scene(scene, **options):
    """Render a :class:`~photolattice.render.Scene`; ``options`` as :func:`render_packing`."""
    return render_packing(scene.shape, scene.disks, scene.contacts, px_per_m=scene.px_per_m,
                          thickness_m=scene.thickness_m,
                          fringe_constant_N_per_m=scene.fringe_constant_N_per_m,
                          field=options.pop("field", scene.field), **options)
