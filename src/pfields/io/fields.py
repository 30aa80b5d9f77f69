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
import stat
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import NDArray

from .._checks import check_bool, check_path
from .._files import replacing
from .._version import __version__
from ..cameras import Camera, camera_from_dict, check_camera, dict_from_camera
from ..conventions import CONVENTIONS_ID
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField, check_field
from ..limits import ARCHIVE_MAX_MEMBERS, MAX_PIXELS, METADATA_MAX_CHARS, METADATA_MAX_DEPTH

__all__ = ["load_camera", "load_field", "load_metadata", "save_field"]

_KEYS = ("up", "latitude", "valid", "metadata")
_UP_UNITS = "unit vector, pixel axes (x right, y down)"
_UNITS = {"up": _UP_UNITS, "latitude": "radians"}
#: Latitude units a file may declare, and the factor to radians.
_LATITUDE_UNITS = {"radians": 1.0, "degrees": math.pi / 180.0}
#: Largest ``.npy`` header read (numpy writes ~128 bytes; its own reader allows 10,000).
_HEADER_LIMIT = 10_000
#: Largest central directory read (bytes): far above what ``ARCHIVE_MAX_MEMBERS`` need.
_DIRECTORY_LIMIT = 1 << 20
#: Bytes decompressed per read.
_CHUNK = 1 << 18  # 256 KiB: the copy and the CRC stay in cache (faster than 4 MiB)
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))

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
        _check_depth(meta, InvalidInputError, "metadata")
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


def _conforming_field(arrays: dict[str, NDArray[Any]]) -> PerspectiveField | None:
    """The field of arrays that already satisfy every invariant, checked in a few passes.

    What [`save_field`][pfields.io.fields.save_field] writes conforms: ``up (..., 2)`` and
    ``latitude (...)`` of one dtype, float32 or float64; ``valid`` bool of the same
    shape; NaN exactly where ``valid`` is False (in the latitude and both up components);
    ``|latitude| ≤ π/2`` (rounded to the dtype) and, where valid, ``|x² + y² − 1| ≤ 16
    eps`` computed as the constructor computes it (so exactly the vectors it leaves
    alone). Then the constructor would change nothing, so the arrays are wrapped as they
    are. Returns ``None`` when any check fails: the caller then runs the constructor,
    which repairs or refuses.
    """
    up, lat, valid = arrays["up"], arrays["latitude"], arrays["valid"]
    dtype = lat.dtype
    if (
        dtype not in (np.float32, np.float64)
        or up.dtype != dtype
        or valid.dtype != np.bool_
        or up.ndim == 0
        or up.shape != (*lat.shape, 2)
        or valid.shape != lat.shape
    ):
        return None
    half_pi = dtype.type(np.pi / 2)  # the constructor's clip bound in this dtype
    if lat.size and valid.all():
        # Every pixel valid (most fields): reductions only. max and min propagate NaN,
        # every comparison with NaN is False, and inf fails the bounds.
        return (
            PerspectiveField.unchecked(up, lat, valid)
            if -half_pi <= lat.min() and lat.max() <= half_pi and _unit(up, skip_nan=False)
            else None
        )
    invalid = ~valid
    if not (
        np.array_equal(np.isnan(lat), invalid)
        and np.array_equal(np.isnan(up[..., 0]), invalid)
        and np.array_equal(np.isnan(up[..., 1]), invalid)
    ):
        return None
    # NaN (at invalid pixels) is skipped by fmin/fmax and fails every comparison.
    if (lat > half_pi).any() or (lat < -half_pi).any() or not _unit(up, skip_nan=True):
        return None
    return PerspectiveField.unchecked(up, lat, valid)


#: Vectors per block of ``_unit`` (its two temporaries stay in cache).
_UNIT_BLOCK = 1 << 14


