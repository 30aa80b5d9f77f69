"""Running tasks: local worker processes that die with their parent, any executor, signals.

- [`process_pool`][pfields.runner.workers.process_pool]: a ``ProcessPoolExecutor`` of
  local processes (from a fork server, or forked from this process after
  [`allow_fork`][pfields.runner.workers.allow_fork]), each on one OpenCV thread, ignoring
  Ctrl-C (the parent handles it) and watching its parent: a worker whose parent is gone —
  killed with ``SIGKILL`` included — exits within ``PARENT_POLL`` seconds.
- [`imap`][pfields.runner.workers.imap]: results of ``fn(item)`` in the items' order, with
  at most ``window`` tasks submitted at a time (items are drawn lazily: memory stays
  bounded however many there are) on any ``concurrent.futures.Executor`` — a local pool,
  a Dask client's ``get_executor()``, a Ray pool — or in this process. Where the
  environment fixed glibc's ``malloc`` thresholds (Dask's workers do), a task's arrays
  still come from the heap (see ``_array_heap``).
- [`stopping`][pfields.runner.workers.stopping]: ``SIGTERM`` raises
  [`Terminated`][pfields.runner.workers.Terminated] in the main thread (as Ctrl-C raises
  ``KeyboardInterrupt``), and on either the pool's processes are ended at once.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import ctypes
import functools
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from types import FrameType
from typing import Any, TypeVar

from .. import _compiled
from .._checks import as_list, check_count
from .._opencv import opencv
from ..errors import InvalidTypeError

__all__ = [
    "PARENT_POLL",
    "PoolExecutor",
    "Terminated",
    "allow_fork",
    "executor_for",
    "exit_status",
    "imap",
    "match_opencv_threads",
    "pool_size",
    "process_pool",
    "stop_pool",
    "stopping",
]

T = TypeVar("T")
R = TypeVar("R")

#: Seconds between a worker's checks that its parent is alive.
PARENT_POLL = 0.2
#: The most local processes (and OpenCV threads per process) a pool may have.
MAX_WORKERS = 4096


class Terminated(BaseException):
    """Raised in the main thread by ``SIGTERM`` while a job runs (like ``KeyboardInterrupt``).

    A ``BaseException``, so ``except Exception`` does not swallow it.
    """

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signum}")
        self.signum = int(signum)


def exit_status(interruption: BaseException) -> int:
    """The shell's exit status for an interruption: ``128 + signal`` (130 Ctrl-C, 143 SIGTERM)."""
    if isinstance(interruption, Terminated):
        return 128 + interruption.signum
    return 128 + int(signal.SIGINT)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie — dead, not yet reaped — does not)."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):  # gone, or the pid reused by another user
        return False
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            return stat.read().rpartition(b")")[2].split()[0] != b"Z"
    except (OSError, IndexError):  # no /proc: trust kill()
        return True


def _watch_parent(owner: int) -> None:
    parent = os.getppid()  # the owner, or the fork server between it and this process
    while os.getppid() == parent and _alive(owner):
        time.sleep(PARENT_POLL)
    os._exit(128 + int(signal.SIGHUP))  # the owner is gone: stop now, write nothing more


def _on_stop(signum: int, frame: FrameType | None) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def _ready() -> int:
    return os.getpid()


#: Whether this process's OpenCV threads are set (an own pool's worker, or matched once).
_threads_set = False


def _start_worker(owner: int, threads: int) -> None:
    """Initializer of every pool process."""
    global _threads_set
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the group; the owner acts
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(owner,), daemon=True).start()
    with contextlib.suppress(ImportError):  # tasks that need OpenCV say so themselves
        opencv().setNumThreads(threads)
    _compiled.set_num_threads(min(threads, _compiled.MAX_THREADS))  # the kernels' bands, alike
    _threads_set = True


def match_opencv_threads() -> None:
    """Run OpenCV on ``OMP_NUM_THREADS`` threads where the environment sets it.

    For tasks that use OpenCV, on any worker but an own pool's (whose processes are on
    ``threads`` each already): Dask's nanny starts its workers with ``OMP_NUM_THREADS=1``
    so that the numeric libraries of processes × threads fit the cores, but OpenCV reads
    no such variable and would run its remap on every core in every worker process.
    Once a process; nothing where the variable is unset or not a whole number ≥ 1.
    """
    global _threads_set
    if _threads_set:
        return
    _threads_set = True
    value = os.environ.get("OMP_NUM_THREADS", "").strip()
    if value.isdigit() and 1 <= int(value) <= MAX_WORKERS:
        opencv().setNumThreads(int(value))


