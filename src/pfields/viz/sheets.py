"""Pictures side by side with labels, and PNG files."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_finite, check_path, check_size
from .._opencv import opencv
from ..errors import InvalidInputError, InvalidTypeError
from .rgb import RGB8, _check_color, ascii_text, check_canvas, to_rgb8

__all__ = ["contact_sheet", "save_png"]

cv2 = opencv()


def save_png(path: str | os.PathLike[str], rgb: ArrayLike) -> Path:
    """Write an RGB (or grey) image as PNG, creating the parent directory.

    Parameters
    ----------
    path : str or PathLike
        Destination; must end in ``.png``.
    rgb : array_like, shape (H, W), (H, W, 3) or (H, W, 4)
        ``uint8`` or ``uint16``, RGB(A) order (as [`draw_field`][pfields.viz.draw_field] returns).

    Returns
    -------
    Path
        The path written.
    """
    from ..io import write_image

    p = check_path("path", path)
    if p.suffix.lower() != ".png":
        raise InvalidInputError(f"path must end in .png; got {str(p)!r}")
    arr = np.asarray(rgb)
    if arr.dtype not in (np.uint8, np.uint16):
        raise InvalidTypeError(
            f"rgb must be uint8 or uint16; got {arr.dtype} — convert with pfields.viz.to_rgb8"
        )
    p.parent.mkdir(parents=True, exist_ok=True)
    return write_image(p, arr)


def contact_sheet(
    images: Sequence[ArrayLike],
    columns: int | None = None,
    labels: Sequence[str] | None = None,
    *,
    gap: int = 8,
    background: Sequence[int] = (255, 255, 255),
    font_scale: float | None = None,
) -> RGB8:
    """Tile images into one picture, optionally with a label under each.

    Parameters
    ----------
    images : sequence of array_like
        Any images [`to_rgb8`][pfields.viz.to_rgb8] accepts, of any sizes; each is centred in a cell
        of
        the largest width and height.
    columns : int, optional
        Images per row; default ``ceil(sqrt(n))``.
    labels : sequence of str, optional
        One per image, drawn under it with ``cv2.putText`` in black (white on a dark
        background). OpenCV fonts are ASCII: ``°`` is written ``deg``, other characters
        become ``?``.
    gap : int, optional
        Pixels between cells and around the sheet.
    background : (int, int, int), optional
        RGB of the sheet.
    font_scale : float, optional
        OpenCV font scale; default from the cell width (0.35 to 0.6). A label wider than its cell is
        drawn smaller (down to 0.3).

    Returns
    -------
    rgb : ndarray of uint8, shape (H, W, 3)
    """
    if not isinstance(images, Sequence) or isinstance(images, str | bytes):
        raise InvalidTypeError(f"images must be a sequence of images; got {type(images).__name__}")
    tiles = [to_rgb8(im) for im in images]
    if not tiles:
        raise InvalidInputError("images must hold at least one image; got none")
    n = len(tiles)
    cols = math.ceil(math.sqrt(n)) if columns is None else check_size("columns", columns)
    cols = min(cols, n)
    rows = math.ceil(n / cols)
    if labels is not None and (not isinstance(labels, Sequence) or isinstance(labels, str)):
        raise InvalidTypeError(f"labels must be a sequence of str; got {type(labels).__name__}")
    if labels is not None and len(labels) != n:
        raise InvalidInputError(f"labels must have one entry per image ({n}); got {len(labels)}")
    if isinstance(gap, bool) or not isinstance(gap, int) or gap < 0:
        raise InvalidInputError(f"gap must be a whole number of pixels ≥ 0; got {gap!r}")
    bg = _check_color("background", background)
    cell_w = max(t.shape[1] for t in tiles)
    cell_h = max(t.shape[0] for t in tiles)
    scale = (
        max(0.35, min(0.6, cell_w / 500.0))
        if font_scale is None
        else check_finite("font_scale", font_scale)
    )
    if scale <= 0:
        raise InvalidInputError(f"font_scale must be > 0; got {scale:g}")
    font = cv2.FONT_HERSHEY_SIMPLEX
    ink = (0, 0, 0) if sum(bg) > 3 * 127 else (255, 255, 255)
    text_thickness = max(1, round(scale * 1.5))
    label_h = 0
    if labels is not None:
        (_, th), base = cv2.getTextSize("Ag", font, scale, text_thickness)
        label_h = th + base + 6
    sheet_h = gap + rows * (cell_h + label_h + gap)
    sheet_w = gap + cols * (cell_w + gap)
    check_canvas(
        "the sheet",
        sheet_w,
        sheet_h,
        f"use fewer or smaller images, a smaller gap ({gap}) or font_scale",
    )
    sheet = np.empty((sheet_h, sheet_w, 3), dtype=np.uint8)
    sheet[...] = bg
    for k, tile in enumerate(tiles):
        r, c = divmod(k, cols)
        y0 = gap + r * (cell_h + label_h + gap)
        x0 = gap + c * (cell_w + gap)
        th_, tw_ = tile.shape[:2]
        oy, ox = y0 + (cell_h - th_) // 2, x0 + (cell_w - tw_) // 2
        sheet[oy : oy + th_, ox : ox + tw_] = tile
        if labels is not None:
            text = ascii_text(str(labels[k]))
            fit = scale
            (tw, _), base = cv2.getTextSize(text, font, fit, text_thickness)
            for _ in range(3):  # shrink a long label to its cell
                if tw <= cell_w - 4 or fit <= 0.3:
                    break
                fit = max(0.3, 0.97 * fit * (cell_w - 4) / tw)
                (tw, _), base = cv2.getTextSize(text, font, fit, text_thickness)
            tx = x0 + max(0, (cell_w - tw) // 2)
            ty = y0 + cell_h + label_h - base - 2
            cv2.putText(sheet, text, (tx, ty), font, fit, ink, text_thickness, cv2.LINE_AA)
    return sheet
