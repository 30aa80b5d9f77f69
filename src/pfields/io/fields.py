"""Field files: Perspective Fields as ``.npz`` with JSON metadata, read strictly and boundedly.

A field file is a zip archive (``numpy.savez``) of four ``.npy`` members: ``up (..., 2)``
and ``latitude (...)`` (float32 or float64, one dtype), ``valid (...)`` (bool) and
``metadata``, a 0-d unicode string holding JSON with the conventions id, the units, the
pfields version, the camera when known
([`pfields.cameras.dict_from_camera`][pfields.cameras.dict_from_camera]) and the caller's
entries under ``"user"``. Any shape pfields makes is a field file: images ``(H, W)``,
batches ``(B, H, W)``, point sets ``(N,)`` and single points ``()``.

Reading is strict and bounded; docs/reliability.md lists every check:

- only the four members are read (others are never decompressed), from an archive that
  lists at most ``ARCHIVE_MAX_MEMBERS`` members; each member's ``.npy`` header (dtype,
  shape, order) is read and checked *before* its data is decompressed, and the size the
  archive declares for it must be exactly what the header implies;
- the latitude holds at most ``MAX_PIXELS`` values; up has its shape plus ``(2,)`` and
  valid its shape; big-endian floats are read as the same numbers; no other dtype is
  accepted (nothing is reinterpreted: a bool or integer latitude is refused);
- the metadata is at most ``METADATA_MAX_CHARS`` characters of JSON nested at most
  ``METADATA_MAX_DEPTH`` deep; its ``units`` are honoured (latitude in ``"radians"`` or
  ``"degrees"``, converted to radians; up as pfields writes it) and a stored camera must
  have the field's ``(H, W)``;
- the arrays are validated once, in a few vectorised passes
  (``PerspectiveField(..., copy=False)``): finite where valid, unit up vectors (not
  renormalised when they are unit to rounding), ``|latitude| ≤ π/2``.

Memory is the field's own arrays plus one 256 KiB buffer; time is proportional to the
field's size, whatever else the archive holds.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import check_bool, check_path
from .._files import replacing
from .._version import __version__
from ..cameras import Camera, camera_from_dict, check_camera, dict_from_camera
from ..conventions import CONVENTIONS_ID
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField, check_field
from ..limits import METADATA_MAX_CHARS
from ._archive import Archive, check_depth
from ._archive import Buffers as Buffers  # for read_field's callers (pfields.evaluation)

__all__ = ["load_camera", "load_field", "load_metadata", "save_field"]

_UP_UNITS = "unit vector, pixel axes (x right, y down)"
_UNITS = {"up": _UP_UNITS, "latitude": "radians"}
#: Latitude units a file may declare, and the factor to radians.
_LATITUDE_UNITS = {"radians": 1.0, "degrees": math.pi / 180.0}

PathLike = str | os.PathLike[str]


# -- writing -------------------------------------------------------------------------------


def save_field(
    path: PathLike,
    field: PerspectiveField,
    *,
    camera: Camera | None = None,
    metadata: Mapping[str, Any] | None = None,
    compress: bool = False,
) -> Path:
    """Write a field (and optionally its camera) to an ``.npz`` file.

    Parameters
    ----------
    path : str or PathLike
        Destination; ``.npz`` is appended when missing (``.NPZ`` is kept).
    field : PerspectiveField
        Any shape: an image ``(H, W)``, a batch ``(..., H, W)``, points ``(N,)`` or one
        point ``()``. A field of another array library (torch) is saved from its host
        copy ([`to_numpy`][pfields.fields.PerspectiveField.to_numpy]).
    camera : Camera, optional
        The camera the field belongs to, stored in the metadata. For a field of two or
        more dimensions its size must be the field's ``(H, W)``. A batch of ``B``
        cameras belongs to a field of ``B`` items, ``(B, H, W)`` (or points ``(B, N)``);
        its parameters are stored as lists, from their host copies, and
        [`load_camera`][pfields.io.fields.load_camera] gives the batch back (NumPy
        float64, each item exactly). The metadata's ``METADATA_MAX_CHARS`` (2²⁰
        characters) holds a batch of some 10,000 pinholes; a bigger one is refused.
    metadata : mapping, optional
        Extra JSON-serialisable entries, stored under ``"user"``.
    compress : bool, optional
        Use ``numpy.savez_compressed`` (smaller, slower).

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    InvalidInputError
        For a camera of another size than the field, or metadata that is not JSON, is
        larger than ``METADATA_MAX_CHARS`` or nested deeper than ``METADATA_MAX_DEPTH``
        (files pfields could not read back are never written).
    InvalidTypeError
        For a field, camera, metadata or path of the wrong type.
    OSError
        When the file cannot be written (a missing folder, no permission).
    """
    out = check_path("path", path)
    field = check_field(field).to_numpy()
    if camera is not None:
        check_camera(camera)
        _check_camera_size(camera, field.shape, InvalidInputError, "camera")
    if metadata is not None and not isinstance(metadata, Mapping):
        raise InvalidTypeError(f"metadata must be a dict; got {type(metadata).__name__}")
    compress = check_bool("compress", compress)
    if out.name in ("", ".", ".."):
        raise InvalidInputError(f"path must name a file (such as field.npz); got {str(path)!r}")
    meta: dict[str, Any] = {
        "conventions": CONVENTIONS_ID,
        "units": _UNITS,
        "pfields_version": __version__,
        "camera": None if camera is None else dict_from_camera(camera),
    }
    if metadata is not None:
        meta["user"] = dict(metadata)
    try:
        check_depth(meta, InvalidInputError, "metadata")
        text = json.dumps(meta)
    except (TypeError, ValueError, RecursionError) as error:
        raise InvalidInputError(f"metadata must be JSON-serialisable: {error}") from error
    if len(text) > METADATA_MAX_CHARS:
        raise InvalidInputError(
            f"metadata must be at most {METADATA_MAX_CHARS} characters as JSON "
            f"(pfields.limits.METADATA_MAX_CHARS); got {len(text)}"
        )
    if out.suffix.lower() != ".npz":
        out = out.with_name(out.name + ".npz")
    save = np.savez_compressed if compress else np.savez
    # A failed write leaves the previous file. numpy is given a file, not a name: it would
    # append ".npz" to a name ending otherwise (".NPZ").
    with replacing(out) as tmp, open(tmp, "wb") as handle:
        save(
            handle, up=field.up, latitude=field.latitude, valid=field.valid, metadata=np.array(text)
        )
    return out


# -- reading -------------------------------------------------------------------------------


def load_field(path: PathLike) -> PerspectiveField:
    """Read a field written by [`save_field`][pfields.io.fields.save_field].

    A file that satisfies every invariant (every file ``save_field`` writes) is checked
    with a few vectorised passes and used as it is; any other goes through the
    [`PerspectiveField`][pfields.PerspectiveField] constructor, which renormalises up
    vectors, or refuses — the result is the same either way, only faster.

    Returns
    -------
    PerspectiveField
        Of the stored shape and dtype (float32 or float64); latitude in radians.

    Raises
    ------
    FileFormatError
        For anything but a field file: not a zip archive, missing, duplicated or
        ill-declared members, wrong dtypes or shapes, truncated or corrupt data (CRC),
        metadata that is not JSON or too large or too deep, another conventions id,
        unknown units, a stored camera of another size, values that break the field's
        invariants. The message starts with the path.
    OSError
        When the file cannot be opened (missing, a folder, no permission).
    """
    return read_field(path)


def read_field(path: PathLike, buffers: Buffers | None = None) -> PerspectiveField:
    """[`load_field`][pfields.io.fields.load_field], into reused arrays when given ``buffers``.

    For pfields' own loops (not public: ``pfields.evaluation``). With a ``Buffers``
    (``io._archive``) the arrays are filled again at each
    read of the same shape and dtype: the field returned is valid only until the next read
    into the same ``buffers`` (for a loop that drops each field before the next, such as
    ``pfields evaluate``'s). Everything else is ``load_field``'s.
    """
    p = check_path("path", path)
    with Archive(p) as archive:
        meta = archive.metadata()
        field = archive.field(_latitude_factor(p, meta), buffers)
        _stored_camera(p, meta, field.shape)
    return field


def field_shape(path: PathLike) -> tuple[int, ...]:
    """The shape of a field file's field, from the latitude's ``.npy`` header alone.

    For pfields' own planning (not public: ``pfields.evaluation``); raises as
    [`load_field`][pfields.io.fields.load_field] for a file that is not an archive of
    the field's members.
    """
    with Archive(check_path("path", path)) as archive:
        return archive.header("latitude")[1]


def load_metadata(path: PathLike) -> dict[str, Any]:
    """The JSON metadata of a field file, as a dict (no array is decompressed).

    Raises
    ------
    FileFormatError
        As [`load_field`][pfields.io.fields.load_field], for the archive and the metadata.
    """
    p = check_path("path", path)
    with Archive(p) as archive:
        meta = archive.metadata()
    _latitude_factor(p, meta)
    return meta


def load_camera(path: PathLike) -> Camera | None:
    """The camera stored in a field file, or ``None`` when none was saved.

    Only the metadata and the latitude's header are read (to check the camera's size).

    Raises
    ------
    FileFormatError
        As [`load_metadata`][pfields.io.fields.load_metadata], and for a stored camera that
        is not a valid camera or not of the field's size.
    """
    p = check_path("path", path)
    with Archive(p) as archive:
        meta = archive.metadata()
        _latitude_factor(p, meta)
        shape = archive.header("latitude")[1]
    return _stored_camera(p, meta, shape)


# -- the checks ----------------------------------------------------------------------------


def _check_camera_size(
    camera: Camera, shape: tuple[int, ...], error: type[PFieldsError], what: str
) -> None:
    if camera.batch_shape:  # a batch: its items are the field's first axis
        if shape[:1] != camera.batch_shape:
            raise error(
                f"{what} is a batch of {camera.batch_shape[0]} cameras but the field has "
                f"shape {shape}; a batch belongs to a field of shape (B, H, W) (or (B, N) "
                "points) with one item per camera"
            )
        shape = shape[1:]
    if len(shape) >= 2 and (camera.height, camera.width) != shape[-2:]:
        raise error(
            f"{what} is {camera.width}×{camera.height} but the field is "
            f"{shape[-1]}×{shape[-2]} (W×H); a camera belongs to a field of its own size "
            "(save a set of points as shape (N,))"
        )


def _latitude_factor(path: Path, meta: dict[str, Any]) -> float:
    """The factor from the file's latitude unit to radians (its ``units``, checked)."""
    units = meta.get("units", _UNITS)
    if not isinstance(units, dict) or not set(units) <= {"up", "latitude"}:
        raise FileFormatError(
            f"{path}: units must be a dict with 'up' and 'latitude'; got {units!r}"
        )
    if units.get("up", _UP_UNITS) != _UP_UNITS:
        raise FileFormatError(f"{path}: up must be a {_UP_UNITS!r}; the file says {units['up']!r}")
    latitude = units.get("latitude", "radians")
    if not isinstance(latitude, str) or latitude not in _LATITUDE_UNITS:
        raise FileFormatError(
            f"{path}: latitude units must be one of {sorted(_LATITUDE_UNITS)}; "
            f"the file says {latitude!r}"
        )
    return _LATITUDE_UNITS[latitude]


def _stored_camera(path: Path, meta: dict[str, Any], shape: tuple[int, ...]) -> Camera | None:
    description = meta.get("camera")
    if description is None:
        return None
    try:
        camera = camera_from_dict(description)
    except PFieldsError as error:
        raise FileFormatError(f"{path}: the stored camera is not valid: {error}") from error
    _check_camera_size(camera, shape, FileFormatError, f"{path}: the stored camera")
    return camera
