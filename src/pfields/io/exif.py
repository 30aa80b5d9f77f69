"""The focal length a photo's EXIF block declares, in pixels of the image.

[`exif_focal_length`][pfields.io.exif.exif_focal_length] reads, in order:

1. ``FocalLengthIn35mmFilm``: the focal length of a 36 × 24 mm frame with the same angle of
   view across the diagonal, so ``f = f35 · hypot(W, H) / hypot(36, 24)`` pixels (COLMAP
   uses ``f35 / 35 · max(W, H)``, 2–6 % longer for 3:2 and 4:3 images);
2. ``FocalLength`` (mm) with ``FocalPlaneXResolution`` (sensor pixels per
   ``FocalPlaneResolutionUnit``), at the image's size relative to ``PixelXDimension``;
3. ``FocalLength`` with a sensor width in mm that the caller knows (the long side), so
   ``f = focal_mm / sensor_width_mm · max(W, H)``.

Sizes are the image's as stored (a turn by the EXIF orientation swaps width and height,
which none of the three depends on). A block that cannot be trusted, or values outside
what any camera has, give a one-line ``PFieldsWarning`` and no focal length: never an
error.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings

from .._checks import check_path
from ..errors import InvalidInputError, PFieldsWarning
from ._headers import ExifFocal, HeaderError, exif_focal, inspect

__all__ = ["EXIF_READ_BYTES", "ExifFocalLength", "exif_focal_length"]

#: The most bytes of a file read for its EXIF block (it precedes the pixels).
EXIF_READ_BYTES = 1 << 26

#: The diagonal of a 35 mm film frame (36 × 24 mm).
FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)

#: Focal lengths (mm, 35 mm equivalent or not) outside this range are not believed.
PLAUSIBLE_FOCAL_MM = (1.0, 5000.0)

#: mm per unit of ``FocalPlaneResolutionUnit`` (2: inch, 3: cm, 4: mm, 5: µm).
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}


@dataclasses.dataclass(frozen=True)
class ExifFocalLength:
    """A focal length read from EXIF.

    Attributes
    ----------
    focal_px : float
        In pixels of the image as stored (``width × height``).
    source : str
        For people: which tags it came from (``"FocalLengthIn35mmFilm 26 mm"``, ...).
    """

    focal_px: float
    source: str


def exif_focal_length(
    path: str | os.PathLike[str], *, sensor_width_mm: float | None = None
) -> ExifFocalLength | None:
    """The focal length in pixels that an image file's EXIF block declares.

    Parameters
    ----------
    path : str or PathLike
        A JPEG, PNG, WebP or TIFF file.
    sensor_width_mm : float, optional
        The sensor's long side in mm, for a block with ``FocalLength`` alone.

    Returns
    -------
    ExifFocalLength or None
        None when the file has no EXIF block, no usable focal tags, or one that cannot be
        trusted (then with a one-line ``PFieldsWarning`` naming the file and the reason).

    Raises
    ------
    OSError
        For a file that cannot be read.
    InvalidInputError
        For a ``sensor_width_mm`` that is not a positive number.
    """
    p = check_path("path", path)
    if sensor_width_mm is not None and not (
        isinstance(sensor_width_mm, int | float) and math.isfinite(sensor_width_mm)
        and sensor_width_mm > 0
    ):  # fmt: skip
        raise InvalidInputError(
            f"sensor_width_mm must be a positive number; got {sensor_width_mm!r}"
        )
    with p.open("rb") as handle:
        data = handle.read(EXIF_READ_BYTES)
    try:
        header = inspect(data, orientation=False)
        tags = exif_focal(data)
    except HeaderError as error:
        warnings.warn(f"{p}: EXIF ignored ({error})", PFieldsWarning, stacklevel=2)
        return None
    if tags is None:
        return None
    try:
        return _focal(tags, header.width, header.height, sensor_width_mm)
    except ValueError as error:
        warnings.warn(f"{p}: EXIF focal length ignored ({error})", PFieldsWarning, stacklevel=2)
        return None


def _plausible(name: str, value: float) -> float:
    low, high = PLAUSIBLE_FOCAL_MM
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{name} = {value:g} mm is outside [{low:g}, {high:g}] mm")
    return value


def _focal(
    tags: ExifFocal, width: int, height: int, sensor_width_mm: float | None
) -> ExifFocalLength | None:
    long_side = max(width, height)
    if tags.focal_35mm:  # 0 means "unknown" in EXIF
        f35 = _plausible("FocalLengthIn35mmFilm", float(tags.focal_35mm))
        focal = f35 * math.hypot(width, height) / FULL_FRAME_DIAGONAL_MM
        return ExifFocalLength(focal, f"FocalLengthIn35mmFilm {f35:g} mm")
    if not tags.focal_mm:
        return None
    f_mm = _plausible("FocalLength", tags.focal_mm)
    unit = _UNIT_MM.get(tags.plane_unit or 2)  # the tag's default unit is the inch
    if tags.plane_x_resolution and unit is not None:
        per_mm = tags.plane_x_resolution / unit
        stored = max(tags.pixel_width or 0, tags.pixel_height or 0) or long_side
        focal = f_mm * per_mm * long_side / stored
        sensor = stored / per_mm
        if not 0.5 <= sensor <= 200:  # mm: no camera has a sensor outside this
            raise ValueError(f"FocalPlaneXResolution gives a sensor {sensor:g} mm wide")
        return ExifFocalLength(focal, f"FocalLength {f_mm:g} mm, sensor {sensor:.4g} mm")
    if sensor_width_mm is not None:
        focal = f_mm / sensor_width_mm * long_side
        return ExifFocalLength(focal, f"FocalLength {f_mm:g} mm, sensor {sensor_width_mm:g} mm")
    return None
