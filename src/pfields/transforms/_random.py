"""Random perturbations of the paper's test protocol, seeded by a NumPy Generator."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._checks import check_rng, check_size
from ..errors import InvalidInputError
from ._compose import Compose
from ._exact import Crop
from ._warps import Homography, Resize

__all__ = ["homography_from_points", "random_crop", "random_perspective"]


def homography_from_points(
    source: NDArray[np.float64], target: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The homography taking four points to four points (direct linear solve).

    Parameters
    ----------
    source, target : ndarray, shape (4, 2)
        Pixel coordinates; no three of either set collinear.

    Returns
    -------
    ndarray, shape (3, 3)
        ``H`` with ``H[2, 2] = 1`` and ``H (source, 1) ∝ (target, 1)``.

    Raises
    ------
    InvalidInputError
        If the points are degenerate (three collinear).
    """
    src = np.asarray(source, dtype=np.float64)
    dst = np.asarray(target, dtype=np.float64)
    if src.shape != (4, 2) or dst.shape != (4, 2):
        raise InvalidInputError(
            f"source and target must have shape (4, 2); got {src.shape} and {dst.shape}"
        )
    a = np.zeros((8, 8))
    b = np.zeros(8)
    for i, ((x, y), (u, v)) in enumerate(zip(src, dst, strict=True)):
        a[2 * i] = [x, y, 1, 0, 0, 0, -u * x, -u * y]
        a[2 * i + 1] = [0, 0, 0, x, y, 1, -v * x, -v * y]
        b[2 * i], b[2 * i + 1] = u, v
    try:
        h = np.linalg.solve(a, b)
    except np.linalg.LinAlgError as error:
        raise InvalidInputError("the four point pairs are degenerate (three collinear)") from error
    return np.append(h, 1.0).reshape(3, 3)


def random_crop(rng: np.random.Generator | int | None, width: int, height: int) -> Compose:
    """The paper's "Crop" perturbation: a random square of a quarter of the area, resized back.

    Parameters
    ----------
    rng : numpy.random.Generator or int or None
        Source of randomness (an int seeds ``numpy.random.default_rng``).
    width, height : int
        Input image size in pixels.

    Returns
    -------
    Compose
        ``Compose([Crop(x0, y0, s, s), Resize(width, height)])`` bound to the input
        size, with side ``s = round(√(W·H/4))`` (clipped to the shorter side, so very
        elongated images keep less than a quarter) and ``(x0, y0)`` uniform over the
        positions that keep the square inside the image.

    Notes
    -----
    Like albumentations' ``RandomResizedCrop(scale=(0.25, 0.25), ratio=(1, 1))`` to the
    original size, as in the PerspectiveFields evaluation. The resize changes the aspect
    ratio back, so the result has ``fx ≠ fy`` unless the image is square.
    """
    g = check_rng("rng", rng)
    w, h = check_size("width", width), check_size("height", height)
    side = int(min(max(1, round(math.sqrt(w * h / 4.0))), w, h))
    x0 = int(g.integers(0, w - side + 1))
    y0 = int(g.integers(0, h - side + 1))
    return Compose([Crop(x0, y0, side, side), Resize(w, h)], input_size=(w, h))


def random_perspective(
    rng: np.random.Generator | int | None,
    width: int,
    height: int,
    scale: tuple[float, float] = (0.1, 0.2),
) -> Homography:
    """The paper's "Warp" perturbation: a random four-point perspective.

    Parameters
    ----------
    rng : numpy.random.Generator or int or None
        Source of randomness (an int seeds ``numpy.random.default_rng``).
    width, height : int
        Image size in pixels (the output has the same size).
    scale : (float, float), optional
        Range of the standard deviation ``σ`` of the corner jitter, as a fraction of
        the image size; ``0 ≤ low ≤ high``.

    Returns
    -------
    Homography
        Bound to ``(width, height)``; maps the quadrilateral of jittered corners onto the
        whole output image.

    Notes
    -----
    albumentations' ``Perspective(scale, keep_size=True, fit_output=False)``:
    ``σ ~ U(scale)``, each corner moves inward by ``|N(0, σ)| mod 0.32`` of the width
    and height, and the quadrilateral is mapped to the output rectangle.
    """
    g = check_rng("rng", rng)
    w, h = check_size("width", width), check_size("height", height)
    try:
        low, high = (float(s) for s in scale)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"scale must be (low, high); got {scale!r}") from error
    if not (math.isfinite(low) and math.isfinite(high) and 0 <= low <= high):
        raise InvalidInputError(f"scale must satisfy 0 ≤ low ≤ high (finite); got {scale!r}")
    sigma = g.uniform(low, high)
    jitter = np.mod(np.abs(g.normal(0.0, sigma, (4, 2))), 0.32)
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    inward = np.where(unit == 0, jitter, 1.0 - jitter)
    size = np.array([w, h], dtype=np.float64)
    quad = inward * size
    matrix = homography_from_points(quad, unit * size)
    return Homography(matrix, w, h, input_size=(w, h))
