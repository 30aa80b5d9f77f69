"""Any field predictor aggregated over windows, for images that are not perspective."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_finite, check_pair, check_size
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from ..limits import MAX_WINDOWS

__all__ = ["sliding_window"]


def _window_starts(size: int, window: int, count: int) -> NDArray[np.intp]:
    return np.round(np.linspace(0.0, size - window, count)).astype(np.intp)


def sliding_window(
    predict: Callable[[NDArray[Any]], PerspectiveField],
    image: ArrayLike,
    grid: tuple[int, int] = (12, 18),
    window: tuple[float, float] = (0.5, 0.5),
) -> PerspectiveField:
    """Aggregate a field predictor over a grid of windows (per-pixel mean).

    Parameters
    ----------
    predict : callable
        ``predict(crop) -> PerspectiveField`` of the crop's shape ``(h, w)``, e.g. a
        network trained on perspective images.
    image : array_like, shape (H, W, ...)
        The image; crops are ``image[y0 : y0 + h, x0 : x0 + w]``.
    grid : (int, int), optional
        Window positions ``(rows, columns)``, spread evenly from the top-left to the
        bottom-right corner (default the paper's 12 × 18); at most ``MAX_WINDOWS``
        (65,536, [`pfields.limits`][pfields.limits]) windows in all.
    window : (float, float), optional
        Window ``(height, width)`` as fractions in ``(0, 1]`` of the image's (default
        0.5 × 0.5), rounded up to whole pixels.

    Returns
    -------
    PerspectiveField
        Shape ``(H, W)``: at each pixel the mean latitude and the renormalised mean up
        vector of the windows whose prediction is valid there; invalid where none is
        (including pixels no window covers, e.g. with a single small window). dtype of
        the predictions.

    Notes
    -----
    The paper's supplement applies a perspective-trained network to non-perspective
    images (fisheye, panoramas) this way: each window is nearly perspective. The first
    and last windows touch the image borders, so every pixel is covered as soon as
    consecutive windows overlap or touch, ``(size − window) / (count − 1) ≤ window``
    (the paper's 12 × 18 grid of half-size windows covers with a wide margin).
    """
    if not callable(predict):
        raise InvalidTypeError(f"predict must be callable; got {type(predict).__name__}")
    img = np.asarray(image)
    if img.ndim < 2:
        raise InvalidInputError(f"image must have shape (H, W, ...); got {img.shape}")
    height, width = int(img.shape[0]), int(img.shape[1])
    rows, cols = (check_size("grid", g) for g in check_pair("grid (rows, columns)", grid))
    if rows * cols > MAX_WINDOWS:
        raise InvalidInputError(
            f"grid must hold at most MAX_WINDOWS = {MAX_WINDOWS} windows (rows · columns); "
            f"got {rows} × {cols} = {rows * cols}"
        )
    fh, fw = (check_finite("window", v) for v in check_pair("window (height, width)", window))
    if not (0.0 < fh <= 1.0 and 0.0 < fw <= 1.0):
        raise InvalidInputError(f"window fractions must lie in (0, 1]; got {(fh, fw)}")
    wh = max(1, math.ceil(fh * height - 1e-9))
    ww = max(1, math.ceil(fw * width - 1e-9))
    up_sum = np.zeros((height, width, 2))
    lat_sum = np.zeros((height, width))
    count = np.zeros((height, width), dtype=np.int64)
    dtype: np.dtype[Any] | None = None
    for y0 in _window_starts(height, wh, rows):
        for x0 in _window_starts(width, ww, cols):
            crop = img[y0 : y0 + wh, x0 : x0 + ww]
            pred = predict(crop)
            if not isinstance(pred, PerspectiveField):
                raise InvalidTypeError(
                    f"predict must return a PerspectiveField; got {type(pred).__name__}"
                )
            if pred.shape != (wh, ww):
                raise InvalidInputError(
                    f"predict returned a field of shape {pred.shape} for a crop of shape "
                    f"{(wh, ww)}; it must match the crop"
                )
            dtype = pred.dtype if dtype is None else np.result_type(dtype, pred.dtype)
            v = pred.valid
            window_up = up_sum[y0 : y0 + wh, x0 : x0 + ww]
            window_lat = lat_sum[y0 : y0 + wh, x0 : x0 + ww]
            if v.all():
                window_up += pred.up
                window_lat += pred.latitude
            else:
                window_up += np.where(v[..., None], pred.up, 0.0)
                window_lat += np.where(v, pred.latitude, 0.0)
            count[y0 : y0 + wh, x0 : x0 + ww] += v
    norm = np.hypot(up_sum[..., 0], up_sum[..., 1])
    valid = (count > 0) & (norm > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        up = np.where(valid[..., None], up_sum / norm[..., None], np.nan)
        lat = np.where(valid, lat_sum / np.maximum(count, 1), np.nan)
    dt = np.dtype(np.float64) if dtype is None else dtype
    lat = np.clip(lat, -math.pi / 2, math.pi / 2)
    return PerspectiveField.unchecked(up.astype(dt), lat.astype(dt), valid)
