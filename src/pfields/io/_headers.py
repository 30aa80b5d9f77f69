"""What an image file declares before it is decoded: format, size, EXIF orientation, completeness.

[`pfields.read_image`][pfields.read_image] reads these from the file's bytes so that it can
refuse an absurd size before any pixel is decoded, apply the EXIF orientation to images of
any depth (OpenCV applies it only when it also converts the image to 8-bit colour) and
refuse a truncated file that a decoder would only warn about (libjpeg fills the missing
rows with grey). Every reader here is bounded by the length of the bytes and raises
``HeaderError`` (a message without the path; the caller adds it) on what it cannot trust.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["FORMATS", "Header", "HeaderError", "format_of", "inspect"]

#: The formats read by content (not by suffix): name → the suffixes they usually have.
FORMATS: dict[str, tuple[str, ...]] = {
    "JPEG": (".jpg", ".jpeg"),
    "PNG": (".png",),
    "TIFF": (".tif", ".tiff"),
    "WebP": (".webp",),
    "BMP": (".bmp",),
    "PNM": (".pbm", ".pgm", ".ppm", ".pnm", ".pfm"),
    "Radiance HDR": (".hdr", ".pic"),
    "OpenEXR": (".exr",),
}


class HeaderError(Exception):
    """A file whose structure cannot be trusted (message without the path)."""


@dataclass(frozen=True)
class Header:
    """Format name, declared size in pixels and EXIF orientation (1–8; 1 = as stored).

    ``notes`` are one-line warnings about metadata that was ignored (an EXIF block that
    cannot be read, an orientation outside 1–8): the image itself is read as stored.
    """

    format: str
    width: int
    height: int
    orientation: int = 1
    notes: tuple[str, ...] = ()


def format_of(data: bytes) -> str | None:
    """The image format (a ``FORMATS`` name) the bytes start like, or ``None``."""
    for magic, reader in _READERS:
        if data.startswith(magic):
            return _NAMES[reader]
    return None


def inspect(data: bytes, *, orientation: bool = True) -> Header:
    """The header of an image file's bytes; raises ``HeaderError`` for what cannot be read.

    ``orientation=False`` skips the EXIF block (``Header.orientation`` is then 1).
    """
    for magic, reader in _READERS:
        if data.startswith(magic):
            return reader(data, orientation)
    names = ", ".join(FORMATS)
    raise HeaderError(f"not an image file pfields reads (by content: {names})")


# -- TIFF structures (TIFF files and EXIF blocks) ----------------------------------------------

_TIFF_SIZES = {1: 1, 3: 2, 4: 4, 16: 8}  # BYTE, SHORT, LONG, LONG8


def _tiff_tags(data: bytes, wanted: tuple[int, ...]) -> dict[int, int]:
    """Integer values of some tags of the first image directory (IFD0) of a TIFF structure."""
    if len(data) < 8 or data[:2] not in (b"II", b"MM"):
        raise HeaderError("TIFF structure without a byte-order mark")
    e = "<" if data[:2] == b"II" else ">"
    (version,) = struct.unpack(e + "H", data[2:4])
    if version == 42:
        (offset,) = struct.unpack(e + "I", data[4:8])
        count_format, entry_size, value_at = "H", 12, 8
    elif version == 43 and len(data) >= 16:
        offset = struct.unpack(e + "Q", data[8:16])[0]
        count_format, entry_size, value_at = "Q", 20, 12
    else:
        raise HeaderError(f"TIFF structure of unknown version {version}")
    count_size = struct.calcsize(count_format)
    if offset + count_size > len(data):
        raise HeaderError("TIFF directory beyond the end of the data")
    (count,) = struct.unpack(e + count_format, data[offset : offset + count_size])
    start = offset + count_size
    if start + count * entry_size > len(data):
        raise HeaderError("TIFF directory beyond the end of the data")
    found: dict[int, int] = {}
    for k in range(count):
        at = start + k * entry_size
        tag, kind = struct.unpack(e + "HH", data[at : at + 4])
        size = _TIFF_SIZES.get(kind)
        if tag in wanted and size is not None:
            value = data[at + value_at : at + value_at + size]
            found[tag] = int.from_bytes(value, "little" if e == "<" else "big")
    return found


def _exif_orientation(block: bytes) -> tuple[int, tuple[str, ...]]:
    """The Orientation tag (274) of an EXIF block, and a note when it was ignored.

    An EXIF block is metadata beside the image: one that cannot be read (a directory
    pointer past its end, no byte-order mark) is ignored with a note, as Pillow and OpenCV
    decode such files; so is an orientation outside 1–8. Both give 1 (as stored).
    """
    try:
        value = _tiff_tags(block, (274,)).get(274, 1)
    except HeaderError as error:
        return 1, (f"its EXIF block cannot be read ({error}): ignored, read as stored",)
    if not 1 <= value <= 8:
        return 1, (f"EXIF orientation {value} is not one of 1–8: ignored, read as stored",)
    return value, ()


def _tiff(data: bytes, orientation: bool) -> Header:
    tags = _tiff_tags(data, (256, 257, 274))
    if 256 not in tags or 257 not in tags:
        raise HeaderError("TIFF without ImageWidth/ImageLength tags")
    turn = tags.get(274, 1)
    if 2 <= turn <= 8:  # whatever ``orientation`` says: OpenCV may or may not rotate these
        raise HeaderError(
            f"TIFF with Orientation = {turn} (OpenCV decodes these inconsistently: as stored, "
            "rotated or not at all, by version and pixel type); save it upright"
        )
    notes = () if turn == 1 else (f"TIFF Orientation {turn} is not one of 1–8: ignored",)
    return Header("TIFF", tags[256], tags[257], 1, notes)


# -- JPEG --------------------------------------------------------------------------------------

_SOF = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})


def _jpeg_marker_positions(data: bytes) -> NDArray[np.intp]:
    """Offsets of every ``0xFF`` that starts a marker (not stuffing, fill or restart)."""
    a = np.frombuffer(data, dtype=np.uint8)
    ff = np.flatnonzero(a[:-1] == 0xFF)
    following = a[ff + 1]
    keep = (following != 0x00) & (following != 0xFF) & ((following < 0xD0) | (following > 0xD7))
    positions: NDArray[np.intp] = ff[keep]
    return positions


def _jpeg(data: bytes, orientation: bool) -> Header:
    """Walk the segments to the end-of-image marker: a truncated file has none."""
    n = len(data)
    pos = 2
    size: tuple[int, int] | None = None
    turn = 1
    notes: tuple[str, ...] = ()
    exif_seen = False
    markers: NDArray[np.intp] | None = None
    while True:
        if pos >= n:
            raise HeaderError("truncated JPEG (no end-of-image marker)")
        if data[pos] != 0xFF:
            raise HeaderError(f"corrupt JPEG (no marker at byte {pos})")
        while pos < n and data[pos] == 0xFF:
            pos += 1
        if pos >= n:
            raise HeaderError("truncated JPEG (no end-of-image marker)")
        code = data[pos]
        pos += 1
        if code == 0xD9:
            break
        if code == 0x01 or 0xD0 <= code <= 0xD7:
            continue
        if pos + 2 > n:
            raise HeaderError("truncated JPEG (inside a segment header)")
        length = int.from_bytes(data[pos : pos + 2], "big")
        end = pos + length
        if length < 2 or end > n:
            raise HeaderError("truncated JPEG (a segment runs past the end of the file)")
        segment = data[pos + 2 : end]
        if code in _SOF and size is None:
            if len(segment) < 6:
                raise HeaderError("corrupt JPEG (short frame header)")
            height, width = struct.unpack(">HH", segment[1:5])
            if height == 0 or width == 0:
                raise HeaderError("JPEG whose size is defined after the first scan (DNL)")
            size = (width, height)
        elif code == 0xE1 and orientation and not exif_seen and segment[:6] == b"Exif\0\0":
            exif_seen = True
            turn, notes = _exif_orientation(segment[6:])
        elif code == 0xDA:
            if size is None:
                raise HeaderError("corrupt JPEG (a scan before the frame header)")
            if markers is None:
                markers = _jpeg_marker_positions(data)
            k = int(np.searchsorted(markers, end))
            if k == len(markers):
                raise HeaderError("truncated JPEG (compressed data without an end-of-image marker)")
            pos = int(markers[k])
            continue
        pos = end
    if size is None:
        raise HeaderError("corrupt JPEG (no frame header)")
    return Header("JPEG", size[0], size[1], turn, notes)


# -- PNG ---------------------------------------------------------------------------------------


def _png(data: bytes, orientation: bool) -> Header:
    """Walk the chunks to IEND: a truncated file has none."""
    n = len(data)
    if n < 33 or data[12:16] != b"IHDR":
        raise HeaderError("truncated or corrupt PNG (no IHDR chunk)")
    width, height = struct.unpack(">II", data[16:24])
    turn = 1
    notes: tuple[str, ...] = ()
    pos = 8
    while True:
        if pos + 8 > n:
            raise HeaderError("truncated PNG (no IEND chunk)")
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if end > n:
            raise HeaderError("truncated PNG (a chunk runs past the end of the file)")
        if kind == b"IEND":
            break
        if kind == b"eXIf" and orientation:
            turn, notes = _exif_orientation(data[pos + 8 : pos + 8 + length])
        pos = end
    return Header("PNG", width, height, turn, notes)


# -- WebP --------------------------------------------------------------------------------------


def _webp(data: bytes, orientation: bool) -> Header:
    if len(data) < 30 or data[8:12] != b"WEBP":
        raise HeaderError("truncated or corrupt WebP")
    (riff,) = struct.unpack("<I", data[4:8])
    if 8 + riff > len(data):
        raise HeaderError("truncated WebP (shorter than its RIFF size)")
    size: tuple[int, int] | None = None
    turn = 1
    notes: tuple[str, ...] = ()
    pos = 12
    while pos + 8 <= 8 + riff:
        kind = data[pos : pos + 4]
        (length,) = struct.unpack("<I", data[pos + 4 : pos + 8])
        body = data[pos + 8 : pos + 8 + length]
        if len(body) < length:
            raise HeaderError("truncated WebP (a chunk runs past the end of the file)")
        if kind == b"VP8X" and len(body) >= 10:
            size = (
                int.from_bytes(body[4:7], "little") + 1,
                int.from_bytes(body[7:10], "little") + 1,
            )
        elif kind == b"VP8 " and size is None and len(body) >= 10 and body[3:6] == b"\x9d\x01\x2a":
            w, h = struct.unpack("<HH", body[6:10])
            size = (w & 0x3FFF, h & 0x3FFF)
        elif kind == b"VP8L" and size is None and len(body) >= 5 and body[0] == 0x2F:
            (bits,) = struct.unpack("<I", body[1:5])
            size = ((bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1)
        elif kind == b"EXIF" and orientation:
            turn, notes = _exif_orientation(body[6:] if body.startswith(b"Exif\0\0") else body)
        pos += 8 + length + (length & 1)
    if size is None:
        raise HeaderError("corrupt WebP (no image chunk)")
    return Header("WebP", size[0], size[1], turn, notes)


# -- the simple formats ------------------------------------------------------------------------


def _bmp(data: bytes, orientation: bool) -> Header:
    if len(data) < 26:
        raise HeaderError("truncated BMP")
    width, height = struct.unpack("<ii", data[18:26])
    (header_size,) = struct.unpack("<I", data[14:18])
    if header_size == 12:  # OS/2 BITMAPCOREHEADER: 16-bit sizes
        width, height = struct.unpack("<HH", data[18:22])
    return Header("BMP", abs(width), abs(height))


_PNM_TOKENS = re.compile(rb"(?:\s|#[^\n]*\n)*(\S+)")


def _pnm(data: bytes, orientation: bool) -> Header:
    tokens: list[bytes] = []
    pos = 2
    while len(tokens) < 2:
        match = _PNM_TOKENS.match(data, pos, min(len(data), pos + 4096))
        if match is None:
            raise HeaderError("truncated or corrupt PNM header")
        tokens.append(match.group(1))
        pos = match.end()
    try:
        width, height = (int(t) for t in tokens)
    except ValueError:
        raise HeaderError(f"corrupt PNM header (size {tokens!r})") from None
    return Header("PNM", width, height)


_RADIANCE_SIZE = re.compile(rb"\n\n([-+][XY]) (\d+) ([-+][XY]) (\d+)\n")


def _hdr(data: bytes, orientation: bool) -> Header:
    match = _RADIANCE_SIZE.search(data, 0, min(len(data), 65536))
    if match is None:
        raise HeaderError("truncated or corrupt Radiance HDR header (no resolution line)")
    if (match.group(1), match.group(3)) != (b"-Y", b"+X"):
        layout = b" ".join(match.group(1, 3)).decode()
        raise HeaderError(f"Radiance HDR with pixel order {layout!r} (only '-Y +X' is read)")
    return Header("Radiance HDR", int(match.group(4)), int(match.group(2)))


def _exr(data: bytes, orientation: bool) -> Header:
    """The ``dataWindow`` attribute of an OpenEXR header (read without the openexr package)."""
    pos = 8
    n = min(len(data), 1 << 20)
    while pos < n and data[pos] != 0:
        name_end = data.find(b"\0", pos, n)
        kind_end = data.find(b"\0", name_end + 1, n)
        if name_end < 0 or kind_end < 0 or kind_end + 5 > n:
            break
        (length,) = struct.unpack("<i", data[kind_end + 1 : kind_end + 5])
        value = data[kind_end + 5 : kind_end + 5 + length]
        if data[pos:name_end] == b"dataWindow" and length == 16 and len(value) == 16:
            x0, y0, x1, y1 = struct.unpack("<iiii", value)
            return Header("OpenEXR", x1 - x0 + 1, y1 - y0 + 1)
        pos = kind_end + 5 + max(length, 0)
    raise HeaderError("truncated or corrupt OpenEXR header (no dataWindow)")


_READERS = (
    (b"\xff\xd8\xff", _jpeg),
    (b"\x89PNG\r\n\x1a\n", _png),
    (b"II*\0", _tiff),
    (b"MM\0*", _tiff),
    (b"II+\0", _tiff),
    (b"MM\0+", _tiff),
    (b"RIFF", _webp),
    (b"BM", _bmp),
    *((magic, _pnm) for magic in (b"P1", b"P2", b"P3", b"P4", b"P5", b"P6", b"PF", b"Pf")),
    (b"#?RADIANCE", _hdr),
    (b"#?RGBE", _hdr),
    (b"v/1\x01", _exr),
)
_NAMES = {
    _jpeg: "JPEG",
    _png: "PNG",
    _tiff: "TIFF",
    _webp: "WebP",
    _bmp: "BMP",
    _pnm: "PNM",
    _hdr: "Radiance HDR",
    _exr: "OpenEXR",
}


# -- EXIF focal length (read by pfields.io.exif) -----------------------------------------------

#: The Exif IFD pointer of IFD0, and the tags of the Exif IFD read for the focal length.
_EXIF_POINTER = 0x8769
_FOCAL_TAGS = {
    0x920A: "focal_mm",  # FocalLength, RATIONAL, mm
    0xA405: "focal_35mm",  # FocalLengthIn35mmFilm, SHORT, mm
    0xA20E: "plane_x_resolution",  # FocalPlaneXResolution, RATIONAL, pixels per unit
    0xA210: "plane_unit",  # FocalPlaneResolutionUnit, SHORT: 2 inch, 3 cm, 4 mm, 5 µm
    0xA002: "pixel_width",  # PixelXDimension, SHORT or LONG
    0xA003: "pixel_height",  # PixelYDimension
}
_MAX_EXIF_ENTRIES = 1000


@dataclass(frozen=True)
class ExifFocal:
    """The focal-length tags of an EXIF block (None: absent); values as stored."""

    focal_mm: float | None = None
    focal_35mm: float | None = None
    plane_x_resolution: float | None = None
    plane_unit: int | None = None
    pixel_width: int | None = None
    pixel_height: int | None = None


def exif_focal(data: bytes) -> ExifFocal | None:
    """The focal-length tags of an image file's EXIF block; None when it has no block.

    Reads JPEG (APP1 ``Exif``), PNG (``eXIf``), WebP (``EXIF``) and TIFF files. Raises
    ``HeaderError`` for a block whose structure cannot be trusted (offsets past its end,
    a directory too long, a zero denominator).
    """
    block = _exif_block(data)
    if block is None:
        return None
    if len(block) < 8 or block[:2] not in (b"II", b"MM"):
        raise HeaderError("EXIF block without a byte-order mark")
    e = "<" if block[:2] == b"II" else ">"
    (offset,) = struct.unpack(e + "I", block[4:8])
    pointer = _exif_entries(block, offset, e).get(_EXIF_POINTER)
    if pointer is None:
        return ExifFocal()
    where = _exif_value(block, *pointer, e)
    if not isinstance(where, int):
        raise HeaderError("EXIF pointer that is not an offset")
    values: dict[str, float | int] = {}
    for tag, (kind, count, at) in _exif_entries(block, where, e).items():
        name = _FOCAL_TAGS.get(tag)
        if name is not None:
            values[name] = _exif_value(block, kind, count, at, e)
    return ExifFocal(**values)  # type: ignore[arg-type]


def _exif_block(data: bytes) -> bytes | None:
    """The TIFF structure of a file's EXIF block (the whole file for a TIFF)."""
    if data[:4] in (b"II*\0", b"MM\0*"):
        return data
    if data[:2] == b"\xff\xd8":  # JPEG: the segments before the first scan
        pos, n = 2, len(data)
        while pos + 4 <= n and data[pos] == 0xFF:
            code = data[pos + 1]
            if code in (0xD9, 0xDA):
                return None
            length = int.from_bytes(data[pos + 2 : pos + 4], "big")
            segment = data[pos + 4 : pos + 2 + length]
            if code == 0xE1 and segment[:6] == b"Exif\0\0":
                return segment[6:]
            pos += 2 + max(length, 2)
        return None
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        pos = 8
        while pos + 8 <= len(data):
            (length,) = struct.unpack(">I", data[pos : pos + 4])
            kind = data[pos + 4 : pos + 8]
            if kind == b"eXIf":
                return data[pos + 8 : pos + 8 + length]
            if kind in (b"IDAT", b"IEND"):
                return None
            pos += 12 + length
        return None
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        pos = 12
        while pos + 8 <= len(data):
            kind = data[pos : pos + 4]
            (length,) = struct.unpack("<I", data[pos + 4 : pos + 8])
            if kind == b"EXIF":
                body = data[pos + 8 : pos + 8 + length]
                return body[6:] if body.startswith(b"Exif\0\0") else body
            pos += 8 + length + (length & 1)
    return None


