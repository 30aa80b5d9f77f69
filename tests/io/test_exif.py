"""EXIF focal lengths of real files written by Pillow; hostile blocks are warnings, never errors."""

from __future__ import annotations

import math
import struct
import warnings

import numpy as np
import pytest

import pfields as pf
from pfields.io.exif import FULL_FRAME_DIAGONAL_MM, exif_focal_length

Image = pytest.importorskip("PIL.Image")

EXIF_IFD = 0x8769
FOCAL_LENGTH, FOCAL_35MM = 0x920A, 0xA405
PLANE_X, PLANE_UNIT = 0xA20E, 0xA210
PIXEL_X, PIXEL_Y = 0xA002, 0xA003


def photo(path, size=(600, 400), tags=None, orientation=None, **save):
    """A photo written by Pillow with the given Exif IFD tags."""
    image = Image.new("RGB", size, (90, 120, 150))
    exif = image.getexif()
    if orientation is not None:
        exif[0x0112] = orientation
    for tag, value in (tags or {}).items():
        exif.get_ifd(EXIF_IFD)[tag] = value
    image.save(path, exif=exif.tobytes(), **save)
    return path


def no_warning(call):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return call()


@pytest.mark.parametrize("suffix", [".jpg", ".png", ".webp"])
def test_the_35mm_equivalent_across_the_diagonal(tmp_path, suffix):
    path = photo(tmp_path / f"p{suffix}", tags={FOCAL_35MM: 28, FOCAL_LENGTH: 4.5})
    focal = no_warning(lambda: exif_focal_length(path))
    # a 3:2 image spans the 36 mm side of the full frame: f = 28 mm · 600 px / 36 mm
    assert math.isclose(focal.focal_px, 28 * 600 / 36, rel_tol=1e-12)
    assert focal.source == "FocalLengthIn35mmFilm 28 mm"


def test_a_4_3_image_is_matched_on_its_diagonal(tmp_path):
    path = photo(tmp_path / "p.jpg", size=(400, 300), tags={FOCAL_35MM: 26})
    focal = exif_focal_length(path)
    # the angle of view across the diagonal: 2·atan(500/(2f)) = 2·atan(43.27/(2·26))
    assert math.isclose(
        math.atan(500 / (2 * focal.focal_px)),
        math.atan(FULL_FRAME_DIAGONAL_MM / (2 * 26)),
        rel_tol=1e-12,
    )


def test_an_orientation_does_not_change_the_focal(tmp_path):
    upright = exif_focal_length(photo(tmp_path / "a.jpg", tags={FOCAL_35MM: 35}))
    turned = exif_focal_length(photo(tmp_path / "b.jpg", tags={FOCAL_35MM: 35}, orientation=6))
    assert upright == turned
    assert pf.read_image(tmp_path / "b.jpg").shape[:2] == (600, 400)  # turned upright


@pytest.mark.parametrize(("unit", "mm"), [(2, 25.4), (3, 10.0), (4, 1.0)])
def test_the_focal_plane_resolution(tmp_path, unit, mm):
    # a 6.4 mm wide sensor of 3200 pixels, the image saved at 600 of them
    per_unit = 3200 / 6.4 * mm
    tags = {FOCAL_LENGTH: 5.2, PLANE_X: per_unit, PLANE_UNIT: unit, PIXEL_X: 3200, PIXEL_Y: 2133}
    focal = exif_focal_length(photo(tmp_path / "p.jpg", tags=tags))
    assert math.isclose(focal.focal_px, 5.2 / 6.4 * 600, rel_tol=1e-9)
    assert "sensor 6.4 mm" in focal.source


def test_a_focal_length_alone_needs_the_sensor_width(tmp_path):
    path = photo(tmp_path / "p.jpg", tags={FOCAL_LENGTH: 18.0})
    assert no_warning(lambda: exif_focal_length(path)) is None
    focal = exif_focal_length(path, sensor_width_mm=23.5)
    assert math.isclose(focal.focal_px, 18 / 23.5 * 600, rel_tol=1e-12)
    with pytest.raises(pf.InvalidInputError, match="sensor_width_mm"):
        exif_focal_length(path, sensor_width_mm=-1.0)


def test_no_exif_or_no_focal_is_none_without_a_warning(tmp_path):
    plain = tmp_path / "plain.jpg"
    Image.new("RGB", (60, 40)).save(plain)
    assert no_warning(lambda: exif_focal_length(plain)) is None
    assert no_warning(lambda: exif_focal_length(photo(tmp_path / "o.jpg", orientation=3))) is None
    assert (
        no_warning(lambda: exif_focal_length(photo(tmp_path / "z.jpg", tags={FOCAL_35MM: 0})))
        is None
    )


# -- hostile blocks --------------------------------------------------------------------------


