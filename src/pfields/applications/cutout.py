"""Training pairs of the paper's distillation: object crops of an image and its field."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_box, check_finite, check_mask, check_rng, check_unit_interval
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field

__all__ = ["Box", "Cutout", "object_cutout"]

Box = tuple[int, int, int, int]


@dataclasses.dataclass(frozen=True)
class Cutout:
    """A training pair made by [`object_cutout`][pfields.applications.cutout.object_cutout].

    Attributes
    ----------
    image : ndarray, shape (h, w, ...)
        The crop of the image (a copy), background filled with 0 when removed.
    field : PerspectiveField
        The teacher's field over the same crop, shape ``(h, w)``.
    box : (int, int, int, int)
        The crop ``(x0, y0, width, height)`` in the original image.
    background_removed : bool
        Whether the pixels outside the mask were cleared.
    """

    image: NDArray[Any]
    field: PerspectiveField
    box: Box
    background_removed: bool


def object_cutout(
    image: ArrayLike,
    field: PerspectiveField,
    box: Sequence[int],
    *,
    mask: ArrayLike | None = None,
    margin: float = 0.2,
    rng: np.random.Generator | int | None = None,
    background_probability: float = 0.7,
) -> Cutout:
    """An object crop of an image and of its (teacher's) field: a distillation pair.

    Parameters
    ----------
    image : array_like, shape (H, W, ...)
        The image.
    field : PerspectiveField
        The teacher's field of the whole image, shape ``(H, W)``.
    box : (int, int, int, int)
        The object's box ``(x0, y0, width, height)`` in pixels.
    mask : array_like of bool, shape (H, W), optional
        The object's pixels. With a mask, the background (pixels outside it) is set to 0
        in the image crop with probability ``background_probability``.
    margin : float, optional
        The box grows by ``margin × width`` left and right and ``margin × height`` above
        and below (then is clipped to the image); default 20 %.
    rng : numpy.random.Generator or int or None, optional
        Source of the background decision (an int seeds ``numpy.random.default_rng``);
        default a fresh ``default_rng()``.
    background_probability : float, optional
        Probability in ``[0, 1]`` of removing the background (paper: 0.7).

    Returns
    -------
    Cutout
        The image crop, the field crop (unchanged values: the teacher's field is the
        target over the whole crop), the crop box and whether the background was
        removed.
    """
    img = np.asarray(image)
    f = check_field(field, image=True)
    if img.ndim < 2 or img.shape[:2] != f.shape:
        raise InvalidInputError(
            f"image must have shape (H, W, ...) matching the field {f.shape}; got {img.shape}"
        )
    x0, y0, w, h = check_box("box", box, f.width, f.height)
    m = check_finite("margin", margin)
    if m < 0:
        raise InvalidInputError(f"margin must be ≥ 0; got {m:g}")
    p = check_unit_interval("background_probability", background_probability)
    generator = check_rng("rng", rng)
    dx, dy = round(m * w), round(m * h)
    cx0, cy0 = max(0, x0 - dx), max(0, y0 - dy)
    cx1, cy1 = min(f.width, x0 + w + dx), min(f.height, y0 + h + dy)
    crop = img[cy0:cy1, cx0:cx1].copy()
    removed = False
    if mask is not None:
        mk = check_mask("mask", mask, f.shape)
        if generator.random() < p:
            crop[~mk[cy0:cy1, cx0:cx1]] = 0
            removed = True
    return Cutout(crop, f[cy0:cy1, cx0:cx1], (cx0, cy0, cx1 - cx0, cy1 - cy0), removed)
