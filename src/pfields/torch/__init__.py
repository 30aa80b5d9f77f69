"""Optional torch layer: differentiable fields, bins, losses and the paper's networks.

``calibrate_image(path, checkpoint=...)`` goes from a photo to its camera in one call.

Importing ``pfields`` never imports torch; ``from pfields import torch as pft`` does
(install with ``pip install pfields[torch]``).
"""

from __future__ import annotations

try:
    import torch as _torch  # noqa: F401
except ImportError as error:  # pragma: no cover - exercised without torch installed
    raise ImportError(
        "pfields.torch needs PyTorch; install it with `pip install pfields[torch]`"
    ) from error

from . import data, nn
from .bins import (
    LATITUDE_BINS,
    LATITUDE_IGNORE,
    UP_BINS,
    UP_INVALID,
    decode_latitude_bins,
    decode_latitude_logits,
    decode_up_bins,
    decode_up_logits,
    encode_latitude_bins,
    encode_up_bins,
)
from .data import PanoramaViews
from .fields import (
    camera_from_params,
    params_from_camera,
    perspective_field,
    perspective_field_generic,
    pinhole_projection,
    unified_projection,
    up_direction,
)
from .image import ImageCalibration, calibrate_image
from .losses import (
    field_targets,
    param_loss,
    param_targets,
    perspective_loss,
    perspective_regression_loss,
)
from .nn import VERSIONS, ParamNet, PerspectiveNet, Prediction

__all__ = [
    "LATITUDE_BINS",
    "LATITUDE_IGNORE",
    "UP_BINS",
    "UP_INVALID",
    "VERSIONS",
    "ImageCalibration",
    "PanoramaViews",
    "ParamNet",
    "PerspectiveNet",
    "Prediction",
    "calibrate_image",
    "camera_from_params",
    "data",
    "decode_latitude_bins",
    "decode_latitude_logits",
    "decode_up_bins",
    "decode_up_logits",
    "encode_latitude_bins",
    "encode_up_bins",
    "field_targets",
    "nn",
    "param_loss",
    "param_targets",
    "params_from_camera",
    "perspective_field",
    "perspective_field_generic",
    "perspective_loss",
    "perspective_regression_loss",
    "pinhole_projection",
    "unified_projection",
    "up_direction",
]
