"""pf.read_image / pf.write_image: formats, depth, RGB order, EXIF orientation, hostile files."""

import io
import struct
import sys
import zlib

import numpy as np
import pytest

import pfields as pf
from pfields.io.images import DEFAULT_MAX_PIXELS, WRITE_FORMATS

LOSSY = {".jpg", ".jpeg", ".hdr"}


def has_openexr():
    try:
        import OpenEXR  # noqa: F401
    except ImportError:
        return False
    return True


def smooth(shape, dtype, rng):
    """A smooth image (JPEG keeps it within a few levels) of a pixel type's range."""
    h, w = shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    planes = [
        np.sin(x / 5 + c) * np.cos(y / 7 - c) for c in range(shape[2] if len(shape) == 3 else 1)
    ]
    t = (np.stack(planes, axis=-1) + 1) / 2 * 0.9 + 0.01 * rng.random((h, w, len(planes)))
    t = t.reshape(shape)
    if np.dtype(dtype).kind == "u":
        return (t * np.iinfo(dtype).max).astype(dtype)
    return (4 * t).astype(dtype)  # HDR values above 1


WRITABLE = [
    (suffix, dtype, channels)
    for suffix, (dtypes, counts) in WRITE_FORMATS.items()
    for dtype in dtypes
    for channels in counts
]


@pytest.mark.parametrize(("suffix", "dtype", "channels"), WRITABLE)
def test_every_written_format_reads_back(tmp_path, suffix, dtype, channels):
    if suffix == ".exr" and not has_openexr():
        pytest.skip("openexr (the exr extra) is not installed")
    rng = np.random.default_rng(0)
    shape = (24, 40) if channels == 1 else (24, 40, channels)
    image = smooth(shape, dtype, rng)
    if suffix == ".webp" and channels == 4:
        image[..., 3] = np.maximum(image[..., 3], 1)  # WebP drops RGB under alpha 0
    path = pf.write_image(tmp_path / f"a{suffix}", image)
    back = pf.read_image(path)
    assert back.shape == image.shape
    expected_dtype = np.float32 if dtype == "float16" else np.dtype(dtype)
    assert back.dtype == expected_dtype
    if suffix == ".hdr":  # RGBE: 8-bit mantissas with a shared exponent per pixel
        bound = image.max(axis=-1, keepdims=True) / 128
        assert (np.abs(back - image) <= bound).all()
    elif suffix in LOSSY:  # JPEG at quality 95 on a smooth image
        assert np.abs(back.astype(int) - image.astype(int)).mean() < 3.0  # swapped channels: ~60
    else:
        np.testing.assert_array_equal(back, image.astype(expected_dtype))


def test_rgb_order_is_kept_and_differs_from_opencv(tmp_path):
    import cv2

    red = np.zeros((2, 3, 3), np.uint8)
    red[..., 0] = 255
    path = pf.write_image(tmp_path / "red.png", red)
    np.testing.assert_array_equal(pf.read_image(path), red)
    assert cv2.imread(str(path))[0, 0].tolist() == [0, 0, 255]  # OpenCV's BGR: the file is red


# -- EXIF orientation -----------------------------------------------------------------------------

#: EXIF orientation → the stored pixels turned upright, with NumPy only (an independent route).
UPRIGHT = {
    1: lambda a: a,
    2: lambda a: a[:, ::-1],
    3: lambda a: np.rot90(a, 2),
    4: lambda a: a[::-1],
    5: lambda a: np.rot90(a[:, ::-1], 1),
    6: lambda a: np.rot90(a, -1),
    7: lambda a: np.rot90(a[:, ::-1], -1),
    8: lambda a: np.rot90(a, 1),
}


def save_with_orientation(path, array, orientation, fmt):
    Image = pytest.importorskip("PIL.Image", reason="Pillow (the reference extra) writes EXIF")
    exif = Image.Exif()
    exif[0x0112] = orientation
    options = {"JPEG": {"quality": 95}, "WEBP": {"lossless": True}}.get(fmt, {})
    Image.fromarray(array).save(path, format=fmt, exif=exif, **options)
    return path


@pytest.mark.parametrize("fmt", ["JPEG", "PNG", "WEBP"])
@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_is_applied(tmp_path, fmt, orientation):
    rng = np.random.default_rng(orientation)
    stored = smooth((30, 50, 3), np.uint8, rng)
    path = save_with_orientation(tmp_path / f"o.{fmt.lower()}", stored, orientation, fmt)
    raw = pf.read_image(path, exif_orientation=False)
    assert raw.shape == (30, 50, 3)
    upright = pf.read_image(path)
    np.testing.assert_array_equal(upright, UPRIGHT[orientation](raw))
    # Pillow's own transpose agrees (the same decoded pixels for the lossless formats).
    from PIL import Image, ImageOps

    reference = np.asarray(ImageOps.exif_transpose(Image.open(path)).convert("RGB"))
    assert reference.shape == upright.shape
    if fmt == "JPEG":
        assert np.abs(reference.astype(int) - upright.astype(int)).max() <= 2
    else:
        np.testing.assert_array_equal(reference, upright)


