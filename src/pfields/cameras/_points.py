"""Points of any array namespace against a camera or a batch: the generic route.

A plain camera (parameters that are numbers) with NumPy points takes the NumPy scalar
path of [`Camera.project`][pfields.cameras.Camera.project]. Everything else — a batch, a
camera whose parameters are tensors, points that are tensors — takes this route, written
once against the array API (``docs/backends.md``): the kernels run in the namespace, dtype
and device of the parameters and the points.

**Broadcasting.** A batch of ``B`` cameras pairs its cameras with the *first* axis of the
points' leading shape: points of shape ``(B, N, 3)`` give each camera its own ``N`` points,
``(1, N, 3)`` give every camera the same ones, and one point ``(3,)`` gives ``(B,)`` results.
Any other first axis is an error (never a silent broadcast of ``(B,)`` against ``(B',)``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._backend import NUMPY, dtype_name, is_array, is_numpy, namespace
from ..errors import InvalidInputError, InvalidTypeError
from ..limits import COORDINATE_LIMIT

__all__ = ["KernelInput", "finish", "kernel_input", "project_any", "unproject_any"]


class KernelInput:
    """Points flattened for the kernels, and how to give the results their shape.

    Attributes
    ----------
    xp : namespace
        The array namespace of the computation.
    camera : Camera
        The camera as the kernels take it (``Camera._for_kernels``).
    components : tuple of arrays
        The coordinates, each of shape ``(B or 1, N)`` for a batch, ``(N,)`` otherwise.
    shape : tuple of int
        The leading shape of the results.
    """

    __slots__ = ("camera", "components", "shape", "xp")

    def __init__(self, xp: Any, camera: Any, components: tuple[Any, ...], shape: tuple[int, ...]):
        self.xp = xp
        self.camera = camera
        self.components = components
        self.shape = shape


def compute_namespace(camera: Any, value: object, name: str) -> tuple[Any, Any, Any]:
    """The namespace, parameter dtype and device of a computation with ``camera`` and ``value``.

    NumPy arrays (and lists) join the namespace of the other side; arrays of two other
    libraries are an error, and so are arrays on two devices.
    """
    arrays = list(camera._array_values())
    sides = [namespace(*arrays)] if arrays else []
    if is_array(value) and not isinstance(value, np.ndarray):
        sides.append(namespace(value))
    foreign = [xp for xp in sides if not is_numpy(xp)]
    if len({xp.__name__ for xp in foreign}) > 1:
        raise InvalidTypeError(
            f"{name} must be an array of the camera's library ({foreign[0].__name__}) or "
            f"NumPy; got {type(value).__module__}.{type(value).__name__}"
        )
    xp = foreign[0] if foreign else NUMPY
    device = camera.device if arrays else getattr(value, "device", "cpu")
    if arrays and is_array(value) and not isinstance(value, np.ndarray):
        found = getattr(value, "device", "cpu")
        if str(found) != str(device):
            raise InvalidInputError(
                f"{name} is on {found}; the camera's parameters are on {device}"
            )
    return xp, camera.dtype if arrays else None, device


def kernel_input(camera: Any, value: object, dim: int, name: str) -> KernelInput:
    """``value`` (shape ``(..., dim)``) as kernel components, broadcast against the batch."""
    xp, camera_dtype, device = compute_namespace(camera, value, name)
    arr: Any
    try:
        if is_array(value) and namespace(value) is xp:
            arr = value  # as given: asarray would copy, or warn about requires_grad
        else:
            arr = xp.asarray(value) if is_numpy(xp) else xp.asarray(value, device=device)
    except (TypeError, ValueError, RuntimeError) as error:
        raise InvalidTypeError(
            f"{name} must be an array of real numbers; got {type(value).__name__}"
        ) from error
    kind = dtype_name(xp, arr.dtype)
    if kind == "bool" or "complex" in kind:
        raise InvalidTypeError(f"{name} must hold real numbers; got dtype {kind}")
    if kind not in ("float32", "float64"):
        if "float" in kind:  # float16, bfloat16
            arr = xp.astype(arr, xp.float64)
        else:
            try:
                arr = xp.astype(arr, xp.float64)
            except (TypeError, ValueError, RuntimeError) as error:
                raise InvalidTypeError(
                    f"{name} must hold real numbers; got dtype {kind}"
                ) from error
    if camera_dtype is not None and camera_dtype != arr.dtype:
        arr = xp.astype(arr, xp.result_type(camera_dtype, arr.dtype))
    if not is_numpy(xp) and str(getattr(arr, "device", device)) != str(device):
        arr = xp.asarray(arr, device=device)
    if arr.ndim == 0 or arr.shape[-1] != dim:
        what = "pixel coordinates (x, y)" if dim == 2 else "3-D points (x, y, z)"
        raise InvalidInputError(
            f"{name} must have shape (..., {dim}) holding {what}; got {tuple(arr.shape)}"
        )
    leading = tuple(int(n) for n in arr.shape[:-1])
    batch = camera.batch_shape
    if batch:
        b = batch[0]
        if not leading:
            leading = (1,)
        if leading[0] not in (1, b):
            raise InvalidInputError(
                f"{name}'s first axis ({leading[0]}) must be 1 or the batch size {b}: a batch "
                f"pairs its cameras with the first axis of the points (shape (B, ..., {dim}), "
                f"or (1, ..., {dim}) for the same points in every camera)"
            )
        n = math.prod(leading[1:])
        flat = xp.reshape(arr, (leading[0], n, dim))
        shape = (b, *leading[1:])
    else:
        flat = xp.reshape(arr, (math.prod(leading), dim))
        shape = leading
    components = tuple(flat[..., k] for k in range(dim))
    kernel = camera._for_kernels(xp, flat.dtype, device)
    return KernelInput(xp, kernel, components, shape)


def finish(xp: Any, values: tuple[Any, ...], valid: Any, shape: tuple[int, ...]) -> tuple[Any, Any]:
    """Stack ``values`` (last axis), NaN and invalid where a value is not finite, shape them."""
    full = xp.broadcast_arrays(*values, valid)
    valid = full[-1]
    for v in full[:-1]:
        valid = valid & xp.isfinite(v)
    out = xp.stack([xp.where(valid, v, xp.nan) for v in full[:-1]], axis=-1)
    return xp.reshape(out, (*shape, len(values))), xp.reshape(valid, shape)


def project_any(camera: Any, points_3d: object) -> tuple[Any, Any]:
    """[`Camera.project`][pfields.cameras.Camera.project] on the generic route."""
    k = kernel_input(camera, points_3d, 3, "points_3d")
    xp = k.xp
    sx, sy, sz = k.components
    # Only the direction matters: scale by the largest component (components beyond
    # 1e±150 would overflow or underflow the kernels' squares).
    largest = xp.maximum(xp.maximum(xp.abs(sx), xp.abs(sy)), xp.abs(sz))
    usable = (largest > 0) & xp.isfinite(largest)
    scale = 1.0 / xp.where(usable, largest, 1.0)
    with np.errstate(all="ignore"):  # the NumPy boundary (docs/backends.md, rule 5)
        x, y, valid = k.camera._project_c(sx * scale, sy * scale, sz * scale)
    return finish(xp, (x, y), valid & usable, k.shape)


def unproject_any(camera: Any, xy: object) -> tuple[Any, Any]:
    """[`Camera.unproject`][pfields.cameras.Camera.unproject] on the generic route."""
    k = kernel_input(camera, xy, 2, "xy")
    xp = k.xp
    x, y = k.components
    inside = (xp.abs(x) <= COORDINATE_LIMIT) & (xp.abs(y) <= COORDINATE_LIMIT)
    x, y = xp.where(inside, x, 0.0), xp.where(inside, y, 0.0)
    with np.errstate(all="ignore"):  # the NumPy boundary (docs/backends.md, rule 5)
        rx, ry, rz, valid = k.camera._unproject_c(x, y)
    norm = xp.sqrt(rx * rx + ry * ry + rz * rz)
    valid = valid & inside & (norm > 0)
    inv = 1.0 / xp.where(valid, norm, 1.0)
    return finish(xp, (rx * inv, ry * inv, rz * inv), valid, k.shape)
