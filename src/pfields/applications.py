"""The paper's applications of Perspective Fields, as library functions.

- :func:`horizon_line` and :func:`horizon_from_field`: the horizon, the 0° latitude line,
  exactly from a camera or as the zero contour of a (predicted) field.
- :func:`vertical_vanishing_point`: where the up lines meet (``K a / a_z`` for a pinhole).
- :func:`rank_by_apfd`: perspective-aware retrieval of object images for a box in a
  background, with the best in-plane rotation (paper §4.4).
- :func:`sliding_window`: any field predictor aggregated over windows, for images that
  are not perspective (the paper's supplement: windows of 0.5 H × 0.5 W on a 12 × 18 grid).
- :func:`object_cutout`: training pairs of the paper's distillation (object crops with a
  margin, background removed with probability 0.7).

Boxes are ``(x0, y0, width, height)`` in whole pixels: columns ``x0 … x0 + width − 1``,
rows ``y0 … y0 + height − 1``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import check_finite, check_size
from ._contours import contour_segments, edge_crossings
from .cameras import Camera, Pinhole
from .errors import InvalidInputError, InvalidTypeError
from .fields import PerspectiveField
from .metrics import apfd

__all__ = [
    "Cutout",
    "Ranking",
    "VanishingPoint",
    "horizon_from_field",
    "horizon_line",
    "object_cutout",
    "rank_by_apfd",
    "sliding_window",
    "vertical_vanishing_point",
]

FloatArray = NDArray[np.floating[Any]]
Box = tuple[int, int, int, int]

#: Default in-plane rotations tried by :func:`rank_by_apfd`: −30° … 30° every 5°.
DEFAULT_ROTATIONS_DEG: tuple[float, ...] = tuple(float(v) for v in range(-30, 35, 5))


# -- horizon ----------------------------------------------------------------------------


def _check_camera(camera: object) -> Camera:
    if not isinstance(camera, Camera):
        raise InvalidTypeError(f"camera must be a pfields camera; got {type(camera).__name__}")
    return camera


def _check_image_field(name: str, field: object) -> PerspectiveField:
    if not isinstance(field, PerspectiveField):
        raise InvalidTypeError(f"{name} must be a PerspectiveField; got {type(field).__name__}")
    if len(field.shape) != 2:
        raise InvalidInputError(f"{name} must cover an image, shape (H, W); got {field.shape}")
    return field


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
        For models other than :class:`~pfields.Pinhole`: spacing in pixels of the grid on
        which the zero contour is traced.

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
    cam = _check_camera(camera)
    if isinstance(cam, Pinhole):
        ax, ay, az = cam.up_direction
        line = np.array(
            [ax / cam.fx, ay / cam.fy, az - cam.cx * ax / cam.fx - cam.cy * ay / cam.fy]
        )
        return _clip_line(line, cam.width, cam.height)
    h = check_finite("step", step)
    if h <= 0:
        raise InvalidInputError(f"step must be > 0 pixels; got {h:g}")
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
    f = _check_image_field("field", field)
    lat = f.latitude.astype(np.float64)
    xs = np.arange(f.width, dtype=np.float64) + 0.5
    ys = np.arange(f.height, dtype=np.float64) + 0.5
    return contour_segments(lat, 0.0, xs, ys)


# -- vertical vanishing point ---------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class VanishingPoint:
    """Result of :func:`vertical_vanishing_point`.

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
    f = _check_image_field("field", field)
    use = f.valid
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != np.bool_:
            raise InvalidTypeError(f"mask must be a bool array; got dtype {m.dtype}")
        if m.shape != f.shape:
            raise InvalidInputError(f"mask must have shape {f.shape}; got {m.shape}")
        use = use & m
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


# -- retrieval -------------------------------------------------------------------------------


