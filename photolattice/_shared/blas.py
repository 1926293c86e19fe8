"""One BLAS thread while the lattice solves: the same path on any number of cores.

The lattice type model's iterations (eq. 3.19's areas, the tension and friction passes of
3.1.6-3.1.7) follow the last digits of every solve (bench/RESULTS.md, "Lattice type model under
the vertical load"). OpenBLAS splits some of its work over its threads, and the split changes
those digits: ``deposited_packing(1000, rng=0)`` under the vertical load takes 15 area iterations
with OpenBLAS's two threads on a two-core machine and 16 with one, to other forces in the last
digits, and at 10,000 disks the six benchmark packings took 32-300 area iterations with two
threads against 18-67 with one (bench/RESULTS.md, session 29). A benchmark pinned to one core
gets one thread (OpenBLAS counts the cores it may use), a user's run got two.

:func:`single_blas_thread` sets every OpenBLAS library loaded in the process to one thread
and restores the counts on leaving. It finds the libraries in ``/proc/self/maps`` (Linux);
elsewhere, or with another BLAS, it does nothing, and the paths are then the BLAS's own. The
count is the process's: while a lattice solves, other threads of the same program get one
BLAS thread too. Nothing is lost on this machine: two threads did not make a factorisation
faster (bench/RESULTS.md, session 24).
"""

import contextlib
import ctypes
import functools
import logging
import sys
import threading

log = logging.getLogger(__name__)

#: The (get, set) symbol pairs of the OpenBLAS builds NumPy and SciPy ship (``scipy_openblas``,
#: 32- and 64-bit integer interfaces) and of system builds.
_SYMBOLS = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)

_lock = threading.Lock()
_state = {"depth": 0, "saved": [], "libraries": None, "modules": -1}


#: Their kernel names (the CPU type OpenBLAS chose at load: Haswell, SkylakeX, ...).
_CORE_NAMES = ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
               "openblas_get_corename")


def _mapped_paths():
    """Paths of the OpenBLAS libraries mapped into this process (Linux; none elsewhere)."""
    try:
        with open("/proc/self/maps") as maps:
            return sorted({line.split()[-1] for line in maps
                           if "openblas" in line.lower() and line.split()[-1].startswith("/")})
    except OSError:        # not Linux: no map to read
        return []


def _mapped_openblas():
    """(path, library) of each OpenBLAS library mapped into this process."""
    found = []
    for path in _mapped_paths():
        try:
            found.append((path, ctypes.CDLL(path)))
        except OSError:
            continue
    return found


def _thread_functions(library):
    """The (get, set) thread-count functions of an OpenBLAS library, or None."""
    for get_name, set_name in _SYMBOLS:
        get, put = getattr(library, get_name, None), getattr(library, set_name, None)
        if get is not None and put is not None:
            get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
            return get, put
    return None


def openblas_kernels():
    """``{library file name: kernel}`` of the OpenBLAS libraries mapped into this process: the
    lattice's last digits, and so its paths, depend on the kernel (bench/RESULTS.md)."""
    kernels = {}
    for path, library in _mapped_openblas():
        for name in _CORE_NAMES:
            function = getattr(library, name, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                kernels[path.rsplit("/", 1)[-1]] = function().decode(errors="replace")
                break
    return kernels


def openblas_libraries(*, refresh=False):
    """Paths of the OpenBLAS libraries :func:`single_blas_thread` sets.

    Found when first asked, and again with ``refresh`` once a module has been imported since
    (each outermost :func:`single_blas_thread` asks so: a library loaded since, SciPy's when
    ``scipy.linalg`` is first imported say, is set too; reading the process's map costs about
    1 ms, and a shear test enters a thousand times).
    """
    if not _state["libraries"] or (refresh and len(sys.modules) != _state["modules"]):
        _state["modules"] = len(sys.modules)
        known = {path: (get, put) for path, get, put in _state["libraries"] or ()}
        libraries = []
        for path in _mapped_paths():
            functions = known.get(path)
            if functions is None:
                try:
                    functions = _thread_functions(ctypes.CDLL(path))
                except OSError:
                    continue
            if functions is not None:
                libraries.append((path, *functions))
        _state["libraries"] = libraries
        if not libraries:
            log.debug("single_blas_thread: no OpenBLAS library found; BLAS threads left as they are")
    return [path for path, _, _ in _state["libraries"]]


def blas_thread_counts():
    """The thread count of each library :func:`openblas_libraries` lists, in its order."""
    openblas_libraries()
    return [int(get()) for _, get, _ in _state["libraries"] or ()]


@contextlib.contextmanager
def single_blas_thread():
    """Run the block with one OpenBLAS thread, then restore each library's thread count.

    Nested and concurrent uses share one setting: the first to enter sets it, the last to
    leave restores it.
    """
    with _lock:
        if _state["depth"] == 0:
            openblas_libraries(refresh=True)
            _state["saved"] = [(get(), put) for _, get, put in _state["libraries"] or ()]
            for _, put in _state["saved"]:
                put(1)
        _state["depth"] += 1
    try:
        yield
    finally:
        with _lock:
            _state["depth"] -= 1
            if _state["depth"] == 0:
                for count, put in _state["saved"]:
                    put(count)
                _state["saved"] = []


def with_single_blas_thread(function):
    """``function`` run inside :func:`single_blas_thread`."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return function(*args, **kwargs)
    return wrapper


def generator_with_single_blas_thread(generator_function):
    """A generator function whose work runs inside :func:`single_blas_thread`, and the caller's
    code between its items outside it."""
    @functools.wraps(generator_function)
    def wrapper(*args, **kwargs):
        items = generator_function(*args, **kwargs)
        try:
            while True:
                with single_blas_thread():
                    try:
                        item = next(items)
                    except StopIteration:
                        return
                yield item
        finally:
            items.close()
    return wrapper
