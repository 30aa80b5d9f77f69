"""The one registry of camera models, and camera descriptions for files.

Every list of models in pfields — file I/O, calibration, samplers, test strategies, the
command line — is ``MODELS``.
"""

from __future__ import annotations

import reprlib
import types
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from .._backend import is_array, to_numpy
from ..errors import InvalidInputError, InvalidTypeError
from ._base import Camera, check_camera

__all__ = [
    "MODELS",
    "camera_from_dict",
    "dict_from_camera",
    "model_class",
    "register_model",
    "unregister_model",
]

T = TypeVar("T", bound=type[Camera])

_MODELS: dict[str, type[Camera]] = {}

#: Every registered camera model: name → class (read-only; see
#: [`register_model`][pfields.cameras._registry.register_model]).
MODELS: Mapping[str, type[Camera]] = types.MappingProxyType(_MODELS)


def register_model(cls: T) -> T:
    """Register a camera model under ``cls.model`` (usable as a class decorator).

    Parameters
    ----------
    cls : type
        A concrete subclass of [`Camera`][pfields.cameras.Camera] with a ``model`` name.

    Returns
    -------
    type
        ``cls``, registered: it is now in ``MODELS``, files can hold it, calibration,
        samplers, test strategies and the command line offer it.

    Raises
    ------
    InvalidTypeError
        If ``cls`` is not a camera class.
    InvalidInputError
        If another class is registered under the same name.
    """
    if not (isinstance(cls, type) and issubclass(cls, Camera)):
        raise InvalidTypeError(f"cls must be a subclass of pfields.Camera; got {cls!r}")
    name = getattr(cls, "model", None)
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"{cls.__name__} must have a 'model' name (a non-empty str)")
    other = _MODELS.get(name)
    if other is not None and other is not cls:
        raise InvalidInputError(
            f"camera model {name!r} is already registered as {other.__module__}.{other.__name__}"
        )
    _MODELS[name] = cls
    return cls


def unregister_model(name: str) -> None:
    """Remove a model from ``MODELS`` (for tests and plugins that register their own)."""
    if not isinstance(name, str) or name not in _MODELS:
        raise InvalidInputError(f"no camera model {name!r} is registered")
    del _MODELS[name]


def model_class(name: object) -> type[Camera]:
    """The registered class of a model name, or an error listing the registered ones."""
    cls = _MODELS.get(name) if isinstance(name, str) else None
    if cls is None:
        shown = repr(name) if isinstance(name, str | int | float | None) else type(name).__name__
        raise InvalidInputError(
            f"unknown camera model {shown:.80}; expected one of {sorted(_MODELS)}"
        )
    return cls


def dict_from_camera(camera: Camera) -> dict[str, Any]:
    """JSON-ready description of a camera: ``{"model": ..., parameters...}``.

    Parameters
    ----------
    camera : Camera
        Any pfields camera. Angles stay in radians, lengths in pixels. A batch's array
        parameters become lists (``B`` numbers each), read from their host copies
        (tensors of any library and device; 0-d arrays become numbers).

    Returns
    -------
    dict
        Plain Python values; [`camera_from_dict`][pfields.cameras._registry.camera_from_dict]
        inverts it exactly (a batch becomes a NumPy float64 batch of the same values).
    """
    check_camera(camera)
    out: dict[str, Any] = {"model": camera.model}
    for key, value in camera._parameters().items():
        if isinstance(value, Camera):
            value = dict_from_camera(value)
        elif is_array(value):
            value = to_numpy(value).tolist()
        out[key] = value
    return out


#: Deepest nesting of camera descriptions ``camera_from_dict`` rebuilds (a ``warped``
#: camera holds its base; deeper descriptions are refused, not a ``RecursionError``).
CAMERA_MAX_DEPTH = 64


def camera_from_dict(data: Mapping[str, Any]) -> Camera:
    """Rebuild a camera from ``dict_from_camera``'s output.

    A parameter given as a list of more dimensions than one camera's value (``B``
    numbers for ``fx``) becomes a float64 NumPy array: the description of a batch gives
    the batch back.

    Raises
    ------
    InvalidInputError
        For an unknown model or missing or unexpected parameters, or cameras nested more
        than ``CAMERA_MAX_DEPTH`` (64) deep.
    """
    return _camera_from_dict(data, 1)


def _camera_from_dict(data: Mapping[str, Any], depth: int) -> Camera:
    if not isinstance(data, Mapping) or "model" not in data:
        shown = f"keys {sorted(map(str, data))[:8]}" if isinstance(data, Mapping) else None
        raise InvalidInputError(
            "camera description must be a dict with a 'model' key; got "
            f"{shown or type(data).__name__}"
        )
    if depth > CAMERA_MAX_DEPTH:
        raise InvalidInputError(
            f"camera descriptions may nest at most {CAMERA_MAX_DEPTH} cameras deep "
            "(a warped camera holds its base); this one nests deeper"
        )
    params = dict(data)
    name = params.pop("model")
    cls = model_class(name)
    for key, value in params.items():
        if isinstance(value, Mapping) and "model" in value:
            params[key] = _camera_from_dict(value, depth + 1)
        elif _depth(value) > cls._item_ndim(key):
            params[key] = _batch_values(name, key, value)
    try:
        return cls._from_parameters(params)
    except TypeError as error:
        raise InvalidInputError(f"bad parameters for a {name} camera: {error}") from error


def _depth(value: object) -> int:
    """How deeply lists nest at the start of ``value`` (0 for anything but a list)."""
    depth = 0
    while isinstance(value, list):
        depth += 1
        value = value[0] if value else None
    return depth


def _batch_values(model: str, key: str, value: list[Any]) -> Any:
    """A batch parameter's list as a float64 array (an error naming it if it is not one)."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(
            f"bad parameters for a {model} camera: {key} must be a list of numbers; got "
            f"{reprlib.repr(value)}"
        ) from error
