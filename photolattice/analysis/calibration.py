"""Fringe readings for calibration images (seed Part II 3.2): a disk's centre order, a half-plane's A."""

import numpy as np
from scipy import ndimage

from .._shared.validation import choice, positive_number
from .preprocess import to_float_image
from .roi import fit_contact_fringes, fit_fringe_amount


def centre_order(image, center_px, radius_px, *, load_axis_deg=90.0, field="light", max_order=15.0):
    """Centre fringe order of a disk in diametral compression, from its whole transverse diameter.

    Along the diameter across the load axis (Part II eq. 3.1),
    ``N(x) = N_c (D^4 - 4 D^2 x^2) / (D^2 + 4 x^2)^2``: the intensity there is fitted
    with ``a + b cos(2 pi N_c g(x))`` (light field; dark flips b), which counts the
    fringes from the unloaded rim (N = 0) inwards and interpolates the fraction.

    Parameters
    ----------
    image : (M, N) ndarray
    center_px : (2,) array_like
    radius_px : float
    load_axis_deg : float
        Direction of the load axis in the image, degrees from the x axis (90: vertical).

    Returns
    -------
    (N_c, r2)
    """
    field = choice(field, "field", ("light", "dark"))
    radius = positive_number(radius_px, "radius_px")
    image = to_float_image(image)
    across = np.deg2rad(load_axis_deg + 90.0)
    x = np.linspace(-0.92, 0.92, 400) * radius
    px = center_px[0] + x * np.cos(across)
    py = center_px[1] + x * np.sin(across)
    values = ndimage.map_coordinates(image, [py, px], order=1, mode="nearest")
    d = 2.0 * radius
    shape = (d**4 - 4 * d**2 * x**2) / (d**2 + 4 * x**2) ** 2
    return fit_fringe_amount(values, shape, field, max_order, n_grid=3000)


def half_plane_amount(image, load_px, *, inward=(0.0, 1.0), window_px, field="light", max_order=15.0):
    """``A = N d`` (px) and the force direction of a point load on a half-plane (Part II 3.2.2).

    Parameters
    ----------
    load_px : (2,) array_like
        Load point on the edge, px.
    inward : (2,) array_like
        Unit vector into the half-plane (default: the edge is at the top of the image).
    window_px : (float, float)
        Diameters of the fringe circles to use, px: away from the load's contact zone
        and from the specimen's far edges.

    Returns
    -------
    dict
        As :func:`photolattice.analysis.roi.fit_contact_fringes`.
    """
    lo, hi = (positive_number(v, "window_px") for v in window_px)
    diameters = np.linspace(lo, hi, 40)
    return fit_contact_fringes(to_float_image(image), load_px, inward, diameters, field=field,
                               max_order=max_order)
