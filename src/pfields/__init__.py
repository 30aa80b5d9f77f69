"""pfields: exact, fast Perspective Fields for single-image camera calibration.

The per-pixel Up vector and Latitude of an image (Jin et al., CVPR 2023) for pinhole,
unified-spherical (fisheye) and equirectangular cameras, in NumPy.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import conventions, transforms, viz
from .applications import (
    Cutout,
    Ranking,
    VanishingPoint,
    horizon_from_field,
    horizon_line,
    object_cutout,
    rank_by_apfd,
    sliding_window,
    vertical_vanishing_point,
)
from .calibrate import CalibrationResult, calibrate, perturb_field
from .cameras import (
    Camera,
    Equirectangular,
    Pinhole,
    UnifiedSpherical,
    Warped,
    camera_from_dict,
    camera_from_world,
    camera_to_dict,
    roll_pitch_from_up,
    up_direction,
)
from .errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from .fields import PerspectiveField, perspective_at, perspective_field
from .io import load_camera, load_field, load_metadata, read_image, save_field, write_image
from .metrics import (
    CameraErrors,
    ErrorSummary,
    FieldErrors,
    aggregate,
    apfd,
    camera_errors,
    field_errors,
    general_vfov,
    latitude_error,
    pfd,
    up_error,
)
from .panorama import render, render_maps, sample_cameras, synthetic_panorama

try:
    __version__ = version("pfields")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "CalibrationResult",
    "Camera",
    "CameraErrors",
    "Cutout",
    "Equirectangular",
    "ErrorSummary",
    "FieldErrors",
    "FileFormatError",
    "InvalidInputError",
    "InvalidTypeError",
    "PFieldsError",
    "PerspectiveField",
    "Pinhole",
    "Ranking",
    "UnifiedSpherical",
    "VanishingPoint",
    "Warped",
    "__version__",
    "aggregate",
    "apfd",
    "calibrate",
    "camera_errors",
    "camera_from_dict",
    "camera_from_world",
    "camera_to_dict",
    "conventions",
    "field_errors",
    "general_vfov",
    "horizon_from_field",
    "horizon_line",
    "latitude_error",
    "load_camera",
    "load_field",
    "load_metadata",
    "object_cutout",
    "perspective_at",
    "perspective_field",
    "perturb_field",
    "pfd",
    "rank_by_apfd",
    "read_image",
    "render",
    "render_maps",
    "roll_pitch_from_up",
    "sample_cameras",
    "save_field",
    "sliding_window",
    "synthetic_panorama",
    "transforms",
    "up_direction",
    "up_error",
    "vertical_vanishing_point",
    "viz",
    "write_image",
]
