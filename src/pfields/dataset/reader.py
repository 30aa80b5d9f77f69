"""Reading a dataset back: ``pfields.dataset.open(out)``, a lazy sequence of views."""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterator, Sequence
from functools import cached_property
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera, camera_from_dict
from ..errors import (
    FileFormatError,
    InvalidIndexError,
    InvalidInputError,
    InvalidTypeError,
    PFieldsError,
)
from ..fields import PerspectiveField, perspective_field
from ..io import load_field, read_image
from ..runner import Store, open_store
from .config import FIELD_DTYPES, SETTINGS
from .job import MANIFEST
from .media import decode_compact

__all__ = ["DatasetViews", "ViewRecord", "open_dataset"]


class ViewRecord:
    """One view of a dataset: its manifest entry, and its image and field on demand.

    Attributes
    ----------
    record : dict
        The manifest line (``name``, ``panorama``, ``view``, ``yaw``, ``*_deg``, …).
    camera : Camera
        The view's camera (from the manifest).

    Parameters
    ----------
    store : Store
        The dataset's folder.
    record : dict
        A manifest line.
    field_dtype : {"float32", "float64"}
        The float type of decoded or computed fields.
    line : int, optional
        The record's line in the manifest: errors then are ``FileFormatError`` naming it.

    Raises
    ------
    FileFormatError
        For a file name that is not inside the dataset's folder (absolute, ``..``, a URL,
        a symlink leaving it), and, with ``line``, for any other bad entry.
    InvalidInputError
        Without ``line``: a record that is not a manifest line (a bad camera, name, yaw
        or size).

    Notes
    -----
    ``image`` and ``field`` read their files at every access (nothing is cached, so a
    sequence of records stays small), and check their size against the camera's.
    """

    def __init__(
        self, store: Store, record: dict[str, Any], field_dtype: str, *, line: int | None = None
    ):
        if not isinstance(store, Store):
            raise InvalidTypeError(f"store must be a pfields Store; got {type(store).__name__}")
        if field_dtype not in FIELD_DTYPES:
            raise InvalidInputError(
                f"field_dtype must be one of {FIELD_DTYPES}; got {field_dtype!r}"
            )
        error: type[PFieldsError]
        if line is None:
            where, error = "record", InvalidInputError
        else:
            where, error = f"{store.url(MANIFEST)} line {line}", FileFormatError
        if not isinstance(record, dict) or not isinstance(record.get("camera"), dict):
            shown = f"keys {sorted(map(str, record))[:8]}" if isinstance(record, dict) else None
            raise error(
                f"{where} must be a manifest line (a dict with a camera dict); got "
                f"{shown or type(record).__name__}"
            )
        self._store = store
        self.record = record
        self._field_dtype = field_dtype
        self._where = where
        try:
            self.camera: Camera = camera_from_dict(record["camera"])
        except PFieldsError as problem:
            raise error(f"{where}, key 'camera': not a valid camera ({problem})") from problem
        _check_entries(store, record, self.camera, where, error)

    def __repr__(self) -> str:
        return f"ViewRecord({self.name!r})"

    @property
    def name(self) -> str:
        """The view's name, ``<panorama>_<index:04d>``."""
        return str(self.record["name"])

    @property
    def yaw(self) -> float:
        """Longitude of the optical axis in the panorama, radians."""
        return float(self.record["yaw"])

    @property
    def image(self) -> NDArray[Any]:
        """The view (as stored: uint8/uint16 from PNG, float32 from EXR).

        Raises
        ------
        FileFormatError
            When the image is not of the camera's size (the manifest line is named).
        """
        key = self.record.get("image")
        if key is None:
            raise InvalidInputError(f"{self._where} names no image")
        with self._store.local_file(key) as path:
            image = read_image(path)
        self._check_size("image", key, image.shape[:2])
        return image

    @property
    def field(self) -> PerspectiveField:
        """The view's field: loaded (``npz``), decoded (``compact``) or computed (``none``).

        Raises
        ------
        FileFormatError
            When the field is not of the camera's size (the manifest line is named).
        """
        key = self.record.get("field")
        if key is None:
            return perspective_field(self.camera, dtype=np.dtype(self._field_dtype))
        with self._store.local_file(key) as path:
            if str(key).endswith(".npz"):
                field = load_field(path)
            else:
                field = decode_compact(read_image(path), self._field_dtype)
        self._check_size("field", key, field.shape)
        return field

    def _check_size(self, kind: str, key: str, shape: tuple[int, ...]) -> None:
        expected = (self.camera.height, self.camera.width)
        if tuple(shape) != expected:
            raise FileFormatError(
                f"{self._where}, key {kind!r}: {self._store.url(key)} is "
                f"{_size(shape)} but the view's camera is {self.camera.width}×"
                f"{self.camera.height}; the dataset's files do not belong together"
            )


