"""The reading of a field file's archive: bounded, each member checked before it is read.

[`pfields.io.fields`][pfields.io.fields] reads field files through ``Archive``: the
end record's member count before ``zipfile`` reads the central directory, each member's
``.npy`` header (dtype, shape, order) and declared size before its data, a stored
member's bytes straight into their array with the CRC-32 ([`pfields._crc`][pfields._crc])
checked as they come, and ``conforming_field``: the few passes that tell a field which
already satisfies every invariant (what ``save_field`` writes) from one that needs the
``PerspectiveField`` constructor.
"""

from __future__ import annotations

import json
import math
import stat
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import NDArray

from .._crc import crc32
from ..conventions import CONVENTIONS_ID
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField
from ..limits import ARCHIVE_MAX_MEMBERS, MAX_PIXELS, METADATA_MAX_CHARS, METADATA_MAX_DEPTH

__all__ = ["KEYS", "Archive", "Buffers", "check_depth", "conforming_field"]

#: The members of a field file.
KEYS = ("up", "latitude", "valid", "metadata")
#: Largest ``.npy`` header read (numpy writes ~128 bytes; its own reader allows 10,000).
_HEADER_LIMIT = 10_000
#: Largest central directory read (bytes): far above what ``ARCHIVE_MAX_MEMBERS`` need.
_DIRECTORY_LIMIT = 1 << 20
#: Bytes read per chunk.
_CHUNK = 1 << 18  # 256 KiB: the copy and the CRC stay in cache (faster than 4 MiB)
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


def check_depth(value: Any, error: type[PFieldsError], what: str) -> None:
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


def conforming_field(
    arrays: dict[str, NDArray[Any]],
    latitude_range: tuple[Any, Any] | None = None,
    squares_range: tuple[Any, Any] | None = None,
) -> PerspectiveField | None:
    """The field of arrays that already satisfy every invariant, checked in a few passes.

    What [`save_field`][pfields.io.fields.save_field] writes conforms: ``up (..., 2)`` and
    ``latitude (...)`` of one dtype, float32 or float64; ``valid`` bool of the same
    shape; NaN exactly where ``valid`` is False (in the latitude and both up components);
    ``|latitude| ≤ π/2`` (rounded to the dtype) and, where valid, ``|x² + y² − 1| ≤ 16
    eps`` computed as the constructor computes it (so exactly the vectors it leaves
    alone). Then the constructor would change nothing, so the arrays are wrapped as they
    are. Returns ``None`` when any check fails: the caller then runs the constructor,
    which repairs or refuses.

    ``latitude_range`` and ``squares_range``, when given, are the smallest and largest
    latitude and ``x·x + y·y`` (NaN if any is NaN), gathered while the arrays were read
    (``Extremes``): for a field valid everywhere they decide without another pass.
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
        low, high = (lat.min(), lat.max()) if latitude_range is None else latitude_range
        unit = (
            _unit(up, skip_nan=False)
            if squares_range is None
            else _unit_bounds(dtype)[0] <= squares_range[0]
            and squares_range[1] <= _unit_bounds(dtype)[1]
        )
        return (
            PerspectiveField.unchecked(up, lat, valid)
            if -half_pi <= low and high <= half_pi and unit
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
    low, high = _unit_bounds(up.dtype)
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


def _unit_bounds(dtype: np.dtype[Any]) -> tuple[Any, Any]:
    """``1 ± 16 eps`` in ``dtype`` (exact): the constructor's bounds on ``x·x + y·y``."""
    tolerance = 16 * np.finfo(dtype).eps
    return dtype.type(1 - tolerance), dtype.type(1 + tolerance)


