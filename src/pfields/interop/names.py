"""The names COLMAP, OpenCV, GeoCalib and kornia give pfields' models, read off the conversions.

Importing this module (``import pfields.interop`` does) registers, for
[`pfields.cameras.describe`][pfields.cameras.description.describe] and ``pfields models``:

- ``COLMAP``: the COLMAP models [`camera_from_colmap`][pfields.interop.colmap.camera_from_colmap]
  turns into each pfields model, and the one
  [`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap] writes for a model that no
  COLMAP model reads into (the unified model is written as ``EUCM``);
- ``OpenCV``: ``calib3d`` (``K`` with ``distCoeffs``, as ``cv2.calibrateCamera``) or
  ``fisheye`` (``K`` with ``cv2.fisheye``'s ``D``), as
  [`opencv_from_camera`][pfields.interop.opencv.opencv_from_camera] converts the model;
- ``GeoCalib``: GeoCalib's camera models
  [`camera_from_vector`][pfields.interop.geocalib.camera_from_vector] turns into each;
- ``kornia``: ``PinholeCamera`` for the models
  [`tensors_from_pinhole`][pfields.interop.kornia.tensors_from_pinhole] converts.

Every name comes from calling the conversion on a camera of the model, so the names cannot
drift from what the conversions do.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

from ..cameras import MODELS, IntrinsicCamera
from ..cameras.description import register_names
from ..errors import PFieldsError
from .colmap import COLMAP_MODELS, camera_from_colmap, camera_to_colmap
from .geocalib import GEOCALIB_MODELS, camera_from_vector
from .kornia import tensors_from_pinhole
from .opencv import opencv_from_camera

__all__ = ["OPENCV_MODULES", "interop_names", "register_all"]

#: OpenCV's modules by the fisheye flag of ``opencv_from_camera``.
OPENCV_MODULES = {False: "calib3d", True: "fisheye"}

#: The image size of the cameras the names are read off (any valid size would do).
_WIDTH, _HEIGHT = 64, 48


def _sample(cls: Any) -> IntrinsicCamera:
    """A camera of an intrinsic model: its defaults, a 60° field of view."""
    camera: IntrinsicCamera = cls.from_fov(_WIDTH, _HEIGHT, math.radians(60))
    return camera


def _colmap_params(name: str) -> list[float]:
    """Valid COLMAP parameters of the model ``name``: focal 50, centred, no distortion."""
    values = {"f": 50.0, "fx": 50.0, "fy": 50.0, "cx": _WIDTH / 2, "cy": _HEIGHT / 2}
    values |= {"w": 2.0 * _WIDTH, "h": float(_WIDTH), "alpha": 0.5, "beta": 1.0}
    return [values.get(p, 0.0) for p in COLMAP_MODELS[name]]


def interop_names() -> dict[str, dict[str, tuple[str, ...]]]:
    """Tool → pfields model → the tool's names, from the conversions of each model."""
    colmap: dict[str, list[str]] = {}
    for name in COLMAP_MODELS:
        camera = camera_from_colmap(name, _WIDTH, _HEIGHT, _colmap_params(name))
        colmap.setdefault(camera.model, []).append(name)
    opencv: dict[str, list[str]] = {}
    kornia: dict[str, list[str]] = {}
    intrinsic = [c for c in MODELS.values() if issubclass(c, IntrinsicCamera)]
    for cls in intrinsic:
        sample = _sample(cls)
        with contextlib.suppress(PFieldsError):  # no kornia camera of it
            tensors_from_pinhole(sample)
            kornia[cls.model] = ["PinholeCamera"]
        if cls.model not in colmap:
            with contextlib.suppress(PFieldsError):  # no COLMAP model of it
                colmap[cls.model] = [camera_to_colmap(sample).model]
        try:
            fisheye = opencv_from_camera(sample)[2]
        except PFieldsError:  # no OpenCV model of it
            continue
        opencv[cls.model] = [OPENCV_MODULES[fisheye]]
    geocalib: dict[str, list[str]] = {}
    for name, uses in GEOCALIB_MODELS.items():
        vector = [_WIDTH, _HEIGHT, 50.0, 50.0, _WIDTH / 2, _HEIGHT / 2] + [0.0] * len(uses)
        geocalib.setdefault(camera_from_vector(vector, model=name).model, []).append(name)
    return {
        tool: {model: tuple(names) for model, names in table.items()}
        for tool, table in (
            ("COLMAP", colmap),
            ("OpenCV", opencv),
            ("GeoCalib", geocalib),
            ("kornia", kornia),
        )
    }


def register_all() -> None:
    """Register every tool's names with ``pfields.cameras.description.register_names``."""
    for tool, table in interop_names().items():
        register_names(tool, table)


register_all()