def _exif_entries(block: bytes, offset: int, e: str) -> dict[int, tuple[int, int, int]]:
    """``tag → (type, count, position of the value field)`` of the directory at ``offset``."""
    if offset + 2 > len(block):
        raise HeaderError("EXIF directory beyond the end of the block")
    (count,) = struct.unpack(e + "H", block[offset : offset + 2])
    if count > _MAX_EXIF_ENTRIES or offset + 2 + 12 * count > len(block):
        raise HeaderError("EXIF directory beyond the end of the block")
    entries = {}
    for k in range(count):
        at = offset + 2 + 12 * k
        tag, kind, n = struct.unpack(e + "HHI", block[at : at + 8])
        entries[tag] = (kind, n, at + 8)
    return entries


def _exif_value(block: bytes, kind: int, count: int, at: int, e: str) -> int | float:
    """The first value of an entry: SHORT, LONG, FLOAT (inline), (S)RATIONAL, DOUBLE."""
    if count < 1:
        raise HeaderError("EXIF entry without a value")
    if kind in (3, 4, 11):
        code = {3: "H", 4: "I", 11: "f"}[kind]
        (value,) = struct.unpack(e + code, block[at : at + struct.calcsize(code)])
        return float(value) if kind == 11 else int(value)
    if kind not in (5, 10, 12):
        raise HeaderError(f"EXIF entry of unexpected type {kind}")
    (where,) = struct.unpack(e + "I", block[at : at + 4])
    if where + 8 > len(block):
        raise HeaderError("EXIF value beyond the end of the block")
    if kind == 12:
        return float(struct.unpack(e + "d", block[where : where + 8])[0])
    numerator, denominator = struct.unpack(
        e + ("II" if kind == 5 else "ii"), block[where : where + 8]
    )
    if denominator == 0:
        raise HeaderError("EXIF rational with a zero denominator")
    return float(numerator) / float(denominator)
