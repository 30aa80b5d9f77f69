"""Differentiable pinhole fields from parameter tensors: a thin layer over the cameras.

Every formula lives in [`pfields.cameras`][pfields.cameras]: a camera whose parameters are
torch tensors (shape ``(B,)`` for a batch, [`pfields.stack`][pfields.stack] builds one)
takes the generic route of [`pfields.perspective_field`][pfields.perspective_field], on the
tensors' device and in their dtype, differentiable in every parameter. This module only
packs and unpacks the ``(roll, pitch, f, cx, cy)`` vectors of networks that regress a
pinhole camera; any other model is used directly (``docs/torch.md``).
"""

from __future__ import annotations

from typing import Any, cast

import torch
from torch import Tensor

from ..cameras import Pinhole
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import perspective_field as camera_field

__all__ = ["camera_from_params", "params_from_camera", "perspective_field"]


def _columns(params: object) -> tuple[Tensor, ...]:
    """``(roll, pitch, fx, fy, cx, cy)`` of ``params (..., 5 or 6)``, float, graph kept."""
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


def _pinholes(params: Tensor, height: int, width: int) -> Pinhole:
    """The pinhole batch of ``params (..., 5 or 6)``, flattened to ``(B,)`` tensor parameters."""
    # the camera types its parameters as floats; tensors are what the batch API takes
    roll, pitch, fx, fy, cx, cy = (cast(Any, c.reshape(-1)) for c in _columns(params))
    if roll.shape[0] == 0:
        raise InvalidInputError(
            f"params must hold at least one camera; got shape {tuple(params.shape)}"
        )
    return Pinhole(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch)


def perspective_field(params: Tensor, *, height: int, width: int) -> tuple[Tensor, Tensor]:
    """Differentiable Perspective Field of pinhole cameras given as parameter vectors.

    Parameters
    ----------
    params : Tensor, shape (..., 5) or (..., 6)
        ``(roll, pitch, f, cx, cy)`` or ``(roll, pitch, fx, fy, cx, cy)``: radians for the
        angles, pixels for focal lengths and principal point (pixel centres at ``+0.5``).
        float32 or float64 (integers become float64), on any device; the output has the
        same dtype and device. Each vector must be a valid [`Pinhole`][pfields.Pinhole]
        (``|roll| ≤ 2π``, ``|pitch| ≤ π/2``, ``0 < f ≤ 1e12``, ...): an error names the
        first one that is not, by its index in ``params.reshape(-1, 5 or 6)``.
    height, width : int
        Image size in pixels.

    Returns
    -------
    up : Tensor, shape (..., H, W, 2)
        Unit up vectors in pixel axes; NaN at the pixels where the field is undefined (the
        at most four pixels around a vertical vanishing point in the image, within
        ``ZENITH_TOLERANCE`` of the zenith or nadir).
    latitude : Tensor, shape (..., H, W)
        Radians in ``[-π/2, π/2]``; NaN where ``up`` is.

    Notes
    -----
    The cameras are ``pf.Pinhole(width, height, fx, fy, cx, cy, roll=, pitch=)`` with the
    columns of ``params`` as ``(B,)`` tensors, and the field is
    [`pfields.perspective_field`][pfields.perspective_field] of that batch (the pinhole's
    kernels on the generic route). Gradients flow to ``params`` and stay finite at the
    undefined pixels (mask them out of a loss: ``torch.isfinite(latitude)``).

    Examples
    --------
    >>> import torch
    >>> from pfields import torch as pft
    >>> p = torch.tensor([[0.1, 0.2, 50.0, 32.0, 24.0]], dtype=torch.float64)
    >>> up, lat = pft.perspective_field(p, height=48, width=64)
    >>> tuple(up.shape), tuple(lat.shape)
    ((1, 48, 64, 2), (1, 48, 64))
    """
    field = camera_field(_pinholes(params, height, width))
    lead = tuple(params.shape[:-1])
    up = cast(Tensor, field.up).reshape(*lead, height, width, 2)
    latitude = cast(Tensor, field.latitude).reshape(*lead, height, width)
    return up, latitude


def params_from_camera(camera: Pinhole, *, dtype: torch.dtype = torch.float64) -> Tensor:
    """``(roll, pitch, fx, fy, cx, cy)`` of a pfields [`Pinhole`][pfields.Pinhole] as a tensor.

    Parameters
    ----------
    camera : Pinhole
        One camera (a batch gives ``list(batch)``).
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
    if camera.batch_shape:
        raise InvalidInputError(
            f"camera must be one camera; got a batch of {len(camera)} (list(batch) gives them)"
        )
    values = [camera.roll, camera.pitch, camera.fx, camera.fy, camera.cx, camera.cy]
    return torch.tensor([float(v) for v in values], dtype=dtype)


def camera_from_params(params: Tensor, *, height: int, width: int) -> Pinhole:
    """The plain pfields [`Pinhole`][pfields.Pinhole] of one parameter vector.

    Parameters
    ----------
    params : Tensor, shape (5,) or (6,)
        As in [`perspective_field`][pfields.torch.fields.perspective_field].
    height, width : int
        Image size in pixels.

    Returns
    -------
    Pinhole
        Its parameters are Python floats (detached from any graph); for a camera that keeps
        the graph, pass the tensors to ``pf.Pinhole`` directly.
    """
    if not isinstance(params, Tensor) or params.ndim != 1:
        shape = tuple(params.shape) if isinstance(params, Tensor) else type(params).__name__
        raise InvalidInputError(f"params must have shape (5,) or (6,); got {shape}")
    roll, pitch, fx, fy, cx, cy = (float(c) for c in _columns(params.detach().cpu()))
    return Pinhole(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch)
