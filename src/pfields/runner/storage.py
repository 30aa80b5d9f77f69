"""Where a job's files live: a local folder, or any fsspec URL (``memory://``, ``s3://``, …).

A [`Store`][pfields.runner.storage.Store] names files by *keys*, ``/``-separated paths
relative to its root, and writes every file atomically:

- **local folders** (a plain path or ``file://``): the file is written to a temporary name
  beside its final one and moved onto it with ``os.replace``; files get the mode the
  user's umask gives (``0o666 & ~umask``), folders ``0o777 & ~umask``;
- **object stores** (``s3``, ``gs``, ``gcs``, ``az``, ``abfs``, ``abfss``, ``adl``): one
  ``PUT`` of the whole object, which those stores make visible all at once;
- **other fsspec file systems** (``memory``, ``sftp``, …): written to a temporary key
  beside the final one, then renamed with the file system's ``mv``.

URLs need the optional ``fsspec`` package (``pip install pfields[cluster]``) and, for a
cloud store, its fsspec backend (``s3fs``, ``gcsfs``, ``adlfs``). Temporaries carry the
prefix ``TMP_PREFIX`` and are never under a final name;
[`Store.remove_stale`][pfields.runner.storage.Store.remove_stale] deletes those an
interrupted run left.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .._checks import check_path
from .._files import TMP_PREFIX, create_empty, replacing
from ..errors import InvalidInputError, PFieldsError

__all__ = ["TMP_PREFIX", "Store", "is_url", "open_store", "read_local"]

#: The lock file of a folder in use by a run.
LOCK = ".pfields.lock"
#: Protocols whose single PUT is atomic (the object appears whole or not at all).
_ATOMIC_PUT = frozenset({"s3", "s3a", "gs", "gcs", "az", "abfs", "abfss", "adl"})
#: Descriptors of the lock files this process holds.
_HELD: set[int] = set()


def _close_held_in_child() -> None:
    """In a forked child: close its copies of the parent's lock descriptors.

    The lock belongs to the parent's run; a child keeping a copy of the descriptor would
    hold it after the parent is gone (killed, say) until the child ends too.
    """
    for fd in _HELD:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):  # POSIX
    os.register_at_fork(after_in_child=_close_held_in_child)


def _location(location: object) -> str:
    """``location`` as text: a non-empty ``str`` or ``os.PathLike`` (a path or a URL)."""
    check_path("location", location)  # a str (or str PathLike), not empty; a URL is no Path
    return location if isinstance(location, str) else str(os.fspath(location))  # type: ignore[call-overload]


def is_url(location: str | os.PathLike[str]) -> bool:
    """Whether ``location`` is a URL with a scheme other than ``file://``."""
    text = _location(location)
    return "://" in text and not text.startswith("file://")


def _local_path(location: str | os.PathLike[str]) -> Path:
    text = os.fspath(location)
    return Path(text[len("file://") :] if text.startswith("file://") else text)


def _filesystem(url: str) -> tuple[Any, str]:
    try:
        import fsspec
    except ImportError as error:
        raise PFieldsError(
            f"{url} is a URL; reading and writing URLs needs fsspec "
            "(pip install 'pfields[cluster]', plus the store's backend such as s3fs)"
        ) from error
    try:
        fs, root = fsspec.core.url_to_fs(url)
    except (ImportError, ValueError) as error:
        raise PFieldsError(f"cannot open {url}: {error}") from error
    return fs, str(root).rstrip("/")


