"""Dataset throughput: views/s with 1 and 2 local workers (and a Dask LocalCluster), and
each field storage format with its size per view.

    python benchmarks/dataset.py [--panoramas 16] [--views 8] [--size 320x320] [--repeat 3]
    python benchmarks/dataset.py --pairs 20 [--panoramas 16] [--views 32]
    python benchmarks/dataset.py --trace [--panoramas 4 --views 40 --size 512x512]
    python benchmarks/dataset.py --critical-path 4 [--panoramas 4 --views 40 --size 512x512]
    python benchmarks/dataset.py --contention 3 [--writes] [--panoramas 1 --views 40 --size 512x512]

The workload of issue 24 is ``--panoramas 4 --views 40 --size 512x512`` (160 views).

With ``--pairs N`` it only runs 1 worker, 1 worker with OpenCV on one thread, 2 workers and
2 workers from a fork server (as before session 31) in turns, N times, and prints each
run with the CPU time *other* processes used meanwhile
(the machine's busy time from ``/proc/stat`` minus this run's own CPU time): on a shared
machine, only the turns where every run had the machine to itself measure the speed-up.

With ``--trace`` it runs ``generate`` with 2 local workers, then on a Dask LocalCluster of
2 processes, in this process, and prints every task's start and end (seconds from the
call) and CPU time by process — the parent's tasks too (it works while its workers
start) — with the time before the first task and after the last: the critical path.

With ``--critical-path N`` it runs the command with 1 worker, 2 workers (forked from the
command) and 2 workers from a fork server (as before session 31) in turns, each traced:
the CPU seconds of each part (serial start, tasks, fork server, the caller's other CPU,
after the last task), page faults per process, and each run placed on an idle 2-core
machine as the runner places it. With ``--contention N`` it renders the same views (no
writes, OpenCV on one thread) in one process, then in two at once: whether the second
core doubles this machine's throughput at all; with ``--writes`` each process makes the
whole dataset instead (``generate`` in the process: every write and the manifest).

Every run makes the whole dataset into a fresh folder, removed again after it (untimed):
reading the PNG panoramas, rendering, the fields, every write and the manifest. Each row
also gives the MiB the kernel wrote back to disk during its runs (``/proc/vmstat``, the
whole machine's: a run's own output, ~540 MiB for issue 24's workload, is written back
as its files close). The local rows take turns in every round
(1 worker, 2, 2 from a fork server), each against the 1-worker run of its round (the
range), and time the command
(``python -m pfields dataset ... --workers N``) from start to exit, as a user sees it —
the interpreter's start and imports and the workers' start included (a row with the
workers from a fork server, as before session 31, too); the Dask rows time ``generate``
on a running cluster, today's settings and those before session 31 (each worker
decoding every panorama it renders, OpenCV on its default threads) in turns, then on a
cluster with Dask's statistical profiler off and its event loops' tick at 1 s (its
monitors cost ~0.1 core on this machine while the cluster merely runs). Worker
start-up is also measured on its own.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import bytecode_line, cache_bytecode, machine, table

import pfields as pf
from pfields import dataset as ds
from pfields.runner import workers as runner_workers

TASK = runner_workers._task


def warm(source: Path, root: Path, config: ds.DatasetConfig, baseline: Path | None) -> None:
    """One untimed run with 2 workers (and of the baseline): the bytecode cache is filled
    and the panoramas are in the page cache before the first timed run."""
    trees = [None] if baseline is None else [None, baseline]
    for tree in trees:
        out = root / "warm"
        shutil.rmtree(out, ignore_errors=True)
        env = {**os.environ, **({} if tree is None else {"PYTHONPATH": str(tree)})}
        for fork_server in ("", "1"):
            run_env = {**env, "BENCH_FORKSERVER": fork_server}
            args = dataset_args(source, out, config, 2)
            subprocess.run(args, check=True, capture_output=True, env=run_env)
            shutil.rmtree(out, ignore_errors=True)


def make_panoramas(folder: Path, count: int) -> None:
    for seed in range(count):
        pf.write_image(folder / f"pano{seed:03d}.png", pf.synthetic_panorama(2048, 1024, seed=seed))


def run(config, source, out, **kwargs) -> tuple[float, float, float]:
    """Seconds of one fresh ``generate`` into ``out`` (removed before and after it, as in
    ``timed_once``), the machine's busy CPU seconds and the MiB written back meanwhile."""
    shutil.rmtree(out, ignore_errors=True)
    busy, written = machine_busy(), page_cache()[1]
    start = time.perf_counter()
    ds.generate(config, source, out, progress=False, **kwargs)
    seconds = time.perf_counter() - start
    busy, written = machine_busy() - busy, page_cache()[1] - written
    shutil.rmtree(out, ignore_errors=True)
    return seconds, busy, written


