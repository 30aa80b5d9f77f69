"""Reading a dataset back: ``pfields.dataset.open(out)``, a lazy sequence of views."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from functools import cached_property
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera, camera_from_dict
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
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

    Notes
    -----
    ``image`` and ``field`` read their files at every access (nothing is cached, so a
    sequence of records stays small).
    """

    def __init__(self, store: Store, record: dict[str, Any], field_dtype: str):
        if not isinstance(store, Store):
            raise InvalidTypeError(f"store must be a pfields Store; got {type(store).__name__}")
        if not isinstance(record, dict) or not isinstance(record.get("camera"), dict):
            raise InvalidInputError(
                f"record must be a manifest line (a dict with a camera dict); got {record!r:.60}"
            )
        if field_dtype not in FIELD_DTYPES:
            raise InvalidInputError(
                f"field_dtype must be one of {FIELD_DTYPES}; got {field_dtype!r}"
            )
        self._store = store
        self.record = record
        self._field_dtype = field_dtype
        self.camera: Camera = camera_from_dict(record["camera"])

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
        """The view (as stored: uint8/uint16 from PNG, float32 from EXR)."""
        with self._store.local_file(self.record["image"]) as path:
            return read_image(path)

    @property
    def field(self) -> PerspectiveField:
        """The view's field: loaded (``npz``), decoded (``compact``) or computed (``none``)."""
        key = self.record.get("field")
        if key is None:
            return perspective_field(self.camera, dtype=np.dtype(self._field_dtype))
        with self._store.local_file(key) as path:
            if str(key).endswith(".npz"):
                return load_field(path)
            return decode_compact(read_image(path), self._field_dtype)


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
            raise IndexError(f"index {index} out of range for {n} views")
        line = self._data[self._offsets[i] : self._offsets[i + 1]]
        try:
            record = json.loads(line)
        except ValueError as error:
            raise FileFormatError(
                f"{self.store.url(MANIFEST)} line {i + 1} is not JSON ({error})"
            ) from error
        return ViewRecord(self.store, record, str(self.settings.get("field_dtype", "float32")))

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
