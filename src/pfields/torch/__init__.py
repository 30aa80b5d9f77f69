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

from ..calibration.batched import BatchCalibration
from ..calibration.batched import calibrate_batch as calibrate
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
from .data import DatasetViews, PanoramaViews, collate_views
from .fields import camera_from_params, params_from_camera, perspective_field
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
    "BatchCalibration",
    "DatasetViews",
    "ImageCalibration",
    "PanoramaViews",
    "ParamNet",
    "PerspectiveNet",
    "Prediction",
    "calibrate",
    "calibrate_image",
    "camera_from_params",
    "collate_views",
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
    "perspective_loss",
    "perspective_regression_loss",
]


#: Names of pfields 0.1's torch layer that had their own copy of a camera formula, and what
#: replaces each (CHANGELOG.md, 0.2.0).
_RETIRED = {
    "perspective_field_generic": "pfields.perspective_field(camera, method='finite_difference') "
    "of a camera whose parameters are tensors (any registered model)",
    "pinhole_projection": "the project / unproject methods of pfields.Pinhole with tensor "
    "parameters",
    "unified_projection": "the project / unproject methods of pfields.UnifiedSpherical with "
    "tensor parameters",
    "up_direction": "camera.up_direction of a camera whose roll and pitch are tensors",
}


def __getattr__(name: str) -> object:
    if name in _RETIRED:
        raise AttributeError(
            f"pfields.torch.{name} was retired in pfields 0.2 (the torch layer has no camera "
            f"formula of its own); use {_RETIRED[name]}"
        )
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
