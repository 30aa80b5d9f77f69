"""Every file pfields writes replaces the previous one only when complete (issue 26).

A writer that fails part-way (a full disk, a file-size limit) must leave the previous
file as it was and no temporary behind; new files get the user's umask.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields import runner
from pfields._files import TMP_PREFIX, replacing


def _field() -> pf.PerspectiveField:
    return pf.perspective_field(pf.Pinhole.from_fov(16, 12, 1.0))


def _write_field(path: Path) -> None:
    pf.save_field(path, _field())


def _write_png(path: Path) -> None:
    pf.write_image(path, np.full((12, 16, 3), 7, np.uint8))


def _write_store(path: Path) -> None:
    runner.Store(path.parent).write_text(path.name, "new content\n" * 100)


WRITERS = {
    "field.npz": _write_field,
    "field.NPZ": _write_field,
    "image.png": _write_png,
    "table.jsonl": _write_store,
}


def _partial_then_fail(real):
    """A writer that writes part of its output, then fails as a full disk does."""

    def write(target, *args, **kwargs):
        if hasattr(target, "write"):
            target.write(b"PK\x03\x04 the first bytes")
        else:
            with open(target, "wb") as handle:
                handle.write(b"\x89PNG the first bytes")
        raise OSError(errno.ENOSPC, "No space left on device")

    return write


@pytest.mark.parametrize("name", list(WRITERS))
def test_a_write_failing_part_way_keeps_the_previous_file(tmp_path, monkeypatch, name):
    path = tmp_path / name
    path.write_bytes(b"the previous good file")
    if name.lower().endswith(".npz"):
        monkeypatch.setattr(np, "savez", _partial_then_fail(np.savez))
    else:
        monkeypatch.setattr(Path, "write_bytes", _partial_then_fail(Path.write_bytes))
    with pytest.raises(OSError, match="No space left"):
        WRITERS[name](path)
    assert path.read_bytes() == b"the previous good file"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary left


@pytest.mark.parametrize("name", list(WRITERS))
def test_a_write_replaces_the_file_and_keeps_the_umask(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(b"old")
    previous = os.umask(0o077)
    try:
        WRITERS[name](path)
    finally:
        os.umask(previous)
    assert path.read_bytes() != b"old"
    assert path.stat().st_mode & 0o777 == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_a_symlink_at_the_destination_is_replaced_not_written_through(tmp_path):
    target = tmp_path / "elsewhere.npz"
    target.write_bytes(b"not yours to overwrite")
    link = tmp_path / "field.npz"
    link.symlink_to(target)
    _write_field(link)
    assert target.read_bytes() == b"not yours to overwrite"
    assert not link.is_symlink()
    assert pf.load_field(link).shape == (12, 16)


def test_the_file_size_limit_of_a_real_process_keeps_the_previous_files(tmp_path):
    """RLIMIT_FSIZE stops the writes part-way (EFBIG), as a full disk would."""
    resource = pytest.importorskip("resource")
    del resource
    good_field = tmp_path / "field.npz"
    good_image = tmp_path / "image.png"
    pf.save_field(good_field, _field())
    pf.write_image(good_image, np.zeros((12, 16), np.uint8))
    before = good_field.read_bytes(), good_image.read_bytes()
    script = textwrap.dedent(
        f"""
        import resource, signal, numpy as np, pfields as pf
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        field = pf.perspective_field(pf.Pinhole.from_fov(256, 256, 1.0))
        image = np.random.default_rng(0).integers(0, 255, (512, 512, 3), dtype=np.uint8)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        for write in (lambda: pf.save_field({str(good_field)!r}, field),
                      lambda: pf.write_image({str(good_image)!r}, image)):
            try:
                write()
            except OSError as error:
                print("refused", error.errno)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(Path(pf.__file__).parents[1])}
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:2] == [f"refused {errno.EFBIG}"] * 2
    assert (good_field.read_bytes(), good_image.read_bytes()) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TMP_PREFIX)]


def test_replacing_needs_the_folder_and_leaves_nothing_on_failure(tmp_path):
    with pytest.raises(FileNotFoundError), replacing(tmp_path / "missing" / "x.txt"):
        pass

    def failing_writer():
        with replacing(tmp_path / "x.txt") as tmp:
            tmp.write_text("half")
            raise ValueError("the writer failed")

    with pytest.raises(ValueError, match="writer"):
        failing_writer()
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "folder").mkdir()

    def onto_a_folder():
        with replacing(tmp_path / "folder") as tmp:
            tmp.write_text("x")

    with pytest.raises(IsADirectoryError):
        onto_a_folder()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


@pytest.mark.parametrize("name", ["f.NPZ", "f.Npz", "f.npz", "f"])
def test_save_field_writes_the_name_it_returns(tmp_path, name):
    path = pf.save_field(tmp_path / name, _field())
    assert path == tmp_path / (name if name.lower().endswith(".npz") else name + ".npz")
    assert pf.load_field(path).shape == (12, 16)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_checkpoint_failing_part_way_keeps_the_previous_one(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    from pfields.torch.nn import PerspectiveNet

    net = PerspectiveNet.tiny(input_size=64)
    path = tmp_path / "net.pth"
    path.write_bytes(b"the previous checkpoint")
    fail = _partial_then_fail(None)
    monkeypatch.setattr(torch, "save", lambda obj, target, *a, **k: fail(target))
    with pytest.raises(OSError, match="No space left"):
        net.save_checkpoint(path)
    assert path.read_bytes() == b"the previous checkpoint"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["net.pth"]
