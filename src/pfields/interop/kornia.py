"""kornia's ``PinholeCamera`` ↔ a pfields [`Pinhole`][pfields.Pinhole] batch, without kornia.

``kornia.geometry.camera.PinholeCamera(intrinsics, extrinsics, height, width)`` holds ``B``
cameras as torch tensors (its docstring, kornia 0.7 to 0.9):

- ``intrinsics`` ``(B, 4, 4)``: top-left block ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``
  (kornia reads only that block) with **integer pixel centres** (pixel ``(0, 0)`` centred at
  ``(0, 0)``, as ``create_meshgrid``), so ``cx_pfields = cx_kornia + 0.5``, as OpenCV's;
- ``extrinsics`` ``(B, 4, 4)``: the **world-to-camera** transform ``[R | t]`` (``project``
  computes ``K (R X + t)``), camera frame x right, y down, z forward — pfields' camera frame;
- ``height``, ``width`` ``(B,)``.

pfields' world frame ([conventions](../conventions.md#the-world-frame)) is x right, y
**down along gravity**, z forward, and [`pfields.camera_from_world`][pfields.camera_from_world]
is its ``R`` with ``d_camera = R d_world``. So a pfields camera is kornia's camera with
``R = camera_from_world(roll, pitch, yaw=0)`` and ``t = 0``, and kornia's extrinsics give
a pfields camera's roll and pitch as those of world up ``(0, −1, 0)`` seen by the camera,
``R (0, −1, 0) = −R[:, 1]`` (kornia's world must then have its y axis along gravity). A
pfields camera has no heading or position: kornia's yaw (a rotation about the world's
vertical) and ``t`` do not change roll and pitch and are dropped.

[`tensors_from_pinhole`][pfields.interop.kornia.tensors_from_pinhole] and
[`pinhole_from_tensors`][pfields.interop.kornia.pinhole_from_tensors] convert those tensors
without importing kornia (differentiably: the tensors are built from, and the batch holds,
slices of the same graph); [`to_kornia`][pfields.interop.kornia.to_kornia] and
[`from_kornia`][pfields.interop.kornia.from_kornia] build or read the ``PinholeCamera``
itself (``to_kornia`` needs kornia: ``pip install kornia``). Focal lengths, principal points
and sizes round trip bit for bit (principal points unless adding 0.5 rounds), roll and
pitch through the rotation to ``1e-15`` rad.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._backend import is_array
from ..cameras import Camera, Pinhole, check_camera, stack
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError, MissingDependencyError
from ._arrays import as_array, column, host, one_library, roll_pitch_of_up, whole_size

__all__ = [
    "KORNIA_OFFSET",
    "from_kornia",
    "pinhole_from_tensors",
    "tensors_from_pinhole",
    "to_kornia",
]

#: kornia's pixel centres are integers: pfields coordinate minus kornia coordinate.
KORNIA_OFFSET = OPENCV_OFFSET

#: How far from orthonormal the rotation of an extrinsics may be (float32 rounding).
_ROTATION_TOLERANCE = 1e-5


def tensors_from_pinhole(camera: Camera) -> tuple[Any, Any, Any, Any]:
    """The tensors of kornia's ``PinholeCamera`` of a pinhole batch (or of one camera).

    Parameters
    ----------
    camera : Pinhole
        A batch (``batch_shape (B,)``; torch tensors, NumPy arrays) or one camera (then
        ``B = 1``).

    Returns
    -------
    intrinsics : array, shape (B, 4, 4)
        ``[[fx, 0, cx − 0.5, 0], [0, fy, cy − 0.5, 0], [0, 0, 1, 0], [0, 0, 0, 1]]``.
    extrinsics : array, shape (B, 4, 4)
        World-to-camera ``[[R, 0], [0, 1]]`` with ``R = camera_from_world(roll, pitch, 0)``
        (pfields' world frame: y down along gravity).
    height, width : array, shape (B,)
        The image size, in the parameters' float dtype.

    All in the parameters' namespace, dtype and device (NumPy float64 for numbers),
    attached to their graph: ``kornia.geometry.camera.PinholeCamera(*tensors)``.

    Raises
    ------
    InvalidTypeError
        For a camera that is not a [`Pinhole`][pfields.Pinhole] (kornia's camera has no
        lens distortion).
    """
    cam = _pinhole(camera)
    if not cam.batch_shape:
        cam = _one_batch(cam)
    xp = cam.xp
    zero, one = column(cam, 0.0), column(cam, 1.0)
    fx, fy = column(cam, cam.fx), column(cam, cam.fy)
    cx, cy = column(cam, cam.cx) - KORNIA_OFFSET, column(cam, cam.cy) - KORNIA_OFFSET
    k = [fx, zero, cx, zero, zero, fy, cy, zero, zero, zero, one, zero, zero, zero, zero, one]
    intrinsics = xp.reshape(xp.stack(k, axis=-1), (*cam.batch_shape, 4, 4))
    r = _rotation(cam)
    e = [*r[0], zero, *r[1], zero, *r[2], zero, zero, zero, zero, one]
    extrinsics = xp.reshape(xp.stack(e, axis=-1), (*cam.batch_shape, 4, 4))
    return intrinsics, extrinsics, column(cam, float(cam.height)), column(cam, float(cam.width))


def _rotation(cam: Camera) -> list[list[Any]]:
    """The rows of ``camera_from_world(roll, pitch, 0) = R_roll R_pitch``, from world up.

    With ``a = up_direction = (−sin r cos p, −cos r cos p, sin p)``, ``cos p = |a_xy|``
    (pitch lies in ``[−π/2, π/2]``), ``sin r = −a_x / cos p``, ``cos r = −a_y / cos p``,
    and ``R = [[cos r, sin r cos p, sin r sin p], [−sin r, cos r cos p, cos r sin p],
    [0, −sin p, cos p]]``. Straight up or down (``cos p = 0``), roll 0.
    """
    xp = cam.xp
    up = cam.up_direction
    ax, ay, sp = up[..., 0], up[..., 1], up[..., 2]
    h2 = ax * ax + ay * ay
    level = h2 > 0
    cp = xp.where(level, xp.sqrt(xp.where(level, h2, 1.0)), 0.0)
    safe = xp.where(level, cp, 1.0)
    sr = xp.where(level, -ax / safe, 0.0)
    cr = xp.where(level, -ay / safe, 1.0)
    zero = column(cam, 0.0)
    return [
        [cr, -ax, sr * sp],  # sin r cos p = −a_x
        [-sr, -ay, cr * sp],  # cos r cos p = −a_y
        [zero, -sp, cp],
    ]


def pinhole_from_tensors(intrinsics: Any, extrinsics: Any, height: Any, width: Any) -> Pinhole:
    """A pinhole batch from kornia's ``PinholeCamera`` tensors.

    Parameters
    ----------
    intrinsics : array, shape (B, 4, 4) (or (B, 3, 3))
        kornia's ``K``: ``fx = K[:, 0, 0]``, ``fy = K[:, 1, 1]``, ``cx = K[:, 0, 2] + 0.5``,
        ``cy = K[:, 1, 2] + 0.5``; no skew, third row ``(0, 0, 1)``.
    extrinsics : array, shape (B, 4, 4)
        World-to-camera; its rotation's middle column gives roll and pitch (the world's y
        axis along gravity), its yaw and translation are dropped.
    height, width : array, shape (B,)
        One whole image size for every camera (a batch shares its size).

    Returns
    -------
    Pinhole
        ``batch_shape (B,)``, parameters slices of the tensors (same namespace, dtype,
        device and graph).

    Raises
    ------
    InvalidInputError
        For shapes other than these, a skewed or non-pinhole ``K``, a rotation that is not
        one, or sizes that differ or are not whole (the message names the index).
    InvalidTypeError
        For integer or complex tensors.
    """
    k = as_array("intrinsics", intrinsics)
    e = as_array("extrinsics", extrinsics)
    one_library(intrinsics=k, extrinsics=e)
    if len(k.shape) != 3 or tuple(k.shape[1:]) not in ((3, 3), (4, 4)):
        raise InvalidInputError(f"intrinsics must have shape (B, 4, 4); got {tuple(k.shape)}")
    b = int(k.shape[0])
    if tuple(e.shape) != (b, 4, 4):
        raise InvalidInputError(f"extrinsics must have shape ({b}, 4, 4); got {tuple(e.shape)}")
    hk = host(k)[:, :3, :3]
    zeros = np.stack([hk[:, 0, 1], hk[:, 1, 0], hk[:, 2, 0], hk[:, 2, 1], hk[:, 2, 2] - 1], -1)
    bad = np.flatnonzero(np.any(zeros != 0, -1) | ~np.isfinite(hk).all((1, 2)))
    if bad.size:
        raise InvalidInputError(
            "intrinsics must be pinhole matrices [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; got "
            f"{hk[bad[0]].tolist()} at index {int(bad[0])}"
        )
    r = host(e)[:, :3, :3]
    off = np.abs(np.einsum("bji,bjk->bik", r, r) - np.eye(3)).max((1, 2), initial=0.0)
    bad = np.flatnonzero(~(off <= _ROTATION_TOLERANCE) | (np.linalg.det(r) <= 0))
    if bad.size:
        raise InvalidInputError(
            "extrinsics[:, :3, :3] must be rotations (orthonormal, determinant 1); got "
            f"{r[bad[0]].tolist()} at index {int(bad[0])}"
        )
    w = whole_size("width", as_array("width", width), "width")
    h = whole_size("height", as_array("height", height), "height")
    if np.shape(host(width)) != (b,) or np.shape(host(height)) != (b,):
        raise InvalidInputError(
            f"height and width must have shape ({b},); got {np.shape(host(height))} and "
            f"{np.shape(host(width))}"
        )
    roll, pitch = roll_pitch_of_up(-e[:, 0, 1], -e[:, 1, 1], -e[:, 2, 1])
    return Pinhole(
        w,
        h,
        fx=k[:, 0, 0],
        fy=k[:, 1, 1],
        cx=k[:, 0, 2] + KORNIA_OFFSET,
        cy=k[:, 1, 2] + KORNIA_OFFSET,
        roll=roll,
        pitch=pitch,
    )


def to_kornia(camera: Camera) -> Any:
    """A ``kornia.geometry.camera.PinholeCamera`` of a pinhole batch (torch parameters).

    Parameters
    ----------
    camera : Pinhole
        A batch or one camera whose parameters are torch tensors, or numbers (then float64
        CPU tensors).

    Returns
    -------
    kornia.geometry.camera.PinholeCamera
        ``PinholeCamera(*tensors_from_pinhole(camera))``.

    Raises
    ------
    MissingDependencyError
        When kornia is not installed (``pip install kornia``).
    InvalidTypeError
        For a camera that is not a pinhole, or parameters of another array library.
    """
    cam = _pinhole(camera)
    try:
        import torch
        from kornia.geometry.camera import PinholeCamera
    except ImportError as error:
        raise MissingDependencyError(
            "to_kornia needs kornia (and PyTorch): pip install kornia; "
            "pfields.interop.kornia.tensors_from_pinhole gives its tensors without it",
            extra="kornia",
        ) from error
    if not cam.batch_shape:
        cam = _one_batch(cam, torch.empty(0, dtype=torch.float64))
    tensors = tensors_from_pinhole(cam)
    if not all(isinstance(t, torch.Tensor) for t in tensors):
        raise InvalidTypeError(
            f"camera: kornia's cameras are torch tensors; this one's parameters are "
            f"{type(tensors[0]).__module__.split('.')[0]} arrays (pfields.stack(list(camera), "
            "like=a_tensor) moves them)"
        )
    return PinholeCamera(*tensors)


def from_kornia(camera: Any) -> Pinhole:
    """The pinhole batch of a ``kornia.geometry.camera.PinholeCamera`` (duck-typed).

    Parameters
    ----------
    camera : kornia.geometry.camera.PinholeCamera
        Anything with ``intrinsics``, ``extrinsics``, ``height`` and ``width`` tensors.

    Returns
    -------
    Pinhole
        As [`pinhole_from_tensors`][pfields.interop.kornia.pinhole_from_tensors].
    """
    names = ("intrinsics", "extrinsics", "height", "width")
    if not all(hasattr(camera, n) for n in names):
        raise InvalidTypeError(
            f"camera must be a kornia PinholeCamera (with {', '.join(names)}); got "
            f"{type(camera).__name__}"
        )
    return pinhole_from_tensors(*(getattr(camera, n) for n in names))


def _pinhole(camera: object) -> Pinhole:
    cam = check_camera(camera)
    if not isinstance(cam, Pinhole):
        raise InvalidTypeError(
            f"camera: kornia's PinholeCamera has no lens distortion; a Pinhole camera "
            f"converts, not a {type(cam).__name__} one"
        )
    return cam


#: The batch fields of a pinhole camera (it has no parameters of its own).
_FIELDS = ("fx", "fy", "cx", "cy", "roll", "pitch")


def _one_batch(cam: Pinhole, like: Any = None) -> Pinhole:
    """A batch of one: ``cam`` with ``(1,)`` parameters (0-d arrays keep their graph)."""
    values = {n: getattr(cam, n) for n in _FIELDS}
    if not any(is_array(v) for v in values.values()):
        out: Pinhole = stack([cam], like=like)
        return out
    xp = cam.xp
    one = cam.replace(**{n: xp.reshape(v, (1,)) for n, v in values.items() if is_array(v)})
    assert isinstance(one, Pinhole)
    return one
