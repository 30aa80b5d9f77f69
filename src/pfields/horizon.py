"""The horizon and the vertical vanishing point, from a camera or from a field.

- [`horizon_line`][pfields.horizon.horizon_line] and
  [`horizon_from_field`][pfields.horizon.horizon_from_field]: the horizon, the 0° latitude line,
  exactly from a camera or as the zero contour of a (predicted) field.
- [`vertical_vanishing_point`][pfields.horizon.vertical_vanishing_point]: where the up lines meet
  (``K a / a_z`` for a pinhole).

These are geometry of the operations layer: [`pfields.viz`][pfields.viz] draws them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import check_finite, check_mask
from ._contours import contour_segments, edge_crossings
from .cameras import Camera, check_camera
from .errors import InvalidInputError
from .fields import PerspectiveField, check_field
from .limits import MAX_PIXELS

__all__ = ["VanishingPoint", "horizon_from_field", "horizon_line", "vertical_vanishing_point"]


def _clip_line(line: NDArray[np.float64], width: int, height: int) -> NDArray[np.float64]:
    """The part of the line ``l·(x, y, 1) = 0`` inside ``[0, W] × [0, H]``, as (K, 2, 2)."""
    l0, l1, l2 = (float(v) for v in line)
    norm = math.hypot(l0, l1)
    if norm <= 1e-15 * abs(l2) or norm == 0.0:
        return np.empty((0, 2, 2))  # the line at infinity
    l0, l1, l2 = l0 / norm, l1 / norm, l2 / norm
    tol = 1e-9 * max(width, height)
    candidates = []
    if abs(l1) > 0:
        for x in (0.0, float(width)):
            candidates.append((x, -(l0 * x + l2) / l1))
    if abs(l0) > 0:
        for y in (0.0, float(height)):
            candidates.append((-(l1 * y + l2) / l0, y))
    inside = [
        (x, y) for x, y in candidates if -tol <= x <= width + tol and -tol <= y <= height + tol
    ]
    if len(inside) < 2:
        return np.empty((0, 2, 2))
    pts = np.clip(np.array(inside), 0.0, [float(width), float(height)])
    direction = np.array([-l1, l0])
    s = pts @ direction
    a, b = pts[int(np.argmin(s))], pts[int(np.argmax(s))]
    if np.hypot(*(b - a)) <= tol:
        return np.empty((0, 2, 2))
    return np.array([[a, b]])


def _latitude_at(cam: Camera, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Latitude (radians) of the rays through pixel positions; NaN where invalid."""
    a = cam.up_direction
    with np.errstate(all="ignore"):
        r, valid = cam._unproject(xy)
        dot = r @ a
        sine = np.linalg.norm(np.cross(r, a), axis=-1)
        lat = np.arctan2(dot, sine)
    return np.where(valid & np.isfinite(lat), lat, np.nan)


def _refine_roots(
    f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    f_lo: NDArray[np.float64],
    f_hi: NDArray[np.float64],
    iterations: int = 60,
) -> NDArray[np.float64]:
    """Roots of ``f`` in brackets ``[lo, hi]`` (signs differ), by the Illinois method."""
    a, b, fa, fb = lo.copy(), hi.copy(), f_lo.copy(), f_hi.copy()
    c = b.copy()
    for _ in range(iterations):
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(fb != fa, b - fb * (b - a) / (fb - fa), 0.5 * (a + b))
        c = np.where(np.isfinite(c), c, 0.5 * (a + b))
        fc = f(c)
        if not np.isfinite(fc).all():
            fc = np.where(np.isfinite(fc), fc, 0.0)
        swap = np.sign(fc) != np.sign(fb)
        a = np.where(swap, b, a)
        fa = np.where(swap, fb, 0.5 * fa)
        b, fb = c, fc
        if np.all(np.abs(fc) <= 1e-15):
            break
    root: NDArray[np.float64] = c
    return root


