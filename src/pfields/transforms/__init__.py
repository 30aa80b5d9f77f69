"""Transforms that keep image, Perspective Field, camera and points consistent.

Every transform has ``.image(img)``, ``.field(field)``, ``.camera(cam)``, ``.points(xy)``,
its 3×3 ``.matrix`` (input to output pixel coordinates, pixel centres at ``+0.5``), its
``.output_size`` and ``.inverse()``. The law they obey (tested with hypothesis):
``t.field(perspective_field(cam)) ≈ perspective_field(t.camera(cam))`` — to float
precision for the exact transforms ([`Crop`][pfields.transforms.Crop],
[`HFlip`][pfields.transforms.HFlip], [`VFlip`][pfields.transforms.VFlip],
[`Rot90`][pfields.transforms.Rot90]), to the interpolation accuracy of
[`resample_field`][pfields.transforms.resample_field] for the
resampling ones ([`Resize`][pfields.transforms.Resize], [`Rotate`][pfields.transforms.Rotate],
[`Homography`][pfields.transforms.Homography]).

Examples
--------
>>> import numpy as np, pfields as pf
>>> from pfields.transforms import Compose, Crop, HFlip, Resize
>>> cam = pf.Pinhole.from_degrees(400, 300, vfov_deg=60, roll_deg=5)
>>> t = Compose([Crop(40, 10, 320, 240), Resize(160, 120), HFlip()])
>>> t.camera(cam).width, round(t.camera(cam).roll, 6) == round(-cam.roll, 6)
(160, True)
>>> t.points([[40.0, 10.0]]).tolist()
[[160.0, 0.0]]
"""

from __future__ import annotations

from ._base import Transform
from ._compose import Compose
from ._exact import Crop, HFlip, Rot90, VFlip
from ._random import homography_from_points, random_crop, random_perspective
from ._warps import (
    MIN_UP_NORM,
    RESAMPLING_WEIGHT_STEP,
    Homography,
    Resize,
    Rotate,
    resample_field,
)

__all__ = [
    "MIN_UP_NORM",
    "RESAMPLING_WEIGHT_STEP",
    "Compose",
    "Crop",
    "HFlip",
    "Homography",
    "Resize",
    "Rot90",
    "Rotate",
    "Transform",
    "VFlip",
    "homography_from_points",
    "random_crop",
    "random_perspective",
    "resample_field",
]