def _check_box(name: str, box: Any, width: int, height: int) -> Box:
    try:
        values = tuple(box)
    except TypeError as error:
        raise InvalidTypeError(
            f"{name} must be (x0, y0, width, height) in pixels; got {box!r}"
        ) from error
    if len(values) != 4 or not all(
        isinstance(v, numbers.Integral | float | np.floating)
        and not isinstance(v, bool)
        and float(v).is_integer()
        for v in values
    ):
        raise InvalidInputError(
            f"{name} must be four whole numbers (x0, y0, width, height); got {box!r}"
        )
    x0, y0, w, h = (int(v) for v in values)
    if w <= 0 or h <= 0 or x0 < 0 or y0 < 0 or x0 + w > width or y0 + h > height:
        raise InvalidInputError(
            f"{name} (x0, y0, width, height) must lie inside the {width}×{height} image with "
            f"a positive size; got {(x0, y0, w, h)}"
        )
    return x0, y0, w, h


def _warp_field(
    field: PerspectiveField,
    linear: NDArray[np.float64],
    offset: NDArray[np.float64],
    width: int,
    height: int,
) -> PerspectiveField:
    """The field moved by the affine map ``p ↦ linear·p + offset`` (pfields pixels).

    Latitudes are resampled bilinearly; up vectors are resampled as vectors, mapped by
    ``linear`` and renormalised. Output pixels whose source neighbourhood is not fully
    valid (or falls outside the source) are invalid.
    """
    inv = np.linalg.inv(linear)
    # source = inv·(dst − offset); in OpenCV coordinates (integer centres): shift by 0.5.
    m = np.empty((2, 3))
    m[:, :2] = inv
    m[:, 2] = inv @ (np.array([0.5, 0.5]) - offset) - 0.5
    valid = field.valid
    data = np.dstack(
        [
            np.where(valid, field.up[..., 0], 0.0),
            np.where(valid, field.up[..., 1], 0.0),
            np.where(valid, field.latitude, 0.0),
            valid.astype(np.float64),
        ]
    ).astype(np.float64)
    out = cv2.warpAffine(
        data,
        m,
        (width, height),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(0.0, 0.0, 0.0, 0.0),
    )
    ok = out[..., 3] >= 1.0 - 1e-6
    up = out[..., :2] @ linear.T
    norm = np.hypot(up[..., 0], up[..., 1])
    ok &= norm > 0
    dt = field.dtype
    with np.errstate(invalid="ignore", divide="ignore"):
        up = np.where(ok[..., None], up / norm[..., None], np.nan).astype(dt)
    lat = np.where(ok, np.clip(out[..., 2], -math.pi / 2, math.pi / 2), np.nan).astype(dt)
    return PerspectiveField._trusted(up, lat, ok)


def _rotation(angle: float) -> NDArray[np.float64]:
    """In-plane rotation by ``angle`` radians, counter-clockwise on screen (y down)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, s], [-s, c]])


@dataclasses.dataclass(frozen=True)
class Ranking:
    """Result of :func:`rank_by_apfd`.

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


def _apfd(a: PerspectiveField, b: PerspectiveField, weight: float) -> float:
    """APFD over the pixels valid in both; ``inf`` when they share none."""
    if not (a.valid & b.valid).any():
        return math.inf
    return apfd(a, b, weight=weight)


