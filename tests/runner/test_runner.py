"""pfields.runner: stores, ordered bounded maps on any executor, pools, signals, progress."""

from __future__ import annotations

import concurrent.futures
import io
import math
import multiprocessing.pool
import os
import signal
import subprocess
import sys
import threading

import pytest

import pfields as pf
from pfields import runner
from pfields.runner import workers


def square(x: int) -> int:
    return x * x


# -- storage -------------------------------------------------------------------------------


def test_local_store_writes_atomically_with_the_umask_mode(tmp_path):
    store = runner.Store(tmp_path / "s")
    store.makedirs()
    previous = os.umask(0o027)
    try:
        store.write_text("a/b/c.txt", "hello")
    finally:
        os.umask(previous)
    assert store.read_text("a/b/c.txt") == "hello"
    assert (tmp_path / "s" / "a" / "b" / "c.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "s" / "a").stat().st_mode & 0o777 == 0o750
    assert sorted(store.files()) == ["a/b/c.txt"]
    assert store.kind() == "folder"
    assert runner.Store(tmp_path / "s" / "a" / "b" / "c.txt").kind() == "file"
    assert runner.Store(tmp_path / "nothing").kind() == "missing"

    def crash():
        with store.writing("x.bin") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError

    with pytest.raises(RuntimeError):
        crash()
    assert sorted(store.files()) == ["a/b/c.txt"]  # nothing under a final name, no temp


def test_remove_stale_and_file_urls(tmp_path):
    store = runner.Store(f"file://{tmp_path}")
    assert store.local
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / f"{runner.TMP_PREFIX}x.png").write_bytes(b"")
    (tmp_path / "keep.png").write_bytes(b"")
    assert store.remove_stale() == 1
    assert sorted(store.files()) == ["keep.png"]


def test_memory_store_and_pickling(tmp_path):
    pytest.importorskip("fsspec")
    import pickle

    store = runner.Store("memory://pfields-runner-test")
    try:
        store.write_bytes("x/y.bin", b"123")
        assert store.exists("x/y.bin")
        assert not store.exists("x/z.bin")
        assert store.read_bytes("x/y.bin") == b"123"
        assert sorted(store.files()) == ["x/y.bin"]  # the temporary was renamed away
        with store.local_file("x/y.bin") as path:
            assert path.read_bytes() == b"123"
        with store.writing("x/w.txt") as tmp:
            tmp.write_text("w")
        assert store.read_text("x/w.txt") == "w"
        again = pickle.loads(pickle.dumps(store))
        assert again.read_bytes("x/y.bin") == b"123"
        store.remove("x/y.bin")
        assert sorted(store.files()) == ["x/w.txt"]
        with runner.read_local("memory://pfields-runner-test/x/w.txt") as path:
            assert path.read_text() == "w"
    finally:
        import fsspec

        fsspec.filesystem("memory").rm("/pfields-runner-test", recursive=True)


def test_a_url_without_fsspec_says_what_to_install(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_fsspec(name, *args, **kwargs):
        if name == "fsspec":
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_fsspec)
    with pytest.raises(pf.PFieldsError, match=r"needs fsspec \(pip install 'pfields\[cluster\]'"):
        runner.Store("s3://bucket/x")
    with pytest.raises(pf.InvalidInputError, match="path or URL"):
        runner.open_store(3)


def test_the_lock_is_exclusive_and_released(tmp_path):
    store = runner.Store(tmp_path)

    def second():
        with runner.Store(tmp_path).lock():
            pass

    with store.lock(), pytest.raises(pf.PFieldsError, match=f"in use .* \\(pid {os.getpid()}"):
        second()
    with store.lock():  # released
        pass


# -- running tasks ---------------------------------------------------------------------------


def test_imap_keeps_order_and_bounds_the_work_in_flight():
    drawn = []

    def items():
        for i in range(50):
            drawn.append(i)
            yield i

    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        results = runner.imap(pool, square, items(), window=4)
        assert next(results) == 0
        assert len(drawn) <= 5  # never more than the window ahead of the consumer
        assert list(results) == [i * i for i in range(1, 50)]
    assert list(runner.imap(None, square, range(4), window=1)) == [0, 1, 4, 9]


def test_pool_executor_wraps_a_multiprocessing_style_pool():
    with multiprocessing.pool.ThreadPool(2) as pool:
        executor = runner.PoolExecutor(pool)
        assert runner.pool_size(executor) == 2
        assert list(runner.imap(executor, square, range(6), window=3)) == [0, 1, 4, 9, 16, 25]
        failing = executor.submit(int, "not a number")
        with pytest.raises(ValueError, match="invalid literal"):
            failing.result()


