"""The official networks' input resize, bit for bit, in NumPy (no Pillow needed).

The official pipeline (``ResizeTransform.apply_image`` in PerspectiveFields, the same as
detectron2's ``T.Resize``) resizes a ``uint8`` image with ``PIL.Image.resize(..., BILINEAR)``.
Pillow's bilinear resize is a *two-pass, fixed-point* filter: a triangle filter stretched
by the scale factor when shrinking (so it averages, it does not alias), weights rounded to
22-bit integers, and the image rounded to ``uint8`` **between** the horizontal and the
vertical pass. A float resize rounded once (what ``torch`` gives) differs from it by one
level on a sizeable fraction of the values, and the networks were trained on Pillow's.
[`pil_bilinear_resize`][pfields.torch.nn.resize.pil_bilinear_resize] reproduces Pillow's
arithmetic exactly (``tests/torch/test_resize.py`` compares it with Pillow).

Pillow 13 (2026) runs the vertical pass first when the height shrinks more than twice as
much as the width (a speed-up, Pillow pull request 9549); then one value in a few may
differ by one level from what the official code computed in 2023 with an older Pillow.
This module keeps the order the networks were trained with: horizontal, then vertical.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import InvalidInputError, InvalidTypeError

__all__ = ["pil_bilinear_resize"]

#: Pillow's fixed-point precision for 8-bit images: ``32 - 8 - 2`` bits.
_PRECISION_BITS = 22


def _coefficients(in_size: int, out_size: int) -> tuple[NDArray[np.intp], NDArray[np.int32]]:
    """Source indices and fixed-point weights of each output sample, Pillow's way.

    Returns
    -------
    index : ndarray of intp, shape (out_size, K)
        Source samples of each output (clipped into the image where the weight is 0).
    weight : ndarray of int32, shape (out_size, K)
        Weights scaled by ``2**22`` and rounded half up; they sum to about ``2**22``.
    """
    scale = in_size / out_size
    filter_scale = max(scale, 1.0)
    support = filter_scale  # the triangle filter's support is 1, stretched when shrinking
    taps = 2 * math.ceil(support) + 1
    center = (np.arange(out_size) + 0.5) * scale
    first = np.maximum(np.floor(center - support + 0.5), 0.0).astype(np.intp)
    stop = np.minimum(np.floor(center + support + 0.5), in_size).astype(np.intp)
    index = first[:, None] + np.arange(taps)
    inside = index < stop[:, None]
    # the same double-precision operations in the same order as Pillow's precompute_coeffs
    distance = np.abs((index - center[:, None] + 0.5) * (1.0 / filter_scale))
    weight = np.where(inside & (distance < 1.0), 1.0 - distance, 0.0)
    total = np.zeros(out_size)
    for k in range(taps):  # sequential sum, as in C (np.sum would pair the terms)
        total += weight[:, k]
    weight = np.divide(weight, total[:, None], out=weight, where=total[:, None] != 0.0)
    fixed = np.floor(0.5 + weight * float(1 << _PRECISION_BITS)).astype(np.int32)
    return np.minimum(index, in_size - 1), fixed


def _resample(image: NDArray[np.uint8], axis: int, out_size: int) -> NDArray[np.uint8]:
    """One pass along ``axis`` (0: rows, 1: columns), rounded and clipped to ``uint8``."""
    index, weight = _coefficients(image.shape[axis], out_size)
    shape = [1] * image.ndim
    shape[axis] = out_size
    out_shape = (*image.shape[:axis], out_size, *image.shape[axis + 1 :])
    acc = np.full(out_shape, 1 << (_PRECISION_BITS - 1), dtype=np.int32)
    for k in range(index.shape[1]):  # a handful of taps, each a whole-image operation
        taken = np.take(image, index[:, k], axis=axis).astype(np.int32)
        taken *= weight[:, k].reshape(shape)
        acc += taken
    acc >>= _PRECISION_BITS
    out: NDArray[np.uint8] = np.clip(acc, 0, 255).astype(np.uint8)
    return out


def pil_bilinear_resize(image: NDArray[Any], height: int, width: int) -> NDArray[np.uint8]:
    """Resize a ``uint8`` image exactly as ``PIL.Image.resize((width, height), BILINEAR)``.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, C)
        Any number of channels, each resized on its own (as Pillow resizes ``L`` and
        ``RGB`` images; Pillow premultiplies the alpha of ``RGBA`` images, this does not).
    height, width : int
        Output size in pixels (``≥ 1``).

    Returns
    -------
    ndarray of uint8, shape (height, width) or (height, width, C)
        Equal to Pillow's result in every value (Pillow ≤ 12 always; Pillow ≥ 13 unless
        the height shrinks more than twice as much as the width, see above): the
        horizontal pass, rounding to ``uint8``, then the vertical pass, with Pillow's
        22-bit fixed-point weights (a triangle filter of support ``max(1, scale)`` input
        pixels, centred on ``(i + 0.5) · scale``). A size that does not change is not
        resampled.

    Examples
    --------
    >>> import numpy as np
    >>> from pfields.torch.nn.resize import pil_bilinear_resize
    >>> pil_bilinear_resize(np.array([[0, 255]], dtype=np.uint8), 1, 1).tolist()
    [[128]]
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise InvalidTypeError(f"image must be uint8; got {arr.dtype}")
    if arr.ndim not in (2, 3) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InvalidInputError(f"image must have shape (H, W) or (H, W, C); got {arr.shape}")
    for name, value in (("height", height), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise InvalidInputError(f"{name} must be an integer ≥ 1; got {value!r}")
    out = arr
    if out.shape[1] != width:
        out = _resample(out, 1, int(width))
    if out.shape[0] != height:
        out = _resample(out, 0, int(height))
    return np.array(out, dtype=np.uint8, copy=out is arr)