def _size(shape: tuple[int, ...]) -> str:
    return f"{shape[1]}×{shape[0]}" if len(shape) == 2 else f"of shape {shape}"


#: The keys of a manifest line that name files, and whether each may be ``null``.
_FILE_KEYS = {"image": False, "field": True}


def _check_entries(
    store: Store, record: dict[str, Any], camera: Camera, where: str, error: type[PFieldsError]
) -> None:
    """The manifest line's names, numbers and files: confined to the root, sizes agreeing."""
    if not isinstance(record.get("name"), str):
        raise error(f"{where}, key 'name': must be a string; got {_kind(record.get('name'))}")
    yaw = record.get("yaw", 0.0 if error is InvalidInputError else None)  # a manifest has it
    if isinstance(yaw, bool) or not isinstance(yaw, int | float) or not math.isfinite(yaw):
        raise error(f"{where}, key 'yaw': must be a finite number; got {_kind(yaw)}")
    for key in ("width", "height"):
        value = record.get(key, getattr(camera, key))
        if value != getattr(camera, key) or isinstance(value, bool):
            raise error(
                f"{where}, key {key!r}: {value!r} is not the camera's {key} {getattr(camera, key)}"
            )
    for key, optional in _FILE_KEYS.items():
        value = record.get(key)
        if value is None and (optional or (key not in record and error is InvalidInputError)):
            continue  # no field stored; a record made by hand without its image
        problem = _unconfined(store, value)
        if problem:
            raise FileFormatError(f"{where}, key {key!r}: {problem}")


def _kind(value: object) -> str:
    return repr(value) if isinstance(value, int | float | None) else type(value).__name__


def _unconfined(store: Store, key: object) -> str | None:
    """Why ``key`` is not a file name inside the dataset's root, or ``None`` when it is.

    A name is a relative ``/``-separated path of plain parts (no ``..``, ``.``, empty
    parts, backslashes, NUL or drive letters), not a URL; in a local folder it must not
    leave the root through a symlink either.
    """
    if not isinstance(key, str):
        return f"must be a file name inside the dataset; got {_kind(key)}"
    shown = repr(key) if len(key) <= 200 else repr(key[:200]) + "…"
    if "://" in key or _SCHEME.match(key):
        return f"{shown} is a URL; a dataset names its files relative to its folder"
    if key.startswith("/"):
        return f"{shown} is an absolute path; a dataset names its files relative to its folder"
    parts = key.split("/")
    if "\\" in key or "\0" in key or any(p in ("", ".", "..") for p in parts):
        return (
            f"{shown} is not a plain relative path (no '..', '.', empty parts, backslashes "
            "or NUL); a dataset's files stay inside its folder"
        )
    if store.local:
        root = os.path.realpath(store.path)
        real = os.path.realpath(store.path / key)
        if os.path.commonpath([root, real]) != root:
            return f"{shown} leaves the dataset's folder (through a symlink, to {real})"
    return None


