"""Writing files so that a failed write never destroys what was there.

Every file pfields writes (fields, images, manifests, settings, cameras, tables) goes
through [`replacing`][pfields._files.replacing]: the content is written to a temporary
name in the destination's folder (``TMP_PREFIX`` + random hex + the destination's
suffix), and renamed onto the destination with ``os.replace`` only once the writer
returned. A writer that raises part-way (a full disk, a file-size limit, an encoder
error) leaves the previous file as it was and removes the temporary. The new file gets
the mode the user's umask gives (``0o666 & ~umask``); a symlink at the destination is
replaced by the file, never written through.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from .errors import InvalidInputError

__all__ = ["TMP_PREFIX", "create_empty", "replacing", "write_bytes"]

#: Prefix of temporary files (never under a final name).
TMP_PREFIX = ".pfields-tmp-"


def create_empty(path: Path) -> None:
    """Create an empty file with the umask's mode (``0o666 & ~umask``), failing if it exists."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o666)
    os.close(fd)


@contextlib.contextmanager
def replacing(final: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``final`` that is renamed onto it when the block ends well.

    Parameters
    ----------
    final : str or PathLike
        The destination. Its folder must exist (``OSError`` otherwise, before any write).

    Yields
    ------
    Path
        An existing empty file in ``final``'s folder, with ``final``'s suffix; the block
        writes it (by name, any number of times).

    Notes
    -----
    If the block raises, ``final`` is untouched and the temporary is removed; if the
    rename fails (``final`` is a folder, say) the ``OSError`` propagates, the same way.
    """
    target = Path(final)
    if not target.name or target.name in (".", ".."):
        raise InvalidInputError(f"the path of a file to write must name a file; got {final!s}")
    tmp = target.with_name(f"{TMP_PREFIX}{secrets.token_hex(8)}{target.suffix}")
    create_empty(tmp)
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_bytes(final: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``final`` through [`replacing`][pfields._files.replacing]."""
    with replacing(final) as tmp:
        tmp.write_bytes(data)
    return Path(final)
