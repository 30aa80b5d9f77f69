"""The files of a dataset: panoramas in, views and fields out, and back.

Images go through [`pfields.read_image`][pfields.read_image] and
[`pfields.write_image`][pfields.write_image]:

- panoramas: every format ``read_image`` reads (8/16-bit PNG, JPEG, TIFF, …; Radiance
  ``.hdr`` and OpenEXR ``.exr`` as float32, the latter with the ``exr`` extra);
- views: ``png`` (8/16 bits as the panorama; float views clipped to [0, 1] and stored as
  16 bits, unseen pixels 0) or ``exr`` (float32, unseen pixels NaN);
- fields: ``npz`` ([`pfields.save_field`][pfields.save_field] with the camera), ``compact``
  (one 16-bit RGB PNG, see [`encode_compact`][pfields.dataset.media.encode_compact]) or
  ``none``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FileFormatError, InvalidInputError
from ..fields import PerspectiveField, check_field
from ..io import read_image, write_image

__all__ = [
    "COMPACT_LATITUDE_ERROR_DEG",
    "COMPACT_UP_ERROR_DEG",
    "UnusablePanorama",
    "decode_compact",
    "encode_compact",
    "exr_view",
    "png_view",
    "read_panorama",
    "write_view",
]

PathLike = str | os.PathLike[str]

_FULL = 65535
#: Largest up-angle error of the compact encoding, degrees: half a step of 2π/65536.
COMPACT_UP_ERROR_DEG = 180.0 / 65536
#: Largest latitude error of the compact encoding, degrees: half a step of π/65534.
COMPACT_LATITUDE_ERROR_DEG = 90.0 / 65534


class UnusablePanorama(FileFormatError):
    """A readable image that is not a panorama the job can use (not 2:1, other pixels)."""


def read_panorama(path: PathLike) -> NDArray[Any]:
    """Read a 2:1 equirectangular panorama (uint8, uint16 or float32).

    Raises
    ------
    UnusablePanorama
        When the image is not 2:1 or has another pixel type (the message is the reason).
    FileFormatError
        When the file is not a readable image.
    """
    p = Path(path)
    image = read_image(p)
    if image.ndim not in (2, 3) or image.size == 0:
        raise UnusablePanorama(f"not an image (shape {image.shape})")
    h, w = image.shape[:2]
    if w != 2 * h:
        raise UnusablePanorama(f"not a 2:1 equirectangular panorama (got {w}×{h} pixels)")
    if image.dtype == np.float64:
        image = image.astype(np.float32)
    if image.dtype not in (np.uint8, np.uint16, np.float32):
        raise UnusablePanorama(f"unsupported pixel type {image.dtype} (need 8/16 bits or float)")
    return image


def png_view(image: NDArray[Any]) -> NDArray[Any]:
    """The pixels a PNG view stores: integers as they are, floats clipped to 16 bits."""
    if image.dtype.kind in "ui":
        return image
    with np.errstate(invalid="ignore"):
        scaled = np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0) * _FULL
    out: NDArray[np.uint16] = np.rint(scaled).astype(np.uint16)
    return out


def exr_view(image: NDArray[Any]) -> NDArray[np.float32]:
    """The pixels an EXR view stores: floats as float32, integers scaled to [0, 1]."""
    out: NDArray[np.float32] = image.astype(np.float32, copy=False)
    if image.dtype.kind in "ui":
        out = out / np.float32(np.iinfo(image.dtype).max)
    return out


def write_view(path: Path, image: NDArray[Any], image_format: str) -> None:
    """Write a view as ``png`` or ``exr`` (see the module docstring)."""
    write_image(path, exr_view(image) if image_format == "exr" else png_view(image))


# -- compact fields ---------------------------------------------------------------------------


def encode_compact(field: PerspectiveField) -> NDArray[np.uint16]:
    """A field as a 16-bit RGB image: up angle, latitude, validity.

    Parameters
    ----------
    field : PerspectiveField, shape (H, W)

    Returns
    -------
    ndarray of uint16, shape (H, W, 3)
        Channel 0: the up vector's angle ``ψ = atan2(u_y, u_x)`` as
        ``round((ψ + π)·65536/2π) mod 65536``; channel 1: the latitude ``φ`` as
        ``1 + round((φ + π/2)·65534/π)`` (1 … 65535); channel 2: 65535 where valid. An
        invalid pixel is 0 in all three channels.

    Notes
    -----
    Decoding ([`decode_compact`][pfields.dataset.media.decode_compact]) is off by at
    most half a step: ``COMPACT_UP_ERROR_DEG``
    = 0.00275° in the up direction and
    ``COMPACT_LATITUDE_ERROR_DEG`` =
    0.00137° in latitude (computed in the field's dtype: exact for float64; float32 adds
    its rounding, ≤ 2e-5°). A PNG reader in any tool gives the three numbers back.
    """
    check_field(field)
    if field.up.ndim != 3:
        raise InvalidInputError(f"a compact field needs shape (H, W); got {field.shape}")
    valid, invalid = field.valid, ~field.valid
    with np.errstate(invalid="ignore"):  # NaN at invalid pixels, replaced below
        angle = np.arctan2(field.up[..., 1], field.up[..., 0])  # in the field's dtype
        angle += math.pi
        angle *= 65536 / (2 * math.pi)
        np.rint(angle, out=angle)
        angle[invalid | (angle >= 65536)] = 0  # ψ = π is ψ = −π
        lat = field.latitude + math.pi / 2
        lat *= 65534 / math.pi
        np.rint(lat, out=lat)
        lat += 1
        lat[invalid] = 0
    out = np.empty((*field.shape, 3), dtype=np.uint16)
    out[..., 0] = angle
    out[..., 1] = np.clip(lat, 0, _FULL)
    out[..., 2] = valid
    out[..., 2] *= _FULL
    return out


def decode_compact(pixels: NDArray[Any], dtype: str = "float32") -> PerspectiveField:
    """The field of an image made by [`encode_compact`][pfields.dataset.media.encode_compact].

    Raises
    ------
    FileFormatError
        When the image is not 16-bit RGB or its channels disagree on validity.
    """
    arr = np.asarray(pixels)
    if arr.dtype != np.uint16 or arr.ndim != 3 or arr.shape[2] != 3:
        raise FileFormatError(
            f"a compact field is a 16-bit RGB image; got {arr.dtype} of shape {arr.shape}"
        )
    valid = arr[..., 2] == _FULL
    if np.any((arr[..., 2] != 0) & ~valid) or np.any(valid & (arr[..., 1] == 0)):
        raise FileFormatError("a compact field's validity channel must be 0 or 65535 everywhere")
    angle = arr[..., 0].astype(np.float64) * (2 * math.pi / 65536) - math.pi
    lat = (arr[..., 1].astype(np.float64) - 1) * (math.pi / 65534) - math.pi / 2
    up = np.stack([np.cos(angle), np.sin(angle)], axis=-1).astype(dtype)
    latitude = lat.astype(dtype)
    up[~valid] = np.nan
    latitude[~valid] = np.nan
    return PerspectiveField(up, latitude, valid)