#: ``pfields`` as a command, then the fork server stopped and waited for, so that the CPU
#: time of the workers it forked counts in this process's children's.
#: With ``BENCH_FORKSERVER=1`` the workers start from a fork server, as before session 31.
FORKSERVER = """
if os.environ.get("BENCH_FORKSERVER"):
    import pfields.runner, pfields.runner.workers
    pfields.runner.allow_fork = pfields.runner.workers.allow_fork = lambda: None
"""

COMMAND = (
    """
import multiprocessing.forkserver, os, sys
if os.environ.get("BENCH_OPENCV_THREADS"):  # the in-process run with OpenCV on N threads
    import cv2
    cv2.setNumThreads(int(os.environ["BENCH_OPENCV_THREADS"]))
"""
    + FORKSERVER
    + """
from pfields.cli import main
status = main(sys.argv[1:])
getattr(multiprocessing.forkserver._forkserver, "_stop", lambda: None)()
sys.exit(status)
"""
)

STARTUP = """
import os, time
import pfields.dataset.job
from pfields.runner import executor_for
start = time.perf_counter()
with executor_for(None, {workers}, 10**6, min_items_per_process=1,
                  preload=("pfields.dataset.job",)) as pool:
    ready = [pool.submit(os.getpid) for _ in range({workers})]  # once the start is done
    pids = {{f.result() for f in ready}}
    print(time.perf_counter() - start)
"""


def dask_as(today: bool) -> None:
    """On a Dask worker: today's settings, or those before session 31 (each worker decodes
    every panorama it renders; OpenCV on its default threads)."""
    import cv2

    from pfields.dataset import decoded
    from pfields.runner import workers

    decoded.SHARED_BYTES = 256 * 1024 * 1024 if today else 0
    workers._threads_set = not today
    cv2.setNumThreads(-1)  # OpenCV's default (every core); today's tasks set it again


def startup(workers: int, repeat: int) -> float:
    """Seconds from a fresh process's call to ``workers`` ready processes (a new fork server
    that imports pfields and OpenCV once, then the forks)."""
    times = []
    for _ in range(repeat):
        code = STARTUP.format(workers=workers)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        times.append(float(done.stdout.split()[-1]))
    return statistics.median(times)


def command(
    source: Path,
    out: Path,
    config: ds.DatasetConfig,
    workers: int,
    repeat: int,
    env: dict[str, str] | None = None,
) -> tuple[float, float, float]:
    """Median wall-clock, CPU seconds (all its processes) and other processes' CPU seconds
    of ``pfields dataset`` (the output kept after the last run, for its sizes)."""
    args = dataset_args(source, out, config, workers)
    times, cpus, others = [], [], []
    for k in range(repeat):
        shutil.rmtree(out, ignore_errors=True)
        wall, own, other, _ = timed_once(args, env, out if k < repeat - 1 else None)
        times.append(wall)
        cpus.append(own)
        others.append(other)
    return statistics.median(times), statistics.median(cpus), statistics.median(others)


#: The local rows of the main table, taking turns in every round: (label, workers, the
#: command's environment).
LOCAL = (
    ("pfields dataset --workers 1", 1, {}),
    ("pfields dataset --workers 2", 2, {}),
    ("pfields dataset --workers 2, from a fork server (before session 31)", 2,
     {"BENCH_FORKSERVER": "1"}),
)  # fmt: skip


def local_rounds(
    source: Path, root: Path, config: ds.DatasetConfig, repeat: int
) -> dict[str, list[tuple[float, float, float, float]]]:
    """The local rows in turns (1 worker, 2, 2 from a fork server; ``repeat`` rounds),
    each run into a fresh folder removed after it: every run starts alike, and a slow
    spell of the machine falls on every row alike. (Before session 33
    each row ran ``repeat`` times in a row, keeping its last output.)"""
    runs: dict[str, list[tuple[float, float, float, float]]] = {label: [] for label, *_ in LOCAL}
    for _ in range(repeat):
        for label, workers, env in LOCAL:
            out = root / "local"
            runs[label].append(timed_once(dataset_args(source, out, config, workers), env, out))
        print([f"{r[-1][0]:.2f}" for r in runs.values()], os.getloadavg()[0], flush=True)
    return runs


def dataset_args(source: Path, out: Path, config: ds.DatasetConfig, workers: int) -> list[str]:
    """``pfields dataset`` as a command (the fork server stopped before it exits)."""
    return [sys.executable, "-c", COMMAND, "dataset", str(source), str(out), "--quiet",
            "--views-per-panorama", str(config.views_per_panorama),
            "--size", f"{config.width}x{config.height}", "--fields", config.fields,
            "--workers", str(workers)]  # fmt: skip