class Store:
    """A folder of files named by ``/``-separated keys: local, or an fsspec URL.

    Parameters
    ----------
    location : str or PathLike
        A local folder (path or ``file://`` URL) or any fsspec URL.

    Notes
    -----
    A store pickles as its location, so it can be sent to worker processes and cluster
    nodes, which reopen it (a ``memory://`` store is per process: use it with threads or
    in-process work only).
    """

    def __init__(self, location: str | os.PathLike[str]):
        self.location = _location(location)
        self.local = not is_url(self.location)
        self._fs: Any = None
        self._root = ""
        if self.local:
            self.path = _local_path(self.location)
        else:
            self._fs, self._root = _filesystem(self.location)
            self.path = Path(self._root)
            self.protocol = str(getattr(self._fs, "protocol", ("",))[0])

    def __reduce__(self) -> tuple[Callable[..., Store], tuple[str]]:
        return Store, (self.location,)

    def __repr__(self) -> str:
        return f"Store({self.location!r})"

    # -- names ----------------------------------------------------------------------------------

    def url(self, key: str) -> str:
        """The full path or URL of ``key`` (for messages and for other readers)."""
        if self.local:
            return str(self.path / key)
        return f"{self.location.rstrip('/')}/{key}"

    def _remote(self, key: str) -> str:
        return f"{self._root}/{key}"

    # -- queries --------------------------------------------------------------------------------

    def kind(self) -> str:
        """``"folder"``, ``"file"`` or ``"missing"``: what the root is."""
        if self.local:
            if self.path.is_dir():
                return "folder"
            return "file" if self.path.exists() else "missing"
        if self._fs.isdir(self._root):
            return "folder"
        return "file" if self._fs.exists(self._root) else "missing"

    def exists(self, key: str) -> bool:
        """Whether the file ``key`` exists."""
        if self.local:
            return (self.path / key).is_file()
        return bool(self._fs.isfile(self._remote(key)))

    def files(self, prefix: str = "") -> Iterator[str]:
        """Every file key under the folder ``prefix`` (all subfolders), in no set order."""
        if self.local:
            base = self.path / prefix if prefix else self.path
            if not base.is_dir():
                return
            for folder, _, names in os.walk(base):
                rel = Path(folder).relative_to(self.path).as_posix()
                for name in names:
                    yield name if rel == "." else f"{rel}/{name}"
            return
        top = self._remote(prefix) if prefix else self._root
        if not self._fs.isdir(top):
            return
        for full in self._fs.find(top, withdirs=False, detail=False):
            yield str(full)[len(self._root) + 1 :].lstrip("/")

    # -- reading --------------------------------------------------------------------------------

    def read_bytes(self, key: str) -> bytes:
        """The content of ``key``."""
        if self.local:
            return (self.path / key).read_bytes()
        data: bytes = self._fs.cat_file(self._remote(key))
        return data

    def read_text(self, key: str) -> str:
        """The content of ``key`` decoded as UTF-8."""
        return self.read_bytes(key).decode("utf-8")

    @contextlib.contextmanager
    def local_file(self, key: str) -> Iterator[Path]:
        """A local path holding ``key``: the file itself, or a temporary copy of a URL's."""
        if self.local:
            yield self.path / key
            return
        with read_local(self.url(key)) as path:
            yield path

    # -- writing --------------------------------------------------------------------------------

    def makedirs(self, prefix: str = "") -> None:
        """Create the folder ``prefix`` (and the root) if needed."""
        if self.local:
            (self.path / prefix).mkdir(parents=True, exist_ok=True)
        else:
            self._fs.makedirs(self._remote(prefix) if prefix else self._root, exist_ok=True)

    @contextlib.contextmanager
    def writing(self, key: str) -> Iterator[Path]:
        """A local path to write ``key`` to; it appears under ``key`` only when complete.

        The file at the yielded path already exists (empty, with the umask's mode); the
        writer overwrites it. If the block raises, nothing is written under ``key``.
        """
        suffix = Path(key).suffix
        if self.local:
            final = self.path / key
            final.parent.mkdir(parents=True, exist_ok=True)
            with replacing(final) as tmp:
                yield tmp
            return
        with tempfile.TemporaryDirectory(prefix=TMP_PREFIX) as folder:
            tmp = Path(folder) / f"file{suffix}"
            create_empty(tmp)
            yield tmp
            self.write_bytes(key, tmp.read_bytes())

    def write_bytes(self, key: str, data: bytes) -> None:
        """Write ``data`` to ``key`` atomically (see the module docstring for how)."""
        if self.local:
            with self.writing(key) as tmp:
                tmp.write_bytes(data)
            return
        final = self._remote(key)
        if self.protocol in _ATOMIC_PUT:
            self._fs.pipe_file(final, data)
            return
        parent, _, name = final.rpartition("/")
        temp_key = f"{parent}/{TMP_PREFIX}{secrets.token_hex(8)}-{name}"
        self._fs.pipe_file(temp_key, data)
        try:
            self._fs.mv(temp_key, final)
        finally:
            if self._fs.exists(temp_key):
                self._fs.rm_file(temp_key)

    def write_text(self, key: str, text: str) -> None:
        """Write ``text`` (UTF-8) to ``key`` atomically."""
        self.write_bytes(key, text.encode("utf-8"))

    def remove(self, key: str) -> None:
        """Delete the file ``key`` if it exists."""
        if self.local:
            with contextlib.suppress(FileNotFoundError):
                (self.path / key).unlink()
        elif self._fs.exists(self._remote(key)):
            self._fs.rm_file(self._remote(key))

    def remove_stale(self) -> int:
        """Delete the temporaries an interrupted run left; returns how many.

        Call it only while holding the store's [`lock`][pfields.runner.storage.Store.lock]:
        the temporaries of a run in progress look the same.
        """
        stale = [k for k in self.files() if k.rpartition("/")[2].startswith(TMP_PREFIX)]
        for key in stale:
            self.remove(key)
        return len(stale)

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder for one run; a second run into it is refused while this one lives.

        Local folders only (``fcntl.flock`` on ``.pfields.lock``, released by the kernel
        when the process ends, however it ends); URLs and systems without ``fcntl`` are not
        locked. The lock file is opened without following a symlink and must be a regular
        file with one link holding nothing but a pid (what a killed run leaves): anything
        else under that name is refused, never truncated or replaced. It is removed when
        the run ends.

        Raises
        ------
        PFieldsError
            When another process holds the folder (its pid is in the message), or
            ``.pfields.lock`` is not a pfields lock file.
        """
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            yield
            return
        if not self.local:
            yield
            return
        path = self.path / LOCK
        while True:  # until the file locked is the one under the name (see _still_named)
            fd = _open_lock(path)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise PFieldsError(
                    f"{self.path} is in use by another pfields run (pid {holder}; lock file "
                    f"{path}); wait for it to finish or stop it, or use another folder"
                ) from None
            except BaseException:
                os.close(fd)
                raise
            if _still_named(fd, path):
                break
            os.close(fd)  # the run before removed it after we opened it: open the new one
        try:
            _check_lock_content(fd, path)
            os.ftruncate(fd, 0)  # a pid, or empty: pfields' own file
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
            _HELD.add(fd)
            try:
                yield
            finally:
                if _still_named(fd, path):
                    with contextlib.suppress(FileNotFoundError):
                        path.unlink()  # while still locked: no run can take the old file
        finally:
            _HELD.discard(fd)
            os.close(fd)  # releases the flock


def _open_lock(path: Path) -> int:
    """Open (or create) the lock file: never through a symlink, only a regular file."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise PFieldsError(
            f"{path} is not a pfields lock file ({_kind(info.st_mode)}); remove it or use "
            "another output folder"
        )
    flags = os.O_RDWR | os.O_CREAT | os.O_NOCTTY | os.O_NONBLOCK
    flags |= getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as error:
        if error.errno == errno.ELOOP:  # a symlink put there since the lstat
            raise PFieldsError(
                f"{path} is not a pfields lock file (a symlink); remove it or use another "
                "output folder"
            ) from None
        raise
    try:
        opened = os.fstat(fd)
        if not stat.S_ISREG(opened.st_mode) or opened.st_nlink > 1:  # 0: removed, retried
            what = _kind(opened.st_mode) if not stat.S_ISREG(opened.st_mode) else "a hard link"
            raise PFieldsError(
                f"{path} is not a pfields lock file ({what}); remove it or use another "
                "output folder"
            )
    except BaseException:
        os.close(fd)
        raise
    return fd


