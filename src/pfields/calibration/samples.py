"""The pixels calibration fits: a regular grid of usable pixels and their weights."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..fields import PerspectiveField
from .problem import F64, Samples

__all__ = ["grid_indices", "make_samples", "sampling_grid", "thin_grid"]


def grid_indices(usable: NDArray[np.bool_], max_pixels: int | None) -> NDArray[np.intp]:
    """Flat indices of the usable pixels on the sampling grid (every pixel if None)."""
    return sampling_grid(usable, max_pixels)[0]


def sampling_grid(
    usable: NDArray[np.bool_], max_pixels: int | None
) -> tuple[NDArray[np.intp], int, int]:
    """Flat indices of the usable pixels on the grid, the grid's stride and offset.

    The grid is every ``s``-th row and column starting at ``o = s // 2``; ``s`` is the
    first stride, counting up from ``⌊√(n / max_pixels)⌋`` for ``n`` usable pixels, whose
    grid holds at most ``max_pixels`` usable pixels (``s = 1`` for None).
    """
    if max_pixels is None:
        return np.flatnonzero(usable), 1, 0
    count = int(usable.sum())
    stride = max(1, math.isqrt(count // max_pixels)) if count > max_pixels else 1
    while True:
        o = stride // 2
        sub = usable[o::stride, o::stride]
        if int(sub.sum()) <= max_pixels:
            break
        stride += 1
    rows, cols = np.nonzero(sub)
    flat: NDArray[np.intp] = (rows * stride + o) * usable.shape[1] + cols * stride + o
    return flat, stride, o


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
    idx, stride, offset = sampling_grid(usable, max_pixels)
    h, w = field.shape
    shape = (len(range(offset, h, stride)), len(range(offset, w, stride)))
    if idx.shape[0] == h * w:  # every pixel: no gathering, the grid is the image
        rows_grid = np.repeat(np.arange(h, dtype=np.intp), w)
        cols_grid = np.tile(np.arange(w, dtype=np.intp), h)
        rows, cols = rows_grid, cols_grid
        up = field.up.reshape(-1, 2).astype(np.float64)
        latitude = field.latitude.reshape(-1).astype(np.float64)
    else:
        rows, cols = np.divmod(idx, w)
        rows_grid, cols_grid = (rows - offset) // stride, (cols - offset) // stride
        up = field.up.reshape(-1, 2)[idx].astype(np.float64)
        latitude = field.latitude.reshape(-1)[idx].astype(np.float64)
    xy = np.empty((idx.shape[0], 2))
    np.add(cols, 0.5, out=xy[:, 0])
    np.add(rows, 0.5, out=xy[:, 1])
    # a valid pixel's up is unit to its dtype's rounding: no overflow or underflow to guard
    up /= np.sqrt(up[:, 0] * up[:, 0] + up[:, 1] * up[:, 1])[:, None]
    if weights is None:
        pixel = np.ones(idx.shape[0])
        sqrt_up = np.full(idx.shape[0], math.sqrt(2 * up_weight))
        sqrt_latitude = np.full(idx.shape[0], math.sqrt(2 * (1 - up_weight)))
    else:
        pixel = weights.reshape(-1)[idx]
        pixel = pixel / pixel.mean() if pixel.size else pixel
        sqrt_up = np.sqrt(2 * up_weight * pixel)
        sqrt_latitude = np.sqrt(2 * (1 - up_weight) * pixel)
    grid = np.stack([rows_grid, cols_grid], axis=1)
    return Samples(
        xy=xy,
        up=up,
        latitude=latitude,
        sqrt_up=sqrt_up,
        sqrt_latitude=sqrt_latitude,
        weight=pixel,
        grid=grid,
        grid_shape=shape,
        stride=stride,
    )


def thin_grid(samples: Samples, max_pixels: int) -> tuple[Samples, NDArray[np.intp]]:
    """Every ``s``-th point of the samples' grid (offset ``s // 2``), at most ``max_pixels``.

    ``s`` counts up from ``⌊√(N / max_pixels)⌋``, as in ``sampling_grid``. Returns the
    thinned samples (on their own, coarser grid) and their indices in ``samples``.
    """
    assert samples.grid is not None
    assert samples.grid_shape is not None
    rows, cols = samples.grid[:, 0], samples.grid[:, 1]
    height, width = samples.grid_shape
    complete = samples.count == height * width  # every grid point, in row-major order
    step = max(1, math.isqrt(samples.count // max_pixels))
    while True:
        o = step // 2
        if complete:  # the kept points are known: no modulo over every sample
            kept_r = np.arange(o, height, step, dtype=np.intp)
            kept_c = np.arange(o, width, step, dtype=np.intp)
            if kept_r.size * kept_c.size <= max_pixels:
                index = (kept_r[:, None] * width + kept_c[None, :]).reshape(-1)
                break
        else:
            keep = ((rows - o) % step == 0) & ((cols - o) % step == 0) & (rows >= o) & (cols >= o)
            if int(keep.sum()) <= max_pixels:
                index = np.flatnonzero(keep)
                break
        step += 1
    grid = np.stack([(rows[index] - o) // step, (cols[index] - o) // step], axis=1)
    shape = (
        len(range(o, samples.grid_shape[0], step)),
        len(range(o, samples.grid_shape[1], step)),
    )
    thinned = Samples(
        xy=samples.xy[index],
        up=samples.up[index],
        latitude=samples.latitude[index],
        sqrt_up=samples.sqrt_up[index],
        sqrt_latitude=samples.sqrt_latitude[index],
        weight=samples.weight[index],
        grid=grid.astype(np.intp),
        grid_shape=shape,
        stride=samples.stride * step,
    )
    return thinned, index