def machine_busy() -> float:
    """CPU seconds every process on the machine has used since boot (``/proc/stat``)."""
    with open("/proc/stat") as stat:
        ticks = [int(t) for t in stat.readline().split()[1:]]
    idle = ticks[3] + ticks[4]  # idle and iowait
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def page_cache() -> tuple[float, float]:
    """MiB of dirty pages now, and MiB the kernel has written back since boot
    (``/proc/vmstat`` ``nr_dirty``, ``nr_written``; zeros where there is none)."""
    values = {"nr_dirty": 0, "nr_written": 0}
    try:
        with open("/proc/vmstat") as vmstat:
            for line in vmstat:
                name, _, value = line.partition(" ")
                if name in values:
                    values[name] = int(value)
    except OSError:
        pass
    page = os.sysconf("SC_PAGE_SIZE") / 2**20
    return values["nr_dirty"] * page, values["nr_written"] * page


def timed_once(
    args: list[str], env: dict[str, str] | None = None, out: Path | None = None
) -> tuple[float, float, float, float]:
    """Wall seconds, own CPU seconds (all processes), other processes' CPU seconds and
    MiB the kernel wrote back to disk meanwhile, of one run of ``args``.

    ``out`` (the run's output folder) is removed before the run and again after it,
    untimed: every run starts alike, and removing files still being written back (which
    waits for their writes) never falls in a timed run. pfields' files are written back
    as they close (ext4's ``auto_da_alloc``: the writer truncates the empty temporary
    ``replacing`` made), so a run's own ~540 MiB (issue 24's workload) show here.
    """
    if out is not None:
        shutil.rmtree(out, ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy = machine_busy()
    written = page_cache()[1]
    start = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - start
    busy = machine_busy() - busy
    written = page_cache()[1] - written
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    own = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if out is not None:
        shutil.rmtree(out, ignore_errors=True)
    return wall, own, max(busy - own, 0.0), written


#: The runs of ``--pairs``, taking turns: (label, workers, the command's environment).
TURNS = (
    ("1 worker", 1, {}),
    ("1 worker, OpenCV 1 thread", 1, {"BENCH_OPENCV_THREADS": "1"}),
    ("2 workers", 2, {}),
    ("2 workers, fork server", 2, {"BENCH_FORKSERVER": "1"}),
)


def interleaved(
    source: Path, root: Path, config: ds.DatasetConfig, pairs: int, baseline: Path | None
) -> None:
    """1 worker (OpenCV on its default threads, and on one), then 2 workers, in turns; each
    run with the CPU time others used meanwhile. With ``baseline``, that source tree's 1
    and 2 workers too, in the same turns."""
    views = len(list(source.iterdir())) * config.views_per_panorama
    turns = list(TURNS)
    if baseline is not None:
        turns += [(f"baseline {label}", workers, {"PYTHONPATH": str(baseline)})
                  for label, workers in (("1 worker", 1), ("2 workers", 2))]  # fmt: skip
    rows, quiet = [], []
    for index in range(pairs):
        runs = []
        for _, workers, env in turns:
            out = root / f"i{workers}"
            runs.append(timed_once(dataset_args(source, out, config, workers), env, out))
        w1, w1t, w2, w2fs = (r[0] for r in runs[:4])
        row = [str(index)]
        for wall, own, other, _ in runs:
            row += [f"{wall:.2f}", f"{own:.2f}", f"{other:.2f}"]
        row += [f"{w1 / w2:.2f}×", f"{w1t / w2:.2f}×", f"{w1 / w2fs:.2f}×",
                f"{max(r[3] for r in runs):.0f}"]  # fmt: skip
        if baseline is not None:
            row.append(f"{runs[4][0] / runs[5][0]:.2f}×")
        rows.append(row)
        if max(other / wall for wall, _, other, _ in runs) < 0.1:  # others < 10 % of a core
            quiet.append((w1 / w2, w1t / w2))
        print(rows[-1], os.getloadavg()[0], flush=True)
    print(f"\n{views} views of {config.width}×{config.height}, the runs taking turns\n")
    header = ["turn"]
    for label, _, _ in turns:
        header += [f"{label} s", "CPU s", "others' CPU s"]
    header += ["2 workers vs 1", "vs 1 on one thread", "fork server vs 1",
               "written back MiB (most in a run)"]  # fmt: skip
    if baseline is not None:
        header.append("baseline 2 vs 1")
    print(table(header, rows))
    if quiet:
        first = [q[0] for q in quiet]
        single = [q[1] for q in quiet]
        print(f"\nturns with the machine otherwise idle (others < 10 % of a core): "
              f"{len(quiet)}; 2 workers vs 1: median {statistics.median(first):.2f}× "
              f"({min(first):.2f}–{max(first):.2f}×); vs 1 worker with OpenCV on one "
              f"thread: median {statistics.median(single):.2f}× "
              f"({min(single):.2f}–{max(single):.2f}×)")  # fmt: skip
    else:
        print("\nno turn had the machine to itself: the speed-up was not measured")


#: The tasks' log of ``--trace``: (pid, start, end, CPU seconds of the process).
TRACE = Path(tempfile.gettempdir()) / f"pfields-trace-{os.getpid()}.txt"


def traced(fn, item):  # runs in the workers too (pickled by reference or by value)
    """``fn(item)`` as pfields runs a task, logged with its times."""
    start, cpu = time.time(), time.process_time()
    result = TASK(fn, item)
    with open(os.environ["PFIELDS_TRACE"], "a") as log:
        print(os.getpid(), start, time.time(), time.process_time() - cpu, file=log)
    return result


def timeline(start: float, seconds: float) -> None:
    """Each process's tasks, from the log."""
    rows = [line.split() for line in TRACE.read_text().splitlines()]
    TRACE.unlink()
    by: dict[int, list[tuple[float, float, float]]] = {}
    for pid, a, b, cpu in rows:
        by.setdefault(int(pid), []).append((float(a) - start, float(b) - start, float(cpu)))
    for pid, tasks in sorted(by.items(), key=lambda kv: min(kv[1])):
        tasks.sort()
        who = "caller" if pid == os.getpid() else "worker"
        busy = sum(b - a for a, b, _ in tasks)
        print(f"  {who} {pid}: {len(tasks)} tasks, busy {busy:.2f} s of {seconds:.2f}, "
              f"CPU {sum(c for *_, c in tasks):.2f} s, first at {tasks[0][0]:.2f} s, "
              f"last ends {tasks[-1][1]:.2f} s")  # fmt: skip
        print("    " + " ".join(f"[{a:.2f}–{b:.2f}]" for a, b, _ in tasks))


def trace(source: Path, root: Path, config: ds.DatasetConfig) -> None:
    """``generate`` on 2 local workers, then on a Dask LocalCluster of 2, with each task's
    times (see the module's notes)."""
    os.environ["PFIELDS_TRACE"] = str(TRACE)
    runner_workers._task = traced  # what imap submits and runs here
    print("load before:", os.getloadavg())
    start = time.time()
    summary = ds.generate(config, source, root / "t-local", workers=2, progress=False)
    seconds = time.time() - start
    print(f"\n2 local workers: generate {seconds:.2f} s, {summary.written} views")
    timeline(start, seconds)
    try:
        import distributed
    except ImportError:
        return
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        executor = client.get_executor()
        ds.generate(config, source, root / "t-warm", executor=executor, progress=False)
        TRACE.unlink(missing_ok=True)
        start = time.time()
        summary = ds.generate(config, source, root / "t-dask", executor=executor, progress=False)
        seconds = time.time() - start
    print(f"\nDask LocalCluster of 2 (running, warmed): generate {seconds:.2f} s")
    timeline(start, seconds)
    print("\nload after:", os.getloadavg())


#: ``--critical-path``: a module on the workers' path that logs every task as
#: ``pid start end cpu before faults`` (wall seconds since the epoch, the task's CPU
#: seconds, the process's CPU seconds before it, its minor page faults).
TRACER = """
import os, resource, time
from pfields.runner import workers
_task = workers._task

def traced(fn, item):
    start, cpu, own = time.time(), time.process_time(), time.thread_time()
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    result = _task(fn, item)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    with open(os.environ["PFIELDS_TRACE"], "a") as log:
        print("task", os.getpid(), start, time.time(), time.process_time() - cpu, cpu,
              faults, time.thread_time() - own, file=log)
    return result

_process_pool = workers.process_pool

def process_pool(*args, **kwargs):  # the caller's CPU seconds when it makes its pool
    with open(os.environ["PFIELDS_TRACE"], "a") as log:
        print("pool", os.getpid(), time.time(), time.process_time(), file=log)
    return _process_pool(*args, **kwargs)

workers.process_pool = process_pool
"""

#: ``pfields dataset`` as a command, its tasks traced, with the caller's start and end
#: (wall, CPU) and the fork server's own CPU seconds.
TRACED_COMMAND = (
    """
import multiprocessing.forkserver, os, sys, time
with open("/proc/self/stat") as stat:
    ticks = int(stat.read().rpartition(")")[2].split()[19])
with open("/proc/stat") as stat:
    boot = next(int(line.split()[1]) for line in stat if line.startswith("btime"))
born = boot + ticks / os.sysconf("SC_CLK_TCK")
import tracer
from pfields.runner import workers
workers._task = tracer.traced
"""
    + FORKSERVER
    + """
from pfields.cli import main
status = main(sys.argv[1:])
server = getattr(multiprocessing.forkserver._forkserver, "_forkserver_pid", None)
server_cpu = 0.0
if server is not None:
    with open(f"/proc/{server}/stat") as stat:
        fields = stat.read().rpartition(")")[2].split()
    server_cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
with open(os.environ["PFIELDS_TRACE"], "a") as log:
    print("caller", os.getpid(), born, time.time(), time.process_time(), server_cpu, file=log)
getattr(multiprocessing.forkserver._forkserver, "_stop", lambda: None)()
sys.exit(status)
"""
)


def traced_command(
    source: Path, out: Path, config: ds.DatasetConfig, workers: int, forkserver: bool = False
) -> dict:
    """One traced run of the command: its events, wall seconds and CPU seconds (with
    ``forkserver``, its workers started from a fork server as before session 31)."""
    folder = Path(tempfile.mkdtemp())
    (folder / "tracer.py").write_text(TRACER)
    log = folder / "trace.txt"
    args = dataset_args(source, out, config, workers)
    args[2] = TRACED_COMMAND
    env = {
        "PFIELDS_TRACE": str(log),
        "PYTHONPATH": os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]),
        **({"BENCH_FORKSERVER": "1"} if forkserver else {}),
    }
    shutil.rmtree(out, ignore_errors=True)
    start = time.time()
    wall, cpu, other, _ = timed_once(args, env, out)
    exited = start + wall
    tasks, caller, pool = [], None, None
    for line in log.read_text().splitlines():
        kind, pid, *values = line.split()
        if kind == "task":
            tasks.append((int(pid), *map(float, values)))
        elif kind == "pool":
            pool = float(values[1])
        else:
            caller = (int(pid), *map(float, values))
    shutil.rmtree(folder)
    assert caller is not None
    return {"tasks": sorted(tasks, key=lambda t: t[1]), "caller": caller, "exited": exited,
            "wall": wall, "cpu": cpu, "other": other, "pool": pool}  # fmt: skip


