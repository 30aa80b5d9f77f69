"""Panoramas decoded once a machine: raw copies the local workers of a run share.

The first local worker that reads a panorama leaves its decoded pixels as a ``.npy`` file
named by the panorama file's SHA-256 in the run's shared folder; the others map that file
instead of decoding the panorama again (37 ms saved a read at 2048×1024). A copy is removed
once the panorama's tasks are back, the folder when the run ends. Only panoramas up to
``SHARED_BYTES`` are shared, and a Dask run (workers on other machines) shares nothing.

The folder is made in the system's temporary directory, named with the process id of the
run (``pfields-panoramas-<pid>-…``, mode 0700). A run that is killed (SIGKILL) cannot remove
it, so each new run first removes the folders whose process is gone (POSIX; elsewhere they
are left to the system's cleaning of temporary files).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .._files import replacing
from ..runner import read_local
from .media import read_panorama

__all__ = ["PREFIX", "SHARED_BYTES", "decoded", "drop", "shared_folder", "sweep_stale"]

#: The largest decoded panorama the local workers share through a file (a few are in
#: flight at a time; larger ones are decoded by each worker).
SHARED_BYTES = 256 * 1024 * 1024
#: The start of a shared folder's name; the owning run's process id follows.
PREFIX = "pfields-panoramas-"


def shared_folder() -> str:
    """A new shared folder for this run (the stale ones of killed runs removed first)."""
    sweep_stale()
    return tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-")


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (POSIX: signal 0 probes without sending)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process: it exists
        return True
    return True


def sweep_stale(root: str | None = None) -> int:
    """Remove the shared folders in ``root`` (the temporary directory) whose run is gone.

    Returns how many were removed. Only on POSIX (``os.kill(pid, 0)`` would end the
    process on Windows); folders of other users or of live processes are left.
    """
    if os.name != "posix":
        return 0
    removed = 0
    with contextlib.suppress(OSError), os.scandir(root or tempfile.gettempdir()) as entries:
        for entry in entries:
            if not entry.name.startswith(PREFIX):
                continue
            pid = entry.name[len(PREFIX) :].split("-", 1)[0]
            with contextlib.suppress(OSError):
                if (
                    pid.isdigit()
                    and entry.is_dir(follow_symlinks=False)
                    and entry.stat(follow_symlinks=False).st_uid == os.getuid()
                    and not _alive(int(pid))
                ):
                    shutil.rmtree(entry.path)
                    removed += 1
    return removed


def _copy(folder: str | None, sha: str | None) -> Path | None:
    """Where a panorama's decoded pixels are shared, or None (no folder or no hash)."""
    return None if folder is None or not sha else Path(folder) / f"{sha}.npy"


def decoded(url: str, folder: str | None, sha: str | None) -> Any:
    """The pixels of the panorama at ``url``: mapped from the shared copy, or decoded.

    Decoding also leaves the copy for the machine's other workers (when ``folder`` is
    given and the pixels are at most ``SHARED_BYTES``); a mapped copy is read-only.
    """
    raw = _copy(folder, sha)
    if raw is not None:
        with contextlib.suppress(OSError, ValueError):
            return np.load(raw, mmap_mode="r")
    with read_local(url) as path:
        pixels = read_panorama(path)
    if raw is not None and pixels.nbytes <= SHARED_BYTES:
        with contextlib.suppress(OSError), replacing(raw) as tmp, open(tmp, "wb") as handle:
            np.save(handle, pixels)
    return pixels


def drop(folder: str | None, sha: str | None) -> None:
    """Remove a panorama's shared copy (its tasks are all back)."""
    raw = _copy(folder, sha)
    if raw is not None:
        with contextlib.suppress(OSError):
            os.remove(raw)
