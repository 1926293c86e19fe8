"""Image -> disks -> contacts -> fringe orders -> forces (seed Part II).

Shares physics with ``render`` through ``elastic`` and ``optics``, never code:
the render -> analyze round trip is an honest test.
"""

from .disks import detect_disks
from .preprocess import to_float_image

__all__ = ["detect_disks", "to_float_image"]