def critical_path(run: dict, cores: int) -> dict[str, float]:
    """The parts of a traced run in CPU seconds, and its wall time on ``cores`` idle cores
    (tasks placed as the runner places them, each taking its measured CPU time)."""
    pid, _, _, caller_cpu, server = run["caller"]
    tasks = run["tasks"]
    mine = [t for t in tasks if t[0] == pid]
    theirs = [t for t in tasks if t[0] != pid]
    # Each task: (pid, start, end, CPU seconds, the process's CPU seconds before it,
    # minor page faults, CPU seconds of the thread that ran it).
    # The caller's CPU before its first task (or, when its workers were forked from it
    # and it runs none, before it made its pool): the interpreter, imports, the set-up.
    serial_cpu = mine[0][4] if mine else run["pool"]
    inflation = sum(t[2] - t[1] for t in tasks) / max(sum(t[3] for t in tasks), 1e-9)
    after = run["exited"] - max(t[2] for t in tasks)  # the last task's end to the exit, wall
    after_cpu = after / max(inflation, 1.0)
    work = sum(t[3] for t in tasks)
    # The caller's CPU outside its tasks after the start (results, manifest, its pool's
    # threads): shared with the workers' cores.
    coordination = max(0.0, caller_cpu - serial_cpu - sum(t[3] for t in mine))
    if not theirs:  # one process: its main thread's CPU in a row (OpenCV's other
        # threads, 0.3–0.9 s of a 1-worker run's CPU, ran beside it: not on its path)
        estimate = serial_cpu + sum(t[6] for t in tasks) + after_cpu
        coordination = 0.0
    else:  # the caller's tasks on one core from the start; the fork server on another,
        # then the workers' tasks, in order, on whichever core is free first
        ready = serial_cpu + server
        free = [serial_cpu + sum(t[3] for t in mine), ready] + [ready] * (cores - 2)
        for t in theirs:
            k = min(range(cores), key=free.__getitem__)
            free[k] = max(free[k], ready) + t[3]
        estimate = max(free) + coordination / cores + after_cpu
    return {"serial start": serial_cpu, "tasks": work, "fork server": server,
            "coordination": coordination, "after the last task": after_cpu,
            "estimate": estimate, "load factor": inflation,
            "main thread": sum(t[6] for t in tasks)}  # fmt: skip


