"""Camera models: intrinsics plus orientation to gravity, in pixel units.

Every model has ``width``, ``height``, ``roll``, ``pitch``, ``project``, ``unproject``,
``up_direction`` and ``replace``; see :class:`Camera`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidInputError, InvalidTypeError
from ._base import Camera
from .equirectangular import Equirectangular
from .pinhole import Pinhole
from .rotation import camera_from_world, roll_pitch_from_up, up_direction
from .unified import UnifiedSpherical
from .warped import Warped

__all__ = [
    "Camera",
    "Equirectangular",
    "Pinhole",
    "UnifiedSpherical",
    "Warped",
    "camera_from_dict",
    "camera_from_world",
    "camera_to_dict",
    "roll_pitch_from_up",
    "up_direction",
]

_MODELS: dict[str, type[Camera]] = {
    cls.model: cls for cls in (Pinhole, UnifiedSpherical, Equirectangular, Warped)
}


def camera_to_dict(camera: Camera) -> dict[str, Any]:
    """JSON-ready description of a camera: ``{"model": ..., parameters...}``.

    Parameters
    ----------
    camera : Camera
        Any pfields camera. Angles stay in radians, lengths in pixels.

    Returns
    -------
    dict
        Plain Python values; :func:`camera_from_dict` inverts it exactly.
    """
    if not isinstance(camera, Camera):
        raise InvalidTypeError(f"camera must be a pfields camera; got {type(camera).__name__}")
    out: dict[str, Any] = {"model": camera.model}
    for key, value in camera._parameters().items():
        out[key] = camera_to_dict(value) if isinstance(value, Camera) else value
    return out


def camera_from_dict(data: dict[str, Any]) -> Camera:
    """Rebuild a camera from :func:`camera_to_dict`'s output.

    Raises
    ------
    InvalidInputError
        For an unknown model or missing or unexpected parameters.
    """
    if not isinstance(data, dict) or "model" not in data:
        raise InvalidInputError(
            f"camera description must be a dict with a 'model' key; got {data!r}"
        )
    params = dict(data)
    model = params.pop("model")
    cls = _MODELS.get(model)
    if cls is None:
        raise InvalidInputError(
            f"unknown camera model {model!r}; expected one of {sorted(_MODELS)}"
        )
    if cls is Warped and isinstance(params.get("base"), dict):
        params["base"] = camera_from_dict(params["base"])
        params["homography"] = np.asarray(params.get("homography"), dtype=np.float64)
    try:
        return cls(**params)
    except TypeError as error:
        raise InvalidInputError(f"bad parameters for a {model} camera: {error}") from error