def _check_lock_content(fd: int, path: Path) -> None:
    """Refuse a lock file holding anything but a pid line (a user's file, never truncated)."""
    data = os.pread(fd, 65, 0)
    if len(data) > 64 or not re.fullmatch(rb"(\d{1,20}\n?)?", data):
        raise PFieldsError(
            f"{path} is not a pfields lock file (it holds {len(data)}+ bytes other than a "
            "pid); pfields never overwrites it: remove it or use another output folder"
        )


def _still_named(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd`` (not removed or replaced)."""
    try:
        named = os.lstat(path)
    except FileNotFoundError:
        return False
    opened = os.fstat(fd)
    return (named.st_dev, named.st_ino) == (opened.st_dev, opened.st_ino)


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symlink"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a pipe"
    return "not a regular file"


def open_store(location: str | os.PathLike[str] | Store) -> Store:
    """A [`Store`][pfields.runner.storage.Store] for a folder or URL (a store is returned as is)."""
    if isinstance(location, Store):
        return location
    if not isinstance(location, (str, os.PathLike)):
        raise InvalidInputError(
            f"a location must be a path or URL string; got {type(location).__name__}"
        )
    return Store(location)


@contextlib.contextmanager
def read_local(location: str | os.PathLike[str]) -> Iterator[Path]:
    """A local path holding the file at ``location``: itself, or a temporary copy of a URL."""
    if not is_url(location):
        yield _local_path(location)
        return
    url = os.fspath(location)
    fs, path = _filesystem(url)
    suffix = Path(path).suffix
    with tempfile.TemporaryDirectory(prefix=TMP_PREFIX) as folder:
        tmp = Path(folder) / f"file{suffix}"
        with fs.open(path, "rb") as source, open(tmp, "wb") as target:
            shutil.copyfileobj(source, target)
        yield tmp
