"""Camera models: intrinsics plus orientation to gravity, in pixel units.

Every model has ``width``, ``height``, ``roll``, ``pitch``, ``project``, ``unproject``,
``up_direction`` and ``replace``; see [`Camera`][pfields.cameras.Camera]. ``MODELS`` is the one
registry
of models (name → class); a new model is one module and one
[`register_model`][pfields.cameras.register_model] line
below (``docs/architecture.md`` shows the steps).
"""

from __future__ import annotations

from ._base import MODEL_PROTOCOL, Camera, check_camera
from ._batch import stack
from ._geometry import centered_vfov, focal_from_general_vfov, general_vfov, principal_point
from ._intrinsic import IntrinsicCamera, Parameter
from ._registry import (
    MODELS,
    camera_from_dict,
    dict_from_camera,
    model_class,
    register_model,
    unregister_model,
)
from .brown_conrady import BrownConrady
from .description import ModelDescription, ParameterDescription, describe, describe_all
from .division import Division
from .double_sphere import DoubleSphere
from .equirectangular import Equirectangular
from .eucm import EnhancedUnified
from .fov import FieldOfView
from .kannala_brandt import KannalaBrandt
from .pinhole import Pinhole
from .rad_tan_thin_prism_fisheye import RadTanThinPrismFisheye
from .rotation import camera_from_world, roll_pitch_from_up, up_direction, wrap_angle
from .thin_prism_fisheye import ThinPrismFisheye
from .unified import UnifiedSpherical
from .warped import Warped

# The registry: one line per model.
register_model(Pinhole)
register_model(UnifiedSpherical)
register_model(Equirectangular)
register_model(Warped)
register_model(BrownConrady)
register_model(KannalaBrandt)
register_model(ThinPrismFisheye)
register_model(RadTanThinPrismFisheye)
register_model(FieldOfView)
register_model(Division)
register_model(EnhancedUnified)
register_model(DoubleSphere)

__all__ = [
    "MODELS",
    "MODEL_PROTOCOL",
    "BrownConrady",
    "Camera",
    "Division",
    "DoubleSphere",
    "EnhancedUnified",
    "Equirectangular",
    "FieldOfView",
    "IntrinsicCamera",
    "KannalaBrandt",
    "ModelDescription",
    "Parameter",
    "ParameterDescription",
    "Pinhole",
    "RadTanThinPrismFisheye",
    "ThinPrismFisheye",
    "UnifiedSpherical",
    "Warped",
    "camera_from_dict",
    "camera_from_world",
    "centered_vfov",
    "check_camera",
    "describe",
    "describe_all",
    "dict_from_camera",
    "focal_from_general_vfov",
    "general_vfov",
    "model_class",
    "principal_point",
    "register_model",
    "roll_pitch_from_up",
    "stack",
    "unregister_model",
    "up_direction",
    "wrap_angle",
]
