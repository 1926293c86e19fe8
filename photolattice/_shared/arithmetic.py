"""The same floating-point loops on every x86-64 machine with AVX2, chosen before NumPy loads.

NumPy picks its SIMD loops when it is imported, from what the CPU offers: on a machine with
AVX-512 its exp, log, power, arctan2, arccos, tan, cbrt, log1p and expm1 take AVX-512 loops
whose last digits differ from those of its AVX2 loops (its sums, products, sqrt, hypot, sin
and cos do not differ). OpenBLAS picks its kernels when it is loaded (Haswell
on AVX2, SkylakeX on an Intel CPU with AVX-512). The lattice type model's tension, friction
and area iterations follow those digits to other paths (bench/RESULTS.md, "Session 43"): on
one machine the dense shear test to 50 % took 900 steps with NumPy's AVX-512 loops, its
first mechanism at 0.189 %, and 1,021 steps with its AVX2 loops, at 0.473 % -- bit for bit
the path that sessions 26-40 measured on a machine without AVX-512.

:func:`pin_arithmetic` asks, before NumPy is imported, for NumPy's AVX2 loops
(``NPY_DISABLE_CPU_FEATURES`` names its AVX-512 targets) and OpenBLAS's Haswell kernels
(``OPENBLAS_CORETYPE``), on an x86-64 CPU with AVX2 and FMA. A variable already set is left
as it is: ``NPY_DISABLE_CPU_FEATURES=`` (empty) keeps every NumPy loop. The command line
calls it first thing; a script can too, before it imports NumPy. Once NumPy is imported it is
too late, and nothing is changed. :func:`numpy_simd` says which loops NumPy took
(``summary.json``: ``numpy_simd``).

This module imports nothing that loads NumPy.
"""

import os
import platform
import sys

#: NumPy's AVX-512 dispatch targets, by the names NumPy 2.4 gave them (X86_V4: Skylake-X).
NUMPY_AVX512_TARGETS = "X86_V4 AVX512_ICL AVX512_SPR"
#: The first NumPy with those names (earlier ones name AVX512F, AVX512_SKX, ...).
NUMPY_TARGET_NAMES_SINCE = (2, 4)
#: OpenBLAS's kernels for a CPU with AVX2 and FMA.
OPENBLAS_KERNELS = "Haswell"


def _numpy_version():
    """(major, minor) of the installed NumPy, read without importing it; None if unknown."""
    from importlib import metadata

    try:
        major, minor = metadata.version("numpy").split(".")[:2]
        return int(major), int(minor)
    except (metadata.PackageNotFoundError, ValueError):
        return None


def _cpu_flags():
    """The CPU's feature flags (Linux ``/proc/cpuinfo``); empty where there is none to read."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def pin_arithmetic(environ=None, *, loaded=None, machine=None, cpu_flags=None, numpy_version=None):
    """Ask for NumPy's AVX2 loops and OpenBLAS's Haswell kernels, if NumPy is not loaded yet.

    Parameters
    ----------
    environ : mapping, optional
        The environment to set (default ``os.environ``).
    loaded, machine, cpu_flags, numpy_version : optional
        What is found otherwise (for tests): the modules loaded (``sys.modules``), the
        machine (``platform.machine()``), the CPU's flags, NumPy's (major, minor).

    Returns
    -------
    dict
        ``pinned`` (bool: the loops are those of every x86-64 machine with AVX2), ``set``
        (the variables this call set, with their values) and ``reason`` (why not pinned).
    """
    environ = os.environ if environ is None else environ
    loaded = sys.modules if loaded is None else loaded
    machine = platform.machine() if machine is None else machine
    if "numpy" in loaded:
        return {"pinned": False, "set": {}, "reason": "NumPy was imported before: its loops are chosen"}
    if machine.lower() not in ("x86_64", "amd64"):
        return {"pinned": False, "set": {}, "reason": f"not an x86-64 machine ({machine})"}
    flags = _cpu_flags() if cpu_flags is None else set(cpu_flags)
    if not {"avx2", "fma"} <= flags:
        return {"pinned": False, "set": {}, "reason": "the CPU has no AVX2 and FMA (or does not say)"}
    version = _numpy_version() if numpy_version is None else tuple(numpy_version)
    if version is None or version < NUMPY_TARGET_NAMES_SINCE:
        return {"pinned": False, "set": {},
                "reason": f"NumPy {version} names its dispatch targets otherwise (pinned from NumPy 2.4)"}
    wanted = {"NPY_DISABLE_CPU_FEATURES": NUMPY_AVX512_TARGETS, "OPENBLAS_CORETYPE": OPENBLAS_KERNELS}
    changed = {name: value for name, value in wanted.items() if name not in environ}
    environ.update(changed)
    pinned = all(environ[name] == value for name, value in wanted.items())
    return {"pinned": pinned, "set": changed,
            "reason": "" if pinned else "set otherwise in the environment: "
            + ", ".join(f"{name}={environ[name]!r}" for name in wanted if environ[name] != wanted[name])}


def numpy_simd():
    """The SIMD dispatch targets NumPy is using (e.g. ``["X86_V3"]``), or None where it does not say."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:   # pragma: no cover - NumPy 1.x keeps them under numpy.core
        try:
            from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
        except ImportError:
            return None
    return [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]
