"""Finding the panoramas of a run: a folder (or URL), optionally recursive, or a list of files."""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Iterable
from pathlib import PurePosixPath

from .._checks import as_list, check_path
from ..errors import InvalidInputError, PFieldsError
from ..runner import Store, is_url, read_local

__all__ = ["SUFFIXES", "Panorama", "discover", "fingerprint"]

#: Panorama file suffixes (case-insensitive); ``.exr`` needs the ``openexr`` package.
SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp", ".hdr", ".exr")

Source = str | os.PathLike[str] | Iterable[str | os.PathLike[str]]


@dataclasses.dataclass(frozen=True)
class Panorama:
    """One input panorama.

    Attributes
    ----------
    file : str
        Its path relative to the source folder, ``/``-separated (the file name for a list
        of files): the ``panorama`` of its views in the manifest.
    name : str
        ``file`` without its suffix; the views are ``<name>_<index:04d>`` and their cameras
        depend on it.
    url : str
        Where to read it (a local path or a URL).
    """

    file: str
    name: str
    url: str


def _is_hidden(key: str) -> bool:
    return any(part.startswith(".") for part in key.split("/"))


def discover(
    panoramas: Source, *, recursive: bool = False
) -> tuple[list[Panorama], list[str], dict[str, str]]:
    """The panoramas of a folder, URL or list of files, sorted by name.

    Parameters
    ----------
    panoramas : path, URL or iterable of them
        A folder (its files with a suffix in ``SUFFIXES``),
        or the panorama files themselves.
    recursive : bool, optional
        Also look in subfolders (a folder only); names keep the relative path
        (``area_1/pano_03``), and so do the views (``images/area_1/pano_03_0000.png``).

    Returns
    -------
    panoramas : list of Panorama
        Sorted by name.
    ignored : list of str
        Files that are not panoramas (other suffixes; hidden files are not listed).
    duplicates : dict
        Files skipped because another one has the same name (``a.png`` beside ``a.jpg``),
        with the reason.

    Raises
    ------
    PFieldsError
        When a folder does not exist or is a file.
    """
    found: list[tuple[str, str]] = []  # (relative file, url)
    if isinstance(panoramas, (str, os.PathLike)):
        check_path("panoramas", panoramas)  # a URL is no Path: only the check
        store = Store(panoramas)
        kind = store.kind()
        if kind != "folder":
            raise PFieldsError(f"panoramas {store.location} is not a folder ({kind})")
        for key in store.files():
            if (recursive or "/" not in key) and not _is_hidden(key):
                found.append((key, store.url(key)))
    else:
        for item in as_list("panoramas", panoramas):
            if not isinstance(item, (str, os.PathLike)):
                raise InvalidInputError(
                    f"panoramas must be a folder or paths of files; got a {type(item).__name__}"
                )
            text = os.fspath(item)
            name = text.rstrip("/").rpartition("/")[2] if is_url(text) else os.path.basename(text)
            found.append((name, text))
    chosen: dict[str, Panorama] = {}
    ignored: list[str] = []
    duplicates: dict[str, str] = {}
    for file, url in sorted(found):
        suffix = PurePosixPath(file).suffix
        if suffix.lower() not in SUFFIXES:
            ignored.append(file)
            continue
        name = file[: len(file) - len(suffix)]
        if name in chosen:
            duplicates[file] = f"same name as {chosen[name].file}"
            continue
        chosen[name] = Panorama(file, name, url)
    return sorted(chosen.values(), key=lambda p: p.name), ignored, duplicates


def fingerprint(url: str) -> dict[str, int | str]:
    """What a panorama's views were made from: ``{"size": bytes, "sha256": hex digest}``.

    Reads the whole file once (a URL through a local copy), 1 MiB at a time.

    Raises
    ------
    OSError, PFieldsError
        When the file cannot be read.
    """
    digest = hashlib.sha256()
    size = 0
    with read_local(url) as path, open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
            size += len(chunk)
    return {"size": size, "sha256": digest.hexdigest()}
