# First, before anything imports NumPy: the floating-point loops the command line uses
# (photolattice.pin_arithmetic), so that the tests take the paths a user's run takes.
import photolattice

photolattice.pin_arithmetic()

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "fixtures"
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture
def fixtures_dir():
    return FIXTURES


@pytest.fixture
def two_blas_threads():
    """Every OpenBLAS library in the process at two threads for the test (as a user's run on a
    two-core machine), then as before; skips where none is found (photolattice._shared.blas)."""
    from photolattice._shared import blas

    if not blas.openblas_libraries(refresh=True):
        pytest.skip("no OpenBLAS library found in this process (not Linux, or another BLAS)")
    libraries = list(blas._state["libraries"])
    before = blas.blas_thread_counts()
    for _, _, put in libraries:
        put(2)
    yield
    for (_, _, put), count in zip(libraries, before):
        put(count)


@pytest.fixture
def singular_after(monkeypatch):
    """``singular_after(n)``: the shear test's lattice solves after its first ``n`` raise a planted
    SingularLatticeError ("planted singular lattice"), as a lattice that turns singular mid-test."""
    from photolattice.lattice import SingularLatticeError
    from photolattice.lattice import shear as shear_module

    def plant(n):
        real = shear_module.solve_vertical_load
        calls = iter(range(10**6))

        def failing(*args, **kwargs):
            if next(calls) >= n:
                raise SingularLatticeError("planted singular lattice", [])
            return real(*args, **kwargs)

        monkeypatch.setattr(shear_module, "solve_vertical_load", failing)

    return plant
