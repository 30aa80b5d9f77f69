"""Vectorised marching squares: level-set segments of a scalar grid (private).

Used by [`pfields.viz`][pfields.viz] (latitude contours) and
[`pfields.applications`][pfields.applications]
(the horizon as the zero-latitude contour).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["candidate_cells", "contour_segments", "edge_crossings"]

FloatArray = NDArray[np.floating[Any]]


def edge_crossings(
    values: NDArray[np.float64], level: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where the level set crosses each grid edge, as a fraction along the edge.

    Parameters
    ----------
    values : ndarray, shape (M, N)
        Samples on a grid; NaN marks undefined samples (their edges never cross).
    level : float
        The level.

    Returns
    -------
    horizontal : ndarray, shape (M, N - 1)
        ``t`` in ``[0, 1]`` along the edge from ``(i, j)`` to ``(i, j + 1)``, NaN where the
        edge does not cross the level.
    vertical : ndarray, shape (M - 1, N)
        The same along the edge from ``(i, j)`` to ``(i + 1, j)``.

    Notes
    -----
    A sample equal to the level counts as above it, so a level through a sample is
    found once on each edge that leaves it toward a sample below.
    """
    above = values >= level
    with np.errstate(invalid="ignore", divide="ignore"):
        d = values - level
        h = (above[:, :-1] != above[:, 1:]) & np.isfinite(d[:, :-1]) & np.isfinite(d[:, 1:])
        v = (above[:-1] != above[1:]) & np.isfinite(d[:-1]) & np.isfinite(d[1:])
        th = np.where(h, d[:, :-1] / (d[:, :-1] - d[:, 1:]), np.nan)
        tv = np.where(v, d[:-1] / (d[:-1] - d[1:]), np.nan)
    return th, tv


Cells = tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]


def candidate_cells(values: NDArray[np.float64], levels: Sequence[float]) -> Cells:
    """The cells that any of ``levels`` crosses, with their corner minimum and maximum.

    Parameters
    ----------
    values : ndarray, shape (M, N)
        Samples; cells with a NaN corner are left out.
    levels : sequence of float
        The levels to be traced.

    Returns
    -------
    i, j : ndarray of int, shape (K,)
        Row and column of each cell's top-left sample.
    low, high : ndarray, shape (K,)
        Minimum and maximum of its four corners.

    Notes
    -----
    Computed once for many levels: each sample gets its band (``searchsorted`` of the
    sorted levels), and a cell can hold a level only where its corners' bands differ.
    """
    m, n = values.shape
    if m < 2 or n < 2 or len(levels) == 0:
        empty = np.empty(0, dtype=np.intp)
        return empty, empty, np.empty(0), np.empty(0)
    finite = np.isfinite(values)
    band = np.searchsorted(np.sort(np.asarray(levels, dtype=np.float64)), values, side="right")
    band = np.where(finite, band, -1)
    a, b, c, d = band[:-1, :-1], band[:-1, 1:], band[1:, :-1], band[1:, 1:]
    ok = finite[:-1, :-1] & finite[:-1, 1:] & finite[1:, :-1] & finite[1:, 1:]
    i, j = np.nonzero(ok & ((a != b) | (a != c) | (a != d)))
    corners = np.stack(
        [values[i, j], values[i, j + 1], values[i + 1, j], values[i + 1, j + 1]], axis=0
    )
    return i, j, corners.min(axis=0), corners.max(axis=0)


def contour_segments(
    values: NDArray[np.float64],
    level: float,
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
    *,
    horizontal: NDArray[np.float64] | None = None,
    vertical: NDArray[np.float64] | None = None,
    cells: Cells | None = None,
) -> NDArray[np.float64]:
    """Line segments of the level set of a grid of samples (marching squares).

    Parameters
    ----------
    values : ndarray, shape (M, N)
        Samples at ``(xs[j], ys[i])``; NaN marks undefined samples (cells touching one
        give no segment).
    level : float
        The level.
    xs : ndarray, shape (N,)
        Increasing x coordinates of the grid columns (pixels).
    ys : ndarray, shape (M,)
        Increasing y coordinates of the grid rows (pixels).
    horizontal, vertical : ndarray, optional
        Crossing points already found, shaped like ``edge_crossings``' outputs but
        holding ``x`` (horizontal edges) and ``y`` (vertical edges) coordinates; used to
        place refined points exactly on the level set.
    cells : (i, j, low, high), optional
        The cells to consider, from ``candidate_cells`` (shared between several
        levels); default every cell.

    Returns
    -------
    segments : ndarray, shape (K, 2, 2)
        ``segments[k] = ((x0, y0), (x1, y1))`` in pixels. Saddle cells are resolved by
        the mean of the four corners (the standard disambiguation). Neighbouring cells
        compute a shared edge's crossing from the same two samples in the same order,
        so the segments join exactly.
    """
    m, n = values.shape
    if m < 2 or n < 2:
        return np.empty((0, 2, 2))
    ci, cj, low, high = candidate_cells(values, [level]) if cells is None else cells
    hit = (low < level) & (high >= level)
    i, j = ci[hit], cj[hit]
    if i.size == 0:
        return np.empty((0, 2, 2))
    v00, v01 = values[i, j] - level, values[i, j + 1] - level
    v10, v11 = values[i + 1, j] - level, values[i + 1, j + 1] - level
    a00, a01, a10, a11 = v00 >= 0, v01 >= 0, v10 >= 0, v11 >= 0
    x0, x1, y0, y1 = xs[j], xs[j + 1], ys[i], ys[i + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        top = x0 + v00 / (v00 - v01) * (x1 - x0)
        bottom = x0 + v10 / (v10 - v11) * (x1 - x0)
        left = y0 + v00 / (v00 - v10) * (y1 - y0)
        right = y0 + v01 / (v01 - v11) * (y1 - y0)
    if horizontal is not None:
        top, bottom = horizontal[i, j], horizontal[i + 1, j]
    if vertical is not None:
        left, right = vertical[i, j], vertical[i, j + 1]
    e = np.stack([a00 != a01, a01 != a11, a10 != a11, a00 != a10], axis=-1)
    px = np.stack([top, x1, bottom, x0], axis=-1)
    py = np.stack([y0, right, y1, left], axis=-1)
    pts = np.stack([px, py], axis=-1)  # (K, 4, 2): top, right, bottom, left
    c = e.sum(axis=-1)
    out = []
    two = c == 2
    if two.any():
        order = np.argsort(~e[two], axis=1, kind="stable")[:, :2]
        sel = pts[two]
        rows = np.arange(sel.shape[0])[:, None]
        out.append(sel[rows, order])
    four = c == 4
    if four.any():
        centre = (v00[four] + v01[four] + v10[four] + v11[four]) / 4.0
        same = (centre >= 0) == a00[four]
        sel = pts[four]
        # centre like the top-left corner: cut off the top-right and bottom-left corners.
        first = np.where(same[:, None], [0, 1], [0, 3])
        second = np.where(same[:, None], [3, 2], [1, 2])
        rows = np.arange(sel.shape[0])[:, None]
        out.append(sel[rows, first])
        out.append(sel[rows, second])
    if not out:
        return np.empty((0, 2, 2))
    return np.concatenate(out, axis=0)