#: ``c:``, ``s3:`` and other drive letters or schemes at the start of a name.
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


class DatasetViews(Sequence[ViewRecord]):
    """The views of a dataset in manifest order (by panorama, then view index).

    Made by [`open_dataset`][pfields.dataset.reader.open_dataset] (``pfields.dataset.open``).
    Indexing gives a [`ViewRecord`][pfields.dataset.reader.ViewRecord]; the manifest is
    held as bytes with one offset per line, a line is parsed when its view is asked for.
    It pickles (to DataLoader workers) with the manifest's bytes.
    """

    def __init__(self, location: str | os.PathLike[str] | Store):
        self.store = open_store(location)
        if not self.store.exists(MANIFEST):
            raise PFieldsError(
                f"{self.store.location} has no {MANIFEST}: not a finished pfields dataset"
            )
        try:
            self.settings: dict[str, Any] = json.loads(self.store.read_text(SETTINGS))
        except (OSError, ValueError) as error:
            raise FileFormatError(f"{self.store.url(SETTINGS)}: unreadable ({error})") from error
        if not isinstance(self.settings, dict):
            raise FileFormatError(f"{self.store.url(SETTINGS)}: not a settings object")
        dtype = self.settings.get("field_dtype", "float32")
        if dtype not in FIELD_DTYPES:
            raise FileFormatError(
                f"{self.store.url(SETTINGS)}: field_dtype must be one of {FIELD_DTYPES}; "
                f"got {_kind(dtype)}"
            )
        self._field_dtype = str(dtype)
        self._data = self.store.read_bytes(MANIFEST)

    @cached_property
    def _offsets(self) -> NDArray[np.int64]:
        ends = np.flatnonzero(np.frombuffer(self._data, dtype=np.uint8) == ord("\n")) + 1
        if self._data and not self._data.endswith(b"\n"):  # a last line without its newline
            ends = np.append(ends, len(self._data))
        return np.concatenate([[0], ends]).astype(np.int64)

    def __len__(self) -> int:
        return len(self._offsets) - 1

    @overload
    def __getitem__(self, index: int) -> ViewRecord: ...

    @overload
    def __getitem__(self, index: slice) -> list[ViewRecord]: ...

    def __getitem__(self, index: int | slice) -> ViewRecord | list[ViewRecord]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise InvalidInputError(f"index must be an int; got {type(index).__name__}")
        n = len(self)
        i = int(index) + n if index < 0 else int(index)
        if not 0 <= i < n:
            raise InvalidIndexError(
                f"index must lie in [{-n}, {n - 1}] for a dataset of {n} views; got {index}"
            )
        line = self._data[self._offsets[i] : self._offsets[i + 1]]
        try:
            record = json.loads(line)
        except (ValueError, RecursionError) as error:
            what = "nested too deeply" if isinstance(error, RecursionError) else str(error)
            raise FileFormatError(
                f"{self.store.url(MANIFEST)} line {i + 1} is not JSON ({what})"
            ) from None
        return ViewRecord(self.store, record, self._field_dtype, line=i + 1)

    def __iter__(self) -> Iterator[ViewRecord]:
        for i in range(len(self)):
            yield self[i]


def open_dataset(location: str | os.PathLike[str]) -> DatasetViews:
    """Open a dataset made by ``pfields dataset`` / [`generate`][pfields.dataset.generate].

    Parameters
    ----------
    location : path or URL
        The output folder of the run.

    Returns
    -------
    DatasetViews
        A lazy sequence of [`ViewRecord`][pfields.dataset.reader.ViewRecord]: ``.image``,
        ``.field``, ``.camera``, ``.record``.

    Notes
    -----
    ``views = pfields.dataset.open("out")``, then ``views[0].camera``,
    ``views[0].image`` and ``views[0].field``; ``pfields.torch.DatasetViews(views)`` serves
    them to a DataLoader.
    """
    return DatasetViews(location)
