"""Row blocks: how pfields walks an image in pieces of bounded size.

Every loop over an image's rows (the field's fast paths and generic route, the grid
fast paths of the models, the map builders of rendering and reprojection, the bands of
resampling) takes its ranges from [`row_blocks`][pfields._blocks.row_blocks], each with
its own block size: bounded temporaries, kept in cache.
"""

from __future__ import annotations

from collections.abc import Iterator

__all__ = ["row_blocks"]


def row_blocks(height: int, width: int, pixels: int) -> Iterator[tuple[int, int]]:
    """``(i0, i1)`` row ranges covering ``height`` rows, each about ``pixels`` pixels.

    Each block holds ``max(1, pixels // width)`` rows of ``width`` pixels (the last one
    fewer): at least one row, however wide.
    """
    rows = max(1, pixels // max(1, width))
    for i0 in range(0, height, rows):
        yield i0, min(height, i0 + rows)
