"""Intensity behind a circular polariscope in monochromatic light."""

import numpy as np

from .._shared.validation import choice

FIELDS = ("light", "dark")


def intensity(order, field="light", *, peak=1.0):
    """Isochromatic intensity for fringe order N.

    Dark field: ``I = I0 sin^2(pi N)``; light field: ``I = I0 cos^2(pi N)``
    (PHYSICS.md section 3). In light field the dark fringes sit at half orders
    0.5, 1.5, ...; in dark field at the integers 0, 1, 2, ...

    Parameters
    ----------
    order : array_like
        Fringe order N (>= 0).
    field : {'light', 'dark'}
    peak : float
        I0, the intensity of a bright fringe.
    """
    choice(field, "field", FIELDS)
    phase = np.pi * np.asarray(order, dtype=np.float64)
    if field == "light":
        return peak * np.cos(phase) ** 2
    return peak * np.sin(phase) ** 2