def _unit(up: NDArray[Any], *, skip_nan: bool) -> bool:
    """Whether ``|x² + y² − 1| ≤ 16 eps`` for every vector, as the constructor tests it.

    ``x·x + y·y`` is rounded as the constructor's ``square`` and ``add``, and ``1 ± 16
    eps`` are exact, so bounds on its smallest and largest values decide exactly as the
    constructor's ``|x² + y² − 1| ≤ 16 eps``. A NaN fails, or with ``skip_nan`` is
    skipped (``fmin``/``fmax``). In blocks: one pass over ``up``, in cache.
    """
    values = up.reshape(-1)  # x0, y0, x1, y1, ...
    n = values.size
    tolerance = 16 * np.finfo(up.dtype).eps
    low, high = up.dtype.type(1 - tolerance), up.dtype.type(1 + tolerance)
    size = max(2, min(n, 2 * _UNIT_BLOCK))
    squares, sums = np.empty(size, up.dtype), np.empty(size // 2, up.dtype)
    smallest, largest = (np.fmin, np.fmax) if skip_nan else (np.minimum, np.maximum)
    for k0 in range(0, n, size):
        k1 = min(n, k0 + size)
        a, b = squares[: k1 - k0], sums[: (k1 - k0) // 2]
        np.multiply(values[k0:k1], values[k0:k1], out=a)  # contiguous: faster than x, y apart
        np.add(a[0::2], a[1::2], out=b)
        lo, hi = smallest.reduce(b), largest.reduce(b)
        if (lo < low or hi > high) if skip_nan else not (low <= lo and hi <= high):
            return False
    return True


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
    p = check_path("path", path)
    with _Archive(p) as archive:
        meta = archive.metadata()
        field = archive.field(_latitude_factor(p, meta))
        _stored_camera(p, meta, field.shape)
    return field


def load_metadata(path: PathLike) -> dict[str, Any]:
    """The JSON metadata of a field file, as a dict (no array is decompressed).

    Raises
    ------
    FileFormatError
        As [`load_field`][pfields.io.fields.load_field], for the archive and the metadata.
    """
    p = check_path("path", path)
    with _Archive(p) as archive:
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
    with _Archive(p) as archive:
        meta = archive.metadata()
        _latitude_factor(p, meta)
        shape = archive.header("latitude")[1]
    return _stored_camera(p, meta, shape)


# -- the checks ----------------------------------------------------------------------------


def _check_depth(value: Any, error: type[PFieldsError], what: str) -> None:
    """Refuse JSON values nested deeper than ``METADATA_MAX_DEPTH`` (iteratively)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, Mapping | list | tuple):
            if depth > METADATA_MAX_DEPTH:
                raise error(
                    f"{what} is nested more than {METADATA_MAX_DEPTH} levels deep "
                    "(pfields.limits.METADATA_MAX_DEPTH)"
                )
            children = item.values() if isinstance(item, Mapping) else item
            stack.extend((child, depth + 1) for child in children)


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


# -- the archive ---------------------------------------------------------------------------


def _directory_entries(handle: IO[bytes], size: int) -> int:
    """The number of members the archive's end record declares (before zipfile reads it)."""
    tail_length = min(size, 22 + 65535)
    handle.seek(size - tail_length)
    tail = handle.read(tail_length)
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < 22:
        raise ValueError("no end of central directory record")
    entries = int.from_bytes(tail[at + 10 : at + 12], "little")
    directory = int.from_bytes(tail[at + 12 : at + 16], "little")
    locator = at - 20
    if (entries == 0xFFFF or directory == 0xFFFFFFFF) and tail[locator : locator + 4] == (
        b"PK\x06\x07"
    ):
        handle.seek(int.from_bytes(tail[locator + 8 : locator + 16], "little"))
        record = handle.read(56)
        if record[:4] != b"PK\x06\x06":
            raise ValueError("bad zip64 end of central directory record")
        entries = int.from_bytes(record[32:40], "little")
        directory = int.from_bytes(record[40:48], "little")
    if directory > _DIRECTORY_LIMIT:
        return ARCHIVE_MAX_MEMBERS + 1
    return entries


class _Archive:
    """A field file opened for bounded reading of its expected members."""

    def __init__(self, path: Path) -> None:
        self.path = path
        if not stat.S_ISREG(path.stat().st_mode):  # OSError (missing, ...) propagates
            kind = "a folder" if path.is_dir() else "not a regular file"
            raise FileFormatError(f"{path}: not a field file ({kind})")
        self.handle = path.open("rb")
        try:
            size = self.handle.seek(0, 2)
            try:
                entries = _directory_entries(self.handle, size)
                if entries > ARCHIVE_MAX_MEMBERS:
                    raise FileFormatError(
                        f"{path}: not a field file: the archive lists {entries} members "
                        f"(at most {ARCHIVE_MAX_MEMBERS}, pfields.limits.ARCHIVE_MAX_MEMBERS)"
                    )
                self.handle.seek(0)
                self.zip = zipfile.ZipFile(self.handle)
            except FileFormatError:
                raise
            except Exception as error:  # BadZipFile, ValueError, struct.error, ...
                raise FileFormatError(
                    f"{path}: not a readable .npz field file (not a zip archive: {error})"
                ) from error
            names = [i.filename for i in self.zip.infolist()]
            missing = [k for k in _KEYS if f"{k}.npy" not in names]
            if missing:
                raise FileFormatError(
                    f"{path}: missing keys {missing}; a field file has {list(_KEYS)}, "
                    f"found {sorted(n.removesuffix('.npy') for n in names)}"
                )
            repeated = sorted({k for k in _KEYS if names.count(f"{k}.npy") > 1})
            if repeated:
                raise FileFormatError(f"{path}: members {repeated} appear more than once")
        except BaseException:
            self.handle.close()
            raise

    def __enter__(self) -> _Archive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.handle.close()

    def _fail(self, key: str, what: str) -> FileFormatError:
        return FileFormatError(f"{self.path}: {key}: {what}")

    def header(self, key: str) -> tuple[np.dtype[Any], tuple[int, ...], bool, Any]:
        """The member's dtype, shape and order, and its stream positioned at the data."""
        info = self.zip.getinfo(f"{key}.npy")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise self._fail(key, f"compression method {info.compress_type} is not numpy's")
        if info.flag_bits & 0x1:
            raise self._fail(key, "the member is encrypted")
        try:
            stream = self.zip.open(info)
            version = npy_format.read_magic(stream)
            if version == (1, 0):
                shape, fortran, dtype = npy_format.read_array_header_1_0(
                    stream, max_header_size=_HEADER_LIMIT
                )
            elif version == (2, 0):
                shape, fortran, dtype = npy_format.read_array_header_2_0(
                    stream, max_header_size=_HEADER_LIMIT
                )
            else:
                raise ValueError(f".npy format version {version} is not 1.0 or 2.0")
            start = stream.tell()
        except Exception as error:
            raise self._fail(key, f"not a readable .npy header ({error})") from error
        if dtype.hasobject:
            raise self._fail(key, f"holds Python objects ({dtype}): pfields never loads pickles")
        if not all(isinstance(n, int) and n >= 0 for n in shape):
            raise self._fail(key, f"the header declares the shape {shape}: sizes must be ≥ 0")
        count = math.prod(shape)
        if info.file_size != start + count * dtype.itemsize:
            raise self._fail(
                key,
                f"the archive declares {info.file_size} bytes but the header {shape} "
                f"{dtype} implies {start + count * dtype.itemsize}",
            )
        return dtype, tuple(shape), bool(fortran), stream

    def read(
        self, key: str, dtype: np.dtype[Any], shape: tuple[int, ...], fortran: bool, stream: Any
    ) -> NDArray[Any]:
        """The member's data into a new array (exactly its declared bytes; CRC checked).

        A stored member (``np.savez``'s) is read from the file straight into the array
        (``readinto``, no intermediate bytes) with its CRC-32 computed over each chunk
        while it is in cache; a deflated one through ``zipfile``, which checks the CRC.
        """
        out = np.empty(shape[::-1] if fortran else shape, dtype=dtype)
        view = out.reshape(-1).view(np.uint8).data
        info = self.zip.getinfo(f"{key}.npy")
        try:
            if info.compress_type == zipfile.ZIP_STORED:
                self._read_stored(info, stream.tell(), view)
            else:
                done = 0
                while done < len(view):
                    chunk = stream.read(min(_CHUNK, len(view) - done))
                    if not chunk:
                        raise ValueError(f"the data ends after {done} of {len(view)} bytes")
                    view[done : done + len(chunk)] = chunk
                    done += len(chunk)
                stream.read(1)  # reaches the end: zipfile checks the CRC there
        except Exception as error:  # BadZipFile (CRC), zlib.error, EOFError, ...
            raise self._fail(key, f"truncated or corrupt data ({error})") from error
        if not dtype.isnative:
            out = out.byteswap(inplace=True).view(dtype.newbyteorder("="))
        return out.T if fortran else out

    def _read_stored(self, info: zipfile.ZipInfo, start: int, view: memoryview) -> None:
        """A stored member's data from byte ``start`` into ``view``, its CRC-32 checked.

        ``zipfile`` has checked the member's local header when it opened it (``header``);
        its name and extra field lengths give where the member's bytes begin.
        """
        handle = self.handle
        handle.seek(info.header_offset)
        local = handle.read(30)
        if len(local) < 30 or local[:4] != b"PK\x03\x04":
            raise ValueError("bad local file header")
        begin = info.header_offset + 30 + int.from_bytes(local[26:28], "little")
        handle.seek(begin + int.from_bytes(local[28:30], "little"))
        crc = zlib.crc32(handle.read(start))  # the .npy header, read and checked before
        done = 0
        while done < len(view):
            count = handle.readinto(view[done : done + _CHUNK])
            if not count:
                raise ValueError(f"the data ends after {done} of {len(view)} bytes")
            crc = zlib.crc32(view[done : done + count], crc)
            done += count
        if crc != info.CRC:
            raise ValueError(f"bad CRC-32 for {info.filename!r}")

    def metadata(self) -> dict[str, Any]:
        dtype, shape, fortran, stream = self.header("metadata")
        if dtype.kind != "U" or shape != ():
            raise self._fail("metadata", f"must be a 0-d unicode string; got {shape} {dtype}")
        if dtype.itemsize // 4 > METADATA_MAX_CHARS:
            raise self._fail(
                "metadata",
                f"{dtype.itemsize // 4} characters exceed the limit of {METADATA_MAX_CHARS} "
                "(pfields.limits.METADATA_MAX_CHARS)",
            )
        raw = self.read("metadata", dtype, shape, fortran, stream)
        points = raw.reshape(1).view(np.uint32)  # UTF-32 code points, native order by now
        if points.size and int(points.max()) > 0x10FFFF:
            raise self._fail(
                "metadata", f"holds the invalid code point {int(points.max()):#x} (> U+10FFFF)"
            )
        try:
            text = str(raw[()])
            meta = json.loads(text)
        except (ValueError, UnicodeError, RecursionError) as error:
            raise FileFormatError(f"{self.path}: metadata is not valid JSON ({error})") from error
        _check_depth(meta, FileFormatError, f"{self.path}: metadata")
        if not isinstance(meta, dict) or meta.get("conventions") != CONVENTIONS_ID:
            found = meta.get("conventions") if isinstance(meta, dict) else meta
            raise FileFormatError(
                f"{self.path}: conventions id {found!r} is not pfields' {CONVENTIONS_ID!r}; "
                "convert the file with the tool that wrote it"
            )
        return meta

    def field(self, latitude_factor: float) -> PerspectiveField:
        lat_dtype, shape, lat_order, lat_stream = self.header("latitude")
        if lat_dtype.newbyteorder("=") not in _FLOATS:
            raise self._fail("latitude", f"must be float32 or float64; got {lat_dtype}")
        if math.prod(shape) > MAX_PIXELS:
            raise self._fail(
                "latitude",
                f"{math.prod(shape)} values exceed the limit of {MAX_PIXELS} "
                "(pfields.limits.MAX_PIXELS)",
            )
        up_dtype, up_shape, up_order, up_stream = self.header("up")
        if up_dtype.newbyteorder("=") != lat_dtype.newbyteorder("="):
            raise self._fail("up", f"must have the latitude's dtype {lat_dtype}; got {up_dtype}")
        if up_shape != (*shape, 2):
            raise self._fail("up", f"must have shape {(*shape, 2)}; got {up_shape}")
        valid_dtype, valid_shape, valid_order, valid_stream = self.header("valid")
        if valid_dtype != np.bool_ or valid_shape != shape:
            raise self._fail(
                "valid", f"must be bool of shape {shape}; got {valid_shape} {valid_dtype}"
            )
        latitude = self.read("latitude", lat_dtype, shape, lat_order, lat_stream)
        up = self.read("up", up_dtype, up_shape, up_order, up_stream)
        valid = self.read("valid", valid_dtype, shape, valid_order, valid_stream)
        if valid.view(np.uint8).max(initial=0) > 1:
            raise self._fail("valid", "holds bytes other than 0 and 1")
        if latitude_factor != 1.0:
            np.multiply(latitude, latitude_factor, out=latitude)
        fast = _conforming_field({"up": up, "latitude": latitude, "valid": valid})
        if fast is not None:
            return fast
        try:
            return PerspectiveField(up, latitude, valid, copy=False)
        except (InvalidInputError, InvalidTypeError) as error:
            raise FileFormatError(f"{self.path}: {error}") from error
