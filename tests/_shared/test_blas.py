"""One BLAS thread while the lattice solves (photolattice._shared.blas)."""

import numpy
import pytest
import scipy.linalg

from photolattice._shared import blas

# Imported for their OpenBLAS libraries, which the tests below look for in the process.
_LOADED = (numpy, scipy.linalg)

pytestmark = pytest.mark.skipif(not blas.openblas_libraries(),
                                reason="no OpenBLAS library found in this process (not Linux, or another BLAS)")


def test_one_thread_inside_and_the_counts_restored_after(two_blas_threads):
    assert blas.blas_thread_counts() == [2] * len(blas.openblas_libraries())
    with blas.single_blas_thread():
        assert set(blas.blas_thread_counts()) == {1}
        with blas.single_blas_thread():          # nested: the inner exit restores nothing
            pass
        assert set(blas.blas_thread_counts()) == {1}
    assert set(blas.blas_thread_counts()) == {2}


def test_the_counts_are_restored_when_the_block_raises(two_blas_threads):
    with pytest.raises(ZeroDivisionError):
        with blas.single_blas_thread():
            1 / 0
    assert set(blas.blas_thread_counts()) == {2}


def test_a_generator_runs_its_work_with_one_thread_and_its_caller_with_the_rest(two_blas_threads):
    seen = []

    @blas.generator_with_single_blas_thread
    def items():
        for k in range(3):
            seen.append(set(blas.blas_thread_counts()))
            yield k

    got = []
    for k in items():
        got.append((k, set(blas.blas_thread_counts())))
    assert seen == [{1}] * 3
    assert got == [(0, {2}), (1, {2}), (2, {2})]
    # Abandoned half-way: the counts come back at once.
    stream = items()
    next(stream)
    stream.close()
    assert set(blas.blas_thread_counts()) == {2}


def test_each_mapped_library_names_its_kernel():
    kernels = blas.openblas_kernels()
    assert kernels and all(isinstance(v, str) and v for v in kernels.values())
    assert {path.rsplit("/", 1)[-1] for path in blas.openblas_libraries()} <= set(kernels)


def test_a_library_loaded_after_the_first_look_is_set_too():
    # In a fresh process: NumPy's OpenBLAS first, SciPy's loaded later (its first linalg import).
    import subprocess
    import sys

    code = """
import numpy
from photolattice._shared import blas
first = blas.openblas_libraries()
import scipy.linalg
with blas.single_blas_thread():
    inside = blas.blas_thread_counts()
    later = blas.openblas_libraries()
print(len(first), len(later), sorted(set(inside)))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    first, later = int(out[0]), int(out[1])
    assert later > first and out[2:] == ["[1]"]
