"""Panoramas: views any camera sees of them, camera samplers, and a procedural scene.

- :mod:`~pfields.panorama.views`: :func:`render`, :func:`render_maps`, :class:`View`;
- :mod:`~pfields.panorama.samplers`: :func:`sample_cameras` and the paper's :data:`PRESETS`;
- :mod:`~pfields.panorama.synthetic`: :func:`synthetic_panorama`.
"""

from __future__ import annotations

from .views import Interpolation, RenderMaps, View, render, render_maps
from .samplers import PRESETS, samplable_models, sample_cameras
from .synthetic import EYE_HEIGHT, synthetic_panorama

__all__ = [
    "EYE_HEIGHT",
    "PRESETS",
    "Interpolation",
    "RenderMaps",
    "View",
    "render",
    "render_maps",
    "samplable_models",
    "sample_cameras",
    "synthetic_panorama",
]
