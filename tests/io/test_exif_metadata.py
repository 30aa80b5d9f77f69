"""EXIF metadata that cannot be used (issue 26): the image is read as stored, with a warning.

Real files made with Pillow, then damaged where the damage is metadata only: an orientation
outside 1–8, an EXIF block whose first directory pointer (or entry count) runs past its end,
a block without a byte-order mark. OpenCV and Pillow decode all of them; so must pfields,
giving the stored pixels (what OpenCV decodes) and one warning line naming the file.
"""

from __future__ import annotations

import struct
import warnings
import zlib

import numpy as np
import pytest

import pfields as pf

Image = pytest.importorskip("PIL.Image", reason="Pillow (the reference extra) writes EXIF")
cv2 = pytest.importorskip("cv2")

FORMATS = ["JPEG", "PNG", "WEBP"]


def _stored(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (4, 6, 3)).astype(np.float64)
    return cv2.resize(base, (50, 30), interpolation=cv2.INTER_LINEAR).astype(np.uint8)


def _save(path, orientation: int, fmt: str) -> bytes:
    exif = Image.Exif()
    exif[0x0112] = orientation
    options = {"JPEG": {"quality": 95}, "WEBP": {"lossless": True}}.get(fmt, {})
    Image.fromarray(_stored(orientation)).save(path, format=fmt, exif=exif, **options)
    return path.read_bytes()


def _tiff_at(data: bytes) -> int:
    """Offset of the EXIF block's TIFF header (its byte-order mark)."""
    at = data.find(b"Exif\0\0")
    if at >= 0:
        return at + 6
    for chunk in (b"eXIf", b"EXIF"):  # PNG's and WebP's chunks hold the TIFF structure
        at = data.find(chunk)
        if at >= 0:
            return at + 8 if chunk == b"EXIF" else at + 4
    raise AssertionError("no EXIF block written")


def _fix_png_crc(data: bytes) -> bytes:
    """Recompute the eXIf chunk's CRC (libpng checks it), so only the EXIF is broken."""
    at = data.find(b"eXIf") - 4
    (length,) = struct.unpack(">I", data[at : at + 4])
    body = data[at + 4 : at + 8 + length]
    crc = struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    return data[: at + 8 + length] + crc + data[at + 12 + length :]


def _damage(data: bytes, how: str) -> bytes:
    t = _tiff_at(data)
    e = "<" if data[t : t + 2] == b"II" else ">"
    out = bytearray(data)
    if how == "directory pointer past the end":
        out[t + 4 : t + 8] = struct.pack(e + "I", 0x7FFFFFF0)
    elif how == "entry count past the end":
        (ifd,) = struct.unpack(e + "I", data[t + 4 : t + 8])
        out[t + ifd : t + ifd + 2] = struct.pack(e + "H", 0xFFFF)
    elif how == "no byte-order mark":
        out[t : t + 2] = b"XX"
    return bytes(out)


def _read(path, **kwargs):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        image = pf.read_image(path, **kwargs)
    return image, [str(w.message) for w in record if issubclass(w.category, UserWarning)]


def _opencv_pixels(path) -> np.ndarray:
    flags = cv2.IMREAD_UNCHANGED | cv2.IMREAD_IGNORE_ORIENTATION
    decoded = cv2.imdecode(np.frombuffer(path.read_bytes(), np.uint8), flags)
    assert decoded is not None
    return decoded[..., ::-1]


@pytest.mark.filterwarnings("ignore:Corrupt EXIF data")  # Pillow's own, reading the reference
@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize(
    "how", ["directory pointer past the end", "entry count past the end", "no byte-order mark"]
)
def test_a_broken_exif_block_is_ignored_with_a_warning(tmp_path, fmt, how):
    path = tmp_path / f"broken.{fmt.lower()}"
    data = _damage(_save(path, 6, fmt), how)
    path.write_bytes(_fix_png_crc(data) if fmt == "PNG" else data)
    with Image.open(path) as im:  # Pillow decodes it (and ignores the orientation)
        pillow = np.asarray(im.convert("RGB"))
    image, messages = _read(path)
    assert len(messages) == 1, messages
    assert messages[0].startswith(f"{path}: its EXIF block cannot be read")
    assert "\n" not in messages[0]
    assert image.shape == (30, 50, 3)  # read as stored: not turned
    np.testing.assert_array_equal(image, _opencv_pixels(path))
    assert np.abs(pillow.astype(int) - image.astype(int)).max() <= (2 if fmt == "JPEG" else 0)
    # asked not to apply the orientation, the EXIF block is not read at all: no warning
    raw, quiet = _read(path, exif_orientation=False)
    assert quiet == []
    np.testing.assert_array_equal(raw, image)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("orientation", [0, 9, 255, 65535])
def test_an_orientation_outside_one_to_eight_is_ignored_with_a_warning(tmp_path, fmt, orientation):
    path = tmp_path / f"odd.{fmt.lower()}"
    _save(path, orientation, fmt)
    image, messages = _read(path)
    assert messages == [
        f"{path}: EXIF orientation {orientation} is not one of 1–8: ignored, read as stored"
    ]
    np.testing.assert_array_equal(image, _opencv_pixels(path))
    from PIL import ImageOps

    with Image.open(path) as im:  # Pillow's transpose leaves it as stored too
        reference = np.asarray(ImageOps.exif_transpose(im).convert("RGB"))
    assert reference.shape == image.shape


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("orientation", [1, 6])
def test_a_sound_exif_block_gives_no_warning(tmp_path, fmt, orientation):
    path = tmp_path / f"fine.{fmt.lower()}"
    _save(path, orientation, fmt)
    image, messages = _read(path)
    assert messages == []
    assert image.shape == ((30, 50, 3) if orientation == 1 else (50, 30, 3))