def test_a_phone_portrait_comes_back_upright(tmp_path):
    """The issue's case: 400×320 stored, Orientation = 6 (rotate 90° clockwise to view)."""
    stored = np.zeros((320, 400, 3), np.uint8)
    stored[:, :40] = (255, 0, 0)  # the stored left edge is the sky: red
    path = save_with_orientation(tmp_path / "phone.jpg", stored, 6, "JPEG")
    image = pf.read_image(path)
    assert image.shape == (400, 320, 3)  # portrait
    assert image[:20, :, 0].mean() > 200  # the sky on top
    assert image[-20:, :, 0].mean() < 50
    assert pf.read_image(path, exif_orientation=False).shape == (320, 400, 3)


def test_orientation_applies_to_16_bit_images(tmp_path):
    rng = np.random.default_rng(3)
    stored = rng.integers(0, 65535, (6, 9), dtype=np.uint16)
    path = pf.write_image(tmp_path / "deep.png", stored)
    data = path.read_bytes()
    exif = b"MM\0*\0\0\0\x08\0\x01" + struct.pack(">HHII", 0x0112, 3, 1, 8 << 16) + b"\0\0\0\0"
    chunk = struct.pack(">I", len(exif)) + b"eXIf" + exif
    chunk += struct.pack(">I", zlib.crc32(b"eXIf" + exif))
    path.write_bytes(data[:33] + chunk + data[33:])  # after IHDR
    image = pf.read_image(path)
    assert image.dtype == np.uint16
    np.testing.assert_array_equal(image, np.rot90(stored, 1))


def test_tiff_with_an_orientation_is_refused(tmp_path):
    path = tmp_path / "o.tif"
    Image = pytest.importorskip("PIL.Image", reason="Pillow (the reference extra) writes EXIF")
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(np.zeros((4, 6), np.uint8)).save(path, format="TIFF", exif=exif)
    raw = path.read_bytes()
    if b"\x12\x01\x03\x00" not in raw:  # this Pillow did not write the tag into IFD0
        pytest.skip("Pillow wrote no Orientation tag")
    with pytest.raises(pf.FileFormatError, match=r"o\.tif: TIFF with Orientation = 6"):
        pf.read_image(path)


# -- hostile and broken files ----------------------------------------------------------------------


def encoded(suffix, shape=(120, 160, 3)):
    import cv2

    rng = np.random.default_rng(1)
    ok, buffer = cv2.imencode(suffix, rng.integers(0, 255, shape, dtype=np.uint8))
    assert ok
    return buffer.tobytes()


@pytest.mark.parametrize("suffix", [".jpg", ".png", ".webp"])
@pytest.mark.parametrize("keep", [0.5, 0.9, -2])
def test_truncated_files_are_refused_by_name(tmp_path, suffix, keep):
    data = encoded(suffix)
    cut = data[: int(len(data) * keep)] if keep > 0 else data[:keep]
    path = tmp_path / f"cut{suffix}"
    path.write_bytes(cut)
    with pytest.raises(pf.FileFormatError, match=rf"cut\{suffix}: truncated"):
        pf.read_image(path)


def test_a_jpeg_with_trailing_data_after_its_end_is_read(tmp_path):
    data = encoded(".jpg")
    path = tmp_path / "motion.jpg"
    path.write_bytes(data + b"\xff\xd8 trailing video or thumbnails \xff" * 10)
    assert pf.read_image(path).shape == (120, 160, 3)


def png_declaring(width, height):
    def chunk(kind, body):
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def jpeg_declaring(width, height):
    data = bytearray(encoded(".jpg", (8, 8, 3)))
    at = data.index(b"\xff\xc0")  # baseline frame header: length, precision, height, width
    data[at + 5 : at + 9] = struct.pack(">HH", height, width)
    return bytes(data)


@pytest.mark.parametrize("make", [png_declaring, jpeg_declaring])
def test_absurd_sizes_are_refused_before_decoding(tmp_path, make):
    path = tmp_path / "bomb.img"
    path.write_bytes(make(60000, 60000))
    with pytest.raises(pf.FileFormatError, match=r"bomb\.img: the header declares 60000×60000"):
        pf.read_image(path)
    assert DEFAULT_MAX_PIXELS < 60000 * 60000
    path.write_bytes(make(300, 200))
    with pytest.raises(pf.FileFormatError, match="more than max_pixels = 1000"):
        pf.read_image(path, max_pixels=1000)