def test_pool_sizes():
    assert runner.pool_size(None) == 1
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        assert runner.pool_size(pool) == 3


def test_executor_for_starts_processes_only_for_enough_work():
    with runner.executor_for(None, 2, 10, min_items_per_process=16) as chosen:
        assert chosen is None
    with runner.executor_for(None, 1, 10**6, min_items_per_process=16) as chosen:
        assert chosen is None
    mine = concurrent.futures.ThreadPoolExecutor(1)
    with runner.executor_for(mine, 2, 10**6, min_items_per_process=16) as chosen:
        assert chosen is mine
    mine.shutdown()
    with runner.executor_for(None, 2, 100, min_items_per_process=16) as pool:
        assert isinstance(pool, concurrent.futures.ProcessPoolExecutor)
        assert runner.pool_size(pool) == 2
        pids = {pool.submit(workers._ready).result() for _ in range(8)}
        assert os.getpid() not in pids


def test_signals_and_exit_statuses():
    assert runner.exit_status(KeyboardInterrupt()) == 130
    assert runner.exit_status(runner.Terminated(signal.SIGTERM)) == 143
    assert not isinstance(runner.Terminated(), Exception)  # except Exception won't swallow it
    before = signal.getsignal(signal.SIGTERM)
    reached = []

    def terminated():
        with runner.stopping():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10**5):  # the handler runs between bytecodes
                pass
            reached.append("after the signal")

    with pytest.raises(runner.Terminated):
        terminated()
    assert signal.getsignal(signal.SIGTERM) is before
    assert reached == []  # raised between bytecodes, not after the loop
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_stopping_elsewhere_than_the_main_thread_changes_nothing():
    seen = []

    def body():
        with runner.stopping():
            seen.append(signal.getsignal(signal.SIGTERM))

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == [signal.getsignal(signal.SIGTERM)]


