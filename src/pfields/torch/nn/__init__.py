"""The PerspectiveFields networks in plain torch (no timm, no torchvision).

``PerspectiveNet`` (MiT-B3 + DPT-style heads, optionally ParamNet's ConvNeXt-T) with the
official checkpoints' exact state_dict layout.
"""

from __future__ import annotations

from .convnext import ConvNeXt, convnext_tiny
from .heads import DPTHead, FeatureFusionBlock, LowLevelEncoder, ResidualConvUnit
from .mit import MixTransformer, mit_b3
from .perspective_net import ParamNet, PerspectiveNet, Prediction
from .resize import pil_bilinear_resize
from .versions import VERSIONS, Version

__all__ = [
    "VERSIONS",
    "ConvNeXt",
    "DPTHead",
    "FeatureFusionBlock",
    "LowLevelEncoder",
    "MixTransformer",
    "ParamNet",
    "PerspectiveNet",
    "Prediction",
    "ResidualConvUnit",
    "Version",
    "convnext_tiny",
    "mit_b3",
    "pil_bilinear_resize",
]
