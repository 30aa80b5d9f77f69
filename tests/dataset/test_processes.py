"""``pfields dataset`` as a process: signals, the parent's death, concurrent runs, resume.

Each test runs the command in a subprocess with two local workers, and follows its
process tree through ``/proc`` (Linux).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pfields as pf
from pfields import dataset as ds
from pfields.runner import TMP_PREFIX

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

VIEWS = 48  # enough work that the workers start before the caller has done it all
SIZE = (96, 72)
CONFIG = ds.DatasetConfig(views_per_panorama=VIEWS, width=SIZE[0], height=SIZE[1])


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("panoramas")
    for seed in range(6):
        pf.write_image(folder / f"p{seed}.png", pf.synthetic_panorama(512, 256, seed=seed))
    return folder


@pytest.fixture(scope="module")
def reference(tmp_path_factory, source) -> dict[str, bytes]:
    """The files of an uninterrupted run (in this process)."""
    out = tmp_path_factory.mktemp("reference")
    ds.generate(CONFIG, source, out, progress=False)
    return files_of(out)


def files_of(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".pfields.lock"
    }


def children() -> dict[int, list[int]]:
    """Every process's children, from /proc."""
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z":  # zombies are dead
            tree.setdefault(int(fields[1]), []).append(int(entry))
    return tree


def descendants(pid: int) -> set[int]:
    tree, out, todo = children(), set(), [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


def alive(pids: set[int]) -> set[int]:
    tree = children()
    living = {p for kids in tree.values() for p in kids}
    return pids & living


def command(source: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "pfields", "dataset", str(source), str(out), "--size",
            f"{SIZE[0]}x{SIZE[1]}", "--views-per-panorama", str(VIEWS), "--workers", "2",
            "--quiet"]  # fmt: skip


def start(source: Path, out: Path) -> subprocess.Popen[str]:
    args = command(source, out)
    return subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def run(source: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command(source, out), capture_output=True, text=True, timeout=120)


def wait_for_work(
    proc: subprocess.Popen[str], out: Path, views: int = 1, may_end: bool = False
) -> set[int]:
    """Wait until the run has its workers and has written ``views`` views; its processes
    (with ``may_end``, an empty set if it ended first: little work left runs in-process).

    The command forks its two workers from itself before its first task
    (``pfields.runner.allow_fork``), so they exist before any view is written.
    """
    deadline = time.monotonic() + 60
    wanted = 2
    while time.monotonic() < deadline:
        if may_end and proc.poll() is not None:
            return set()
        if proc.poll() == 0 and views:  # ended before this saw its workers
            pytest.skip("the run ended before its workers had started (a loaded machine)")
        assert proc.poll() is None, proc.communicate()
        procs = descendants(proc.pid)
        if len(procs) >= wanted and len(finished(out)) >= views:
            return procs
        time.sleep(0.02)
    raise AssertionError("the run did not start its workers")


def finished(out: Path) -> list[Path]:
    """The field files under their final names (temporaries start with a dot)."""
    folder = out / "fields"
    return [p for p in folder.iterdir() if not p.name.startswith(".")] if folder.is_dir() else []


def wait_gone(pids: set[int], seconds: float) -> set[int]:
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return alive(pids)


def no_temporaries(out: Path) -> None:
    assert not list(out.rglob(f"{TMP_PREFIX}*"))


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_quickly_and_cleanly(tmp_path, source, reference, signum, status):
    out = tmp_path / "out"
    proc = start(source, out)
    procs = wait_for_work(proc, out)
    sent = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=10)
    took = time.monotonic() - sent
    assert proc.returncode == status
    assert took < 2.0
    assert err.count("\n") == 1, err  # one line, no traceback
    assert "finished work is kept, run again to resume" in err
    assert not wait_gone(procs, 1.0)  # no orphan: workers, fork server, resource tracker
    no_temporaries(out)
    for field in finished(out):
        pf.load_field(field)
    if signum == signal.SIGINT:
        return  # the resume is checked once (below, and after random kills)
    # the next run resumes and completes to the same files
    done = len(finished(out))
    assert 0 < done < 6 * VIEWS
    resumed = run(source, out)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{done} already done" in resumed.stderr
    assert files_of(out) == reference


@pytest.mark.slow
def test_workers_die_with_a_killed_parent(tmp_path, source):
    out = tmp_path / "out"
    proc = start(source, out)
    procs = wait_for_work(proc, out)
    proc.kill()
    proc.wait()
    assert not wait_gone(procs, 3.0), "orphaned pool processes"


@pytest.mark.slow
def test_a_concurrent_run_into_the_same_folder_is_refused(tmp_path, source):
    out = tmp_path / "out"
    first = start(source, out)
    wait_for_work(first, out)
    first.send_signal(signal.SIGSTOP)  # holds the folder while the second one tries
    try:
        second = run(source, out)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2
    assert f"is in use by another pfields run (pid {first.pid}" in second.stderr
    assert second.stderr.count("\n") == 1
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=10)
    assert first.returncode == 143


@pytest.mark.slow
def test_killed_at_random_points_then_resumed_is_byte_identical(tmp_path, source, reference):
    out = tmp_path / "out"
    rng = random.Random(1)
    kills = [signal.SIGKILL, signal.SIGTERM, signal.SIGKILL, signal.SIGINT, signal.SIGKILL]
    for signum in kills:
        proc = start(source, out)
        procs = wait_for_work(proc, out, views=0, may_end=True)
        time.sleep(rng.uniform(0.0, 0.6))
        proc.send_signal(signum)
        proc.communicate(timeout=10)
        assert not wait_gone(procs, 3.0)
        for field in finished(out):
            pf.load_field(field)  # every file under a final name is complete
    final = run(source, out)
    assert final.returncode == 0, final.stderr
    no_temporaries(out)
    assert files_of(out) == reference
