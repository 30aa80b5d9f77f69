"""The lock of an output folder: never through a symlink, never a user's file, removed after."""

from __future__ import annotations

import os
import threading

import pytest

import pfields as pf
from pfields import runner
from pfields.runner.storage import LOCK


def held(store: runner.Store) -> None:
    with store.lock():
        assert (store.path / LOCK).read_text() == f"{os.getpid()}\n"


def test_the_lock_is_removed_after_the_run_however_it_ends(tmp_path):
    store = runner.Store(tmp_path)
    held(store)
    assert not (tmp_path / LOCK).exists()
    with pytest.raises(RuntimeError, match="boom"), store.lock():
        raise RuntimeError("boom")
    assert not (tmp_path / LOCK).exists()


def test_a_stale_lock_of_a_killed_run_is_taken_and_removed(tmp_path):
    (tmp_path / LOCK).write_text("4242\n")
    held(runner.Store(tmp_path))
    assert not (tmp_path / LOCK).exists()
    (tmp_path / LOCK).write_text("")  # killed between create and write
    held(runner.Store(tmp_path))
    assert not (tmp_path / LOCK).exists()


def _symlink(tmp_path, target):
    os.symlink(target, tmp_path / LOCK)
    return "a symlink"


def _user_file(tmp_path, target):
    (tmp_path / LOCK).write_text("my notes, not a pid\n")
    return "other than a pid"


def _hard_link(tmp_path, target):
    os.link(target, tmp_path / LOCK)
    return "a hard link"


def _folder(tmp_path, target):
    (tmp_path / LOCK).mkdir()
    return "a folder"


def _pipe(tmp_path, target):
    os.mkfifo(tmp_path / LOCK)
    return "a pipe"


def _big_pid_like(tmp_path, target):
    (tmp_path / LOCK).write_text("1" * 100)
    return "other than a pid"


@pytest.mark.parametrize(
    "make",
    [_symlink, _user_file, _hard_link, _folder, _pipe, _big_pid_like],
    ids=lambda f: f.__name__,
)
def test_anything_but_a_lock_file_is_refused_and_left_as_it_was(tmp_path, make):
    out = tmp_path / "out"
    out.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("12345\n")  # looks like a pid: through a link it would be taken
    what = make(out, target)
    before = os.lstat(out / LOCK)
    content = (out / LOCK).read_bytes() if (out / LOCK).is_file() else None
    with pytest.raises(pf.PFieldsError, match=f"not a pfields lock file \\(.*{what}"):
        held(runner.Store(out))
    after = os.lstat(out / LOCK)
    assert (after.st_ino, after.st_mode, after.st_size) == (
        before.st_ino,
        before.st_mode,
        before.st_size,
    )
    if content is not None:
        assert (out / LOCK).read_bytes() == content
    assert target.read_text() == "12345\n"


def test_a_symlink_to_a_missing_file_creates_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(tmp_path / "created.txt", out / LOCK)
    with pytest.raises(pf.PFieldsError, match="a symlink"):
        held(runner.Store(out))
    assert not (tmp_path / "created.txt").exists()


def test_runs_that_race_for_the_lock_never_hold_it_together(tmp_path):
    """Each run removes the lock at its end: one that opened the removed file retries."""
    inside = 0
    most = 0
    taken = 0
    guard = threading.Lock()
    errors: list[str] = []

    def worker():
        nonlocal inside, most, taken
        for _ in range(150):
            try:
                with runner.Store(tmp_path).lock():
                    with guard:
                        inside += 1
                        most = max(most, inside)
                        taken += 1
                    with guard:
                        inside -= 1
            except pf.PFieldsError as error:
                if "in use by another pfields run" not in str(error):
                    errors.append(str(error))

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert most == 1
    assert taken > 0
    assert not (tmp_path / LOCK).exists()


def test_a_run_that_opened_the_lock_of_a_run_that_ended_retries(tmp_path, monkeypatch):
    """B opens A's lock file; A ends (removes it) and C starts: B must find C's lock."""
    import contextlib

    from pfields.runner import storage

    store = runner.Store(tmp_path)
    runs = contextlib.ExitStack()
    first = contextlib.ExitStack()
    first.enter_context(store.lock())  # A
    real_open = storage._open_lock
    calls = []

    def interleaved(path):
        fd = real_open(path)
        calls.append(path)
        if len(calls) == 1:
            first.close()  # A ends: its file is removed
            runs.enter_context(runner.Store(tmp_path).lock())  # C takes a new file
        return fd

    monkeypatch.setattr(storage, "_open_lock", interleaved)
    with runs, pytest.raises(pf.PFieldsError, match="in use by another pfields run"):
        held(store)  # B
    assert len(calls) == 3  # B, C (inside B's first), B again
    assert not (tmp_path / LOCK).exists()