def horizon_line(camera: Camera, *, step: float = 1.0) -> NDArray[np.float64]:
    """The horizon of a camera (its 0° latitude line) inside the image, as segments.

    Parameters
    ----------
    camera : Camera
        Any pfields camera.
    step : float, optional
        For models that do not image the horizon as a straight line (all but the
        pinhole): spacing in pixels of the grid on which the zero contour is traced.

    Returns
    -------
    segments : ndarray, shape (K, 2, 2)
        ``segments[k] = ((x0, y0), (x1, y1))`` in pixels (pixel centres at ``+0.5``).
        Empty when the horizon is not in the image.

    Notes
    -----
    Pinhole (exact): the horizon is the set of pixels whose ray ``q = K⁻¹ (x, y, 1)`` is
    horizontal, ``q·a = 0``, i.e. the image line ``l = K⁻ᵀ a``; it is clipped to the image
    rectangle ``[0, W] × [0, H]`` (``K = 1`` segment at most; none at pitch ±90°).
    Other models: marching squares on the latitude sampled every ``step`` pixels over
    the whole rectangle (image corners included), with every contour point then moved
    onto the true horizon by a root finder along its grid edge, so each endpoint has
    latitude 0 to ~1e-12 rad and only the chords between them are approximate.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60)
    >>> pf.horizon_line(cam).tolist()
    [[[0.0, 240.0], [640.0, 240.0]]]
    """
    cam = check_camera(camera)
    line = cam._horizon_line()
    if line is not None:
        return _clip_line(line, cam.width, cam.height)
    h = check_finite("step", step)
    if h <= 0:
        raise InvalidInputError(f"step must be > 0 pixels; got {h:g}")
    points = (cam.width / h + 2) * (cam.height / h + 2)
    if points > MAX_PIXELS:
        raise InvalidInputError(
            f"step = {h:g} pixels is too fine for a {cam.width}×{cam.height} image: the grid "
            f"would hold {points:.3g} points, above {MAX_PIXELS} (pfields.limits.MAX_PIXELS)"
        )
    xs = np.linspace(0.0, cam.width, max(2, math.ceil(cam.width / h) + 1))
    ys = np.linspace(0.0, cam.height, max(2, math.ceil(cam.height / h) + 1))
    grid = np.empty((ys.size, xs.size, 2))
    grid[..., 0] = xs
    grid[..., 1] = ys[:, None]
    lat = _latitude_at(cam, grid)
    th, tv = edge_crossings(lat, 0.0)
    hx = np.full(th.shape, np.nan)
    vy = np.full(tv.shape, np.nan)
    hi, hj = np.nonzero(np.isfinite(th))
    if hi.size:
        y = ys[hi]

        def along_x(x: NDArray[np.float64]) -> NDArray[np.float64]:
            return _latitude_at(cam, np.stack([x, y], axis=-1))

        hx[hi, hj] = _refine_roots(along_x, xs[hj], xs[hj + 1], lat[hi, hj], lat[hi, hj + 1])
    vi, vj = np.nonzero(np.isfinite(tv))
    if vi.size:
        x = xs[vj]

        def along_y(yy: NDArray[np.float64]) -> NDArray[np.float64]:
            return _latitude_at(cam, np.stack([x, yy], axis=-1))

        vy[vi, vj] = _refine_roots(along_y, ys[vi], ys[vi + 1], lat[vi, vj], lat[vi + 1, vj])
    return contour_segments(lat, 0.0, xs, ys, horizontal=hx, vertical=vy)


def horizon_from_field(field: PerspectiveField) -> NDArray[np.float64]:
    """The horizon of a field: its zero-latitude contour, as segments.

    Parameters
    ----------
    field : PerspectiveField
        Shape ``(H, W)``; invalid pixels break the contour.

    Returns
    -------
    segments : ndarray, shape (K, 2, 2)
        ``((x0, y0), (x1, y1))`` in pixels, from marching squares on the latitude at
        pixel centres ``(j + 0.5, i + 0.5)`` with linear interpolation along cell edges.
        The contour therefore spans ``[0.5, W − 0.5] × [0.5, H − 0.5]``.

    Notes
    -----
    For an exact pinhole field the error of each point is that of linear interpolation
    of the latitude along a one-pixel edge, ``≤ max|∂²φ/∂x²| / 8`` divided by the
    gradient, far below a pixel.
    """
    f = check_field(field, image=True)
    lat = f.latitude.astype(np.float64)
    xs = np.arange(f.width, dtype=np.float64) + 0.5
    ys = np.arange(f.height, dtype=np.float64) + 0.5
    return contour_segments(lat, 0.0, xs, ys)


