"""Training losses of the PerspectiveFields networks.

- [`perspective_loss`][pfields.torch.losses.perspective_loss]: the paper's cross-entropy over the up
  bins (72 + the invalid
  class, which is ignored) and the latitude bins (180; pixels without a latitude ignored).
- [`perspective_regression_loss`][pfields.torch.losses.perspective_regression_loss]: the regression
  variant of the ParamNet versions, the
  squared error of unit up vectors plus that of ``sin(latitude)`` over valid pixels (the
  official heads add a multi-scale gradient term, which is not reproduced here).
- [`param_loss`][pfields.torch.losses.param_loss]: ParamNet's L1 on ``(roll, pitch, vfov)/90°`` and
  ``(rel_cx, rel_cy)``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from ..cameras import Camera, general_vfov, principal_point, stack
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, perspective_field
from .bins import LATITUDE_IGNORE, UP_INVALID, encode_latitude_bins, encode_up_bins

__all__ = [
    "field_targets",
    "param_loss",
    "param_targets",
    "perspective_loss",
    "perspective_regression_loss",
]

Target = (
    PerspectiveField
    | Camera
    | Sequence[PerspectiveField]
    | Sequence[Camera]
    | tuple[Tensor, Tensor]
)


def field_targets(
    target: Target, *, device: torch.device | None = None, dtype: torch.dtype = torch.float32
) -> tuple[Tensor, Tensor]:
    """Ground-truth fields as tensors ``up (B, H, W, 2)``, ``latitude (B, H, W)``.

    Parameters
    ----------
    target : PerspectiveField, Camera, a sequence of either, or (Tensor, Tensor)
        - fields: one field ``(H, W)`` or a batch ``(B, H, W)``, of NumPy arrays or of
          tensors (a field of the generic route), or a list of same-size fields;
        - cameras of **any** model: one camera, a batch (``pf.stack``), or a list of
          same-size cameras (models may differ). Their exact fields are computed with
          [`pfields.perspective_field`][pfields.perspective_field] on the generic route,
          in ``dtype`` on ``device``: plain and NumPy cameras are first stacked there (one
          batch per run of one model); a camera whose parameters are already tensors is
          used as it is, on its own device, and the result moved;
        - tensors ``up (B, H, W, 2)`` and ``latitude (B, H, W)``.

        Invalid pixels hold NaN.
    device, dtype : optional
        Where and in which float type to put (and compute) the tensors.

    Returns
    -------
    up : Tensor, shape (B, H, W, 2)
    latitude : Tensor, shape (B, H, W)
        Radians; NaN where the field is not valid. Gradients flow back to tensor inputs
        (tensor fields, camera parameters that record them).
    """
    if isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], Tensor):
        up: Tensor = target[0]
        lat: Tensor = target[1]
        if not isinstance(lat, Tensor):
            raise InvalidTypeError("target latitude must be a Tensor like the up vectors")
        if up.ndim != 4 or up.shape[-1] != 2 or lat.shape != up.shape[:-1]:
            raise InvalidInputError(
                "target tensors must be up (B, H, W, 2) and latitude (B, H, W); "
                f"got {tuple(up.shape)} and {tuple(lat.shape)}"
            )
        return up.to(device=device, dtype=dtype), lat.to(device=device, dtype=dtype)
    given: object = target
    items: list[object] = []
    if isinstance(given, PerspectiveField | Camera):
        items = [given]
    elif isinstance(given, Sequence) and not isinstance(given, str):
        items = list(given)
    if items and all(isinstance(t, Camera) for t in items):
        pairs = _camera_targets(cast(list[Camera], items), device, dtype)
    elif items and all(isinstance(t, PerspectiveField) for t in items):
        pairs = [_field_tensors(f, device, dtype) for f in cast(list[PerspectiveField], items)]
    else:
        raise InvalidTypeError(
            "target must be a PerspectiveField, a camera, a list of either, or (up, latitude) "
            f"tensors; got {type(target).__name__}"
        )
    shapes = sorted({tuple(lat.shape[1:]) for _, lat in pairs})
    if len(shapes) != 1:
        raise InvalidInputError(f"target fields must share one (H, W) shape; got {shapes}")
    if len(pairs) == 1:
        return pairs[0]
    return torch.cat([u for u, _ in pairs]), torch.cat([lat for _, lat in pairs])


def _field_tensors(
    field: PerspectiveField, device: torch.device | None, dtype: torch.dtype
) -> tuple[Tensor, Tensor]:
    """``up (B, H, W, 2)`` and ``latitude (B, H, W)`` of a field ``(H, W)`` or ``(B, H, W)``."""
    if len(field.shape) not in (2, 3):
        raise InvalidInputError(
            f"target fields must be (H, W) or a batch (B, H, W); got shape {field.shape}"
        )
    up, lat = (_tensor(x, device, dtype) for x in (field.up, field.latitude))
    if lat.ndim == 2:
        return up[None], lat[None]
    return up, lat


def _tensor(x: object, device: torch.device | None, dtype: torch.dtype) -> Tensor:
    """``x`` (a tensor, its graph kept, or a NumPy array) as a tensor on ``device``."""
    if isinstance(x, Tensor):
        return x.to(device=device, dtype=dtype)
    return torch.tensor(np.asarray(x), device=device, dtype=dtype)


def _singles(camera: Camera) -> list[Camera]:
    """The plain cameras (parameters Python floats) of one camera or of a batch."""
    if camera.batch_shape:
        return list(camera)
    return [camera] if camera._plain else list(stack([camera]))


def _camera_targets(
    cameras: list[Camera], device: torch.device | None, dtype: torch.dtype
) -> list[tuple[Tensor, Tensor]]:
    """The exact fields of cameras, ``[(up (B, H, W, 2), latitude (B, H, W)), ...]``.

    A camera whose parameters are tensors is used as it is (its graph kept); the others
    are stacked on ``device`` in ``dtype``, one batch per run of cameras of one model.
    """
    sizes = sorted({(c.width, c.height) for c in cameras})
    if len(sizes) != 1:
        raise InvalidInputError(f"target cameras must share one image size; got {sizes}")
    like = torch.empty(0, dtype=dtype, device=device)
    batches: list[Camera] = []
    for tensors, run in itertools.groupby(cameras, key=_has_tensors):
        if tensors:
            batches += run
            continue
        for _, same in itertools.groupby(run, key=type):
            batches.append(stack([c for cam in same for c in _singles(cam)], like=like))
    out = []
    for batch in batches:
        field = perspective_field(batch)
        up, lat = _tensor(field.up, device, dtype), _tensor(field.latitude, device, dtype)
        out.append((up, lat) if batch.batch_shape else (up[None], lat[None]))
    return out


def _has_tensors(camera: Camera) -> bool:
    return isinstance(camera.dtype, torch.dtype)


def _match(name: str, pred: Tensor, channels: int, lat: Tensor) -> None:
    if pred.ndim != 4 or pred.shape[1] != channels or pred.shape[2:] != lat.shape[1:]:
        raise InvalidInputError(
            f"{name} must have shape (B, {channels}, {lat.shape[1]}, {lat.shape[2]}) to match "
            f"the target; got {tuple(pred.shape)}"
        )


def perspective_loss(
    up_logits: Tensor,
    latitude_logits: Tensor,
    target: Target,
    *,
    up_weight: float = 1.0,
    latitude_weight: float = 1.0,
) -> Tensor:
    """The paper's cross-entropy loss on the up and latitude bins.

    Parameters
    ----------
    up_logits : Tensor, shape (B, 73, H, W)
        Scores of the up head.
    latitude_logits : Tensor, shape (B, 180, H, W)
        Scores of the latitude head.
    target : PerspectiveField, Camera, a sequence of either, or (Tensor, Tensor)
        Ground truth at the logits' resolution: fields, or cameras of any model whose
        exact fields are computed on the logits' device in float64 (see
        [`field_targets`][pfields.torch.losses.field_targets]).
    up_weight, latitude_weight : float, optional
        Weights of the two terms (1 and 1 in the official configs).

    Returns
    -------
    Tensor, shape ()
        ``w_up · CE(up) + w_lat · CE(latitude)``, each the mean over the pixels whose label
        is not ignored (up class 72, latitude NaN).
    """
    up, lat = field_targets(target, device=up_logits.device, dtype=torch.float64)
    _match("up_logits", up_logits, UP_INVALID + 1, lat)
    _match("latitude_logits", latitude_logits, 180, lat)
    up_labels = encode_up_bins(torch.nan_to_num(up, nan=0.0))
    lat_labels = encode_latitude_bins(lat)
    loss_up = F.cross_entropy(up_logits, up_labels, ignore_index=UP_INVALID)
    loss_lat = F.cross_entropy(latitude_logits, lat_labels, ignore_index=LATITUDE_IGNORE)
    return up_weight * loss_up + latitude_weight * loss_lat


def perspective_regression_loss(
    up: Tensor,
    sin_latitude: Tensor,
    target: Target,
    *,
    up_weight: float = 1.0,
    latitude_weight: float = 1.0,
) -> Tensor:
    """Regression loss of the ParamNet versions' heads.

    Parameters
    ----------
    up : Tensor, shape (B, 2, H, W)
        Predicted unit up vectors (the head normalises them).
    sin_latitude : Tensor, shape (B, 1, H, W)
        Predicted ``sin(latitude)`` in ``[-1, 1]``.
    target : PerspectiveField, Camera, a sequence of either, or (Tensor, Tensor)
        Ground truth at the prediction's resolution (fields, or cameras of any model
        whose fields are computed on the prediction's device in its dtype; see
        [`field_targets`][pfields.torch.losses.field_targets]).
    up_weight, latitude_weight : float, optional
        Weights of the two terms.

    Returns
    -------
    Tensor, shape ()
        ``w_up · mean ‖u − u*‖² + w_lat · mean (s − sin φ*)²`` over the valid pixels.
    """
    gt_up, gt_lat = field_targets(target, device=up.device, dtype=up.dtype)
    _match("up", up, 2, gt_lat)
    _match("sin_latitude", sin_latitude, 1, gt_lat)
    valid = torch.isfinite(gt_lat) & torch.isfinite(gt_up).all(dim=-1)
    if not bool(valid.any()):
        raise InvalidInputError("target has no valid pixel")
    du = (up.movedim(1, -1) - torch.nan_to_num(gt_up)).pow(2).sum(-1)
    dl = (sin_latitude[:, 0] - torch.sin(torch.nan_to_num(gt_lat))).pow(2)
    return up_weight * du[valid].mean() + latitude_weight * dl[valid].mean()


def param_targets(
    cameras: Camera | Sequence[Camera],
    *,
    dtype: torch.dtype = torch.float32,
    device: torch.device | None = None,
) -> Tensor:
    """ParamNet's regression targets of cameras.

    Parameters
    ----------
    cameras : Camera or sequence of Camera
        Ground-truth cameras of any model: one camera, a batch (``pf.stack``), or a list
        of either.
    dtype : torch.dtype, optional
        Output float type.
    device : torch.device, optional
        Output device. Default: that of the first camera with tensor parameters, else the
        CPU.

    Returns
    -------
    Tensor, shape (B, 5)
        ``(roll, pitch, general vfov) / (π/2)`` and ``(cx/W − 0.5, cy/H − 0.5)``
        (constants: computed per camera on the host, no gradient).
    """
    items = [cameras] if isinstance(cameras, Camera) else list(cameras)
    rows = []
    for item in items:
        if not isinstance(item, Camera):
            raise InvalidTypeError(f"cameras must be pfields cameras; got {type(item).__name__}")
        if device is None and isinstance(item.dtype, torch.dtype):
            device = item.device
        for cam in _singles(item):
            cx, cy = principal_point(cam)
            quarter = math.pi / 2
            rows.append(
                [
                    cam.roll / quarter,
                    cam.pitch / quarter,
                    general_vfov(cam) / quarter,
                    cx / cam.width - 0.5,
                    cy / cam.height - 0.5,
                ]
            )
    return torch.tensor(rows, dtype=dtype, device=device)


def param_loss(pred: Tensor, target: Tensor, *, centered: bool = False) -> Tensor:
    """ParamNet's L1 loss.

    Parameters
    ----------
    pred : Tensor, shape (B, 5)
        Raw network outputs: ``(roll, pitch, vfov)/90°`` and ``(rel_cx, rel_cy)``.
    target : Tensor, shape (B, 5)
        From [`param_targets`][pfields.torch.losses.param_targets].
    centered : bool, optional
        Centred versions do not learn the principal point: its two terms are masked out
        (they still count in the mean, as in the official code).

    Returns
    -------
    Tensor, shape ()
        ``mean |pred − target| · mask``.
    """
    if pred.ndim != 2 or pred.shape[1] != 5 or target.shape != pred.shape:
        raise InvalidInputError(
            f"pred and target must both have shape (B, 5); got {tuple(pred.shape)} and "
            f"{tuple(target.shape)}"
        )
    mask = torch.ones_like(pred)
    if centered:
        mask[:, 3:] = 0.0
    return (F.l1_loss(pred, target.to(pred), reduction="none") * mask).mean()
