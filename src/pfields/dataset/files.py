"""Atomic files: written beside their final name, moved onto it when complete."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["TMP_PREFIX", "atomic_path", "remove_stale", "write_text"]

#: Prefix of the temporary files (never under a final name).
TMP_PREFIX = ".pfields-tmp-"


@contextlib.contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """A temporary path beside ``final`` (same suffix); moved onto ``final`` on success."""
    fd, name = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=final.suffix, dir=final.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(final: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``final`` atomically."""
    with atomic_path(final) as tmp:
        tmp.write_text(text, encoding="utf-8")


def remove_stale(folder: Path) -> None:
    """Delete the temporaries an interrupted run left in ``folder`` and its subfolders."""
    for stale in [*folder.glob(f"*/{TMP_PREFIX}*"), *folder.glob(f"{TMP_PREFIX}*")]:
        stale.unlink()
