"""The work of one view: its camera (a pure function of its name), its image and field."""

from __future__ import annotations

import hashlib
import math
from pathlib import PurePosixPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_finite, float_dtype
from ..cameras import Camera, check_camera, dict_from_camera, general_vfov
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, perspective_field
from ..panorama import Interpolation, render, sample_cameras
from .config import DatasetConfig

__all__ = ["make_view", "view_camera", "view_files", "view_record", "view_stem"]


def view_camera(config: DatasetConfig, panorama_name: str, index: int) -> tuple[Camera, float]:
    """The camera and yaw of one view: a pure function of its arguments.

    Parameters
    ----------
    config : DatasetConfig
        Seed, model, preset and view size.
    panorama_name : str
        The panorama's name: its file name without the suffix (with its folder relative
        to the source for a recursive run, ``area_1/pano_03``).
    index : int
        View index, ``0 ≤ index < views_per_panorama``.

    Returns
    -------
    camera : Camera
        Drawn with [`pfields.sample_cameras`][pfields.sample_cameras] from ``config.preset``.
    yaw : float
        Radians, uniform in ``[−π, π)``.

    Notes
    -----
    The random stream is ``numpy.random.default_rng(SeedSequence([seed, index, *h]))``
    with ``h`` the first 16 bytes of the SHA-256 of the name as four 32-bit words: the
    same view gets the same camera whichever worker renders it, and whichever other
    panoramas are in the folder.
    """
    _check_view(config, panorama_name, index)
    digest = hashlib.sha256(panorama_name.encode("utf-8")).digest()
    words = [int.from_bytes(digest[k : k + 4], "little") for k in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, index, *words]))
    (camera,) = sample_cameras(
        1, rng, model=config.model, preset=config.preset, width=config.width, height=config.height
    )
    yaw = float(rng.uniform(-math.pi, math.pi))
    return camera, yaw


def make_view(
    panorama: NDArray[Any],
    camera: Camera,
    yaw: float,
    *,
    interpolation: Interpolation = "linear",
    field_dtype: str = "float32",
) -> tuple[NDArray[Any], PerspectiveField]:
    """One training pair: the view of ``panorama`` and its exact Perspective Field.

    Parameters
    ----------
    panorama : ndarray, shape (H, W) or (H, W, C)
        Equirectangular panorama (see [`pfields.render`][pfields.render]).
    camera : Camera
        The view's camera.
    yaw : float
        Longitude of the optical axis, radians.
    interpolation : {"nearest", "linear", "cubic"}, optional
        Resampling kernel.
    field_dtype : {"float32", "float64"}, optional
        Float type of the field.

    Returns
    -------
    image : ndarray, shape (h, w) or (h, w, C)
        The view; pixels the camera cannot see hold 0 (NaN for float panoramas) and are
        invalid in the field too.
    field : PerspectiveField
        ``perspective_field(camera)``.
    """
    view = render(panorama, camera, yaw=yaw, interpolation=interpolation)
    return view.image, perspective_field(camera, dtype=float_dtype(field_dtype, "field_dtype"))


def _vfov_deg(camera: Camera) -> float:
    """FoV* in degrees, NaN where it is undefined (a fisheye's disc misses an edge)."""
    try:
        return math.degrees(general_vfov(camera))
    except InvalidInputError:
        return math.nan


def view_files(config: DatasetConfig, panorama_name: str, index: int) -> tuple[str, str | None]:
    """The keys of a view's image and field file (``None`` when fields are not stored)."""
    stem = view_stem(panorama_name, index)
    image = f"images/{stem}.{config.image_format}"
    if config.fields == "none":
        return image, None
    return image, f"fields/{stem}.{'png' if config.fields == 'compact' else 'npz'}"


def view_record(
    config: DatasetConfig, panorama_file: str, index: int, camera: Camera, yaw: float
) -> dict[str, Any]:
    """The manifest entry of a view (radians in ``yaw`` and the camera; degrees in ``_deg``).

    ``panorama_file`` is the panorama's path relative to the source folder (its name is
    that without the suffix).
    """
    _check_view(config, panorama_file, index)
    check_camera(camera)
    yaw = check_finite("yaw", yaw)
    if not PurePosixPath(panorama_file).name:
        raise InvalidInputError(f"panorama_file must name a file (a/b.jpg); got {panorama_file!r}")
    name = str(PurePosixPath(panorama_file).with_suffix(""))
    image, field = view_files(config, name, index)
    return {
        "name": view_stem(name, index),
        "image": image,
        "field": field,
        "panorama": panorama_file,
        "view": index,
        "yaw": yaw,
        "yaw_deg": math.degrees(yaw),
        "roll_deg": math.degrees(camera.roll),
        "pitch_deg": math.degrees(camera.pitch),
        "vfov_deg": _vfov_deg(camera),
        "width": camera.width,
        "height": camera.height,
        "camera": dict_from_camera(camera),
    }


def _check_view(config: object, name: object, index: object) -> None:
    if not isinstance(config, DatasetConfig):
        raise InvalidTypeError(f"config must be a DatasetConfig; got {type(config).__name__}")
    if not isinstance(name, str):
        raise InvalidTypeError(f"the panorama name must be a str; got {type(name).__name__}")
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
        raise InvalidInputError(f"index must be a whole number ≥ 0; got {index!r}")


def view_stem(panorama_name: str, index: int) -> str:
    """The file stem of a view: ``<panorama>_<index:04d>``."""
    return f"{panorama_name}_{index:04d}"