def critical(source: Path, root: Path, config: ds.DatasetConfig, pairs: int) -> None:
    """1 worker, 2 forked workers (today) and 2 workers from a fork server (before session
    31) in turns, each run traced; the parts and the quiet-machine estimate."""
    rows = []
    for turn in range(pairs):
        one = traced_command(source, root / "c1", config, 1)
        two = traced_command(source, root / "c2", config, 2)
        old = traced_command(source, root / "c3", config, 2, forkserver=True)
        p1, p2, p3 = (critical_path(r, 2) for r in (one, two, old))
        rows.append([str(turn), f"{one['wall']:.2f}", f"{two['wall']:.2f}",
                     f"{old['wall']:.2f}", f"{one['other']:.2f}", f"{two['other']:.2f}",
                     f"{old['other']:.2f}", f"{one['wall'] / two['wall']:.2f}×",
                     f"{one['wall'] / old['wall']:.2f}×", f"{p1['load factor']:.2f}",
                     f"{p1['serial start']:.2f}", f"{p2['serial start']:.2f}",
                     f"{p3['serial start']:.2f}", f"{p1['tasks']:.2f}", f"{p1['main thread']:.2f}",
                     f"{p2['tasks']:.2f}",
                     f"{p3['tasks']:.2f}", f"{p3['fork server']:.2f}",
                     f"{p2['coordination']:.2f}", f"{p3['coordination']:.2f}",
                     f"{p1['after the last task']:.2f}", f"{p2['after the last task']:.2f}",
                     f"{p1['estimate']:.2f}", f"{p2['estimate']:.2f}", f"{p3['estimate']:.2f}",
                     f"{p1['estimate'] / p2['estimate']:.2f}×",
                     f"{p1['estimate'] / p3['estimate']:.2f}×"])  # fmt: skip
        print(rows[-1], os.getloadavg()[0], flush=True)
        for label, run in (("1 worker", one), ("2 workers", two), ("2 workers, fork server", old)):
            by: dict[int, list[tuple[float, float]]] = {}
            for pid, _, _, cpu, _, faults, _ in run["tasks"]:
                by.setdefault(int(pid), []).append((cpu, faults))
            born = run["caller"][1]
            for pid, parts in by.items():
                last = max(t[2] for t in run["tasks"] if t[0] == pid) - born
                print(f"   {label}: process {pid}: {len(parts)} tasks, "
                      f"{sum(c for c, _ in parts):.2f} s CPU, "
                      f"{sum(f for _, f in parts):.0f} minor page faults, "
                      f"last ends {last:.2f} s after the command started")  # fmt: skip
    views = len(list(source.iterdir())) * config.views_per_panorama
    print(f"\n{views} views of {config.width}×{config.height}: 1 worker (1), 2 workers "
          "forked from the command (2) and 2 workers from a fork server as before session "
          "31 (2fs), in turns; CPU seconds of each part, and each run on an idle 2-core "
          "machine (the parts placed as the runner places them)\n")  # fmt: skip
    print(table(["turn", "wall s (1)", "(2)", "(2fs)", "others' CPU s (1)", "(2)", "(2fs)",
                 "measured (2)", "(2fs)", "load factor (1)",
                 "serial start s (1)", "(2)", "(2fs)", "task CPU s (1)",
                 "(1) its main thread", "(2)", "(2fs)",
                 "fork server CPU s (2fs)", "caller's other CPU s (2)", "(2fs)",
                 "after last task s (1)", "(2)", "idle estimate s (1)", "(2)", "(2fs)",
                 "estimated (2) vs (1)", "(2fs) vs (1)"], rows))  # fmt: skip


