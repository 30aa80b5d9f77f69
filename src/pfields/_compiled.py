"""The optional compiled accelerator (numba): whether it is used, and how kernels run.

``pip install "pfields[fast]"`` adds numba; then the paths that have a compiled kernel run
it instead of their NumPy passes, with the same results (each kernel module is tested
against its NumPy route). A layer's kernels live in its own ``_compiled_kernels`` module
(``pfields.cameras._compiled_kernels``: the pinhole and warped-pinhole field, the
Brown–Conrady and Kannala–Brandt undistortion maps), which imports numba and the shared pieces of
[`_numba`][pfields._numba]; the layer reaches them only through a
[`Kernels`][pfields._compiled.Kernels] of this module. The environment variable
``PFIELDS_COMPILED=0`` selects the NumPy routes (read at every call); any other value, or
none, uses the kernels when numba imports.

Only grids of at least ``MIN_PIXELS`` pixels take a kernel (the choice depends on the call
alone, so the same call gives the same bits in every process): ``import pfields`` does not
import numba, and the first such grid imports it and loads (or, the first time, compiles:
1–3 s a signature) its kernels: about 1 s of CPU once per process on the benchmark
machine, repaid by some 50 pinhole fields of 1080p in float32 (20 ms faster each) and
never by a dataset worker that makes small views. When numba is missing, fails to import or a
kernel fails to compile, the NumPy route runs, silently: one debug message on the
``pfields._compiled`` logger, then no further attempt in the process.

**Threads.** A kernel that takes a row range ``(start, stop, ...)`` runs through
[`Kernels.run_rows`][pfields._compiled.Kernels.run_rows]: the rows are split into
[`get_num_threads`][pfields._compiled.get_num_threads] bands of consecutive rows, one on the
calling thread and the others on a small pool of threads this module owns (the kernels are
compiled ``nogil``: the bands run at once); ``pfields.get_num_threads`` and
``pfields.set_num_threads`` are the public names. Each output row is written by one band
with the same compiled code, so the bits do not depend on the thread count. The count is
the CPUs this process may use (``os.sched_getaffinity``), at most ``OMP_NUM_THREADS`` where the
environment sets it (as Dask's workers do), or what
[`set_num_threads`][pfields._compiled.set_num_threads] set. Fork-safe: the pool is shut down
(its idle threads joined) before a ``fork()``, so the child starts with one thread and no
lock held, and made again on the next use in either process. No numba threading layer
(OpenMP, TBB, workqueue) is involved.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import logging
import os
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from types import ModuleType
from typing import Any

import numpy as np

from .errors import InvalidInputError, InvalidTypeError

__all__ = [
    "ENV",
    "MAX_THREADS",
    "MIN_BAND_VALUES",
    "MIN_PIXELS",
    "Kernels",
    "enabled",
    "get_num_threads",
    "numpy_routes",
    "run_bands",
    "set_num_threads",
    "stop_pool",
]

#: The switch: ``PFIELDS_COMPILED=0`` selects the NumPy routes.
ENV = "PFIELDS_COMPILED"
#: Grids of fewer pixels keep the NumPy route (0.5 Mpx: 1280×720 takes the kernels,
#: 1024×512 does not).
MIN_PIXELS = 1 << 19
#: A band writes at least this many values of the largest array argument (fewer bands on
#: a small grid: handing a band to a thread costs some 10–50 µs).
MIN_BAND_VALUES = 1 << 16
#: The most threads [`set_num_threads`][pfields._compiled.set_num_threads] accepts.
MAX_THREADS = 256

_log = logging.getLogger(__name__)
#: Set when a kernel failed (to compile): the NumPy routes for the rest of the process.
_failed: list[BaseException] = []


def enabled() -> bool:
    """False when ``PFIELDS_COMPILED=0`` or a kernel has failed in this process."""
    return os.environ.get(ENV, "").strip() != "0" and not _failed


@contextlib.contextmanager
def numpy_routes() -> Iterator[None]:
    """The NumPy routes for the block: ``PFIELDS_COMPILED=0`` set, then put back as it was.

    For comparing a kernel with its reference in one process (tests, benchmarks); not
    thread-safe (the environment is the process's).
    """
    old = os.environ.get(ENV)
    os.environ[ENV] = "0"
    try:
        yield
    finally:
        if old is None:
            del os.environ[ENV]
        else:
            os.environ[ENV] = old


@functools.cache
def _load(name: str) -> ModuleType | None:
    """Import the kernel module ``name`` (and numba) once; None, logged, if that fails."""
    try:
        return importlib.import_module(name)
    except Exception as error:  # ImportError, or a numba/llvmlite that cannot start
        _log.debug("pfields: numba unavailable (%r); the NumPy routes run", error)
        return None


class Kernels:
    """The compiled kernels of one layer: its ``_compiled_kernels`` module, by name.

    Parameters
    ----------
    name : str
        The module's full name, e.g. ``"pfields.cameras._compiled_kernels"``; it is
        imported on the first call that wants it, never before.
    """

    def __init__(self, name: str) -> None:
        self.name = name

    def module(self) -> ModuleType | None:
        """The kernels' module, or None: switched off, numba missing or broken."""
        return _load(self.name) if enabled() else None

    def use(self, pixels: int) -> bool:
        """True when a grid of ``pixels`` pixels takes the kernels (module docstring)."""
        return pixels >= MIN_PIXELS and self.module() is not None

    def run(self, kernel: str, *arguments: Any) -> bool:
        """Run ``kernel(*arguments)`` once, on the calling thread; False as ``run_rows``.

        For a kernel that cannot be split into row bands (one that adds into shared
        outputs: ``calibration``'s normal equations).
        """
        function = self._kernel(kernel, arguments)
        if function is None:
            return False
        try:
            function(*arguments)
        except Exception as error:  # numba's TypingError, LoweringError, an LLVM failure
            return _failure(kernel, error)
        return True

    def run_rows(self, kernel: str, rows: int, *arguments: Any) -> bool:
        """Run ``kernel(start, stop, *arguments)`` over ``rows`` rows, in bands on threads.

        The rows ``0 … rows − 1`` are split into at most
        [`get_num_threads`][pfields._compiled.get_num_threads] bands of consecutive rows,
        each of at least ``MIN_BAND_VALUES`` values of the largest array argument (its size
        over ``rows`` a row); the first runs on the calling thread, the others on the
        module's pool, and the call returns when every band has. The kernel must write each
        output row from its inputs alone (no row depends on another's outputs), so the
        result is the same for any split.

        False (nothing to trust written) when [`module`][pfields._compiled.Kernels.module]
        is None, when an array argument is not C-contiguous (the kernels are compiled for
        those), or when a band raises (a compilation failure: logged once at debug level,
        and no kernel is tried again in this process) — after every band has stopped, so
        none is still writing when the caller's NumPy route overwrites every output.
        """
        function = self._kernel(kernel, arguments)
        if function is None:
            return False
        values = max((a.size for a in arguments if isinstance(a, np.ndarray)), default=0)
        count = max(1, min(get_num_threads(), rows, values // max(MIN_BAND_VALUES, 1)))
        bands = [(rows * k // count, rows * (k + 1) // count) for k in range(count)]
        try:
            run_bands(function, bands, *arguments)
        except Exception as error:  # as in ``run``
            return _failure(kernel, error)
        return True

    def _kernel(self, kernel: str, arguments: tuple[Any, ...]) -> Any:
        """The compiled ``kernel``, or None: no module, or an array not C-contiguous."""
        module = self.module()
        if module is None:
            return None
        if not all(a.flags.c_contiguous for a in arguments if isinstance(a, np.ndarray)):
            return None
        return getattr(module, kernel)


def _failure(kernel: str, error: BaseException) -> bool:
    """Record a kernel's failure (no kernel runs again in this process): False."""
    _failed.append(error)
    _log.debug("pfields: compiled kernel %s failed (%r); the NumPy routes run", kernel, error)
    return False


# -- threads -------------------------------------------------------------------------------

#: The thread count set by ``set_num_threads`` (None: from the CPUs and ``OMP_NUM_THREADS``).
_threads: int | None = None
#: The pool of the bands after the first (``get_num_threads() − 1`` workers), made on demand.
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_pid = 0
_pool_lock = threading.Lock()


def get_num_threads() -> int:
    """The most bands a kernel runs in at once: the threads the kernels use.

    [`set_num_threads`][pfields._compiled.set_num_threads]'s count where one was set; else the
    CPUs this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` where that
    does not exist), at most ``OMP_NUM_THREADS`` where the environment sets it to a whole
    number ≥ 1 (read at every call).
    """
    if _threads is not None:
        return _threads
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        cpus = os.cpu_count() or 1
    value = os.environ.get("OMP_NUM_THREADS", "").strip()
    if value.isdigit() and int(value) >= 1:
        cpus = min(cpus, int(value))
    return max(1, cpus)


def set_num_threads(count: int | None) -> None:
    """Run the compiled kernels on at most ``count`` threads (None: the default again).

    For a process that runs several at once, e.g. a dataset worker: ``set_num_threads(1)`` in
    each of two worker processes on two cores. The results do not depend on it.

    Raises
    ------
    InvalidTypeError
        When ``count`` is neither None nor a whole number.
    InvalidInputError
        When ``count`` is outside ``[1, MAX_THREADS]``.
    """
    global _threads
    if count is not None:
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
            raise InvalidTypeError(
                f"count must be a whole number in [1, {MAX_THREADS}] or None, got {count!r}"
            )
        if not 1 <= count <= MAX_THREADS:
            raise InvalidInputError(f"count must be in [1, {MAX_THREADS}], got {count}")
        count = int(count)
    _threads = count


def run_bands(function: Any, bands: Sequence[tuple[int, int]], *arguments: Any) -> None:
    """``function(start, stop, *arguments)`` for every band, on up to ``get_num_threads()`` threads.

    The bands are dealt out in turn to the calling thread and ``get_num_threads() − 1`` threads of
    the module's pool (band ``k`` to thread ``k mod n``), so a function that releases the
    GIL (a ``nogil`` kernel, NumPy's and OpenCV's passes) runs on the cores at once. Each
    band must write its own outputs; the call returns when every band has ended, and then
    raises the first band's exception, if any.

    Parameters
    ----------
    function : callable
        Called as ``function(start, stop, *arguments)``.
    bands : sequence of (int, int)
        The ``(start, stop)`` ranges, e.g. of rows.
    *arguments
        Passed on to every call.
    """
    count = max(1, min(get_num_threads(), len(bands)))
    if count == 1:
        for start, stop in bands:
            function(start, stop, *arguments)
        return

    def share(first: int) -> None:
        for start, stop in bands[first::count]:
            function(start, stop, *arguments)

    pool = _the_pool(count - 1)
    futures: list[Future[Any]] = []
    here = [0]
    for first in range(1, count):
        try:
            futures.append(pool.submit(share, first))
        except RuntimeError:  # the pool was shut down (a fork from another thread)
            here.append(first)
    errors: list[BaseException] = []
    for first in here:
        try:
            share(first)
        except Exception as error:
            errors.append(error)
    for future in futures:  # every band stops before the caller goes on
        failed = future.exception()
        if failed is not None:
            errors.append(failed)
    if errors:
        raise errors[0]


def _the_pool(workers: int) -> ThreadPoolExecutor:
    """The module's pool with at least ``workers`` threads (made again after a fork)."""
    global _pool, _pool_size, _pool_pid
    with _pool_lock:
        pool = _pool
        if pool is None or _pool_pid != os.getpid() or _pool_size < workers:
            if pool is not None and _pool_pid == os.getpid():
                pool.shutdown(wait=False)  # its threads end when their queue is empty
            pool = ThreadPoolExecutor(workers, thread_name_prefix="pfields-kernels")
            _pool, _pool_size, _pool_pid = pool, workers, os.getpid()
        return pool


def stop_pool() -> None:
    """Join the kernels' pool threads (before every fork; the next kernel makes a new pool).

    So a child starts with no thread of this module; and a caller that forks only when it
    is single-threaded (``runner.workers``) can stop the pool first.
    """
    global _pool
    with _pool_lock:
        pool, _pool = _pool, None
    if pool is not None and _pool_pid == os.getpid():
        pool.shutdown(wait=True)


def _forget_pool() -> None:
    """In a forked child: no pool, a new lock (the parent's may have been held)."""
    global _pool, _pool_lock
    _pool = None
    _pool_lock = threading.Lock()


if hasattr(os, "register_at_fork"):  # POSIX
    os.register_at_fork(before=stop_pool, after_in_child=_forget_pool)
