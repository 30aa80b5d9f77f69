"""Perspective Fields drawn over images: arrows, the latitude overlay, contours, the horizon."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, check_finite, check_size, check_unit_interval
from .._contours import candidate_cells, contour_segments
from .._opencv import opencv
from ..cameras import Camera
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, check_field
from .rgb import RGB8, Color, _check_color, to_rgb8

__all__ = [
    "DEFAULT_CONTOUR_LEVELS_DEG",
    "draw_field",
    "draw_horizon",
    "draw_segments",
    "latitude_colormap",
]

cv2 = opencv()

#: Latitude contour levels drawn by default: every 10° from −80° to 80° (0° included).
DEFAULT_CONTOUR_LEVELS_DEG: tuple[float, ...] = tuple(float(v) for v in range(-80, 90, 10))

# The "seismic" map: dark blue, blue, white, red, dark red at t = 0, 1/4, 1/2, 3/4, 1
# (the same control points as matplotlib's ``seismic``).
_SEISMIC_T = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_SEISMIC_RGB = np.array(
    [[0.0, 0.0, 0.3], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]
)
_SHIFT = 4  # sub-pixel bits for OpenCV drawing
_SCALE = 1 << _SHIFT
#: Coordinates (pixels) beyond which lines are clipped before drawing: OpenCV takes int32
#: fixed-point coordinates (2**31 / _SCALE pixels), and every image side is below this.
_FAR = float(1 << 26)


def _seismic(t: NDArray[np.float64]) -> RGB8:
    rgb = np.stack([np.interp(t, _SEISMIC_T, _SEISMIC_RGB[:, k]) for k in range(3)], axis=-1)
    out: RGB8 = np.floor(rgb * 255.0 + 0.5).astype(np.uint8)
    return out


#: The map tabulated at 4097 latitudes (every π/4096 rad); ±π/2, ±π/4 and 0 are entries.
_LUT_SIZE = 4097
_LUT = _seismic(np.linspace(0.0, 1.0, _LUT_SIZE))
_LUT.setflags(write=False)


def latitude_colormap(latitude: ArrayLike) -> RGB8:
    """Colours of latitudes on the seismic map (blue below, white at 0, red above).

    Parameters
    ----------
    latitude : array_like, shape (...)
        Radians; values outside ``[-π/2, π/2]`` are clipped.

    Returns
    -------
    rgb : ndarray of uint8, shape (..., 3)
        Piecewise linear through dark blue ``(0, 0, 77)`` at ``-π/2``, blue
        ``(0, 0, 255)`` at ``-π/4``, white ``(255, 255, 255)`` at ``0``, red
        ``(255, 0, 0)`` at ``π/4`` and dark red ``(128, 0, 0)`` at ``π/2`` (matplotlib's
        ``seismic`` control points, rounded half up). NaN maps to black ``(0, 0, 0)``.

    Notes
    -----
    The map is read from a table of 4097 entries (nearest entry, every π/4096 rad ≈
    0.044°), so a colour is within one level of the exact interpolation and the five
    control points are exact.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> pf.viz.latitude_colormap([-np.pi / 2, 0.0, np.pi / 2]).tolist()
    [[0, 0, 77], [255, 255, 255], [128, 0, 0]]
    """
    lat = as_float_array("latitude", latitude)
    finite = np.isfinite(lat)
    with np.errstate(invalid="ignore", over="ignore"):
        t = (lat.astype(np.float64) * (1.0 / math.pi) + 0.5) * (_LUT_SIZE - 1)
        index = np.rint(np.clip(np.where(finite, t, 0.0), 0, _LUT_SIZE - 1)).astype(np.intp)
    out: RGB8 = np.take(_LUT, index, axis=0)  # a copy, also for 0-d input
    out[~finite] = 0
    return out


def _check_field(field: object, shape: tuple[int, int] | None = None) -> PerspectiveField:
    f = check_field(field, image=True)
    if shape is not None and f.shape != shape:
        raise InvalidInputError(
            f"field has shape {f.shape} but the image is {shape}; "
            "resize one of them (pfields.transforms.Resize)"
        )
    return f


def _thickness(name: str, value: Any) -> int:
    return check_size(name, value)


def _cv_points(xy: NDArray[np.floating[Any]]) -> NDArray[np.int32]:
    """Pfields pixel coordinates → OpenCV fixed-point coordinates (integer centres)."""
    return np.round((np.asarray(xy, dtype=np.float64) - 0.5) * _SCALE).astype(np.int32)


def draw_segments(
    image: ArrayLike,
    segments: ArrayLike,
    *,
    color: Sequence[int] = (0, 0, 0),
    thickness: int = 1,
) -> RGB8:
    """Draw line segments (e.g. a horizon or contours) anti-aliased on an image.

    Parameters
    ----------
    image : array_like, shape (H, W) or (H, W, C)
        Any image [`to_rgb8`][pfields.viz.to_rgb8] accepts.
    segments : array_like, shape (K, 2, 2)
        ``((x0, y0), (x1, y1))`` in pfields pixel coordinates (centres at ``+0.5``).
    color : (int, int, int), optional
        RGB.
    thickness : int, optional
        Line width in pixels.

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
    """
    out = to_rgb8(image)
    seg = as_float_array("segments", segments)
    if seg.ndim != 3 or seg.shape[1:] != (2, 2):
        raise InvalidInputError(f"segments must have shape (K, 2, 2); got {seg.shape}")
    _polylines(out, seg, _check_color("color", color), _thickness("thickness", thickness))
    return out


def _polylines(out: RGB8, lines: NDArray[np.floating[Any]], color: Color, thickness: int) -> None:
    """Draw polylines ``(K, P, 2)`` (pfields coordinates) into ``out`` in place."""
    lines = lines[np.isfinite(lines).all(axis=(1, 2))]
    far = np.abs(lines).max(axis=(1, 2)) > _FAR if lines.size else np.zeros(0, bool)
    if far.any():  # beyond OpenCV's fixed-point range: their pieces, clipped, drawn alone
        pieces = np.stack([lines[far, :-1], lines[far, 1:]], axis=2).reshape(-1, 2, 2)
        cv2.polylines(
            out, list(_cv_points(_clip(pieces))), False, color, thickness, cv2.LINE_AA, _SHIFT
        )
        lines = lines[~far]
    if lines.shape[0] == 0:
        return
    pts = list(_cv_points(lines))
    cv2.polylines(out, pts, False, color, thickness, cv2.LINE_AA, _SHIFT)


def _clip(segments: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
    """Segments ``(K, 2, 2)`` cut to the square ``[-_FAR, _FAR]²`` (Liang–Barsky).

    The parts inside are unchanged; segments wholly outside are dropped.
    """
    p0 = segments[:, 0].astype(np.float64)
    d = segments[:, 1] - p0
    t0, t1 = np.zeros(len(p0)), np.ones(len(p0))
    keep = np.ones(len(p0), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in (0, 1):
            for p, q in ((-d[:, k], p0[:, k] + _FAR), (d[:, k], _FAR - p0[:, k])):
                keep &= (p != 0) | (q >= 0)
                r = q / p
                t0 = np.where(p < 0, np.maximum(t0, r), t0)
                t1 = np.where(p > 0, np.minimum(t1, r), t1)
    keep &= t0 <= t1
    ends = np.stack([p0 + t0[:, None] * d, p0 + t1[:, None] * d], axis=1)
    clipped: NDArray[np.float64] = ends[keep]
    return clipped


def _grid_positions(height: int, width: int, spacing: float) -> tuple[NDArray[Any], NDArray[Any]]:
    """Rows and columns of a regular grid of pixels, centred in the image."""

    def axis(n: int) -> NDArray[np.intp]:
        count = n if spacing < 1 else max(1, int(n // spacing))  # one arrow a pixel at most
        start = (n - (count - 1) * spacing) / 2.0
        idx = np.floor(start + spacing * np.arange(count)).astype(np.intp)
        clipped: NDArray[np.intp] = np.clip(idx, 0, n - 1)
        return clipped

    return axis(height), axis(width)


def _arrow_polylines(field: PerspectiveField, spacing: float, length: float) -> NDArray[np.float64]:
    """Shafts and heads of the up arrows on a grid of valid pixels (pfields coordinates).

    Returns
    -------
    lines : ndarray, shape (2 K, 3, 2)
        For each arrow a shaft (tail, tip, tip) and a head (left barb, tip, right barb).
        Arrows are centred on their grid pixel's centre.
    """
    rows, cols = _grid_positions(field.height, field.width, spacing)
    ii, jj = np.meshgrid(rows, cols, indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    keep = field.valid[ii, jj]
    ii, jj = ii[keep], jj[keep]
    u = field.up[ii, jj].astype(np.float64)
    centre = np.stack([jj + 0.5, ii + 0.5], axis=-1)
    tail = centre - 0.5 * length * u
    tip = centre + 0.5 * length * u
    head = 0.3 * length
    c, s = math.cos(math.radians(25)), math.sin(math.radians(25))
    back = -u
    left = tip + head * np.stack(
        [c * back[:, 0] - s * back[:, 1], s * back[:, 0] + c * back[:, 1]], -1
    )
    right = tip + head * np.stack(
        [c * back[:, 0] + s * back[:, 1], -s * back[:, 0] + c * back[:, 1]], -1
    )
    shafts = np.stack([tail, tip, tip], axis=1)
    heads = np.stack([left, tip, right], axis=1)
    return np.concatenate([shafts, heads], axis=0)


def draw_field(
    image: ArrayLike | None,
    field: PerspectiveField,
    *,
    spacing: float | None = None,
    length: float | None = None,
    color: Sequence[int] = (0, 255, 0),
    overlay_alpha: float = 0.5,
    contour_levels_deg: Sequence[float] = DEFAULT_CONTOUR_LEVELS_DEG,
    horizon: bool = True,
    thickness: int | None = None,
    contour_color: Sequence[int] = (20, 20, 20),
) -> RGB8:
    """Draw a Perspective Field on an image, as in the paper's figures.

    Parameters
    ----------
    image : array_like, shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), or None
        ``uint8``, ``uint16`` or float in ``[0, 1]``; RGB order. ``None`` draws on a mid
        grey canvas of the field's size.
    field : PerspectiveField
        Shape ``(H, W)``, matching the image.
    spacing : float, optional
        Distance in pixels between arrows, ``≥ 1``; default ``max(8, min(H, W) / 12)``.
    length : float, optional
        Arrow length in pixels; default ``0.8 · spacing``.
    color : (int, int, int), optional
        RGB of the arrows (default green).
    overlay_alpha : float, optional
        Opacity in ``[0, 1]`` of the latitude colour overlay
        ([`latitude_colormap`][pfields.viz.latitude_colormap])
        over valid pixels; ``0`` draws no overlay. Invalid pixels keep the image.
    contour_levels_deg : sequence of float, optional
        Latitudes in degrees of the contour lines (default every 10° from −80° to 80°);
        empty for none.
    horizon : bool, optional
        Draw the 0° contour (the horizon) thicker, whether or not 0 is in the levels.
    thickness : int, optional
        Line width of arrows and contours in pixels; default ``max(1, round(min(H, W) / 240))``.
        The horizon is drawn twice as thick (at least 2 px).
    contour_color : (int, int, int), optional
        RGB of the contour lines and the horizon.

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
        A new image; the inputs are not modified.

    Notes
    -----
    Arrows are centred on a regular grid of pixels and drawn only where
    ``field.valid``; they point along the up vector (image ``y`` is down, so an upright
    camera's arrows point to the top of the picture). Contours come from marching
    squares on the latitude at pixel centres, so they are placed to sub-pixel precision.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=10)
    >>> pf.viz.draw_field(None, pf.perspective_field(cam)).shape
    (48, 64, 3)
    """
    if image is None:
        f = _check_field(field)
        out = np.full((f.height, f.width, 3), 128, dtype=np.uint8)
    else:
        out = to_rgb8(image)
        f = _check_field(field, out.shape[:2])
    h, w = f.shape
    rgb = _check_color("color", color)
    line_rgb = _check_color("contour_color", contour_color)
    alpha = check_unit_interval("overlay_alpha", overlay_alpha)
    step = max(8.0, min(h, w) / 12.0) if spacing is None else check_finite("spacing", spacing)
    if step < 1:
        raise InvalidInputError(f"spacing must be ≥ 1 pixel; got {step:g}")
    size = 0.8 * step if length is None else check_finite("length", length)
    if size < 0:
        raise InvalidInputError(f"length must be ≥ 0 pixels; got {size:g}")
    width = (
        max(1, round(min(h, w) / 240)) if thickness is None else _thickness("thickness", thickness)
    )
    levels = np.array([check_finite("contour_levels_deg", v) for v in contour_levels_deg])
    if levels.size and np.any(np.abs(levels) > 90):
        raise InvalidInputError(
            f"contour_levels_deg must lie in [-90, 90] degrees; got {levels.tolist()}"
        )

    lat = f.latitude.astype(np.float64)
    if alpha > 0:
        colours = latitude_colormap(lat)
        blend = cv2.addWeighted(out, 1.0 - alpha, colours, alpha, 0.0)
        np.copyto(out, blend, where=f.valid[..., None])
    xs = np.arange(w, dtype=np.float64) + 0.5
    ys = np.arange(h, dtype=np.float64) + 0.5
    radians = [math.radians(float(v)) for v in levels if not (horizon and v == 0)]
    cells = candidate_cells(lat, [*radians, 0.0] if horizon else radians)
    for level in radians:
        seg = contour_segments(lat, level, xs, ys, cells=cells)
        _polylines(out, seg, line_rgb, width)
    if horizon:
        seg = contour_segments(lat, 0.0, xs, ys, cells=cells)
        _polylines(out, seg, line_rgb, max(2, 2 * width))
    if size > 0 and f.valid.any():
        _polylines(out, _arrow_polylines(f, step, size), rgb, width)
    return out


def draw_horizon(
    image: ArrayLike,
    camera_or_field: Camera | PerspectiveField,
    *,
    color: Sequence[int] = (255, 215, 0),
    thickness: int | None = None,
) -> RGB8:
    """Draw the horizon (the 0° latitude line) of a camera or a field on an image.

    Parameters
    ----------
    image : array_like, shape (H, W) or (H, W, C)
        Any image [`to_rgb8`][pfields.viz.to_rgb8] accepts, of the camera's or field's size.
    camera_or_field : Camera or PerspectiveField
        A camera gives the exact line ([`pfields.horizon_line`][pfields.horizon_line]), a field its
        zero-latitude contour ([`pfields.horizon_from_field`][pfields.horizon_from_field]).
    color : (int, int, int), optional
        RGB (default gold).
    thickness : int, optional
        Line width in pixels; default ``max(2, min(H, W) // 150)``.

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
    """
    from ..horizon import horizon_from_field, horizon_line

    out = to_rgb8(image)
    h, w = out.shape[:2]
    if isinstance(camera_or_field, Camera):
        if (camera_or_field.height, camera_or_field.width) != (h, w):
            raise InvalidInputError(
                f"camera is {camera_or_field.width}×{camera_or_field.height} but the image "
                f"is {w}×{h}"
            )
        seg = horizon_line(camera_or_field)
    elif isinstance(camera_or_field, PerspectiveField):
        seg = horizon_from_field(_check_field(camera_or_field, (h, w)))
    else:
        raise InvalidTypeError(
            "camera_or_field must be a pfields camera or a PerspectiveField; "
            f"got {type(camera_or_field).__name__}"
        )
    width = max(2, min(h, w) // 150) if thickness is None else _thickness("thickness", thickness)
    _polylines(out, seg, _check_color("color", color), width)
    return out
