"""The pixels calibration fits: a regular grid of usable pixels and their weights."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..fields import PerspectiveField
from .problem import F64, Samples

__all__ = ["grid_indices", "make_samples"]


def grid_indices(usable: NDArray[np.bool_], max_pixels: int | None) -> NDArray[np.intp]:
    """Flat indices of the usable pixels on the sampling grid (every pixel if None)."""
    if max_pixels is None:
        return np.flatnonzero(usable)
    count = int(usable.sum())
    stride = max(1, math.isqrt(count // max_pixels)) if count > max_pixels else 1
    while True:
        o = stride // 2
        sub = usable[o::stride, o::stride]
        if int(sub.sum()) <= max_pixels:
            break
        stride += 1
    rows, cols = np.nonzero(sub)
    return (rows * stride + o) * usable.shape[1] + cols * stride + o  # type: ignore[no-any-return]


def make_samples(
    field: PerspectiveField,
    weights: F64 | None,
    mask: NDArray[np.bool_] | None,
    max_pixels: int | None,
    up_weight: float,
) -> Samples:
    """The sampled pixels of a field: the grid of usable pixels, observations, weights.

    ``up_weight`` is ``λ``; per-pixel ``weights`` are normalised to mean 1 over the grid.
    """
    usable = field.valid.copy()
    if mask is not None:
        usable &= mask
    if weights is not None:
        usable &= weights > 0
    idx = grid_indices(usable, max_pixels)
    w = field.shape[1]
    xy = np.stack([idx % w + 0.5, idx // w + 0.5], axis=1).astype(np.float64)
    up = field.up.reshape(-1, 2)[idx].astype(np.float64)
    up /= np.linalg.norm(up, axis=1)[:, None]
    latitude = field.latitude.reshape(-1)[idx].astype(np.float64)
    if weights is None:
        pixel = np.ones(idx.shape[0])
    else:
        pixel = weights.reshape(-1)[idx]
        pixel = pixel / pixel.mean() if pixel.size else pixel
    return Samples(
        xy=xy,
        up=up,
        latitude=latitude,
        sqrt_up=np.sqrt(2 * up_weight * pixel),
        sqrt_latitude=np.sqrt(2 * (1 - up_weight) * pixel),
        weight=pixel,
    )
