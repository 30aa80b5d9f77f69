"""The paper's applications of Perspective Fields, as library functions.

- [`rank_by_apfd`][pfields.applications.rank_by_apfd] (``retrieval``): perspective-aware retrieval
  of object images for a box in a background, with the best in-plane rotation (paper §4.4).
- [`sliding_window`][pfields.applications.sliding_window] (``windows``): any field predictor
  aggregated over windows, for images that are not perspective (the paper's supplement:
  windows of 0.5 H × 0.5 W on a 12 × 18 grid).
- [`object_cutout`][pfields.applications.object_cutout] (``cutout``): training pairs of the paper's
  distillation (object crops with a margin, background removed with probability 0.7).

The horizon and the vertical vanishing point are in [`pfields.horizon`][pfields.horizon]. Boxes are
``(x0, y0, width, height)`` in whole pixels: columns ``x0 … x0 + width − 1``, rows
``y0 … y0 + height − 1``.
"""

from __future__ import annotations

from .cutout import Box, Cutout, object_cutout
from .retrieval import DEFAULT_ROTATIONS_DEG, Ranking, rank_by_apfd
from .windows import sliding_window

__all__ = [
    "DEFAULT_ROTATIONS_DEG",
    "Box",
    "Cutout",
    "Ranking",
    "object_cutout",
    "rank_by_apfd",
    "sliding_window",
]
