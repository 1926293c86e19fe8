"""What a benchmark ran on: CPU model, NumPy / SciPy versions and the OpenBLAS kernels in use.

The lattice iterations are sensitive to the last digits, which the BLAS kernels set (bench/RESULTS.md),
so benchmark records carry them. ``python bench/machine.py`` prints the line.
"""

import ctypes
import glob
import json
import os
import platform

import numpy as np
import scipy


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
            "openblas": _openblas_cores(), "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")}


if __name__ == "__main__":
    print(json.dumps({"machine": describe()}))