def test_not_images_and_not_files(tmp_path):
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    with pytest.raises(pf.FileFormatError, match=r"notes\.png: not an image file pfields reads"):
        pf.read_image(text)
    with pytest.raises(pf.FileFormatError, match="not a regular file"):
        pf.read_image(tmp_path)
    with pytest.raises(FileNotFoundError):
        pf.read_image(tmp_path / "missing.png")
    for bad in (0, -1, True, 2.5):
        with pytest.raises(pf.InvalidInputError, match="max_pixels"):
            pf.read_image(text, max_pixels=bad)


def test_radiance_layouts_other_than_the_standard_are_refused(tmp_path):
    path = pf.write_image(tmp_path / "a.hdr", np.ones((4, 6, 3), np.float32))
    data = path.read_bytes().replace(b"-Y 4 +X 6", b"+X 6 -Y 4")
    path.write_bytes(data)
    with pytest.raises(pf.FileFormatError, match="pixel order"):
        pf.read_image(path)


def test_exr_needs_its_extra(tmp_path, monkeypatch):
    path = tmp_path / "a.exr"
    if has_openexr():
        pf.write_image(path, np.ones((4, 6, 3), np.float32))
        data = path.read_bytes()
        path.write_bytes(data[: len(data) - 20])
        with pytest.raises(pf.FileFormatError, match=r"a\.exr: truncated or corrupt OpenEXR"):
            pf.read_image(path)
        path.write_bytes(data)
    else:
        path.write_bytes(
            b"v/1\x01\x02\0\0\0dataWindow\0box2i\0" + struct.pack("<i4i", 16, 0, 0, 5, 3)
        )
    monkeypatch.setitem(sys.modules, "OpenEXR", None)
    with pytest.raises(pf.FileFormatError, match=r"pip install 'pfields\[exr\]'"):
        pf.read_image(path)
    with pytest.raises(pf.FileFormatError, match=r"pip install 'pfields\[exr\]'"):
        pf.write_image(tmp_path / "b.exr", np.ones((2, 2), np.float32))


def test_write_refuses_what_the_format_cannot_hold(tmp_path):
    grey = np.zeros((4, 4), np.uint8)
    for name in ("noext", "a.gif", "a.npz"):
        with pytest.raises(pf.FileFormatError, match="cannot write images with suffix"):
            pf.write_image(tmp_path / name, grey)
    with pytest.raises(
        pf.InvalidTypeError, match=r"a \.png image must be uint8 or uint16; got float64"
    ):
        pf.write_image(tmp_path / "a.png", np.zeros((2, 2)))
    with pytest.raises(pf.InvalidTypeError, match=r"float32 goes to \.tif, \.tiff, \.hdr, \.exr"):
        pf.write_image(tmp_path / "a.jpg", np.zeros((2, 2), np.float32))
    with pytest.raises(pf.InvalidInputError, match="1, 3 channel"):
        pf.write_image(tmp_path / "a.jpg", np.zeros((2, 2, 4), np.uint8))
    with pytest.raises(pf.InvalidInputError, match="shape"):
        pf.write_image(tmp_path / "a.png", np.zeros((2, 2, 3, 1), np.uint8))
    with pytest.raises(pf.InvalidInputError, match="≥ 0"):
        pf.write_image(tmp_path / "a.hdr", -np.ones((2, 2, 3), np.float32))
    with pytest.raises(pf.InvalidTypeError, match="numpy array"):
        pf.write_image(tmp_path / "a.png", [[0, 1]])
    assert not any(tmp_path.iterdir())  # nothing half-written
    path = pf.write_image(tmp_path / "UPPER.PNG", grey)  # suffixes are case-insensitive
    np.testing.assert_array_equal(pf.read_image(path), grey)
    single = pf.write_image(tmp_path / "one.png", grey[..., None])
    assert pf.read_image(single).shape == (4, 4)


def test_written_files_get_the_umask(tmp_path):
    import os

    old = os.umask(0o027)
    try:
        path = pf.write_image(tmp_path / "a.png", np.zeros((2, 2), np.uint8))
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o640


def test_opencv_says_nothing_on_stderr(tmp_path, capfd):
    rgba = np.full((4, 4, 4), 200, np.uint8)
    path = pf.write_image(tmp_path / "a.tif", rgba)  # OpenCV warns about its own RGBA TIFFs
    pf.read_image(path)
    cut = tmp_path / "cut.bmp"
    cut.write_bytes(encoded(".bmp")[:-100])
    with pytest.raises(pf.FileFormatError):
        pf.read_image(cut)
    assert capfd.readouterr().err == ""


def test_a_path_must_be_a_path():
    with pytest.raises(pf.InvalidTypeError, match="path must be"):
        pf.read_image(io.BytesIO(b""))
    with pytest.raises(pf.InvalidTypeError, match="path must be"):
        pf.write_image(None, np.zeros((2, 2), np.uint8))
