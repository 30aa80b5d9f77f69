"""Differentiable Perspective Fields in torch: the pinhole closed form and finite differences.

Both functions follow [`pfields.conventions`][pfields.conventions] exactly: pixel ``(i, j)`` is
sampled at its
centre ``(j + 0.5, i + 0.5)``, world up in the camera frame is
``a = (-sin r cos p, -cos r cos p, sin p)``, up vectors are unit 2-vectors in pixel axes (x
right, y down) and latitudes are radians. They agree with
[`pfields.perspective_field`][pfields.perspective_field]
to ~1e-10 rad in float64 (tests pin it) and are differentiable in every camera parameter.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from ..cameras import Pinhole
from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "camera_from_params",
    "params_from_camera",
    "perspective_field",
    "perspective_field_generic",
    "pinhole_projection",
    "unified_projection",
    "up_direction",
]

Projection = Callable[[Tensor], Tensor]

#: Angular step (radians) of the central difference of
#: [`perspective_field_generic`][pfields.torch.fields.perspective_field_generic].
FINITE_DIFFERENCE_STEP = 1e-5


def _float_tensor(name: str, value: Tensor | float, like: Tensor | None = None) -> Tensor:
    if isinstance(value, Tensor):
        if not value.is_floating_point():
            value = value.to(torch.float64)
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidTypeError(f"{name} must be a float tensor or a number; got {type(value)}")
    dtype = like.dtype if like is not None else torch.float64
    device = like.device if like is not None else None
    return torch.tensor(float(value), dtype=dtype, device=device)


def _size(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InvalidInputError(f"{name} must be a positive int; got {value!r}")
    return value


def up_direction(roll: Tensor, pitch: Tensor) -> Tensor:
    """World up in the camera frame, ``(-sin r cos p, -cos r cos p, sin p)``.

    Parameters
    ----------
    roll, pitch : Tensor, shape (...)
        Radians (broadcast together).

    Returns
    -------
    Tensor, shape (..., 3)
        Unit vectors in camera axes (x right, y down, z forward).
    """
    roll, pitch = torch.broadcast_tensors(roll, pitch)
    cp = torch.cos(pitch)
    return torch.stack([-torch.sin(roll) * cp, -torch.cos(roll) * cp, torch.sin(pitch)], dim=-1)


def _split_params(params: Tensor) -> tuple[Tensor, ...]:
    if not isinstance(params, Tensor):
        raise InvalidTypeError(f"params must be a torch.Tensor; got {type(params).__name__}")
    if params.ndim == 0 or params.shape[-1] not in (5, 6):
        raise InvalidInputError(
            "params must have shape (..., 5) (roll, pitch, f, cx, cy) or (..., 6) "
            f"(roll, pitch, fx, fy, cx, cy); got {tuple(params.shape)}"
        )
    if not params.is_floating_point():
        params = params.to(torch.float64)
    if params.shape[-1] == 5:
        roll, pitch, f, cx, cy = params.unbind(-1)
        return roll, pitch, f, f, cx, cy
    return tuple(params.unbind(-1))


def perspective_field(params: Tensor, *, height: int, width: int) -> tuple[Tensor, Tensor]:
    """Differentiable pinhole Perspective Field (closed form), batched.

    Parameters
    ----------
    params : Tensor, shape (..., 5) or (..., 6)
        ``(roll, pitch, f, cx, cy)`` or ``(roll, pitch, fx, fy, cx, cy)``: radians for the
        angles, pixels for focal lengths and principal point (pixel centres at ``+0.5``).
        float32 or float64 (integers become float64); the output has the same dtype.
    height, width : int
        Image size in pixels.

    Returns
    -------
    up : Tensor, shape (..., H, W, 2)
        Unit up vectors in pixel axes. At the (measure-zero) vertical vanishing point the
        vector is ``(0, 0)`` instead of NaN.
    latitude : Tensor, shape (..., H, W)
        Radians in ``[-π/2, π/2]``.

    Notes
    -----
    With ``xn = (x − cx)/fx``, ``yn = (y − cy)/fy`` and ``a`` the world up,
    ``u ∝ (fx (ax − xn az), fy (ay − yn az))`` (toward the vertical vanishing point ``K a``)
    and ``φ = atan2(q·a, ‖q × a‖)`` with ``q = (xn, yn, 1)`` — the formulas of
    [`pfields.perspective_field`][pfields.perspective_field], written with broadcasting so that
    autograd sees them.

    Examples
    --------
    >>> import torch
    >>> from pfields import torch as pft
    >>> p = torch.tensor([[0.1, 0.2, 50.0, 32.0, 24.0]], dtype=torch.float64)
    >>> up, lat = pft.perspective_field(p, height=48, width=64)
    >>> tuple(up.shape), tuple(lat.shape)
    ((1, 48, 64, 2), (1, 48, 64))
    """
    h = _size("height", height)
    w = _size("width", width)
    roll, pitch, fx, fy, cx, cy = _split_params(params)
    a = up_direction(roll, pitch)
    ax, ay, az = (c[..., None, None] for c in a.unbind(-1))
    fx, fy, cx, cy = (c[..., None, None] for c in (fx, fy, cx, cy))
    dtype, device = params.dtype if params.is_floating_point() else torch.float64, params.device
    xs = torch.arange(w, dtype=dtype, device=device) + 0.5
    ys = torch.arange(h, dtype=dtype, device=device)[:, None] + 0.5
    xn = (xs - cx) / fx  # (..., 1, W)
    yn = (ys - cy) / fy  # (..., H, 1)
    ux = fx * (ax - xn * az)
    uy = fy * (ay - yn * az)
    ux, uy = torch.broadcast_tensors(ux, uy)
    norm = torch.sqrt(ux * ux + uy * uy).clamp_min(torch.finfo(dtype).tiny)
    up = torch.stack([ux / norm, uy / norm], dim=-1)
    # q × a with q = (xn, yn, 1)
    c1 = yn * az - ay
    c2 = ax - xn * az
    c3 = xn * ay - yn * ax
    dot = xn * ax + yn * ay + az
    latitude = torch.atan2(dot, torch.sqrt(c1 * c1 + c2 * c2 + c3 * c3))
    return up, latitude


def params_from_camera(camera: Pinhole, *, dtype: torch.dtype = torch.float64) -> Tensor:
    """``(roll, pitch, fx, fy, cx, cy)`` of a pfields [`Pinhole`][pfields.Pinhole] as a tensor.

    Parameters
    ----------
    camera : Pinhole
        The camera.
    dtype : torch.dtype, optional
        float64 (default) or float32.

    Returns
    -------
    Tensor, shape (6,)
        For [`perspective_field`][pfields.torch.fields.perspective_field] (with
        ``height=camera.height, width=camera.width``).
    """
    if not isinstance(camera, Pinhole):
        raise InvalidTypeError(f"camera must be a pfields Pinhole; got {type(camera).__name__}")
    values = [camera.roll, camera.pitch, camera.fx, camera.fy, camera.cx, camera.cy]
    return torch.tensor(values, dtype=dtype)


def camera_from_params(params: Tensor, *, height: int, width: int) -> Pinhole:
    """The pfields [`Pinhole`][pfields.Pinhole] of one parameter vector.

    Parameters
    ----------
    params : Tensor, shape (5,) or (6,)
        As in [`perspective_field`][pfields.torch.fields.perspective_field].
    height, width : int
        Image size in pixels.

    Returns
    -------
    Pinhole
    """
    if params.ndim != 1:
        raise InvalidInputError(f"params must have shape (5,) or (6,); got {tuple(params.shape)}")
    roll, pitch, fx, fy, cx, cy = (float(v) for v in _split_params(params.detach().cpu()))
    return Pinhole(
        _size("width", width), _size("height", height), fx, fy, cx, cy, roll=roll, pitch=pitch
    )


def pinhole_projection(
    fx: Tensor | float, fy: Tensor | float, cx: Tensor | float, cy: Tensor | float
) -> tuple[Projection, Projection]:
    """Differentiable ``(project, unproject)`` of a pinhole camera, for the generic field.

    Parameters
    ----------
    fx, fy, cx, cy : Tensor or float, shape (...)
        Pixels; tensors broadcast against the leading dimensions of the points.

    Returns
    -------
    project : callable
        ``rays (..., H, W, 3) -> xy (..., H, W, 2)``.
    unproject : callable
        ``xy (..., H, W, 2) -> unit rays (..., H, W, 3)``.
    """
    names = ("fx", "fy", "cx", "cy")
    fx_, fy_, cx_, cy_ = (_float_tensor(n, v) for n, v in zip(names, (fx, fy, cx, cy), strict=True))

    def _b(t: Tensor) -> Tensor:
        return t[..., None, None]

    def project(s: Tensor) -> Tensor:
        sx, sy, sz = s.unbind(-1)
        return torch.stack([_b(fx_) * sx / sz + _b(cx_), _b(fy_) * sy / sz + _b(cy_)], dim=-1)

    def unproject(xy: Tensor) -> Tensor:
        xn = (xy[..., 0] - _b(cx_)) / _b(fx_)
        yn = (xy[..., 1] - _b(cy_)) / _b(fy_)
        xn, yn = torch.broadcast_tensors(xn, yn)
        q = torch.stack([xn, yn, torch.ones_like(xn)], dim=-1)
        return q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)

    return project, unproject


def unified_projection(
    fx: Tensor | float,
    fy: Tensor | float,
    cx: Tensor | float,
    cy: Tensor | float,
    xi: Tensor | float,
) -> tuple[Projection, Projection]:
    """Differentiable ``(project, unproject)`` of the unified spherical (Mei) model.

    Parameters
    ----------
    fx, fy, cx, cy : Tensor or float, shape (...)
        Pixels.
    xi : Tensor or float, shape (...)
        Mirror parameter ``ξ ≥ 0`` (``0`` is the pinhole).

    Returns
    -------
    project, unproject : callable
        As in [`pinhole_projection`][pfields.torch.fields.pinhole_projection];
        ``x = fx·sx/(sz + ξ) + cx`` for unit rays ``s`` and
        the closed-form lift ``λ = (ξ + √(1 + (1−ξ²) r²)) / (1 + r²)`` back. Pixels the model
        cannot unproject give NaN rays.
    """
    names = ("fx", "fy", "cx", "cy", "xi")
    fx_, fy_, cx_, cy_, xi_ = (
        _float_tensor(n, v) for n, v in zip(names, (fx, fy, cx, cy, xi), strict=True)
    )

    def _b(t: Tensor) -> Tensor:
        return t[..., None, None]

    def project(s: Tensor) -> Tensor:
        s = s / torch.linalg.vector_norm(s, dim=-1, keepdim=True)
        sx, sy, sz = s.unbind(-1)
        den = sz + _b(xi_)
        return torch.stack([_b(fx_) * sx / den + _b(cx_), _b(fy_) * sy / den + _b(cy_)], dim=-1)

    def unproject(xy: Tensor) -> Tensor:
        mx = (xy[..., 0] - _b(cx_)) / _b(fx_)
        my = (xy[..., 1] - _b(cy_)) / _b(fy_)
        mx, my = torch.broadcast_tensors(mx, my)
        r2 = mx * mx + my * my
        xi_b = _b(xi_)
        lam = (xi_b + torch.sqrt(1.0 + (1.0 - xi_b * xi_b) * r2)) / (1.0 + r2)
        lam, xi_b = torch.broadcast_tensors(lam, xi_b)
        return torch.stack([lam * mx, lam * my, lam - xi_b], dim=-1)

    return project, unproject


def perspective_field_generic(
    project: Projection,
    unproject: Projection,
    roll: Tensor | float,
    pitch: Tensor | float,
    *,
    height: int,
    width: int,
    step: float = FINITE_DIFFERENCE_STEP,
    dtype: torch.dtype = torch.float64,
) -> tuple[Tensor, Tensor]:
    """Differentiable Perspective Field of any camera model by finite differences.

    Parameters
    ----------
    project : callable
        ``rays (..., H, W, 3) -> xy (..., H, W, 2)``, differentiable torch code (e.g. from
        [`pinhole_projection`][pfields.torch.fields.pinhole_projection] or
        [`unified_projection`][pfields.torch.fields.unified_projection]).
    unproject : callable
        ``xy (H, W, 2) -> unit rays (..., H, W, 3)``.
    roll, pitch : Tensor or float, shape (...)
        Radians; the batch shape must broadcast with that of the rays.
    height, width : int
        Image size in pixels.
    step : float, optional
        Angular step ``h`` of the central difference (radians); error ``O(h²)``.
    dtype : torch.dtype, optional
        dtype of the pixel grid passed to ``unproject`` (float64 by default).

    Returns
    -------
    up : Tensor, shape (..., H, W, 2)
        Unit up vectors in pixel axes.
    latitude : Tensor, shape (..., H, W)
        Radians.

    Notes
    -----
    For the unit ray ``r`` of each pixel and the world up ``a``, ``t̂`` is the unit tangent
    ``a − (a·r) r``; the up vector is ``P(normalize(r + h t̂)) − P(normalize(r − h t̂))``
    normalised, and ``φ = atan2(r·a, ‖r × a‖)`` (DESIGN.md §2). The dtype is that of the rays.
    """
    h = _size("height", height)
    w = _size("width", width)
    if not step > 0:
        raise InvalidInputError(f"step must be > 0 radians; got {step}")
    xs = torch.arange(w, dtype=dtype) + 0.5
    ys = torch.arange(h, dtype=dtype) + 0.5
    grid = torch.stack(torch.meshgrid(xs, ys, indexing="xy"), dim=-1)  # (H, W, 2)
    r = unproject(grid)
    roll_t = _float_tensor("roll", roll, r)
    pitch_t = _float_tensor("pitch", pitch, r)
    a = up_direction(roll_t, pitch_t).to(r.dtype)[..., None, None, :]
    r, a = torch.broadcast_tensors(r, a)
    cross = torch.linalg.cross(r, a, dim=-1)
    sine = torch.linalg.vector_norm(cross, dim=-1)
    dot = (r * a).sum(-1)
    latitude = torch.atan2(dot, sine)
    tangent = a - dot[..., None] * r
    tangent = tangent / torch.linalg.vector_norm(tangent, dim=-1, keepdim=True).clamp_min(
        torch.finfo(r.dtype).tiny
    )
    forward = r + step * tangent
    backward = r - step * tangent
    forward = forward / torch.linalg.vector_norm(forward, dim=-1, keepdim=True)
    backward = backward / torch.linalg.vector_norm(backward, dim=-1, keepdim=True)
    d = project(forward) - project(backward)
    norm = torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp_min(torch.finfo(r.dtype).tiny)
    return d / norm, latitude