#: Whether the next [`executor_for`][pfields.runner.workers.executor_for] may fork its
#: pool from this process (set by [`allow_fork`][pfields.runner.workers.allow_fork]).
_fork_next = False


def allow_fork() -> None:
    """Let the next own pool fork its workers from this process instead of a fork server.

    For a process that has not run OpenCV's (or another library's) native worker threads
    yet — the ``pfields`` command before its first task: forking a process whose threads
    have run can deadlock the child, which is why pools start from a fresh fork server
    otherwise. Forked, the workers have at once what this process imported, where a fork
    server first imports it all again (~0.4 s of CPU a run). Only the next call of
    [`executor_for`][pfields.runner.workers.executor_for] uses it (whether or not it
    starts a pool), and only while this process runs one Python thread.
    """
    global _fork_next
    _fork_next = True


def _forkable() -> bool:
    """Whether a pool may fork this process now (one Python thread, ``fork`` exists)."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return False
    _compiled.stop_pool()  # the compiled kernels' idle threads (joined before a fork anyway)
    return threading.active_count() == 1


def process_pool(
    workers: int, *, threads: int = 1, preload: tuple[str, ...] = (), fork: bool = False
) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of ``workers`` local processes that die with this one.

    Parameters
    ----------
    workers : int
        Number of processes, in ``[1, MAX_WORKERS]``.
    threads : int, optional
        OpenCV's threads per process, and the compiled kernels' (default 1: one process
        per core), in ``[1, MAX_WORKERS]``.
    preload : tuple of str, optional
        Modules the fork server imports once, before it forks the workers (the modules
        of the tasks), so that a worker starts in milliseconds.
    fork : bool, optional
        Fork the workers from this process (all at once, at the first ``submit``; no fork
        server, ``preload`` unused) — only for a process that has run no native worker
        threads (see [`allow_fork`][pfields.runner.workers.allow_fork]). Ignored (a fork
        server is used) where ``fork`` does not exist or this process runs more than one
        Python thread.

    Notes
    -----
    On Linux (and wherever ``forkserver`` exists) the workers are forked from a fresh
    server process that imported ``preload`` and never ran OpenCV's thread pool
    (forking a process whose OpenCV threads have run can deadlock the child); elsewhere
    they are spawned. They start when the first tasks are submitted, all at once, and
    live until [`stop_pool`][pfields.runner.workers.stop_pool] or ``shutdown``. A worker
    whose owner is gone (or whose fork server is) exits within
    ``PARENT_POLL`` s.
    """
    workers = check_count("workers", workers, 1, MAX_WORKERS)
    threads = check_count("threads", threads, 1, MAX_WORKERS)
    modules = as_list("preload", preload)
    for k, module in enumerate(modules):
        if not isinstance(module, str):
            raise InvalidTypeError(
                f"preload[{k}] must be a module name (str); got {type(module).__name__}"
            )
    if fork and _forkable():
        context: Any = multiprocessing.get_context("fork")
    elif "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["cv2", *modules])
    else:  # pragma: no cover - Windows
        context = multiprocessing.get_context("spawn")
    return concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_start_worker, initargs=(os.getpid(), threads)
    )


def pool_size(executor: concurrent.futures.Executor | None) -> int:
    """How many tasks ``executor`` runs at once, as far as it tells (1 for ``None``)."""
    if executor is None:
        return 1
    for attribute in ("_max_workers", "_processes"):  # ThreadPool / ProcessPool, ray Pool
        value = getattr(executor, attribute, None)
        if isinstance(value, int) and value > 0:
            return value
    client = getattr(executor, "_client", None)  # a Dask client's executor
    if client is not None:
        with contextlib.suppress(Exception):
            return max(1, int(sum(client.nthreads().values())))
    return os.cpu_count() or 1


_PROCESS_METHODS = ("terminate", "join", "is_alive", "kill")


def stop_pool(executor: concurrent.futures.Executor, children: Iterable[Any] = ()) -> None:
    """Cancel what is queued and end ``children`` (the pool's processes) now.

    Parameters
    ----------
    executor : Executor
        Shut down without waiting, queued tasks cancelled.
    children : iterable of multiprocessing.Process
        Processes to terminate (``SIGTERM``; ``SIGKILL`` after 1 s).
    """
    if not callable(getattr(executor, "shutdown", None)):
        raise InvalidTypeError(
            f"executor must be a concurrent.futures.Executor; got {type(executor).__name__}"
        )
    procs = as_list("children", children)
    for k, proc in enumerate(procs):
        if not all(callable(getattr(proc, m, None)) for m in _PROCESS_METHODS):
            raise InvalidTypeError(
                f"children[{k}] must be a multiprocessing.Process; got {type(proc).__name__}"
            )
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()
    deadline = time.monotonic() + 1.0
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


