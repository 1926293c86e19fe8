"""The command line's floating-point loops for a benchmark: imported first, before NumPy.

``photolattice_cli`` calls :func:`photolattice.pin_arithmetic` before anything loads NumPy
(NumPy's AVX2 loops and OpenBLAS's Haswell kernels on every x86-64 machine with AVX2), and a
benchmark measures what the command line runs. This loads ``photolattice/_shared/arithmetic.py``
of this checkout by its path, not the package, so that ``--root`` can still import another
checkout's photolattice afterwards. The environment it sets is inherited by the subprocesses
a benchmark starts. ``PINNED`` is what the call returned; ``numpy_simd`` is the module's (the
loops NumPy took, for the benchmarks' machine line).
"""

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "photolattice" / "_shared" / "arithmetic.py"
_SPEC = importlib.util.spec_from_file_location("_bench_pinned_arithmetic", _PATH)
_MODULE = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_MODULE)

PINNED = _MODULE.pin_arithmetic()
numpy_simd = _MODULE.numpy_simd
