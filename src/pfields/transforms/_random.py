"""Random perturbations of the paper's test protocol, seeded by a NumPy Generator."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_finite, check_image_size, check_pair, check_rng, points
from ..errors import InvalidInputError
from ._compose import Compose
from ._exact import Crop
from ._warps import Homography, Resize

__all__ = ["homography_from_points", "random_crop", "random_perspective"]


def _normalising(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The map moving points to their centroid, scaled to a mean distance of about √2.

    Hartley's normalisation, with the power of two nearest to the scale (exact for simple
    coordinates).
    """
    centre = p.mean(axis=0)
    spread = float(np.sqrt(((p - centre) ** 2).sum(axis=1)).mean())
    if not (spread > 0 and math.isfinite(spread)):
        raise InvalidInputError("the four points must not all coincide")
    s = 2.0 ** round(math.log2(math.sqrt(2.0) / spread))
    return np.array([[s, 0.0, -s * centre[0]], [0.0, s, -s * centre[1]], [0.0, 0.0, 1.0]])


def _denormalising(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """The inverse of ``_normalising``'s map, exactly."""
    s = t[0, 0]
    return np.array([[1 / s, 0.0, -t[0, 2] / s], [0.0, 1 / s, -t[1, 2] / s], [0.0, 0.0, 1.0]])


def _check_quad(name: str, value: ArrayLike) -> NDArray[np.float64]:
    p = np.array(points(name, value, 2), dtype=np.float64)
    if p.shape != (4, 2) or not np.isfinite(p).all():
        raise InvalidInputError(f"{name} must be four finite points, shape (4, 2); got {p.shape}")
    return p


#: Smallest triangle area of three of the four points, in the normalised coordinates (mean
#: distance about √2 from the centroid, where a square has triangles of area 1): below it
#: the points count as collinear.
_MIN_AREA = 1e-8


def homography_from_points(
    source: NDArray[np.float64], target: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The homography taking four points to four points (normalised direct linear solve).

    Parameters
    ----------
    source, target : array_like, shape (4, 2)
        Finite pixel coordinates; no three of either set collinear.

    Returns
    -------
    ndarray, shape (3, 3)
        ``H`` with ``H (source, 1) ∝ (target, 1)``, scaled so that ``H[2, 2] = 1`` (or,
        when the map sends ``(0, 0)`` to infinity, so that its largest entry is 1).

    Raises
    ------
    InvalidInputError
        If a set holds three (numerically) collinear points — a triangle of three of them
        has an area below ``1e-8`` of a square's after normalising the set — or the map
        does not reproduce the targets to ``1e-9`` of their spread.

    Notes
    -----
    Each set is moved to its centroid and scaled by a power of two to a mean distance of
    about √2 (Hartley), the 8×8 linear system solved with ``H[2, 2] = 1`` in those
    coordinates (the centroids correspond; the null vector of the 8×9 system where they do
    not), and the normalisation undone. Equal point sets give the identity exactly.
    """
    src = _check_quad("source", source)
    dst = _check_quad("target", target)
    ts, td = _normalising(src), _normalising(dst)
    qs = src * ts[0, 0] + ts[:2, 2]
    qd = dst * td[0, 0] + td[:2, 2]
    for name, q in (("source", qs), ("target", qd)):
        for i in range(4):
            rest = np.delete(q, i, axis=0)
            (a, b), (c, d) = rest[1] - rest[0], rest[2] - rest[0]
            if abs(a * d - b * c) / 2 < _MIN_AREA:
                raise InvalidInputError(
                    f"the four {name} points are degenerate: three of them are collinear"
                )
    a = np.zeros((8, 9))
    for i, ((x, y), (u, v)) in enumerate(zip(qs, qd, strict=True)):
        a[2 * i] = [x, y, 1, 0, 0, 0, -u * x, -u * y, -u]
        a[2 * i + 1] = [0, 0, 0, x, y, 1, -v * x, -v * y, -v]
    try:
        h = np.append(np.linalg.solve(a[:, :8], -a[:, 8]), 1.0).reshape(3, 3)
    except np.linalg.LinAlgError:
        h = np.linalg.svd(a)[2][-1].reshape(3, 3)
    h = _denormalising(td) @ h @ ts
    largest = float(np.abs(h).max())
    with np.errstate(all="ignore"):
        h /= h[2, 2] if abs(h[2, 2]) > 1e-12 * largest else largest
        mapped = np.column_stack([src, np.ones(4)]) @ h.T
        back = mapped[:, :2] / mapped[:, 2:]
    spread = float(np.ptp(dst, axis=0).max())
    if not (np.isfinite(h).all() and np.all(np.abs(back - dst) <= 1e-9 * spread)):
        raise InvalidInputError(
            "the four point pairs are numerically degenerate: no homography maps the "
            "source points onto the targets"
        )
    out: NDArray[np.float64] = h
    return out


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
    w, h = check_image_size(width, height)
    side = int(min(max(1, round(math.sqrt(w * h / 4.0))), w, h))
    x0 = int(g.integers(0, w - side + 1))
    y0 = int(g.integers(0, h - side + 1))
    return Compose([Crop(x0, y0, side, side), Resize(w, h)], input_size=(w, h))


#: Largest standard deviation ``random_perspective`` takes (far beyond any use: the
#: jitter is ``|N(0, σ)| mod 0.32``; ``σ`` near the float range overflows the normal draw).
_MAX_SCALE = 1e3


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
        the image size; ``0 ≤ low ≤ high ≤ 1000``.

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
    w, h = check_image_size(width, height)
    pair = check_pair("scale (low, high)", scale)
    # + 0.0 turns −0.0 into 0.0 (NumPy's uniform refuses high = −0.0 above low = 0.0).
    low, high = (
        check_finite(f"scale {n}", v) + 0.0 for n, v in zip(("low", "high"), pair, strict=True)
    )
    if not 0 <= low <= high <= _MAX_SCALE:
        raise InvalidInputError(
            f"scale must satisfy 0 ≤ low ≤ high ≤ {_MAX_SCALE:g} (the jitter is taken modulo "
            f"0.32 anyway); got {scale!r}"
        )
    sigma = g.uniform(low, high)
    jitter = np.mod(np.abs(g.normal(0.0, sigma, (4, 2))), 0.32)
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    inward = np.where(unit == 0, jitter, 1.0 - jitter)
    size = np.array([w, h], dtype=np.float64)
    quad = inward * size
    matrix = homography_from_points(quad, unit * size)
    return Homography(matrix, w, h, input_size=(w, h))