@contextlib.contextmanager
def stopping() -> Iterator[None]:
    """While the block runs, ``SIGTERM`` raises [`Terminated`][pfields.runner.workers.Terminated].

    Ctrl-C raises ``KeyboardInterrupt`` as usual. Only in the main thread (elsewhere
    signals cannot be handled and nothing changes); the previous handlers are restored
    afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _on_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


#: ``mallopt`` parameters (glibc's malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: glibc's default ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD``.
_MMAP_DEFAULT = _TRIM_DEFAULT = 128 * 1024
#: While a task runs: blocks up to this size come from the heap, and the heap keeps this
#: much free memory at its top (given back when the last task of the process ends).
_TASK_MMAP_THRESHOLD = 64 * 1024 * 1024
_TASK_TRIM_THRESHOLD = 256 * 1024 * 1024
_heap_lock = threading.Lock()
_heap_users = 0


@functools.cache
def _glibc() -> Any:
    """The C library with ``mallopt`` and ``malloc_trim`` (glibc's), or None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
        libc.malloc_trim.argtypes = (ctypes.c_size_t,)
    except (OSError, AttributeError):  # musl, or a malloc without them
        return None
    return libc


def _fixed_thresholds() -> tuple[int, int] | None:
    """The mmap and trim thresholds the environment fixed (glibc's tunables), or None.

    Setting either (Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` in its workers)
    turns off glibc's dynamic thresholds: every block above 128 KiB is then ``mmap``-ed and
    unmapped again, so each new array faults its pages in afresh.
    """
    trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    mmap = os.environ.get("MALLOC_MMAP_THRESHOLD_")
    if trim is None and mmap is None:
        return None
    try:
        return int(mmap or _MMAP_DEFAULT), int(trim or _TRIM_DEFAULT)
    except ValueError:
        return None


@contextlib.contextmanager
def _array_heap() -> Iterator[None]:
    """While the block runs, arrays of up to 64 MiB come from the heap (glibc).

    A no-op unless the environment fixed glibc's thresholds (``MALLOC_TRIM_THRESHOLD_`` or
    ``MALLOC_MMAP_THRESHOLD_``, as Dask's worker processes do), under which every array
    above 128 KiB is a fresh ``mmap`` whose pages fault in on first touch: a dataset view
    costs 1.7× its CPU time that way. The block then takes its temporaries from the heap;
    when the last block of the process ends (blocks may run in several threads), the
    thresholds the environment set are restored and the free memory given back
    (``malloc_trim``), as the environment asked.
    """
    global _heap_users
    fixed = _fixed_thresholds()
    libc = _glibc() if fixed is not None else None
    if fixed is None or libc is None:
        yield
        return
    with _heap_lock:
        _heap_users += 1
        if _heap_users == 1:
            libc.mallopt(_M_MMAP_THRESHOLD, _TASK_MMAP_THRESHOLD)
            libc.mallopt(_M_TRIM_THRESHOLD, _TASK_TRIM_THRESHOLD)
    try:
        yield
    finally:
        with _heap_lock:
            _heap_users -= 1
            if _heap_users == 0:
                libc.mallopt(_M_MMAP_THRESHOLD, fixed[0])
                libc.mallopt(_M_TRIM_THRESHOLD, fixed[1])
                libc.malloc_trim(0)


def _task(fn: Callable[[T], R], item: T) -> R:
    """``fn(item)`` as a task of [`imap`][pfields.runner.workers.imap] runs it."""
    with _array_heap():
        return fn(item)


def imap(
    executor: concurrent.futures.Executor | None,
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    window: int,
) -> Iterator[R]:
    """``fn(item)`` for every item, in order, at most ``window`` submitted at a time.

    With ``executor=None`` each item is computed here when its result is asked for. When
    the consumer stops early (an exception, ``close()``), the tasks still queued are
    cancelled. The arguments are checked when this is called (``window`` ≥ 1); the items
    are drawn as the results are asked for.
    """
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise InvalidTypeError(
            f"executor must be a concurrent.futures.Executor or None; got {type(executor).__name__}"
        )
    if not callable(fn):
        raise InvalidTypeError(f"fn must be callable; got {type(fn).__name__}")
    try:
        iterator = iter(items)
    except TypeError:
        raise InvalidTypeError(f"items must be iterable; got {type(items).__name__}") from None
    window = check_count("window", window, 1, sys.maxsize)
    return _imap(executor, fn, iterator, window)


class _Start:
    """The processes of an own pool, started by a thread; tasks wait here meanwhile.

    Starting a process of a fork-server pool waits for the server to import the task
    modules (~0.5 s of CPU, as long as this process's own imports): the thread waits, the
    tasks submitted meanwhile are queued here, and [`imap`][pfields.runner.workers.imap]
    takes the first of them back to do in this process; the rest go to the pool the
    moment its processes answer.
    """

    def __init__(self, pool: concurrent.futures.Executor, count: int):
        self.pool = pool
        self._lock = threading.Lock()
        self._queued: list[tuple[concurrent.futures.Future[Any], Callable[..., Any], Any]] = []
        self._started = False
        self._stopped = False
        self._thread = threading.Thread(target=self._start, args=(count,), daemon=True)
        self._thread.start()

    def _start(self, count: int) -> None:
        try:
            # Each submit to a pool without an idle process starts one.
            ready = [self.pool.submit(_ready) for _ in range(count) if not self._stopped]
            concurrent.futures.wait(ready)
        except Exception:  # a broken pool: the tasks' futures report it (submit raises again)
            pass
        with self._lock:
            self._started = True
            queued, self._queued = self._queued, []
        for outer, fn, item in queued:
            self._forward(outer, fn, item)

    def _forward(
        self, outer: concurrent.futures.Future[Any], fn: Callable[..., Any], item: Any
    ) -> None:
        if self._stopped or not outer.set_running_or_notify_cancel():
            return
        try:
            inner = self.pool.submit(_task, fn, item)
        except Exception as error:  # a broken or shut-down pool
            outer.set_exception(error)
            return

        def done(future: concurrent.futures.Future[Any]) -> None:
            if future.cancelled():
                outer.cancel()
            elif future.exception() is not None:
                outer.set_exception(future.exception())
            else:
                outer.set_result(future.result())

        inner.add_done_callback(done)

    def submit(self, fn: Callable[[T], R], item: T) -> concurrent.futures.Future[R]:
        """``fn(item)`` on the pool, queued until its processes have started."""
        with self._lock:
            if not self._started:
                outer: concurrent.futures.Future[R] = concurrent.futures.Future()
                self._queued.append((outer, fn, item))
                return outer
        return self.pool.submit(_task, fn, item)

    def run_here(self, outer: concurrent.futures.Future[Any]) -> None:
        """Do ``outer``'s task in this process if it still waits for the processes."""
        with self._lock:
            if self._started:
                return
            found = [k for k, entry in enumerate(self._queued) if entry[0] is outer]
            if not found:
                return
            _, fn, item = self._queued.pop(found[0])
        if not outer.set_running_or_notify_cancel():
            return
        try:
            outer.set_result(_task(fn, item))
        except Exception as error:  # raised when its turn comes, as a worker's would be
            outer.set_exception(error)

    def stop(self, *, abort: bool = False) -> None:
        """Start no more processes and forward nothing more; wait for the thread.

        With ``abort`` (Ctrl-C, ``SIGTERM``, an error) while the processes still start,
        the fork server is ended first — it would otherwise finish its imports (seconds
        on a loaded machine) before the thread could stop waiting for it — but only when
        no other pool of this process uses it (it is shared: no other pool starting, no
        process of another pool alive); otherwise the abort waits for it.
        """
        self._stopped = True
        if abort and not self._started and not self._server_shared():
            server = getattr(multiprocessing.forkserver, "_forkserver", None)
            pid = getattr(server, "_forkserver_pid", None)
            if isinstance(pid, int):
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        self._thread.join()

    def _server_shared(self) -> bool:
        """Whether another pool of this process uses (or waits for) the fork server."""
        if any(start is not self and not start._started for start in _STARTS.values()):
            return True
        mine = set(_processes(self.pool))
        return any(child not in mine for child in multiprocessing.active_children())


#: Own pools of [`executor_for`][pfields.runner.workers.executor_for] → their start.
_STARTS: dict[int, _Start] = {}


def _processes(pool: concurrent.futures.Executor) -> list[Any]:
    """The processes of a ``ProcessPoolExecutor`` (none for other executors)."""
    processes = getattr(pool, "_processes", None)
    return list(processes.values()) if isinstance(processes, dict) else []


def _imap(
    executor: concurrent.futures.Executor | None,
    fn: Callable[[T], R],
    items: Iterator[T],
    window: int,
) -> Iterator[R]:
    if executor is None:
        for item in items:
            yield _task(fn, item)
        return
    start = _STARTS.get(id(executor))
    if start is not None and start.pool is not executor:
        start = None

    def submit(item: T) -> concurrent.futures.Future[R]:
        if start is not None:
            return start.submit(fn, item)
        return executor.submit(_task, fn, item)

    def result(future: concurrent.futures.Future[R]) -> R:
        if start is not None:
            start.run_here(future)  # still waiting for the processes: do it here
        return future.result()

    pending: collections.deque[concurrent.futures.Future[R]] = collections.deque()
    try:
        for item in items:
            pending.append(submit(item))
            if len(pending) >= window:
                yield result(pending.popleft())
        while pending:
            yield result(pending.popleft())
    finally:
        for future in pending:
            future.cancel()


class PoolExecutor(concurrent.futures.Executor):
    """An ``Executor`` over a ``multiprocessing.Pool``-like object (``apply_async``).

    For pools that are not executors, e.g. ``ray.util.multiprocessing.Pool`` (Ray) or
    ``multiprocessing.pool.ThreadPool``::

        from ray.util.multiprocessing import Pool
        executor = PoolExecutor(Pool(8))

    Parameters
    ----------
    pool : object
        Has ``apply_async(fn, args, callback=..., error_callback=...)``; its ``_processes``
        (when an int) is taken as its size.
    """

    def __init__(self, pool: Any):
        self.pool = pool
        size = getattr(pool, "_processes", None)
        self._max_workers = size if isinstance(size, int) and size > 0 else os.cpu_count() or 1

    def submit(
        self, fn: Callable[..., R], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future[R]:
        """Schedule ``fn(*args, **kwargs)`` on the pool."""
        future: concurrent.futures.Future[R] = concurrent.futures.Future()
        future.set_running_or_notify_cancel()

        def failed(error: BaseException) -> None:
            future.set_exception(error)

        self.pool.apply_async(fn, args, kwargs, callback=future.set_result, error_callback=failed)
        return future


@contextlib.contextmanager
def executor_for(
    executor: concurrent.futures.Executor | None,
    workers: int,
    items: int,
    *,
    min_items_per_process: int,
    preload: tuple[str, ...] = (),
) -> Iterator[concurrent.futures.Executor | None]:
    """The executor a job runs on: the caller's, a local pool of its own, or none.

    Parameters
    ----------
    executor : Executor or None
        The caller's (used as is, never shut down here).
    workers : int
        Without ``executor``: local processes wanted (``0``: one per core, ``1``: none).
    items : int
        The work to do, in items.
    min_items_per_process : int
        Start a process only for at least this many items (starting one costs time).
    preload : tuple of str
        The task modules (see [`process_pool`][pfields.runner.workers.process_pool]).

    Notes
    -----
    Yields ``None`` (work in this process) when one process is enough. After
    [`allow_fork`][pfields.runner.workers.allow_fork] an own pool's processes are forked
    from this process before the block starts (milliseconds). Otherwise it is yielded as
    soon as its processes are asked for: until they have all started (the fork server
    imports the task modules, ~0.5 s), the tasks [`imap`][pfields.runner.workers.imap]
    submits wait for them and it does the first ones in this process, so the start-up
    is not serial time. An own pool is shut down at the end; when the block raises
    (Ctrl-C, [`Terminated`][pfields.runner.workers.Terminated], an error) its processes
    are ended at once and its queued tasks cancelled.
    """
    global _fork_next
    fork, _fork_next = _fork_next, False  # for this call only
    if executor is not None:
        yield executor
        return
    workers = check_count("workers", workers, 0, MAX_WORKERS)
    items = check_count("items", items, 0, sys.maxsize)
    per_process = check_count("min_items_per_process", min_items_per_process, 0, sys.maxsize)
    count = workers if workers > 0 else (os.cpu_count() or 1)
    count = min(count, items // max(1, per_process))  # each gets enough work
    if count <= 1:
        yield None
        return
    fork = fork and _forkable()
    pool = process_pool(count, preload=preload, fork=fork)
    if fork:
        try:
            pool.submit(_ready)  # forks every process now, from this thread
            yield pool
        except BaseException:
            stop_pool(pool, _processes(pool))
            raise
        finally:
            pool.shutdown(wait=True)
        return
    try:
        # Start every process now, in a thread (imap works here meanwhile).
        start = _STARTS[id(pool)] = _Start(pool, count)
        try:
            yield pool
        except BaseException:
            start.stop(abort=True)  # no process is left half-started
            stop_pool(pool, _processes(pool))  # this pool's processes only
            raise
        finally:
            del _STARTS[id(pool)]
            start.stop()
    finally:
        pool.shutdown(wait=True)