#: ``--contention``: one process rendering ``views`` views (OpenCV on one thread, nothing
#: written), printing its wall and CPU seconds once all processes of the turn are ready.
RENDER = """
import sys, time
import cv2
cv2.setNumThreads(1)
from pfields import dataset as ds
from pfields.dataset.media import read_panorama
from pfields.dataset.views import make_view, view_camera
config = ds.DatasetConfig(views_per_panorama=1000, width={width}, height={height})
pixels = read_panorama({panorama!r})
make_view(pixels, *view_camera(config, "warm", 0))
print("ready", flush=True)
sys.stdin.readline()  # all processes start together
start, cpu = time.perf_counter(), time.process_time()
for index in range({views}):
    make_view(pixels, *view_camera(config, "pano", index))
print(time.perf_counter() - start, time.process_time() - cpu, flush=True)
"""


#: ``--contention --writes``: one process making the whole dataset of ``source`` into its
#: own folder (``generate`` in the process, OpenCV on one thread: every write included).
GENERATE = """
import shutil, sys, time
import cv2
cv2.setNumThreads(1)
from pfields import dataset as ds
config = ds.DatasetConfig(views_per_panorama={views}, width={width}, height={height})
warm = ds.DatasetConfig(views_per_panorama=1, width=64, height=64)
ds.generate(warm, {source!r}, sys.argv[1] + "-warm", progress=False)
shutil.rmtree(sys.argv[1] + "-warm")
print("ready", flush=True)
sys.stdin.readline()  # all processes start together
start, cpu = time.perf_counter(), time.process_time()
ds.generate(config, {source!r}, sys.argv[1], progress=False)
print(time.perf_counter() - start, time.process_time() - cpu, flush=True)
"""


