"""Image files: read and write images in RGB(A) order with their bit depth kept.

[`read_image`][pfields.io.images.read_image] recognises the format by content (not by
suffix), checks the size the header declares before decoding anything, refuses truncated
files, applies the EXIF orientation and returns channels in RGB(A) order:

| format | pixel types read | notes |
|---|---|---|
| JPEG | uint8 | EXIF orientation; truncated files refused (no end-of-image marker) |
| PNG | uint8, uint16 | EXIF orientation (``eXIf``); truncated files refused (no ``IEND``) |
| TIFF, BigTIFF | uint8, uint16, float32 (others as stored) | Orientation tag |
| WebP | uint8 | EXIF orientation; truncated files refused (RIFF size) |
| BMP, PNM (PBM/PGM/PPM/PFM) | uint8, uint16, float32 | |
| Radiance HDR (``.hdr``) | float32 | the ``-Y H +X W`` layout |
| OpenEXR (``.exr``) | float32 (half is widened exactly) | needs the ``exr`` extra (``openexr``) |

[`write_image`][pfields.io.images.write_image] chooses the format from the suffix
(``WRITE_FORMATS``) and refuses a pixel type or channel count the format cannot hold instead
of converting it: every file it writes, ``read_image`` reads back (exactly, except JPEG and
Radiance HDR, which are lossy).
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_path
from .._files import replacing
from .._opencv import opencv
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError
from ._headers import FORMATS, Header, HeaderError, format_of, inspect

__all__ = [
    "DEFAULT_MAX_PIXELS",
    "READ_FORMATS",
    "WRITE_FORMATS",
    "check_image_suffix",
    "content_kind",
    "read_image",
    "write_image",
]

PathLike = str | os.PathLike[str]

#: Largest image ``read_image`` decodes by default: 2**28 pixels (a 23170² image; a
#: 16384 × 8192 panorama is half of it). A 3-channel uint8 image of this size takes 768 MiB.
DEFAULT_MAX_PIXELS = 1 << 28

#: The formats ``read_image`` recognises by content, with their usual suffixes.
READ_FORMATS: dict[str, tuple[str, ...]] = dict(FORMATS)

#: Suffix → (pixel types, channel counts) that ``write_image`` writes.
WRITE_FORMATS: dict[str, tuple[tuple[str, ...], tuple[int, ...]]] = {
    ".png": (("uint8", "uint16"), (1, 3, 4)),
    ".jpg": (("uint8",), (1, 3)),
    ".jpeg": (("uint8",), (1, 3)),
    ".tif": (("uint8", "uint16", "float32"), (1, 3, 4)),
    ".tiff": (("uint8", "uint16", "float32"), (1, 3, 4)),
    ".webp": (("uint8",), (3, 4)),
    ".bmp": (("uint8",), (1, 3)),
    ".hdr": (("float32",), (3,)),
    ".exr": (("float16", "float32"), (1, 3, 4)),
}


def read_image(
    path: PathLike, *, exif_orientation: bool = True, max_pixels: int | None = DEFAULT_MAX_PIXELS
) -> NDArray[Any]:
    """Read an image file: RGB(A) or grey, with its bit depth kept, the right way up.

    Parameters
    ----------
    path : str or PathLike
        A regular file in one of ``READ_FORMATS`` (recognised by content).
    exif_orientation : bool, optional
        Apply the EXIF orientation (default), so a phone portrait stored sideways with
        ``Orientation = 6`` comes back upright (``(H, W)`` swapped); ``False`` returns the
        pixels as stored.
    max_pixels : int or None, optional
        Refuse an image whose header declares more pixels than this, before decoding it
        (default ``DEFAULT_MAX_PIXELS`` = 2**28); ``None`` lifts the limit.

    Returns
    -------
    image : ndarray, shape (H, W), (H, W, 3) or (H, W, 4)
        ``uint8``, ``uint16`` or ``float32`` (TIFF may hold other types, returned as
        stored); colour channels in **RGB(A) order** (OpenCV's ``imread`` gives BGR).
        A grey image with alpha comes back as RGBA.

    Raises
    ------
    FileFormatError
        A file that is not an image pfields reads, is truncated or corrupt, declares more
        than ``max_pixels`` pixels, or needs a missing optional package (``.exr``). The
        message names the file.
    OSError
        A missing or unreadable file.

    Notes
    -----
    Truncation is detected from the file's structure (JPEG: the segments and scans up to
    the end-of-image marker; PNG: the chunks up to ``IEND``; WebP: the RIFF size), whatever
    the decoder says. Bit errors *inside* a JPEG's compressed data are concealed by libjpeg
    with a warning and cannot be told from the structure: they are not detected.

    Examples
    --------
    >>> import numpy as np, pfields as pf, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "red.png")
    >>> _ = pf.write_image(path, np.array([[[255, 0, 0]]], dtype=np.uint8))
    >>> pf.read_image(path).tolist()  # RGB order: red first
    [[[255, 0, 0]]]
    """
    p = check_path("path", path)
    limit = _check_max_pixels(max_pixels)
    if p.exists() and not p.is_file():
        raise FileFormatError(f"{p}: not a regular file")
    data = p.read_bytes()
    try:
        header = inspect(data, orientation=exif_orientation)
    except HeaderError as error:
        raise FileFormatError(f"{p}: {error}") from None
    for note in header.notes:  # metadata ignored: the file is still read
        warnings.warn(f"{p}: {note}", UserWarning, stacklevel=2)
    if header.width <= 0 or header.height <= 0:
        raise FileFormatError(f"{p}: the header declares {header.width}×{header.height} pixels")
    if limit is not None and header.width * header.height > limit:
        raise FileFormatError(
            f"{p}: the header declares {header.width}×{header.height} = "
            f"{header.width * header.height} pixels, more than max_pixels = {limit}"
        )
    image = _decode_exr(data, p) if header.format == "OpenEXR" else _decode(data, p)
    if image.shape[:2] != (header.height, header.width):
        raise FileFormatError(
            f"{p}: decoded {image.shape[1]}×{image.shape[0]} pixels, but the header declares "
            f"{header.width}×{header.height}"
        )
    return np.ascontiguousarray(_orient(image, header))


def write_image(path: PathLike, image: NDArray[Any]) -> Path:
    """Write an image in the format its suffix names (``WRITE_FORMATS``).

    Parameters
    ----------
    path : str or PathLike
        Destination; its suffix (case-insensitive) chooses the format.
    image : ndarray, shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4)
        Channels in RGB(A) order; a pixel type and channel count the format holds:
        PNG and TIFF uint8/uint16 (TIFF also float32), JPEG, WebP and BMP uint8, Radiance
        HDR float32 RGB (finite, ≥ 0), OpenEXR float16/float32 (needs the ``exr`` extra).

    Returns
    -------
    Path
        The path written (with the user's umask).

    Raises
    ------
    FileFormatError
        A suffix that names no format ``write_image`` writes.
    InvalidTypeError, InvalidInputError
        A pixel type, shape or value the format cannot hold (nothing is converted).
    OSError
        The file cannot be written.
    """
    p = check_path("path", path)
    suffix = check_image_suffix(p)
    if not isinstance(image, np.ndarray):
        raise InvalidTypeError(f"image must be a numpy array; got {type(image).__name__}")
    dtypes, channel_counts = WRITE_FORMATS[suffix]
    arr = image[..., 0] if image.ndim == 3 and image.shape[2] == 1 else image
    if arr.ndim not in (2, 3) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidInputError(
            f"image must have shape (H, W), (H, W, 3) or (H, W, 4); got {image.shape}"
        )
    channels = 1 if arr.ndim == 2 else arr.shape[2]
    if arr.dtype.name not in dtypes:
        holders = [s for s, (types, _) in WRITE_FORMATS.items() if arr.dtype.name in types]
        hint = f"; {arr.dtype} goes to {', '.join(holders)}" if holders else ""
        raise InvalidTypeError(
            f"a {suffix} image must be {' or '.join(dtypes)}; got {arr.dtype} (nothing is "
            f"converted){hint}"
        )
    if channels not in channel_counts:
        counts = ", ".join(map(str, channel_counts))
        raise InvalidInputError(f"a {suffix} image must have {counts} channel(s); got {channels}")
    if suffix == ".hdr" and not (np.isfinite(arr).all() and (arr >= 0).all()):
        raise InvalidInputError("a .hdr image must be finite and ≥ 0 (RGBE stores no sign)")
    data = _encode_exr(arr) if suffix == ".exr" else _encode(arr, suffix)
    with replacing(p) as tmp:  # a failed write leaves the previous file
        tmp.write_bytes(data)
    return p


#: How field files start: a zip archive (``.npz``, ``torch.save``) or a pickle (old torch).
_FIELD_MAGIC = (b"PK\x03\x04", b"\x80\x02", b"\x80\x03", b"\x80\x04", b"\x80\x05")


def content_kind(path: PathLike) -> str | None:
    """What a file holds by its first bytes: ``"image"``, ``"field"`` or ``None`` (neither).

    An image is a format ``read_image`` reads (``READ_FORMATS``); a field file is a zip
    archive (``.npz``, a ``torch.save`` file) or a pickle. A missing or unreadable path
    (a folder) is ``None``: its reader says why.
    """
    p = check_path("path", path)
    try:
        if not p.is_file():
            return None
        with p.open("rb") as handle:
            head = handle.read(16)
    except OSError:
        return None
    if format_of(head) is not None:
        return "image"
    return "field" if head.startswith(_FIELD_MAGIC) else None


def check_image_suffix(path: PathLike) -> str:
    """The (lower-case) suffix of a path ``write_image`` can write, checked before any work.

    Raises
    ------
    FileFormatError
        A suffix that names no format in ``WRITE_FORMATS``.
    """
    p = check_path("path", path)
    suffix = p.suffix.lower()
    if suffix not in WRITE_FORMATS:
        known = ", ".join(WRITE_FORMATS)
        raise FileFormatError(
            f"{p}: cannot write images with suffix {p.suffix!r}; use one of {known}"
        )
    return suffix


# -- decoding and encoding ---------------------------------------------------------------------


def _check_max_pixels(value: object) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise InvalidInputError(f"max_pixels must be a positive integer or None; got {value!r}")
    return int(value)


@contextlib.contextmanager
def _quiet_opencv() -> Iterator[Any]:
    """OpenCV without its log lines on stderr (failures become pfields errors instead)."""
    cv2 = opencv()
    logging = cv2.utils.logging
    before = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        yield cv2
    finally:
        logging.setLogLevel(before)


def _decode(data: bytes, path: Path) -> NDArray[Any]:
    with _quiet_opencv() as cv2:
        try:
            image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        except cv2.error as error:
            raise FileFormatError(f"{path}: cannot be decoded ({_first_line(error)})") from None
        if image is None:
            raise FileFormatError(
                f"{path}: corrupt or unsupported image data (OpenCV cannot decode it)"
            )
        if image.ndim == 3 and image.shape[2] == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        elif image.ndim == 3 and image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA)
    return np.asarray(image)


def _encode(image: NDArray[Any], suffix: str) -> bytes:
    with _quiet_opencv() as cv2:
        arr = image
        if arr.ndim == 3 and arr.shape[2] == 3:
            arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
        elif arr.ndim == 3 and arr.shape[2] == 4:
            arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
        try:
            ok, buffer = cv2.imencode(suffix, np.ascontiguousarray(arr))
        except cv2.error as error:
            raise InvalidInputError(
                f"cannot encode a {suffix} image ({_first_line(error)})"
            ) from None
    if not ok:
        raise InvalidInputError(f"OpenCV cannot encode this {image.dtype} image as {suffix}")
    return bytes(buffer.tobytes())


def _first_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


def _openexr(path: Path | None) -> Any:
    try:
        import OpenEXR
    except ImportError:
        where = f"{path}: " if path is not None else ""
        raise FileFormatError(
            f"{where}OpenEXR files need the openexr package: pip install 'pfields[exr]'"
        ) from None
    return OpenEXR


_EXR_LAYOUTS = (("R", "G", "B", "A"), ("R", "G", "B"), ("Y", "A"), ("Y",))


def _decode_exr(data: bytes, path: Path) -> NDArray[Any]:
    exr = _openexr(path)
    try:
        file = exr.File(io.BytesIO(data), separate_channels=True)
        channels = file.channels()
    except Exception as error:  # the bindings raise RuntimeError, ValueError, ...
        detail = _first_line(error)
        raise FileFormatError(f"{path}: truncated or corrupt OpenEXR file ({detail})") from None
    if not file.parts or not channels:
        raise FileFormatError(f"{path}: truncated or corrupt OpenEXR file (no pixel data)")
    for layout in _EXR_LAYOUTS:
        if set(layout) <= set(channels):
            break
    else:
        raise FileFormatError(
            f"{path}: OpenEXR channels {sorted(channels)}; pfields reads R, G, B (A) or Y (A)"
        )
    planes = [np.asarray(channels[name].pixels) for name in layout]
    if any(p.dtype.kind != "f" or p.shape != planes[0].shape for p in planes):
        kinds = {name: str(np.asarray(channels[name].pixels).dtype) for name in layout}
        raise FileFormatError(
            f"{path}: OpenEXR channels must be half or float of one size; got {kinds}"
        )
    image = np.stack(planes, axis=-1).astype(np.float32)
    return image[..., 0] if image.shape[-1] == 1 else image


def _encode_exr(image: NDArray[Any]) -> bytes:
    exr = _openexr(None)
    names = {1: "Y", 3: "RGB", 4: "RGBA"}[1 if image.ndim == 2 else image.shape[2]]
    header = {"compression": exr.ZIP_COMPRESSION, "type": exr.scanlineimage}
    buffer = io.BytesIO()
    exr.File(header, {names: np.ascontiguousarray(image)}).write(buffer)
    return buffer.getvalue()


def _orient(image: NDArray[Any], header: Header) -> NDArray[Any]:
    """Apply an EXIF orientation (1–8) to an image of any depth and channel count."""
    turn = header.orientation
    if turn in (5, 6, 7, 8):
        image = image.swapaxes(0, 1)  # transpose: orientation 5
        turn = {5: 1, 6: 2, 7: 3, 8: 4}[turn]  # then mirror like 1–4
    if turn == 2:
        return image[:, ::-1]
    if turn == 3:
        return image[::-1, ::-1]
    if turn == 4:
        return image[::-1]
    return image
