"""photolattice: measure, predict and compare contact forces in photoelastic disk packings.

Subpackages: ``elastic`` (disk stress and displacements), ``optics``
(stress-optic law, polariscope, materials), ``render`` (synthetic fringe
images), ``io`` (files), and, as they arrive, ``analysis``, ``lattice``,
``compare`` and ``plot``.
"""

from ._shared.errors import InputError, NumericalError, PhotolatticeError, UnbalancedForcesError
from ._version import __version__

__all__ = ["InputError", "NumericalError", "PhotolatticeError", "UnbalancedForcesError", "__version__"]