def contention(
    source: Path, root: Path, config: ds.DatasetConfig, views: int, turns: int, writes: bool
) -> None:
    """The same rendering in 1 process, then in 2 at once: does the second core double the
    throughput of this machine at all (shared caches, memory, the host's cores)? With
    ``writes``, each process makes the whole dataset (the PNGs, ``.npz`` and manifest too)."""
    if writes:
        code = GENERATE.format(width=config.width, height=config.height, source=str(source),
                               views=views)  # fmt: skip
        views *= len(list(source.iterdir()))
    else:
        panorama = str(sorted(source.iterdir())[0])
        code = RENDER.format(width=config.width, height=config.height, panorama=panorama,
                             views=views)  # fmt: skip
    rows = []
    for turn in range(turns):
        row = [str(turn)]
        for count in (1, 2):
            outs = [root / f"contention-{k}" for k in range(count)]
            for out in outs:
                shutil.rmtree(out, ignore_errors=True)
            procs = [subprocess.Popen([sys.executable, "-c", code, str(out)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                     for out in outs]  # fmt: skip
            for proc in procs:
                assert proc.stdout is not None
                assert proc.stdout.readline().strip() == "ready"
            busy, start = machine_busy(), time.perf_counter()
            for proc in procs:
                assert proc.stdin is not None
                proc.stdin.write("go\n")
                proc.stdin.flush()
            parts = [proc.communicate()[0].split() for proc in procs]
            wall = time.perf_counter() - start
            cpu = sum(float(cpu) for _, cpu in parts)
            other = max(0.0, machine_busy() - busy - cpu)
            row += [f"{wall:.2f}", f"{cpu / (views * count) * 1e3:.1f}", f"{other:.2f}"]
            if count == 1:
                one = wall
            else:
                row.append(f"{2 * one / wall:.2f}×")
        rows.append(row)
        print(rows[-1], os.getloadavg()[0], flush=True)
    what = "the whole dataset, every write" if writes else "no writes"
    print(f"\n{views} views of {config.width}×{config.height} a process ({what}, OpenCV "
          "on one thread), 1 process then 2 at once, in turns\n")  # fmt: skip
    print(table(["turn", "1 process wall s", "CPU ms/view", "others' CPU s",
                 "2 processes wall s", "CPU ms/view", "others' CPU s",
                 "throughput 2 vs 1"], rows))  # fmt: skip


#: Dask settings of the "monitors relaxed" row: its statistical profiler off (it samples
#: every worker thread's stack every 10 ms) and the event loops' tick at 1 s (20 ms).
RELAXED = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}


def dask_rows(source: Path, root: Path, config: ds.DatasetConfig, repeat: int) -> list[dict]:
    """``generate`` on a running Dask LocalCluster of 2 processes: today's settings and
    those before session 31 in turns, then a cluster with Dask's monitors relaxed."""
    try:
        import dask
        import distributed
    except ImportError:
        return []
    labels = {"today": "", "before": ", as before session 31",
              "relaxed": ", Dask's profiler off and tick 1 s"}  # fmt: skip
    runs: dict[str, list[tuple[float, float, float]]] = {k: [] for k in labels}
    for settings, kinds in (({}, ("today", "before")), (RELAXED, ("relaxed",))):
        with (
            dask.config.set(settings),
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            executor = client.get_executor()
            run(config, source, root / "warm", executor=executor)
            for _ in range(repeat):
                for kind in kinds:
                    client.run(dask_as, kind != "before")
                    runs[kind].append(run(config, source, root / "dask", executor=executor))
    rows = []
    for kind, label in labels.items():
        walls = [r[0] for r in runs[kind]]
        rows.append({"label": f"generate on a Dask LocalCluster (2 processes, running){label}",
                     "walls": walls, "cpu": float("nan"), "others": float("nan"),
                     "busy": statistics.median(r[1] / r[0] for r in runs[kind]),
                     "written": max(r[2] for r in runs[kind])})  # fmt: skip
    return rows


def main_table(source: Path, root: Path, config: ds.DatasetConfig, repeat: int, dask: bool) -> None:
    """The local rows in turns, then the Dask rows; each against 1 local worker."""
    rows = []
    for label, runs in local_rounds(source, root, config, repeat).items():
        rows.append({"label": label, "walls": [r[0] for r in runs],
                     "cpu": statistics.median(r[1] for r in runs),
                     "others": statistics.median(r[2] for r in runs),
                     "busy": statistics.median((r[1] + r[2]) / r[0] for r in runs),
                     "written": max(r[3] for r in runs)})  # fmt: skip
    if dask:
        rows += dask_rows(source, root, config, repeat)
    ones = rows[0]["walls"]
    one = statistics.median(ones)
    views = len(list(source.iterdir())) * config.views_per_panorama
    print(f"\n{len(list(source.iterdir()))} panoramas 2048×1024 PNG × "
          f"{config.views_per_panorama} views of {config.width}x{config.height} = {views} "
          f"views; median of {repeat} rounds, the local rows taking turns in each; each "
          "run into a fresh folder removed after it\n")  # fmt: skip
    table_rows = []
    for r in rows:
        wall = statistics.median(r["walls"])
        if len(r["walls"]) == len(ones) and r["cpu"] == r["cpu"]:  # a local row: by turn
            turns = [a / b for a, b in zip(ones, r["walls"], strict=True)]
            spread = f"{min(turns):.2f}–{max(turns):.2f}×"
        else:
            spread = f"{one / max(r['walls']):.2f}–{one / min(r['walls']):.2f}×"
        table_rows.append([r["label"], f"{wall:.2f}", f"{views / wall:.1f}", f"{r['cpu']:.2f}",
                           f"{one / wall:.2f}×", spread, f"{r['others']:.2f}",
                           f"{r['busy']:.2f}", f"{r['written']:.0f}"])  # fmt: skip
    print(table(["run", "wall s", "views/s", "CPU s (all processes)", "vs 1 worker",
                 "range (turns)", "others' CPU s", "machine busy, cores",
                 "written back MiB (machine, most in a run)"], table_rows))  # fmt: skip


def size_per_view(out: Path, sub: str, count: int) -> float:
    files = list((out / sub).rglob("*.*")) if (out / sub).is_dir() else []
    return sum(p.stat().st_size for p in files) / max(count, 1) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--panoramas", type=int, default=16)
    parser.add_argument("--views", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--no-formats", action="store_true", help="skip the storage table")
    parser.add_argument("--size", default="320x320", help="view size WxH")
    parser.add_argument("--pairs", type=int, default=0, help="only 1 vs 2 workers, alternately")
    parser.add_argument("--trace", action="store_true", help="every task's start and end")
    parser.add_argument("--contention", type=int, default=0, metavar="TURNS",
                        help="the same rendering in 1 process, then 2 at once")  # fmt: skip
    parser.add_argument("--writes", action="store_true",
                        help="with --contention: each process makes the whole dataset")  # fmt: skip
    parser.add_argument("--critical-path", type=int, default=0, metavar="TURNS",
                        help="1 and 2 workers traced in turns: the critical path")  # fmt: skip
    parser.add_argument("--baseline", type=Path, metavar="SRC",
                        help="with --pairs: also run 1 and 2 workers of this source tree "
                             "(e.g. main's src) in the same turns")  # fmt: skip
    parser.add_argument("--no-bytecode-cache", action="store_true",
                        help="compile pfields on every start, as runs before session 32 "
                             "did where PYTHONDONTWRITEBYTECODE is set")  # fmt: skip
    args = parser.parse_args()
    if not args.no_bytecode_cache:
        cache_bytecode()
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(machine(), "|", load)
    print(bytecode_line())
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        source = root / "panoramas"
        source.mkdir()
        make_panoramas(source, args.panoramas)
        views = args.panoramas * args.views
        width, height = (int(n) for n in args.size.split("x"))
        config = ds.DatasetConfig(views_per_panorama=args.views, width=width, height=height)
        warm(source, root, config, args.baseline if args.pairs else None)
        if args.trace:
            trace(source, root, config)
            return
        if args.contention:
            contention(source, root, config, args.views, args.contention, args.writes)
            return
        if args.critical_path:
            critical(source, root, config, args.critical_path)
            return
        if args.pairs:
            interleaved(source, root, config, args.pairs, args.baseline)
            return
        main_table(source, root, config, args.repeat, not args.no_dask)
        after = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
        print(f"\nafter the rows: {after}")
        print(
            f"\nworker start-up in a fresh process (fork server importing pfields and OpenCV "
            f"once, then the forks), 2 processes ready: {startup(2, args.repeat):.2f} s"
        )

        if args.no_formats:
            return
        formats = []
        for fields in ("npz", "compact", "none"):
            cfg = ds.DatasetConfig(
                views_per_panorama=args.views, width=width, height=height, fields=fields
            )
            out = root / f"f-{fields}"
            seconds, _, _ = command(source, out, cfg, 1, args.repeat)
            seconds2, _, _ = command(source, out, cfg, 2, args.repeat)
            formats.append(
                [
                    fields,
                    f"{views / seconds:.1f}",
                    f"{views / seconds2:.1f}",
                    f"{size_per_view(out, 'images', views):.0f}",
                    f"{size_per_view(out, 'fields', views):.0f}",
                ]
            )
        print(f"\nfield storage, {args.size} views (float32 fields)\n")
        print(
            table(
                [
                    "--fields",
                    "views/s, 1 process",
                    "views/s, 2 processes",
                    "image KiB/view",
                    "field KiB/view",
                ],
                formats,
            )
        )


if __name__ == "__main__":
    main()
