"""pfields: exact, fast Perspective Fields for single-image camera calibration.

The per-pixel Up vector and Latitude of an image (Jin et al., CVPR 2023) for every camera
model in ``pfields.cameras.MODELS``, in NumPy.

``import pfields`` loads only the cameras and fields; everything else (and OpenCV, SciPy)
is imported on first use of a name.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .cameras import (
    MODELS,
    BrownConrady,
    Camera,
    Division,
    DoubleSphere,
    EnhancedUnified,
    Equirectangular,
    FieldOfView,
    IntrinsicCamera,
    KannalaBrandt,
    Pinhole,
    RadTanThinPrismFisheye,
    ThinPrismFisheye,
    UnifiedSpherical,
    Warped,
    camera_from_dict,
    camera_from_world,
    centered_vfov,
    dict_from_camera,
    general_vfov,
    principal_point,
    roll_pitch_from_up,
    stack,
    up_direction,
)
from .errors import (
    FileFormatError,
    InvalidIndexError,
    InvalidInputError,
    InvalidTypeError,
    MissingDependencyError,
    PFieldsError,
    PFieldsWarning,
)
from .fields import PerspectiveField, perspective_at, perspective_field

if TYPE_CHECKING:  # the lazy names below, for type checkers and IDEs
    from . import conventions, interop, limits, transforms, viz
    from ._compiled import get_num_threads, set_num_threads
    from .applications import (
        Cutout,
        Ranking,
        object_cutout,
        rank_by_apfd,
        sliding_window,
    )
    from .calibration import (
        BatchCalibration,
        CalibrationResult,
        calibrate,
        calibrate_batch,
        calibrate_many,
        perturb_field,
    )
    from .horizon import (
        VanishingPoint,
        horizon_from_field,
        horizon_line,
        vertical_vanishing_point,
    )
    from .io import load_camera, load_field, load_metadata, read_image, save_field, write_image
    from .metrics import (
        CameraErrors,
        ErrorSummary,
        FieldErrors,
        aggregate,
        apfd,
        camera_errors,
        field_errors,
        latitude_error,
        pfd,
        up_error,
    )
    from .panorama import (
        View,
        render,
        render_maps,
        reproject,
        reproject_maps,
        reproject_points,
        sample_cameras,
        synthetic_panorama,
        undistorted,
        upright,
    )

#: Names imported on first use: name → module.
_LAZY: dict[str, str] = {
    **dict.fromkeys(["get_num_threads", "set_num_threads"], "_compiled"),
    **dict.fromkeys(
        ["Cutout", "Ranking", "object_cutout", "rank_by_apfd", "sliding_window"],
        "applications",
    ),
    **dict.fromkeys(
        [
            "BatchCalibration",
            "CalibrationResult",
            "calibrate",
            "calibrate_batch",
            "calibrate_many",
            "perturb_field",
        ],
        "calibration",
    ),
    **dict.fromkeys(
        ["VanishingPoint", "horizon_from_field", "horizon_line", "vertical_vanishing_point"],
        "horizon",
    ),
    **dict.fromkeys(
        ["load_camera", "load_field", "load_metadata", "read_image", "save_field", "write_image"],
        "io",
    ),
    **dict.fromkeys(
        [
            "CameraErrors",
            "ErrorSummary",
            "FieldErrors",
            "aggregate",
            "apfd",
            "camera_errors",
            "field_errors",
            "latitude_error",
            "pfd",
            "up_error",
        ],
        "metrics",
    ),
    **dict.fromkeys(
        [
            "View",
            "render",
            "render_maps",
            "reproject",
            "reproject_maps",
            "reproject_points",
            "sample_cameras",
            "synthetic_panorama",
            "undistorted",
            "upright",
        ],
        "panorama",
    ),
}
#: Subpackages available as attributes, imported on first use.
_SUBMODULES = frozenset({"conventions", "interop", "limits", "transforms", "viz"})


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "MODELS",
    "BatchCalibration",
    "BrownConrady",
    "CalibrationResult",
    "Camera",
    "CameraErrors",
    "Cutout",
    "Division",
    "DoubleSphere",
    "EnhancedUnified",
    "Equirectangular",
    "ErrorSummary",
    "FieldErrors",
    "FieldOfView",
    "FileFormatError",
    "IntrinsicCamera",
    "InvalidIndexError",
    "InvalidInputError",
    "InvalidTypeError",
    "KannalaBrandt",
    "MissingDependencyError",
    "PFieldsError",
    "PFieldsWarning",
    "PerspectiveField",
    "Pinhole",
    "RadTanThinPrismFisheye",
    "Ranking",
    "ThinPrismFisheye",
    "UnifiedSpherical",
    "VanishingPoint",
    "View",
    "Warped",
    "__version__",
    "aggregate",
    "apfd",
    "calibrate",
    "calibrate_batch",
    "calibrate_many",
    "camera_errors",
    "camera_from_dict",
    "camera_from_world",
    "centered_vfov",
    "conventions",
    "dict_from_camera",
    "field_errors",
    "general_vfov",
    "get_num_threads",
    "horizon_from_field",
    "horizon_line",
    "interop",
    "latitude_error",
    "limits",
    "load_camera",
    "load_field",
    "load_metadata",
    "object_cutout",
    "perspective_at",
    "perspective_field",
    "perturb_field",
    "pfd",
    "principal_point",
    "rank_by_apfd",
    "read_image",
    "render",
    "render_maps",
    "reproject",
    "reproject_maps",
    "reproject_points",
    "roll_pitch_from_up",
    "sample_cameras",
    "save_field",
    "set_num_threads",
    "sliding_window",
    "stack",
    "synthetic_panorama",
    "transforms",
    "undistorted",
    "up_direction",
    "up_error",
    "upright",
    "vertical_vanishing_point",
    "viz",
    "write_image",
]
