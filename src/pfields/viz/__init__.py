"""Pictures of Perspective Fields, drawn with OpenCV (no matplotlib needed).

[`draw_field`][pfields.viz.draw_field] makes the picture of the paper's figures: green Up
arrows on a grid of valid pixels, the Latitude as a seismic colour overlay (blue below the
horizon, white on it, red above) with contour lines every 10°, and the horizon (0°)
emphasised. [`latitude_legend`][pfields.viz.latitude_legend] is its colour bar,
[`error_colormap`][pfields.viz.error_colormap] and [`error_legend`][pfields.viz.error_legend]
colour error maps and give their scale, [`with_legend`][pfields.viz.with_legend] puts a
legend beside a picture, and [`contact_sheet`][pfields.viz.contact_sheet] tiles labelled
panels. Every function takes ``uint8``, ``uint16`` or float images (float in ``[0, 1]``),
grey or colour, of any size, and returns an RGB ``uint8`` array.
"""

from __future__ import annotations

from .fields import (
    DEFAULT_CONTOUR_LEVELS_DEG,
    draw_field,
    draw_horizon,
    draw_segments,
    latitude_colormap,
)
from .legends import error_colormap, error_legend, latitude_legend, with_legend
from .rgb import to_rgb8
from .sheets import contact_sheet, save_png

__all__ = [
    "DEFAULT_CONTOUR_LEVELS_DEG",
    "contact_sheet",
    "draw_field",
    "draw_horizon",
    "draw_segments",
    "error_colormap",
    "error_legend",
    "latitude_colormap",
    "latitude_legend",
    "save_png",
    "to_rgb8",
    "with_legend",
]