def rank_by_apfd(
    background_field: PerspectiveField,
    box: Sequence[int],
    sprite_fields: Sequence[PerspectiveField],
    *,
    rotations_deg: Sequence[float] = DEFAULT_ROTATIONS_DEG,
    weight: float = 0.5,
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
    weight : float, optional
        The Up weight ``λ`` of the PFD (paper Eq. 3).

    Returns
    -------
    Ranking
        Indices best first, the best rotation of each and its APFD.

    Notes
    -----
    Paper §4.4: crop the background field to the box, compare with every sprite's field
    moved into the box, score by APFD (:func:`pfields.apfd`) over the pixels valid in
    both, keep each sprite's best rotation and sort. A sprite turned by ``θ`` adds ``θ``
    to its camera's roll. The resampling (bilinear, up vectors mapped by the Jacobian
    and renormalised) is exact at pixel centres that map to pixel centres; elsewhere its
    error is that of linear interpolation over one source pixel.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023,
    §4.4 (perspective-aware object placement).
    """
    bg = _check_image_field("background_field", background_field)
    x0, y0, w, h = _check_box("box", box, bg.width, bg.height)
    target = bg[y0 : y0 + h, x0 : x0 + w]
    sprites = list(sprite_fields)
    if not sprites:
        raise InvalidInputError("sprite_fields must hold at least one field; got none")
    for k, s in enumerate(sprites):
        _check_image_field(f"sprite_fields[{k}]", s)
    angles = np.array([check_finite("rotations_deg", a) for a in rotations_deg], dtype=float)
    if angles.size == 0:
        raise InvalidInputError("rotations_deg must hold at least one angle; got none")
    lam = check_finite("weight", weight)
    if not 0.0 <= lam <= 1.0:
        raise InvalidInputError(f"weight must lie in [0, 1]; got {lam:g}")
    centre = np.array([w / 2.0, h / 2.0])
    table = np.empty((len(sprites), angles.size))
    for k, sprite in enumerate(sprites):
        scale = np.diag([w / sprite.width, h / sprite.height])
        for r, angle in enumerate(angles):
            rot = _rotation(math.radians(float(angle)))
            linear = rot @ scale
            moved = _warp_field(sprite, linear, centre - rot @ centre, w, h)
            table[k, r] = _apfd(moved, target, lam)
    best = np.argmin(table, axis=1)
    score = table[np.arange(len(sprites)), best]
    order = np.argsort(score, kind="stable")
    return Ranking(order, angles[best][order], score[order], table)


# -- sliding window -------------------------------------------------------------------------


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
        bottom-right corner (default the paper's 12 × 18).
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
    try:
        rows, cols = (check_size("grid", g) for g in grid)
        fh, fw = (check_finite("window", v) for v in window)
    except ValueError:
        raise
    except TypeError as error:
        raise InvalidTypeError(
            f"grid and window must be pairs; got {grid!r}, {window!r}"
        ) from error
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
    return PerspectiveField._trusted(up.astype(dt), lat.astype(dt), valid)


# -- distillation pairs ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Cutout:
    """A training pair made by :func:`object_cutout`.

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
    rng: np.random.Generator | None = None,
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
    rng : numpy.random.Generator, optional
        Source of the background decision; default a fresh ``default_rng()``.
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
    f = _check_image_field("field", field)
    if img.ndim < 2 or img.shape[:2] != f.shape:
        raise InvalidInputError(
            f"image must have shape (H, W, ...) matching the field {f.shape}; got {img.shape}"
        )
    x0, y0, w, h = _check_box("box", box, f.width, f.height)
    m = check_finite("margin", margin)
    if m < 0:
        raise InvalidInputError(f"margin must be ≥ 0; got {m:g}")
    p = check_finite("background_probability", background_probability)
    if not 0.0 <= p <= 1.0:
        raise InvalidInputError(f"background_probability must lie in [0, 1]; got {p:g}")
    if rng is None:
        rng = np.random.default_rng()
    elif not isinstance(rng, np.random.Generator):
        raise InvalidTypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    dx, dy = round(m * w), round(m * h)
    cx0, cy0 = max(0, x0 - dx), max(0, y0 - dy)
    cx1, cy1 = min(f.width, x0 + w + dx), min(f.height, y0 + h + dy)
    crop = img[cy0:cy1, cx0:cx1].copy()
    removed = False
    if mask is not None:
        mk = np.asarray(mask)
        if mk.dtype != np.bool_:
            raise InvalidTypeError(f"mask must be a bool array; got dtype {mk.dtype}")
        if mk.shape != f.shape:
            raise InvalidInputError(f"mask must have shape {f.shape}; got {mk.shape}")
        if rng.random() < p:
            crop[~mk[cy0:cy1, cx0:cx1]] = 0
            removed = True
    return Cutout(crop, f[cy0:cy1, cx0:cx1], (cx0, cy0, cx1 - cx0, cy1 - cy0), removed)
