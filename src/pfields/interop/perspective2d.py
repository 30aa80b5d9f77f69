"""The official PerspectiveFields code (``perspective2d``) ↔ pfields.

Conventions of ``jinlinyi/PerspectiveFields`` (read from ``perspective2d/utils/panocam.py``,
``perspective2d/utils/utils.py`` and the gravity and latitude heads):

- angles in **degrees**: ``roll``, ``pitch`` (their "elevation"), ``vfov``, ``general_vfov``;
  their roll and pitch have the same signs as pfields' (their latitude is
  ``asin(q · a) / |q|`` with pfields' world up ``a(roll, pitch)``, and their up vectors point
  at the same vertical vanishing point);
- ``rel_focal = f / H`` (one focal length: square pixels);
- ``rel_cx = cx / W − 0.5``, ``rel_cy = cy / H − 0.5``, with ``cx, cy`` measured in pfields'
  frame (pixel centres at ``+0.5``: their up-vector generator samples
  ``linspace(−W/2 + 0.5, W/2 − 0.5, W) + W/2``);
- ``vfov = 2·atan(H / (2 f))`` whatever the principal point; ``general_vfov`` is FoV*, the
  angle between the rays through ``(W/2, 0)`` and ``(W/2, H)``;
- network outputs ``pred_gravity_original``, shape ``(2, H, W)``, unit up vectors
  ``(x right, y down)`` channel-first, and ``pred_latitude_original``, shape ``(H, W)``, in
  degrees.

**Their latitude ground truth is not sampled at pixel centres.** ``get_lat_general`` samples
``x − cx ∈ linspace(−cx, W − cx, W)`` and ``y − cy ∈ linspace(−cy, H − cy, H)``, i.e. the
points ``(j·W/(W−1), i·H/(H−1))``, from edge to edge, while their up vectors (and every
pfields field) use the centres ``(j + 0.5, i + 0.5)``.
[`latitude_grid`][pfields.interop.perspective2d.latitude_grid] gives their
points, so ``perspective_at(camera, latitude_grid(W, H))`` reproduces their latitude maps and
[`ground_truth_field`][pfields.interop.perspective2d.ground_truth_field] their whole ground truth.
On small images the two samplings differ
by up to about one degree (half a pixel of latitude at the image edges).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .._checks import as_float_array, check_finite, check_image_size, check_size, float_dtype
from ..cameras import Camera, Pinhole, focal_from_general_vfov, general_vfov
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, check_field, perspective_at, perspective_field

__all__ = [
    "CameraParams",
    "camera_from_params",
    "field_from_prediction",
    "ground_truth_field",
    "latitude_grid",
    "params_from_camera",
    "prediction_from_field",
]

FloatArray = NDArray[np.floating[Any]]


@dataclasses.dataclass(frozen=True)
class CameraParams:
    """A pinhole camera in PerspectiveFields' parameters (see ``params_from_camera``).

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    roll_deg, pitch_deg : float
        Degrees, their signs (the same as pfields').
    rel_focal : float
        ``f / H``.
    vfov_deg : float
        ``2·atan(H / (2 f))`` in degrees.
    general_vfov_deg : float
        FoV* in degrees (angle between the rays through ``(W/2, 0)`` and ``(W/2, H)``).
    rel_cx, rel_cy : float
        ``cx / W − 0.5`` and ``cy / H − 0.5`` (pixel centres at ``+0.5``).
    """

    width: int
    height: int
    roll_deg: float
    pitch_deg: float
    rel_focal: float
    vfov_deg: float
    general_vfov_deg: float
    rel_cx: float
    rel_cy: float

    def as_dict(self) -> dict[str, float | int]:
        """Every attribute as a plain Python value."""
        return dataclasses.asdict(self)


def camera_from_params(
    *,
    width: int,
    height: int,
    roll_deg: float,
    pitch_deg: float,
    rel_focal: float | None = None,
    vfov_deg: float | None = None,
    general_vfov_deg: float | None = None,
    rel_cx: float = 0.0,
    rel_cy: float = 0.0,
) -> Pinhole:
    """A pfields pinhole from PerspectiveFields' camera parameters.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    roll_deg, pitch_deg : float
        Degrees (their ``roll`` and ``pitch``/``elevation``; same signs as pfields').
    rel_focal, vfov_deg, general_vfov_deg : float
        Exactly one of: the focal length over the image height; the vfov
        ``2·atan(H / (2 f))`` in degrees; FoV* in degrees (see
        [`pfields.general_vfov`][pfields.general_vfov]).
    rel_cx, rel_cy : float, optional
        ``cx / W − 0.5`` and ``cy / H − 0.5``; default a centred principal point.

    Returns
    -------
    Pinhole
        Square pixels, ``cx = (rel_cx + 0.5)·W``, ``cy = (rel_cy + 0.5)·H``, roll and pitch
        in radians.

    Raises
    ------
    InvalidInputError
        When not exactly one focal parameter is given, or it is out of range.

    Notes
    -----
    FoV* is converted in closed form (the official code solves it numerically with
    ``fsolve``). Their ``general_vfov`` helper is called with ``rel_cx`` relative to the
    width where its formula expects an offset relative to the height; this module uses the
    geometric definition, and the two agree when ``rel_cx = 0`` or ``W = H``.

    Examples
    --------
    >>> from pfields.interop import perspective2d
    >>> cam = perspective2d.camera_from_params(
    ...     width=640, height=480, roll_deg=5, pitch_deg=-10, vfov_deg=60, rel_cx=0.05
    ... )
    >>> round(cam.fy, 3), cam.cx
    (415.692, 352.0)
    """
    w = check_size("width", width)
    h = check_size("height", height)
    roll_d = check_finite("roll_deg", roll_deg)
    if not -360.0 <= roll_d <= 360.0:
        raise InvalidInputError(f"roll_deg must lie in [-360, 360] degrees; got {roll_d:g}")
    roll = math.radians(roll_d)
    pitch_d = check_finite("pitch_deg", pitch_deg)
    if not -90.0 <= pitch_d <= 90.0:
        raise InvalidInputError(f"pitch_deg must lie in [-90, 90] degrees; got {pitch_d:g}")
    cx = (check_finite("rel_cx", rel_cx) + 0.5) * w
    cy = (check_finite("rel_cy", rel_cy) + 0.5) * h
    given = {
        k: v
        for k, v in (
            ("rel_focal", rel_focal),
            ("vfov_deg", vfov_deg),
            ("general_vfov_deg", general_vfov_deg),
        )
        if v is not None
    }
    if len(given) != 1:
        raise InvalidInputError(
            "give exactly one of rel_focal, vfov_deg, general_vfov_deg; got "
            f"{sorted(given) or 'none'}"
        )
    name, value = next(iter(given.items()))
    v = check_finite(name, value)
    if name == "rel_focal":
        if v <= 0:
            raise InvalidInputError(f"rel_focal must be > 0 (focal / height); got {v:g}")
        f = v * h
    else:
        if not 0.0 < v < 180.0:
            raise InvalidInputError(f"{name} must lie in (0, 180) degrees; got {v:g}")
        if name == "vfov_deg":
            f = h / (2.0 * math.tan(math.radians(v) / 2.0))
        else:
            f = focal_from_general_vfov(math.radians(v), w, h, cx, cy)
    return Pinhole(w, h, f, f, cx, cy, roll=roll, pitch=math.radians(pitch_d))


def params_from_camera(camera: Pinhole) -> CameraParams:
    """PerspectiveFields' parameters of a pfields pinhole.

    Parameters
    ----------
    camera : Pinhole
        With square pixels (``fx = fy`` to 1e-9 relative): their model has one focal.

    Returns
    -------
    CameraParams
        Degrees, ``rel_focal = fy / H``, ``rel_cx = cx / W − 0.5``, ``rel_cy = cy / H − 0.5``.

    Raises
    ------
    InvalidTypeError
        For a camera that is not a [`Pinhole`][pfields.Pinhole].
    InvalidInputError
        For non-square pixels.
    """
    if not isinstance(camera, Pinhole):
        raise InvalidTypeError(
            f"camera must be a Pinhole (PerspectiveFields' parameters describe a pinhole); got "
            f"{type(camera).__name__}"
        )
    if abs(camera.fx - camera.fy) > 1e-9 * camera.fy:
        raise InvalidInputError(
            f"PerspectiveFields' cameras have square pixels; got fx = {camera.fx:g}, "
            f"fy = {camera.fy:g}"
        )
    return CameraParams(
        width=camera.width,
        height=camera.height,
        roll_deg=math.degrees(camera.roll),
        pitch_deg=math.degrees(camera.pitch),
        rel_focal=camera.fy / camera.height,
        vfov_deg=math.degrees(camera.vfov),
        general_vfov_deg=math.degrees(general_vfov(camera)),
        rel_cx=camera.cx / camera.width - 0.5,
        rel_cy=camera.cy / camera.height - 0.5,
    )


def latitude_grid(width: int, height: int, dtype: DTypeLike = np.float64) -> FloatArray:
    """The points at which PerspectiveFields samples its latitude ground truth.

    Parameters
    ----------
    width, height : int
        Image size in pixels, each in ``[1, 32766]``, at most ``2**28`` pixels
        (``pfields.limits.MAX_PIXELS``, as a camera).
    dtype : {float64, float32}, optional

    Returns
    -------
    xy : ndarray, shape (height, width, 2)
        pfields pixel coordinates ``xy[i, j] = (j·W/(W−1), i·H/(H−1))``: the edge-to-edge
        grid ``x − cx = linspace(−cx, W − cx, W)`` of their ``get_lat_general`` (for a size
        of 1, the single point 0). Pass it to [`pfields.perspective_at`][pfields.perspective_at].

    Examples
    --------
    >>> from pfields.interop import perspective2d
    >>> perspective2d.latitude_grid(3, 2)[..., 0].tolist()
    [[0.0, 1.5, 3.0], [0.0, 1.5, 3.0]]
    """
    w, h = check_image_size(width, height)
    dt = float_dtype(dtype)
    xy = np.empty((h, w, 2), dtype=dt)
    xy[..., 0] = np.linspace(0.0, float(w), w)[None, :]
    xy[..., 1] = np.linspace(0.0, float(h), h)[:, None]
    return xy


def ground_truth_field(camera: Camera, *, dtype: DTypeLike = np.float64) -> PerspectiveField:
    """The field PerspectiveFields' data pipeline would make for a camera.

    Parameters
    ----------
    camera : Camera
        Usually a [`Pinhole`][pfields.Pinhole] (their generators are pinhole formulas); any
        model works.
    dtype : {float64, float32}, optional

    Returns
    -------
    PerspectiveField, shape (H, W)
        Up vectors at pixel centres (as their ``get_up_general``) and latitudes at
        [`latitude_grid`][pfields.interop.perspective2d.latitude_grid] (as their
        ``get_lat_general``); valid where both are.
    """
    field = perspective_field(camera, dtype=dtype)
    latitude = perspective_at(camera, latitude_grid(camera.width, camera.height, dtype))
    valid = field.valid & latitude.valid
    up = np.where(valid[..., None], field.up, np.nan).astype(field.dtype, copy=False)
    lat = np.where(valid, latitude.latitude, np.nan).astype(field.dtype, copy=False)
    return PerspectiveField.unchecked(up, lat, valid)


def field_from_prediction(gravity: ArrayLike, latitude_deg: ArrayLike) -> PerspectiveField:
    """A [`PerspectiveField`][pfields.PerspectiveField] from PerspectiveFields' network outputs.

    Parameters
    ----------
    gravity : array_like, shape (2, H, W)
        ``pred_gravity_original``: up vectors (x right, y down), channel first. Need not
        be unit length. A torch tensor works after ``.cpu().numpy()``.
    latitude_deg : array_like, shape (H, W)
        ``pred_latitude_original``, degrees (their ``pred_latitude_original_mode`` is
        ``"deg"``).

    Returns
    -------
    PerspectiveField, shape (H, W)
        Latitude in radians; pixels with non-finite values are invalid. float32 inputs
        stay float32.
    """
    g = as_float_array("gravity", gravity)
    lat = as_float_array("latitude_deg", latitude_deg)
    if g.ndim != 3 or g.shape[0] != 2:
        hint = " — is it channel-last? use np.moveaxis(g, -1, 0)" if g.shape[-1:] == (2,) else ""
        raise InvalidInputError(f"gravity must have shape (2, H, W); got {g.shape}{hint}")
    if lat.shape != g.shape[1:]:
        raise InvalidInputError(
            f"latitude_deg must have shape {g.shape[1:]} to match gravity {g.shape}; "
            f"got {lat.shape}"
        )
    dt = np.result_type(g.dtype, lat.dtype)
    return PerspectiveField(np.moveaxis(g, 0, -1).astype(dt), np.radians(lat).astype(dt))


def prediction_from_field(field: PerspectiveField) -> tuple[FloatArray, FloatArray]:
    """PerspectiveFields' output arrays from a field: the inverse of ``field_from_prediction``.

    Parameters
    ----------
    field : PerspectiveField, shape (H, W)

    Returns
    -------
    gravity : ndarray, shape (2, H, W)
        Unit up vectors, channel first; NaN where invalid.
    latitude_deg : ndarray, shape (H, W)
        Degrees; NaN where invalid.
    """
    check_field(field, image=True)
    gravity = np.ascontiguousarray(np.moveaxis(field.up, -1, 0))
    return gravity, np.degrees(field.latitude)