@dataclasses.dataclass(frozen=True)
class VanishingPoint:
    """Result of [`vertical_vanishing_point`][pfields.horizon.vertical_vanishing_point].

    Attributes
    ----------
    point : ndarray, shape (2,), or None
        The meeting point ``(x, y)`` of the up lines in pixels, or ``None`` when the
        lines are parallel (the point is at infinity, e.g. pitch 0).
    homogeneous : ndarray, shape (3,)
        The point as a unit homogeneous vector ``(x, y, w)`` in pixel coordinates with
        ``w ≥ 0`` (``w = 0``: a direction); NaN only with fewer than two pixels.
    residual : float
        When ``point`` is finite: root-mean-square distance in pixels from the point to
        the up lines. Otherwise: root-mean-square angle in radians between the up lines
        and the common direction.
    count : int
        Number of pixels used.
    """

    point: NDArray[np.float64] | None
    homogeneous: NDArray[np.float64]
    residual: float
    count: int


def vertical_vanishing_point(
    field: PerspectiveField, *, mask: ArrayLike | None = None
) -> VanishingPoint:
    """Least-squares meeting point of the up lines of a field (the vertical VP).

    Parameters
    ----------
    field : PerspectiveField
        Shape ``(H, W)``. Every valid pixel ``p`` with up vector ``u`` gives the image
        line through ``p`` along ``u``.
    mask : array_like of bool, shape (H, W), optional
        Pixels to use (and-ed with ``field.valid``).

    Returns
    -------
    VanishingPoint
        Never raises for degenerate data; with fewer than two usable pixels the point is
        ``None`` and the residual NaN.

    Notes
    -----
    The line through ``p`` along ``u`` is ``l = (p, 1) × (u, 0)``, normalised so that
    ``l·(x, y, 1)`` is the signed distance to it. The homogeneous point ``v`` minimising
    ``Σ (l·v)²`` with ``‖v‖ = 1`` is the last right singular vector of the stacked lines,
    computed in coordinates centred on the image and scaled by its size (Hartley's
    conditioning). For a pinhole field every line passes through ``K a`` exactly, so the
    point is ``(fx ax/az + cx, fy ay/az + cy)``; ``az = 0`` (pitch 0) makes the lines
    parallel. The point is reported at infinity when its ``w`` is below
    ``100 · eps`` of the field's dtype (float64: beyond ~10¹³ image sizes; float32:
    ~10⁵).
    """
    f = check_field(field, image=True)
    use = f.valid
    if mask is not None:
        use = use & check_mask("mask", mask, f.shape)
    ii, jj = np.nonzero(use)
    n = int(ii.size)
    if n < 2:
        return VanishingPoint(None, np.array([0.0, 0.0, 1.0]) * np.nan, math.nan, n)
    scale = max(f.width, f.height) / 2.0
    centre = np.array([f.width / 2.0, f.height / 2.0])
    px = (jj + 0.5 - centre[0]) / scale
    py = (ii + 0.5 - centre[1]) / scale
    u = f.up[ii, jj].astype(np.float64)
    ux, uy = u[:, 0], u[:, 1]
    lines = np.stack([-uy, ux, px * uy - py * ux], axis=-1)
    # The right singular vectors of the N × 3 stack are those of its R factor.
    _, _, vt = np.linalg.svd(np.linalg.qr(lines, mode="r"))
    v = vt[-1]
    # Back to pixel coordinates: x = scale·x' + c·w.
    hom = np.array([scale * v[0] + centre[0] * v[2], scale * v[1] + centre[1] * v[2], v[2]])
    hom /= np.linalg.norm(hom)
    if hom[2] < 0 or (hom[2] == 0 and (hom[1] > 0 or (hom[1] == 0 and hom[0] > 0))):
        hom = -hom
    eps = 100.0 * float(np.finfo(f.dtype).eps)
    if abs(v[2]) <= eps * math.hypot(v[0], v[1]):
        # At infinity: the direction d = (v0, v1); angle of each line to it.
        d = v[:2] / math.hypot(v[0], v[1])
        sines = ux * d[1] - uy * d[0]
        residual = float(np.sqrt(np.mean(np.arcsin(np.clip(sines, -1.0, 1.0)) ** 2)))
        return VanishingPoint(None, hom, residual, n)
    point = hom[:2] / hom[2]
    dist = -uy * (jj + 0.5 - point[0]) + ux * (ii + 0.5 - point[1])
    return VanishingPoint(point, hom, float(np.sqrt(np.mean(dist**2))), n)
