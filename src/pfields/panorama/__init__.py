"""Panoramas: views any camera sees of them, camera samplers, and a procedural scene.

- ``views``: [`render`][pfields.panorama.render], [`render_maps`][pfields.panorama.render_maps],
  [`View`][pfields.panorama.View];
- ``reprojection``: [`reproject`][pfields.panorama.reproject],
  [`reproject_maps`][pfields.panorama.reproject_maps] (one camera's image seen by another
  with the same centre: undistortion, uprighting), [`upright`][pfields.panorama.upright],
  [`undistorted`][pfields.panorama.undistorted];
- ``samplers``: [`sample_cameras`][pfields.panorama.sample_cameras] and the paper's ``PRESETS``;
- ``synthetic``: [`synthetic_panorama`][pfields.panorama.synthetic_panorama].
"""

from __future__ import annotations

from .reprojection import reproject, reproject_maps, reproject_points, undistorted, upright
from .samplers import PRESETS, samplable_models, sample_cameras
from .synthetic import EYE_HEIGHT, synthetic_panorama
from .views import Interpolation, RenderMaps, View, render, render_maps

__all__ = [
    "EYE_HEIGHT",
    "PRESETS",
    "Interpolation",
    "RenderMaps",
    "View",
    "render",
    "render_maps",
    "reproject",
    "reproject_maps",
    "reproject_points",
    "samplable_models",
    "sample_cameras",
    "synthetic_panorama",
    "undistorted",
    "upright",
]
