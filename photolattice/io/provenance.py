"""The provenance record written as ``summary.json`` in every output folder."""

import datetime
import hashlib
import platform
from pathlib import Path

import numpy as np
import scipy

from .._shared.arithmetic import numpy_simd
from .._shared.blas import openblas_kernels
from .._version import __version__


def file_sha256(path):
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def provenance(command, parameters, *, inputs=(), timings=None, results=None):
    """A dict that records how an output folder was made.

    Parameters
    ----------
    command : str
        The command or library entry point.
    parameters : dict
        Every parameter the result depends on (explicit and default).
    inputs : iterable of path
        Input files; their SHA-256 is recorded.
    timings : dict, optional
        Wall-clock seconds per stage.
    results : dict, optional
        Summary figures of the result.
    """
    return {
        "photolattice_version": __version__,
        "command": command,
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        # The BLAS kernels set the last digits, which the lattice's iterations follow.
        "openblas_kernels": openblas_kernels(),
        # And NumPy's SIMD loops (the command line asks for AVX2's: photolattice.pin_arithmetic).
        "numpy_simd": numpy_simd(),
        "parameters": parameters,
        "inputs": {str(p): file_sha256(p) for p in inputs if Path(p).is_file()},
        "timings_s": timings or {},
        "results": results or {},
    }