class Extremes:
    """The smallest and largest value of a member (``squares``: of its vectors' ``x·x + y·y``).

    Gathered chunk by chunk while ``Archive.read`` reads the member, each chunk while it
    is in cache, so a field valid everywhere needs no other pass for the conforming check.
    ``x·x + y·y`` is rounded as ``_unit`` (and the constructor) round it; ``np.minimum``
    and ``np.maximum`` propagate NaN, as the check's reductions do. ``result`` is None
    unless the read bound it (a stored member of native byte order in C order) and saw
    every value.
    """

    def __init__(self, *, squares: bool) -> None:
        self.squares = squares
        self.values: NDArray[Any] | None = None
        self.seen = 0
        self.low: Any = None
        self.high: Any = None

    def bind(self, array: NDArray[Any]) -> None:
        """Gather over ``array``'s values as its bytes arrive (``update``)."""
        self.values = array.reshape(-1)
        if self.squares:
            count = _CHUNK // array.itemsize + 2
            self.work = (np.empty(count, array.dtype), np.empty(count // 2, array.dtype))

    def update(self, done: int) -> None:
        """The first ``done`` bytes of the bound array are read: take its new values."""
        if self.values is None:
            return
        step = 2 if self.squares else 1
        end = done // self.values.itemsize // step * step  # whole values (vectors) only
        part = self.values[self.seen : end]
        self.seen = end
        if not part.size:
            return
        if self.squares:
            squares, sums = self.work[0][: part.size], self.work[1][: part.size // 2]
            np.multiply(part, part, out=squares)
            part = np.add(squares[0::2], squares[1::2], out=sums)
        low, high = np.minimum.reduce(part), np.maximum.reduce(part)
        self.low = low if self.low is None else np.minimum(self.low, low)
        self.high = high if self.high is None else np.maximum(self.high, high)

    def result(self) -> tuple[Any, Any] | None:
        """``(smallest, largest)``, or None when not every value was seen."""
        if self.values is None or self.seen != self.values.size or self.low is None:
            return None
        return self.low, self.high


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


class Buffers:
    """The arrays of one field, filled again by the next read of the same shape and dtype.

    For a caller that reads many fields one after another and drops each before the next
    (``pfields evaluate``): the fresh arrays of a 1024×768 float64 field are 20 MiB of new
    pages a file, which the kernel maps and zeroes on first touch (about a third of a
    read's CPU time on the project's machine) and unmaps again when they are freed; these
    are kept and reused. A field read into them is valid only until the next read into
    them.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, NDArray[Any]] = {}

    def array(self, key: str, shape: tuple[int, ...], dtype: np.dtype[Any]) -> NDArray[Any]:
        """The member ``key``'s array of ``shape`` and ``dtype``: the kept one, or a new one."""
        out = self._arrays.get(key)
        if out is None or out.shape != shape or out.dtype != dtype:
            out = np.empty(shape, dtype=dtype)
            self._arrays[key] = out
        else:
            out.setflags(write=True)  # the field that held it last made it read-only
        return out


class Archive:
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
            missing = [k for k in KEYS if f"{k}.npy" not in names]
            if missing:
                raise FileFormatError(
                    f"{path}: missing keys {missing}; a field file has {list(KEYS)}, "
                    f"found {sorted(n.removesuffix('.npy') for n in names)}"
                )
            repeated = sorted({k for k in KEYS if names.count(f"{k}.npy") > 1})
            if repeated:
                raise FileFormatError(f"{path}: members {repeated} appear more than once")
        except BaseException:
            self.handle.close()
            raise

    def __enter__(self) -> Archive:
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
        self,
        key: str,
        dtype: np.dtype[Any],
        shape: tuple[int, ...],
        fortran: bool,
        stream: Any,
        buffers: Buffers | None = None,
        extremes: Extremes | None = None,
    ) -> NDArray[Any]:
        """The member's data (exactly its declared bytes; CRC checked), in a new array.

        Or in ``buffers``' array for the member (see ``Buffers``); ``extremes`` gathers
        the values' range as they are read.

        A stored member (``np.savez``'s) is read from the file straight into the array
        (``readinto``, no intermediate bytes) with its CRC-32 computed over each chunk
        while it is in cache; a deflated one through ``zipfile``, which checks the CRC.
        """
        stored = shape[::-1] if fortran else shape
        out = np.empty(stored, dtype) if buffers is None else buffers.array(key, stored, dtype)
        view = out.reshape(-1).view(np.uint8).data
        info = self.zip.getinfo(f"{key}.npy")
        try:
            if info.compress_type == zipfile.ZIP_STORED:
                if extremes is not None and dtype.isnative and not fortran:
                    extremes.bind(out)
                self._read_stored(info, stream.tell(), view, extremes)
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

    def _read_stored(
        self, info: zipfile.ZipInfo, start: int, view: memoryview, extremes: Extremes | None
    ) -> None:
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
        crc = crc32(handle.read(start))  # the .npy header, read and checked before
        done = 0
        while done < len(view):
            count = handle.readinto(view[done : done + _CHUNK])
            if not count:
                raise ValueError(f"the data ends after {done} of {len(view)} bytes")
            crc = crc32(view[done : done + count], crc)
            done += count
            if extremes is not None:
                extremes.update(done)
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
        check_depth(meta, FileFormatError, f"{self.path}: metadata")
        if not isinstance(meta, dict) or meta.get("conventions") != CONVENTIONS_ID:
            found = meta.get("conventions") if isinstance(meta, dict) else meta
            raise FileFormatError(
                f"{self.path}: conventions id {found!r} is not pfields' {CONVENTIONS_ID!r}; "
                "convert the file with the tool that wrote it"
            )
        return meta

    def field(self, latitude_factor: float, buffers: Buffers | None = None) -> PerspectiveField:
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
        lat_range, squares_range = Extremes(squares=False), Extremes(squares=True)
        latitude = self.read(
            "latitude", lat_dtype, shape, lat_order, lat_stream, buffers, lat_range
        )
        up = self.read("up", up_dtype, up_shape, up_order, up_stream, buffers, squares_range)
        valid = self.read("valid", valid_dtype, shape, valid_order, valid_stream, buffers)
        if valid.view(np.uint8).max(initial=0) > 1:
            raise self._fail("valid", "holds bytes other than 0 and 1")
        if latitude_factor != 1.0:
            np.multiply(latitude, latitude_factor, out=latitude)
            lat_range = Extremes(squares=False)  # gathered before the conversion: not used
        arrays = {"up": up, "latitude": latitude, "valid": valid}
        fast = conforming_field(arrays, lat_range.result(), squares_range.result())
        if fast is not None:
            return fast
        try:
            return PerspectiveField(up, latitude, valid, copy=False)
        except (InvalidInputError, InvalidTypeError) as error:
            raise FileFormatError(f"{self.path}: {error}") from error
