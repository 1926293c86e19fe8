"""photolattice: measure, predict and compare contact forces in photoelastic disk packings.

Subpackages: ``elastic`` (disk stress and displacements), ``optics``
(stress-optic law, polariscope, materials, calibration arithmetic), ``render``
(synthetic fringe images), ``analysis`` (frames -> disks, contacts, forces by the
ROI method or a full-field fit), ``lattice`` (the lattice type model), ``plot``
(force pictures), ``io`` (files), ``compare`` (measured against predicted forces).
:func:`pin_arithmetic`, called before NumPy is imported, gives every x86-64 machine with AVX2
the same floating-point loops (the command line calls it first).
"""

# Neither import loads NumPy: pin_arithmetic must run before NumPy is imported.
from ._shared.arithmetic import numpy_simd, pin_arithmetic
from ._shared.errors import InputError, NumericalError, PhotolatticeError, UnbalancedForcesError
from ._version import __version__

__all__ = ["InputError", "NumericalError", "PhotolatticeError", "UnbalancedForcesError", "__version__",
           "numpy_simd", "pin_arithmetic"]
