"""Checks at the library boundary, with messages that say how to fix the input."""

import numbers

import numpy as np

from .errors import InputError


def as_float_array(value, name, *, ndim=None, shape=None):
    """Convert ``value`` to a float64 array, or raise a clear :class:`InputError`."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, got {value!r}") from None
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    if shape is not None:
        for want, got in zip(shape, arr.shape):
            if want is not None and want != got:
                raise InputError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or infinity; give finite numbers")
    return arr


def positive_number(value, name, *, allow_zero=False):
    """Return ``value`` as a float after checking it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: must be {bound}, got {value!r}")
    return value


def whole_number(value, name, *, least=0):
    """Return ``value`` as an int after checking it is a whole number >= ``least`` (not a bool,
    not a float that happens to be whole)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"{name}: must be a whole number >= {least}, got {value!r}")
    return int(value)


def choice(value, name, options):
    """Check that ``value`` is one of ``options``."""
    if value not in options:
        raise InputError(f"{name}: must be one of {', '.join(map(str, options))}; got {value!r}")
    return value
