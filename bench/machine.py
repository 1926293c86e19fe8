"""What a benchmark ran on: CPU model, NumPy / SciPy versions, the OpenBLAS kernels in use, and
how fast the machine is right now.

The lattice iterations are sensitive to the last digits, which the BLAS kernels set (bench/RESULTS.md),
so benchmark records carry them. The same code has run up to twice as slow from one session to
the next: on another machine (session 13: an Intel Xeon instead of an AMD EPYC), or on the same
one with other work beside it (bench/RESULTS.md). So each record also carries the time of three
fixed reference workloads (:func:`reference_seconds`): a figure is then comparable with another
session's at the same reference times. ``python bench/machine.py`` prints the line.
"""

import ctypes
import glob
import importlib
import json
import os
import platform
import time

# First, before NumPy (as every benchmark does; its numpy_simd says which loops NumPy took).
pinned_arithmetic = importlib.import_module("pinned_arithmetic")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy import sparse  # noqa: E402
from scipy.sparse import linalg as splinalg  # noqa: E402


def _openblas_cores():
    """OpenBLAS core name of each OpenBLAS library NumPy and SciPy ship (their wheels' ``.libs``)."""
    cores = {}
    for package in (np, scipy):
        folder = os.path.join(os.path.dirname(os.path.dirname(package.__file__)), f"{package.__name__}.libs")
        for path in sorted(glob.glob(os.path.join(folder, "*openblas*"))):
            try:
                library = ctypes.CDLL(path)
            except OSError:
                continue
            for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                         "openblas_get_corename64_", "openblas_get_corename"):
                function = getattr(library, name, None)
                if function is not None:
                    function.restype = ctypes.c_char_p
                    cores[package.__name__] = function().decode()
                    break
    return cores


def describe():
    """A dict: cpu, python, numpy, scipy, openblas (core per package; empty if not OpenBLAS)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            cpu = next((line.split(":", 1)[1].strip() for line in handle if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "openblas": _openblas_cores(), "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
            # NumPy's SIMD loops in use (the benchmarks ask for the command line's, AVX2's:
            # bench/pinned_arithmetic.py), and what asked for them.
            "numpy_simd": pinned_arithmetic.numpy_simd(), "NPY_DISABLE_CPU_FEATURES": os.environ.get("NPY_DISABLE_CPU_FEATURES")}


def _best_of(work, repeat):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return round(best, 4)


def reference_seconds(repeat=3):
    """Best-of-``repeat`` times (s) of three fixed workloads, one per kind of work the benchmarks do.

    ``splu``: SuperLU factors and one solve of the 5-point Laplacian on a 150 x 150 grid (22,500
    unknowns, the lattice model's kernel, with its options). ``numpy``: cos^2 and two reductions
    over 2e6 floats (the fit's model images). ``python``: 2e5 iterations of a small pure-Python
    loop (the per-step bookkeeping of the shear test). Seconds, so a slower machine shows larger
    figures; single-threaded work only, as the benchmarks are pinned to one core.
    """
    side = 150
    one = sparse.diags([-np.ones(side - 1), 2 * np.ones(side), -np.ones(side - 1)], [-1, 0, 1])
    laplacian = (sparse.kron(one, sparse.identity(side)) + sparse.kron(sparse.identity(side), one)).tocsc()
    rhs = np.ones(side * side)

    def factorise():
        splinalg.splu(laplacian, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True}).solve(rhs)

    values = np.linspace(0.0, 10.0, 2_000_000)

    def images():
        shape = np.cos(np.pi * values) ** 2
        float(shape @ values) + float(shape.sum())

    def bookkeeping():
        total = 0
        for k in range(200_000):
            total += k % 7
        return total

    return {"splu_s": _best_of(factorise, repeat), "numpy_s": _best_of(images, repeat),
            "python_s": _best_of(bookkeeping, repeat)}


def machine_line():
    """The JSON line a benchmark starts its output with: :func:`describe` and :func:`reference_seconds`."""
    return json.dumps({"machine": describe(), "reference": reference_seconds()})


if __name__ == "__main__":
    print(machine_line())
