"""Legends: the latitude colour bar, error maps and their scale, a legend beside a picture."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, as_list, check_finite, check_size
from .._opencv import opencv
from ..errors import InvalidInputError, InvalidTypeError
from .fields import latitude_colormap
from .rgb import RGB8, Color, _check_color, ascii_text, check_canvas, to_rgb8

__all__ = ["error_colormap", "error_legend", "latitude_legend", "with_legend"]

cv2 = opencv()

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FRAME: Color = (60, 60, 60)
_MARGIN = 4  # pixels around the title, the bar and the labels
_TICK = 4  # tick length in pixels
_MIN_BAR = 16  # the shortest bar worth drawing, in pixels
#: OpenCV's viridis table (256 levels), RGB.
_VIRIDIS: RGB8 = np.ascontiguousarray(
    cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_VIRIDIS)[:, 0, ::-1]
)


def error_colormap(error: ArrayLike, vmax: float) -> RGB8:
    """Colours of errors on the viridis map, from 0 (dark purple) to ``vmax`` (yellow).

    Parameters
    ----------
    error : array_like, shape (...)
        Errors ``≥ 0`` in any unit (values below 0 are drawn as 0, above ``vmax`` as
        ``vmax``); NaN (an invalid pixel) is black.
    vmax : float
        The error drawn yellow, ``> 0``, in the unit of ``error``.

    Returns
    -------
    rgb : ndarray of uint8, shape (..., 3)
        OpenCV's ``COLORMAP_VIRIDIS`` at 256 levels: ``(68, 1, 84)`` at 0 and
        ``(253, 231, 37)`` at ``vmax``, the nearest level in between.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> pf.viz.error_colormap([0.0, 5.0, np.nan], vmax=5.0).tolist()
    [[68, 1, 84], [253, 231, 37], [0, 0, 0]]
    """
    top = check_finite("vmax", vmax)
    if top <= 0:
        raise InvalidInputError(f"vmax must be > 0; got {top:g}")
    values = as_float_array("error", error).astype(np.float64)
    finite = np.isfinite(values)
    with np.errstate(invalid="ignore", over="ignore"):  # inf (a tiny vmax) clips to 1
        t = np.clip(np.where(finite, values, 0.0) / top, 0.0, 1.0)
    out: RGB8 = _VIRIDIS[np.rint(t * 255.0).astype(np.intp)]
    out[~finite] = 0
    return out


def _font_scale(height: int) -> float:
    """The default font scale of a legend ``height`` pixels tall.

    0.35 to 0.6 up to 600 pixels, then growing with the height (a legend beside a photo
    stays legible), at most 3.
    """
    if height <= 600:
        return min(0.6, max(0.35, height / 500.0))
    return min(3.0, height / 1000.0)


def _tick_label(value: float, signed: bool) -> str:
    return "0" if value == 0 else f"{value:+.3g}" if signed else f"{value:.3g}"


def _bar(
    height: int,
    colours: Callable[[NDArray[np.float64]], RGB8],
    vmin: float,
    vmax: float,
    ticks: Sequence[float],
    title: str,
    labels: Sequence[str],
    emphasis: float | None,
    background: Any,
    font_scale: float | None,
) -> RGB8:
    """A vertical colour bar, ``vmax`` at the top, with ticks, labels and a title."""
    h = check_size("height", height)
    if not isinstance(title, str):
        raise InvalidTypeError(f"title must be a str; got {type(title).__name__}")
    bg = _check_color("background", background)
    scale = _font_scale(h) if font_scale is None else check_finite("font_scale", font_scale)
    if scale <= 0:
        raise InvalidInputError(f"font_scale must be > 0; got {scale:g}")
    ink: Color = (0, 0, 0) if sum(bg) > 3 * 127 else (255, 255, 255)
    texts = [ascii_text(s) for s in labels]
    (title_w, title_h), title_base = cv2.getTextSize(ascii_text(title), _FONT, scale, 1)
    sizes = [cv2.getTextSize(t, _FONT, scale, 1)[0] for t in texts]
    label_w = max((w for w, _ in sizes), default=0)
    label_h = max((th for _, th in sizes), default=title_h)
    bar_w = max(10, round(30 * scale))
    x0 = _MARGIN
    y0 = _MARGIN + title_h + title_base + _MARGIN + label_h // 2 + 1
    y1 = h - _MARGIN - label_h // 2 - 1
    if y1 - y0 < _MIN_BAR:
        raise InvalidInputError(
            f"height must be ≥ {h + _MIN_BAR - (y1 - y0)} pixels for a legend with "
            f"font_scale {scale:g}; got {h}"
        )
    width = max(title_w, bar_w + _TICK + 2 + label_w) + 2 * _MARGIN
    check_canvas("the legend", width, h, "use a shorter title or labels, or a smaller font_scale")
    out = np.empty((h, width, 3), dtype=np.uint8)
    out[...] = bg
    cv2.putText(out, ascii_text(title), (x0, _MARGIN + title_h), _FONT, scale, ink, 1, cv2.LINE_AA)
    rows = vmax - (np.arange(y0, y1) + 0.5 - y0) / (y1 - y0) * (vmax - vmin)
    out[y0:y1, x0 : x0 + bar_w] = colours(rows)[:, None, :]

    def row_of(value: float) -> int:
        row = math.floor(y0 + (vmax - value) / (vmax - vmin) * (y1 - y0))
        return int(min(y1 - 1, max(y0, row)))

    if emphasis is not None:
        r = row_of(emphasis)
        out[max(y0, r - 1) : min(y1, r + 1), x0 : x0 + bar_w] = _FRAME
    cv2.rectangle(out, (x0 - 1, y0 - 1), (x0 + bar_w, y1), _FRAME, 1)
    for value, text, (_, th) in zip(ticks, texts, sizes, strict=True):
        r = row_of(value)
        cv2.line(out, (x0 + bar_w, r), (x0 + bar_w + _TICK - 1, r), _FRAME, 1)
        position = (x0 + bar_w + _TICK + 2, r + th // 2)
        cv2.putText(out, text, position, _FONT, scale, ink, 1, cv2.LINE_AA)
    return out


def _ticks(name: str, values: Sequence[float], low: float, high: float) -> list[float]:
    ticks = [check_finite(name, v) for v in as_list(name, values)]
    if any(not low <= v <= high for v in ticks):
        raise InvalidInputError(f"{name} must lie in [{low:g}, {high:g}]; got {ticks}")
    return ticks


def latitude_legend(
    height: int,
    *,
    ticks_deg: Sequence[float] = (-90.0, -45.0, 0.0, 45.0, 90.0),
    background: Sequence[int] = (255, 255, 255),
    font_scale: float | None = None,
) -> RGB8:
    """The colour bar of [`latitude_colormap`][pfields.viz.latitude_colormap], in degrees.

    Parameters
    ----------
    height : int
        Pixels; the bar fills it below the title ``latitude (deg)``.
    ticks_deg : sequence of float, optional
        Latitudes in ``[-90, 90]`` degrees to tick and label (default every 45°).
    background : (int, int, int), optional
        RGB around the bar (default white; the text is black, white on a dark background).
    font_scale : float, optional
        OpenCV font scale; default from the height: 0.35 to 0.6 up to 600 pixels, then
        ``height / 1000`` (at most 3), so that a legend beside a large photo stays legible.

    Returns
    -------
    rgb : ndarray of uint8, shape (height, W, 3)
        The zenith (+90°, dark red) at the top, the nadir (−90°, dark blue) at the bottom,
        white at the horizon, which is marked by a dark line as in
        [`draw_field`][pfields.viz.draw_field]. Row ``r`` of the bar shows the latitude at
        its centre. ``W`` fits the labels.

    Raises
    ------
    InvalidInputError
        If ``height`` leaves no room for a bar (about 60 pixels at the smallest font).

    Examples
    --------
    >>> import pfields as pf
    >>> pf.viz.latitude_legend(200).shape[0]
    200
    """
    ticks = _ticks("ticks_deg", ticks_deg, -90.0, 90.0)
    return _bar(
        height,
        lambda deg: latitude_colormap(np.radians(deg)),
        -90.0,
        90.0,
        ticks,
        "latitude (deg)",
        [_tick_label(v, signed=True) for v in ticks],
        0.0,
        background,
        font_scale,
    )


def error_legend(
    height: int,
    vmax: float,
    *,
    ticks: Sequence[float] | None = None,
    title: str = "error (deg)",
    background: Sequence[int] = (255, 255, 255),
    font_scale: float | None = None,
) -> RGB8:
    """The scale of [`error_colormap`][pfields.viz.error_colormap]: 0 below, ``vmax`` on top.

    Parameters
    ----------
    height : int
        Pixels.
    vmax : float
        The error drawn yellow (``> 0``), in the unit the title names.
    ticks : sequence of float, optional
        Values in ``[0, vmax]`` to tick and label (default ``0, vmax/2, vmax``).
    title : str, optional
        Written above the bar (default ``"error (deg)"``; ``°`` is written ``deg``).
    background, font_scale
        As in [`latitude_legend`][pfields.viz.latitude_legend].

    Returns
    -------
    rgb : ndarray of uint8, shape (height, W, 3)
    """
    top = check_finite("vmax", vmax)
    if top <= 0:
        raise InvalidInputError(f"vmax must be > 0; got {top:g}")
    values = _ticks("ticks", (0.0, top / 2, top) if ticks is None else ticks, 0.0, top)
    return _bar(
        height,
        lambda v: error_colormap(v, top),
        0.0,
        top,
        values,
        title,
        [_tick_label(v, signed=False) for v in values],
        None,
        background,
        font_scale,
    )


def with_legend(
    image: ArrayLike,
    legend: ArrayLike,
    *,
    gap: int = 8,
    background: Sequence[int] = (255, 255, 255),
) -> RGB8:
    """A picture with a legend to its right, both centred vertically.

    Parameters
    ----------
    image, legend : array_like
        Any images [`to_rgb8`][pfields.viz.to_rgb8] accepts (e.g. a
        [`draw_field`][pfields.viz.draw_field] picture and a
        [`latitude_legend`][pfields.viz.latitude_legend]).
    gap : int, optional
        Pixels between the two.
    background : (int, int, int), optional
        RGB of the space around them.

    Returns
    -------
    rgb : ndarray of uint8, shape (max(H1, H2), W1 + gap + W2, 3)
        ``image`` unchanged at the left.
    """
    a, b = to_rgb8(image), to_rgb8(legend)
    if isinstance(gap, bool) or not isinstance(gap, int) or gap < 0:
        raise InvalidInputError(f"gap must be a whole number of pixels ≥ 0; got {gap!r}")
    bg = _check_color("background", background)
    h = max(a.shape[0], b.shape[0])
    w = a.shape[1] + gap + b.shape[1]
    check_canvas("the picture with its legend", w, h, f"use a smaller gap ({gap}) or image")
    out = np.empty((h, w, 3), dtype=np.uint8)
    out[...] = bg
    ya, yb = (h - a.shape[0]) // 2, (h - b.shape[0]) // 2
    out[ya : ya + a.shape[0], : a.shape[1]] = a
    out[yb : yb + b.shape[0], a.shape[1] + gap :] = b
    return out