def test_progress_lines():
    out = io.StringIO()
    bar = runner.Progress(20, out, True, unit="views")
    for _ in range(20):
        bar.advance(1)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10  # a log gets one line per tenth
    assert lines[-1].startswith("[##############################] 20/20 views")
    assert "views/s  ETA 0:00" in lines[-1]
    quiet = io.StringIO()
    runner.Progress(5, quiet, False).advance(5)
    assert quiet.getvalue() == ""


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: runner.Store(1.5), pf.InvalidTypeError, "location must be a path"),
        (lambda: runner.Store(""), pf.InvalidInputError, "location must be a non-empty path"),
        (lambda: runner.is_url(None), pf.InvalidTypeError, "location must be a path"),
        (lambda: runner.Progress(math.nan, None, False), pf.InvalidInputError, "total must be"),
        (lambda: runner.Progress(-1, None, False), pf.InvalidInputError, r"\[0, "),
        (lambda: runner.Progress(3, None, True), pf.InvalidTypeError, "stream must be"),
        (lambda: runner.Progress(3, None, False, unit=1), pf.InvalidTypeError, "unit must be"),
        (lambda: runner.process_pool(0), pf.InvalidInputError, r"workers must .* \[1, 4096\]"),
        (lambda: runner.process_pool(2**63), pf.InvalidInputError, "workers must"),
        (lambda: runner.process_pool(1, threads=0.5), pf.InvalidInputError, "threads must"),
        (lambda: runner.process_pool(1, preload=math.nan), pf.InvalidTypeError, "preload must"),
        (lambda: runner.process_pool(1, preload=(1,)), pf.InvalidTypeError, r"preload\[0\]"),
        (lambda: runner.stop_pool(math.nan), pf.InvalidTypeError, "executor must"),
        (
            lambda: runner.stop_pool(concurrent.futures.ThreadPoolExecutor(1), [1]),
            pf.InvalidTypeError,
            r"children\[0\] must be a multiprocessing.Process",
        ),
        (lambda: runner.imap(1, len, [], window=1), pf.InvalidTypeError, "executor must"),
        (lambda: runner.imap(None, 1, [], window=1), pf.InvalidTypeError, "fn must"),
        (lambda: runner.imap(None, len, 1, window=1), pf.InvalidTypeError, "items must"),
        (lambda: runner.imap(None, len, [], window=0), pf.InvalidInputError, "window must"),
        (
            lambda: runner.executor_for(None, None, 9, min_items_per_process=1).__enter__(),
            pf.InvalidInputError,
            r"workers must be a whole number in \[0, 4096\]",
        ),
    ],
)
def test_bad_arguments_are_named_at_the_call(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_imap_checks_when_called_and_draws_items_lazily():
    drawn = []

    def items():
        for k in range(3):
            drawn.append(k)
            yield k

    results = runner.imap(None, lambda k: 2 * k, items(), window=1)
    assert drawn == []  # checked, nothing drawn yet
    assert list(results) == [0, 2, 4]
    with pytest.raises(pf.InvalidInputError, match="window"):
        runner.imap(None, len, items(), window=math.nan)  # not on the first next()


# -- start-up and memory of the tasks ---------------------------------------------------------


SLOW_START = """
import os, sys, time
sys.path.insert(0, {folder!r})
from pfields.runner import executor_for, imap
from tasks import which

if __name__ == "__main__":
    os.environ["CALLER"] = str(os.getpid())
    with executor_for(None, 2, 100, min_items_per_process=1, preload=("slow",)) as pool:
        rows = list(imap(pool, which, range(400), window=2))
    assert [i for i, _ in rows] == list(range(400)), rows
    pids = {{pid for _, pid in rows}}
    print(int(os.getpid() in pids), len(pids - {{os.getpid()}}))
"""


def test_an_own_pool_starting_leaves_the_work_to_this_process_meanwhile(tmp_path):
    # The fork server imports ``slow`` (1 s): the caller does the first waiting tasks
    # meanwhile (50 ms each here, up to 20 s), then the workers take over (at once each);
    # the order is kept.
    (tmp_path / "slow.py").write_text("import time\ntime.sleep(1.0)\n")
    (tmp_path / "tasks.py").write_text(
        "import os, time\n\ndef which(i):\n"
        "    if os.getpid() == int(os.environ['CALLER']):\n        time.sleep(0.05)\n"
        "    return i, os.getpid()\n"
    )
    script = tmp_path / "run.py"
    script.write_text(SLOW_START.format(folder=str(tmp_path)))
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    here, workers_used = map(int, done.stdout.split())
    assert here == 1  # the caller worked while the fork server imported
    assert workers_used >= 1  # and the workers did the rest once started


HEAP = """
import resource
import numpy as np
from pfields.runner.workers import _array_heap

def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(40):
        np.ones(1 << 20)  # 8 MiB, freed at once
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

fixed = faults()
with _array_heap():
    faults()  # the heap grows once
    heap = faults()
restored = faults()
print(fixed, heap, restored)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_tasks_take_their_arrays_from_the_heap_when_the_environment_fixed_mallocs_thresholds():
    # Dask's workers run with MALLOC_TRIM_THRESHOLD_=65536: every array is a fresh mmap
    # whose pages fault in (2048 of 4 KiB, fewer with transparent huge pages); under
    # _array_heap the heap's pages are reused, and the environment's setting is back
    # afterwards.
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    done = subprocess.run(
        [sys.executable, "-c", HEAP], capture_output=True, text=True, env=env, timeout=60
    )
    assert done.returncode == 0, done.stderr
    fixed, heap, restored = map(int, done.stdout.split())
    assert fixed > 40 * 100
    assert heap < fixed / 10
    assert restored > fixed / 2


SHARED_SERVER = """
import os, sys, time
from pfields.runner import executor_for, workers

original = workers._Start._start

def slow_start(self, count):  # a start still under way when its block aborts
    while not self._stopped:
        time.sleep(0.01)
    original(self, count)

def server(pool):  # the fork server is the workers' parent (public: no stdlib internals)
    pid = pool.submit(os.getppid).result()
    assert pid != os.getpid()
    return pid

def alive(pid):
    return workers._alive(pid)

def aborted():
    try:
        with executor_for(None, 2, 100, min_items_per_process=1):
            raise RuntimeError("a task failed")
    except RuntimeError:
        pass

with executor_for(None, 2, 100, min_items_per_process=1) as first:
    [first.submit(abs, 1).result() for _ in range(8)]
    before = {child.pid for child in workers.multiprocessing.active_children()}
    pid = server(first)
    workers._Start._start = slow_start
    aborted()  # another pool's abort while it starts: the server is shared, left alone
    workers._Start._start = original
    time.sleep(3 * workers.PARENT_POLL)  # workers of a killed server would be gone by now
    results = [first.submit(abs, -k).result() for k in range(4)]
    after = {child.pid for child in workers.multiprocessing.active_children()}
    print(alive(pid), len(before) == 2 and after == before, results)
workers._Start._start = slow_start
aborted()  # alone: the server is ended (it may still be importing)
time.sleep(0.5)
print(alive(pid))
"""


def test_an_abort_while_starting_ends_only_its_own_pool():
    done = subprocess.run(
        [sys.executable, "-c", SHARED_SERVER], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    shared, alone = done.stdout.splitlines()
    assert shared == "True True [0, 1, 2, 3]"
    assert alone == "False"


FORKED = """
import os, threading
from pfields.runner import allow_fork, executor_for

def forked(pool):  # the workers' parent: this process (forked), or a fork server
    parents = {pool.submit(os.getppid).result() for _ in range(8)}
    return parents == {os.getpid()}, len(parents)

allow_fork()
with executor_for(None, 2, 100, min_items_per_process=1) as pool:
    print(*forked(pool))
with executor_for(None, 2, 100, min_items_per_process=1) as pool:  # used once only
    print(*forked(pool))
allow_fork()
with executor_for(None, 1, 100, min_items_per_process=1) as pool:  # no pool: used up too
    pass
with executor_for(None, 2, 100, min_items_per_process=1) as pool:
    print(*forked(pool))
stop = threading.Event()
other = threading.Thread(target=stop.wait)
other.start()
allow_fork()
with executor_for(None, 2, 100, min_items_per_process=1) as pool:  # two threads: no fork
    print(*forked(pool), sorted(pool.map(abs, [-1, -2])))
stop.set()
other.join()
"""


@pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="needs the fork start"
)
def test_allow_fork_forks_the_next_pool_from_this_process_only():
    # The processes of the next own pool are forked from the caller before the block
    # starts (no fork server between them); later pools, and any pool while another
    # Python thread runs here, start from a fork server again.
    done = subprocess.run(
        [sys.executable, "-c", FORKED], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["True 1", "False 1", "False 1", "False 1 [1, 2]"]


FORKED_LOCK = """
import os, sys, time
from pfields.runner import open_store

with open_store(sys.argv[1]).lock():
    started, ready = os.pipe()
    child = os.fork()
    if child == 0:  # a child of the run (a forked worker) outlives it
        os.write(ready, b"1")  # running (its at-fork handlers have run)
        time.sleep(60)
        os._exit(0)
    os.read(started, 1)
    print(child, flush=True)
    os._exit(0)  # the run ends without unlocking: the kernel releases its lock
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_does_not_hold_its_parents_run_lock(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-c", FORKED_LOCK, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    child = int(proc.stdout.readline())  # locked, then forked
    try:
        assert proc.wait(timeout=30) == 0
        assert workers._alive(child)  # still running, with its copy of the descriptors
        with runner.open_store(tmp_path).lock():  # yet the folder is free
            pass
    finally:
        os.kill(child, signal.SIGKILL)


THREADS = """
import os
import cv2
from pfields.runner import match_opencv_threads, process_pool

def threads():
    match_opencv_threads()
    return cv2.getNumThreads()

cv2.setNumThreads(2)
with process_pool(1, fork=True) as pool:  # an own pool's worker keeps its one thread
    print(pool.submit(threads).result(), end=" ")
match_opencv_threads()
here = cv2.getNumThreads()
cv2.setNumThreads(2)
match_opencv_threads()  # once a process
print(here, cv2.getNumThreads())
"""


@pytest.mark.parametrize(
    ("value", "expected"), [("1", "1 1 2"), ("3", "1 3 2"), (None, "1 2 2"), ("x", "1 2 2")]
)
def test_opencv_follows_omp_num_threads_outside_own_pools(value, expected):
    # Dask's nanny sets OMP_NUM_THREADS=1 in its workers; OpenCV reads no such variable.
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    if value is not None:
        env["OMP_NUM_THREADS"] = value
    done = subprocess.run(
        [sys.executable, "-c", THREADS], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == expected.split()


def compiled_threads() -> int:
    from pfields import _compiled

    return _compiled.get_num_threads()


@pytest.mark.parametrize("threads", [1, 2])
def test_an_own_pools_worker_runs_the_compiled_kernels_on_its_threads(threads):
    # the kernels' bands follow the pool's `threads`, as OpenCV's threads do
    with runner.process_pool(1, threads=threads) as pool:
        assert pool.submit(compiled_threads).result() == threads


def test_the_compiled_kernels_idle_threads_do_not_stop_a_fork():
    from pfields import _compiled

    _compiled.stop_pool()  # none left by earlier kernels of this process
    before = threading.active_count()
    _compiled._the_pool(1).submit(int).result()  # the pool a two-band kernel leaves idle
    assert threading.active_count() == before + 1
    forkable = workers._forkable()
    assert threading.active_count() == before  # joined: a fork takes no idle thread along
    if before == 1:
        assert forkable == ("fork" in multiprocessing.get_all_start_methods())
