"""cos(2 pi x) and sin(2 pi x) of large arrays, fast, to within 1e-6 absolute.

NumPy's float64 cosine runs at about 40 ns an element on the benchmark machine (no SIMD
kernel for float64 there), its float32 cosine at about 3.5 ns. The fringe fits evaluate
cos^2(pi N) over thousands of pixels hundreds of times per disk, where the image itself is
known to ~1e-3: so the argument is reduced to its fractional period in float64 (exact), and
the cosine of that, in [0, 2 pi), is taken in float32. The error is that of a float32
argument in [0, 2 pi) (about 5e-7 rad) and of the float32 cosine (a few ulp): < 1e-6.
"""

import numpy as np

_TWO_PI = np.float32(2.0 * np.pi)


def _phase(x):
    x = np.asarray(x, dtype=np.float64)
    phase = np.asarray(x - np.floor(x), dtype=np.float32)
    phase *= _TWO_PI
    return phase


def cos_2pi(x):
    """cos(2 pi x), float64 result (computed in float32 on the reduced argument)."""
    phase = _phase(x)
    return np.cos(phase, out=phase).astype(np.float64)


def sin_2pi(x):
    """sin(2 pi x), float64 result (computed in float32 on the reduced argument)."""
    phase = _phase(x)
    return np.sin(phase, out=phase).astype(np.float64)
