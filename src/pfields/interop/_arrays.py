"""What the batched conversions (GeoCalib, kornia) share: columns and orientations as arrays.

Every function here takes and returns arrays of one array-API namespace (NumPy, torch, ...)
and keeps the autograd graph: a conversion of a torch batch is differentiable in its
parameters, and a batch made from tensors is differentiable in the tensors.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._backend import dtype_name, is_array, is_float_dtype, namespace, to_numpy
from .._checks import as_float_array
from ..cameras import Camera
from ..errors import InvalidInputError, InvalidTypeError

__all__ = ["as_array", "column", "host", "one_library", "roll_pitch_of_up", "whole_size"]


def as_array(name: str, value: Any) -> Any:
    """``value`` as a float32/float64 array of its own namespace (array-likes: NumPy).

    Raises
    ------
    InvalidTypeError
        For an integer, complex or non-numeric array.
    """
    if not is_array(value):
        return np.asarray(as_float_array(name, value))
    xp = namespace(value)
    if not is_float_dtype(xp, value.dtype):
        raise InvalidTypeError(
            f"{name} must be a float32 or float64 array; got dtype {dtype_name(xp, value.dtype)}"
        )
    return value


def one_library(**arrays: Any) -> Any:
    """The namespace of ``arrays`` (by argument name), which must come from one library.

    Raises
    ------
    InvalidTypeError
        For arrays of two libraries (a NumPy gravity with torch rows, say).
    """
    try:
        return namespace(*arrays.values())
    except TypeError as error:
        kinds = ", ".join(
            f"{n} is a {type(v).__module__.split('.')[0]} array" for n, v in arrays.items()
        )
        raise InvalidTypeError(
            f"{' and '.join(arrays)} must be arrays of one library; {kinds}"
        ) from error


def host(value: Any) -> np.ndarray[Any, Any]:
    """A float64 NumPy copy of a number or an array (cut from any autograd graph)."""
    return np.asarray(to_numpy(value) if is_array(value) else value, dtype=np.float64)


def column(camera: Camera, value: Any) -> Any:
    """A parameter value of ``camera`` as an array of shape ``camera.batch_shape``.

    In the camera's namespace, dtype and device; an array keeps its graph (a 0-d array is
    broadcast), a number becomes a constant.
    """
    xp, shape = camera.xp, camera.batch_shape
    if is_array(value):
        return xp.broadcast_to(value, shape)
    return xp.full(shape, float(value), dtype=camera.dtype, device=camera.device)


def whole_size(name: str, values: Any, what: str) -> int:
    """The one whole number of pixels every element of ``values`` holds (width or height).

    Raises
    ------
    InvalidInputError
        For elements that differ (a batch shares its image size), are not whole or are
        not positive: the message names the index.
    """
    v = host(values).reshape(-1)
    if not v.size:
        raise InvalidInputError(f"{name}: a batch holds at least one camera; got none")
    bad = np.flatnonzero((v != v[0]) | (v != np.round(v)) | ~(v > 0))
    if bad.size:
        i = int(bad[0])
        raise InvalidInputError(
            f"{name}: the {what} of every camera must be one positive whole number of pixels "
            f"(a batch shares its image size); got {v[i]:g} at index {i} and {v[0]:g} at 0"
        )
    return int(v[0])


def roll_pitch_of_up(x: Any, y: Any, z: Any) -> tuple[Any, Any]:
    """Roll and pitch (radians) of camera-frame up directions ``(x, y, z)``, elementwise.

    The arrays' [`roll_pitch_from_up`][pfields.roll_pitch_from_up]: ``roll =
    atan2(−x, −y)`` in ``[−π, π]``, ``pitch = atan2(z, hypot(x, y))`` in ``[−π/2, π/2]``
    (the length of ``(x, y, z)`` does not matter). Straight up or down (``x = y = 0``)
    the roll is 0, and no gradient is NaN there.
    """
    xp = namespace(x, y, z)
    h2 = x * x + y * y
    level = h2 > 0
    horizontal = xp.where(level, xp.sqrt(xp.where(level, h2, 1.0)), 0.0)
    pitch = xp.atan2(z, horizontal)
    roll = xp.atan2(xp.where(level, -x, 0.0), xp.where(level, -y, 1.0))
    return roll, pitch
