"""Perspective-aware retrieval: rank object images for a box by how well their field fits."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .._checks import as_list, check_box, check_finite, check_unit_interval
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field
from ..metrics import apfd
from ..transforms import resample_field

__all__ = ["DEFAULT_ROTATIONS_DEG", "Ranking", "rank_by_apfd"]

#: Default in-plane rotations tried by
#: [`rank_by_apfd`][pfields.applications.retrieval.rank_by_apfd]: −30° … 30° every 5°.
DEFAULT_ROTATIONS_DEG: tuple[float, ...] = tuple(float(v) for v in range(-30, 35, 5))


def _rotation(angle: float) -> NDArray[np.float64]:
    """In-plane rotation by ``angle`` radians, counter-clockwise on screen (y down)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, s], [-s, c]])


@dataclasses.dataclass(frozen=True)
class Ranking:
    """Result of [`rank_by_apfd`][pfields.applications.retrieval.rank_by_apfd].

    Attributes
    ----------
    indices : ndarray of int, shape (M,)
        Sprite indices, best (lowest APFD) first.
    rotations_deg : ndarray, shape (M,)
        Best in-plane rotation in degrees of each ranked sprite (same order as
        ``indices``); positive turns the sprite counter-clockwise on screen.
    apfd : ndarray, shape (M,)
        APFD in radians at the best rotation (same order); ``inf`` when the sprite and
        the box share no valid pixel.
    table : ndarray, shape (M, R)
        APFD in radians of every sprite (input order) at every rotation tried.
    """

    indices: NDArray[np.intp]
    rotations_deg: NDArray[np.float64]
    apfd: NDArray[np.float64]
    table: NDArray[np.float64]


def _apfd(a: PerspectiveField, b: PerspectiveField, up_weight: float) -> float:
    """APFD over the pixels valid in both; ``inf`` when they share none."""
    if not (a.valid & b.valid).any():
        return math.inf
    return apfd(a, b, up_weight=up_weight)


def rank_by_apfd(
    background_field: PerspectiveField,
    box: Sequence[int],
    sprite_fields: Sequence[PerspectiveField],
    *,
    rotations_deg: Sequence[float] = DEFAULT_ROTATIONS_DEG,
    up_weight: float = 0.5,
) -> Ranking:
    """Rank object images for a box in a background by how well their perspective fits.

    Parameters
    ----------
    background_field : PerspectiveField
        Shape ``(H, W)``: the background's field (predicted or exact).
    box : (int, int, int, int)
        ``(x0, y0, width, height)`` in pixels, inside the background.
    sprite_fields : sequence of PerspectiveField
        The fields of the candidate object images, of any sizes; each is resized to the
        box (stretched if the aspect ratio differs).
    rotations_deg : sequence of float, optional
        In-plane rotations tried for each sprite, in degrees, counter-clockwise on
        screen about the box centre (default −30° … 30° every 5°).
    up_weight : float, optional
        The Up weight ``λ`` in ``[0, 1]`` of the PFD (paper Eq. 3).

    Returns
    -------
    Ranking
        Indices best first, the best rotation of each and its APFD.

    Notes
    -----
    Paper §4.4: crop the background field to the box, compare with every sprite's field
    moved into the box, score by APFD ([`pfields.apfd`][pfields.apfd]) over the pixels valid in
    both, keep each sprite's best rotation and sort. A sprite turned by ``θ`` adds ``θ``
    to its camera's roll. The sprite's field is moved into the box by
    [`pfields.transforms.resample_field`][pfields.transforms.resample_field] (bilinear, up vectors
    mapped by the
    Jacobian and renormalised; exact at pixel centres that map to pixel centres,
    otherwise the error of linear interpolation over one source pixel).

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023,
    §4.4 (perspective-aware object placement).
    """
    bg = check_field(background_field, "background_field", image=True)
    x0, y0, w, h = check_box("box", box, bg.width, bg.height)
    target = bg[y0 : y0 + h, x0 : x0 + w]
    sprites = as_list("sprite_fields", sprite_fields)
    if not sprites:
        raise InvalidInputError("sprite_fields must hold at least one field; got none")
    for k, s in enumerate(sprites):
        check_field(s, f"sprite_fields[{k}]", image=True)
    angles = np.array(
        [check_finite("rotations_deg", a) for a in as_list("rotations_deg", rotations_deg)],
        dtype=float,
    )
    if angles.size == 0:
        raise InvalidInputError("rotations_deg must hold at least one angle; got none")
    lam = check_unit_interval("up_weight", up_weight)
    centre = np.array([w / 2.0, h / 2.0])
    table = np.empty((len(sprites), angles.size))
    for k, sprite in enumerate(sprites):
        scale = np.diag([w / sprite.width, h / sprite.height])
        for r, angle in enumerate(angles):
            rot = _rotation(math.radians(float(angle)))
            matrix = np.eye(3)
            matrix[:2, :2] = rot @ scale
            matrix[:2, 2] = centre - rot @ centre
            moved = resample_field(sprite, matrix, (w, h))
            table[k, r] = _apfd(moved, target, lam)
    best = np.argmin(table, axis=1)
    score = table[np.arange(len(sprites)), best]
    order = np.argsort(score, kind="stable")
    return Ranking(order, angles[best][order], score[order], table)