def tiff_block(entries_ifd0, entries_exif=(), *, exif_offset=None, extra=b""):
    """A little-endian EXIF TIFF structure: IFD0 with the Exif IFD pointer, then the Exif IFD."""
    ifd0_at = 8
    ifd0 = list(entries_ifd0)
    exif_at = ifd0_at + 2 + 12 * (len(ifd0) + 1) + 4
    pointer = exif_at if exif_offset is None else exif_offset
    ifd0.append((EXIF_IFD, 4, 1, struct.pack("<I", pointer)))
    data_at = exif_at + 2 + 12 * len(entries_exif) + 4
    out = b"II*\0" + struct.pack("<I", ifd0_at)
    out += struct.pack("<H", len(ifd0))
    for tag, kind, count, value in sorted(ifd0):
        out += struct.pack("<HHI", tag, kind, count) + value.ljust(4, b"\0")
    out += b"\0\0\0\0"
    out += struct.pack("<H", len(entries_exif))
    for tag, kind, count, value in entries_exif:
        out += struct.pack("<HHI", tag, kind, count) + value.ljust(4, b"\0")
    out += b"\0\0\0\0"
    assert len(out) == data_at
    return out + extra


def jpeg_with_block(path, block):
    """A Pillow JPEG with ``block`` as its APP1 Exif segment."""
    Image.new("RGB", (60, 40), (10, 200, 30)).save(path)
    data = path.read_bytes()
    segment = b"Exif\0\0" + block
    path.write_bytes(
        data[:2] + b"\xff\xe1" + struct.pack(">H", len(segment) + 2) + segment + data[2:]
    )
    return path


#: Where ``tiff_block`` puts ``extra`` when the Exif IFD has one entry (8 + 2 + 12 + 4 for
#: IFD0 with the pointer, then 2 + 12 + 4).
DATA_AT = 44


def rational_at(offset):
    return struct.pack("<I", offset)


HOSTILE = {  # name → (block, what the warning says)
    "pointer past the end": tiff_block([], exif_offset=10_000),
    "directory past the end": tiff_block([], [(FOCAL_35MM, 3, 1, b"\x1a\0")])[:-8],
    "rational past the end": tiff_block([], [(FOCAL_LENGTH, 5, 1, rational_at(10_000))]),
    "zero denominator": tiff_block(
        [], [(FOCAL_LENGTH, 5, 1, rational_at(DATA_AT))], extra=struct.pack("<II", 18, 0)
    ),
    "focal of 0.001 mm": tiff_block(
        [], [(FOCAL_LENGTH, 5, 1, rational_at(DATA_AT))], extra=struct.pack("<II", 1, 1000)
    ),
    "35 mm focal of 60000 mm": tiff_block([], [(FOCAL_35MM, 3, 1, struct.pack("<H", 60000))]),
    "a string for the focal": tiff_block([], [(FOCAL_35MM, 2, 4, b"26mm")]),
    "no byte order": b"XX*\0" + b"\0" * 40,
}


REASONS = {
    "pointer past the end": "directory beyond the end",
    "directory past the end": "directory beyond the end",
    "rational past the end": "value beyond the end",
    "zero denominator": "zero denominator",
    "focal of 0.001 mm": "FocalLength = 0.001 mm is outside",
    "35 mm focal of 60000 mm": "FocalLengthIn35mmFilm = 60000 mm is outside",
    "a string for the focal": "unexpected type 2",
    "no byte order": "byte-order mark",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_block_is_one_warning_and_no_focal(tmp_path, name):
    path = jpeg_with_block(tmp_path / "h.jpg", HOSTILE[name])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert exif_focal_length(path, sensor_width_mm=6.0) is None
    assert len(caught) == 1
    assert issubclass(caught[0].category, pf.PFieldsWarning)
    message = str(caught[0].message)
    assert message.startswith(f"{path}: EXIF")
    assert REASONS[name] in message
    assert "\n" not in message
    if name != "no byte order":  # (read_image's orientation reader refuses that one)
        assert pf.read_image(path).shape == (40, 60, 3)  # the photo itself still reads


def test_the_hand_made_block_is_read_when_it_is_sound(tmp_path):
    # the same builder with sound values: what the hostile cases break is all they break
    block = tiff_block(
        [], [(FOCAL_LENGTH, 5, 1, rational_at(DATA_AT))], extra=struct.pack("<II", 18, 1)
    )
    focal = exif_focal_length(jpeg_with_block(tmp_path / "ok.jpg", block), sensor_width_mm=6.0)
    assert math.isclose(focal.focal_px, 18 / 6 * 60, rel_tol=1e-12)


def test_random_corruptions_never_raise(tmp_path):
    path = photo(tmp_path / "p.jpg", tags={FOCAL_35MM: 28, FOCAL_LENGTH: 4.5, PLANE_X: 500.0})
    data = bytearray(path.read_bytes())
    start = data.index(b"Exif\0\0") + 6
    rng = np.random.default_rng(0)
    for k in range(300):
        corrupt = bytearray(data)
        for at in rng.integers(start, start + 120, size=int(rng.integers(1, 6))):
            corrupt[int(at)] = int(rng.integers(0, 256))
        target = tmp_path / f"c{k % 3}.jpg"
        target.write_bytes(bytes(corrupt))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            focal = exif_focal_length(target)
        assert len(caught) <= 1
        assert focal is None or 0 < focal.focal_px < 1e7
