"""The DPT-style decoder heads of PerspectiveNet and its low-level encoder.

Each head projects the four MiT maps to ``embed_dim`` channels (per-token linear layers
``linear_c{1..4}.proj``), then 3×3 convs to ``fusion_dim`` (``linear_c{i}_proc``) and fuses
them coarse to fine with DPT fusion blocks (each upsamples 2×). The stride-2 result is
concatenated with the low-level encoder's features, then ``conv_fuse_conv0`` (3×3 + ReLU),
2× bilinear upsampling, ``conv_fuse_conv1`` (3×3 + ReLU) and a 1×1 prediction conv give
per-pixel outputs at the input resolution.

The official residual units apply an *in-place* ReLU to their input, so the skip connection
adds ``relu(x)``, not ``x``; the fusion blocks add into their first input in place. Both
are reproduced (without mutating tensors autograd still needs).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["DPTHead", "FeatureFusionBlock", "LowLevelEncoder", "ResidualConvUnit"]


class LowLevelEncoder(nn.Module):
    """Conv 7×7/2 (no bias) → BatchNorm → ReLU: stride-2 features for the heads."""

    def __init__(self, channels: int = 64, in_channels: int = 3) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, channels, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, 3, H, W)`` to ``(B, channels, H/2, W/2)``."""
        return F.relu(self.bn1(self.conv1(x)))


class ResidualConvUnit(nn.Module):
    """``relu(x) + conv2(relu(conv1(relu(x))))`` (the official in-place ReLU on the skip)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        """Same shape in and out."""
        x = F.relu(x)
        return self.conv2(F.relu(self.conv1(x))) + x


class FeatureFusionBlock(nn.Module):
    """``up2(unit2(coarse + unit1(skip)))``, or ``up2(unit2(coarse))`` for the coarsest."""

    def __init__(self, channels: int, unit2_only: bool = False) -> None:
        super().__init__()
        if not unit2_only:
            self.resConfUnit1 = ResidualConvUnit(channels)
        self.resConfUnit2 = ResidualConvUnit(channels)

    def forward(self, coarse: Tensor, skip: Tensor | None = None) -> Tensor:
        """Fuse and upsample 2× (bilinear, half-pixel centres)."""
        x = coarse if skip is None else coarse + self.resConfUnit1(skip)
        x = self.resConfUnit2(x)
        return F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)


class TokenProjection(nn.Module):
    """Per-pixel linear map of a ``(B, C, H, W)`` map to ``(B, D, H, W)`` (``proj``)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.proj = nn.Linear(in_channels, out_channels)

    def forward(self, x: Tensor) -> Tensor:
        """Project the channels."""
        return self.proj(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


class ConvReLU(nn.Module):
    """3×3 conv (``conv``) followed by ReLU."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        """Conv then ReLU."""
        return F.relu(self.conv(x))


class DPTHead(nn.Module):
    """One decoder head (``gravity_head`` or ``latitude_head``).

    Parameters
    ----------
    outputs : int
        Output channels of the 1×1 prediction conv.
    prediction_name : str
        Attribute name of that conv (``"linear_pred_gravity"``, ``"linear_pred_latitude"``).
    in_dims : tuple of 4 int, optional
        Channels of the four backbone maps.
    embed_dim, fusion_dim : int, optional
        Widths of the token projections (768) and of the fusion path (256).
    low_level_dim : int, optional
        Channels of the low-level features concatenated at stride 2 (64).
    head_dims : (int, int), optional
        Outputs of ``conv_fuse_conv0`` and ``conv_fuse_conv1`` (64, 32).
    """

    def __init__(
        self,
        outputs: int,
        prediction_name: str,
        in_dims: tuple[int, int, int, int] = (64, 128, 320, 512),
        embed_dim: int = 768,
        fusion_dim: int = 256,
        low_level_dim: int = 64,
        head_dims: tuple[int, int] = (64, 32),
    ) -> None:
        super().__init__()
        self.prediction_name = prediction_name
        for i in (4, 3, 2, 1):
            self.add_module(f"linear_c{i}", TokenProjection(in_dims[i - 1], embed_dim))
        for i in (4, 3, 2, 1):
            self.add_module(f"linear_c{i}_proc", nn.Conv2d(embed_dim, fusion_dim, 3, padding=1))
        self.fusion1 = FeatureFusionBlock(fusion_dim)
        self.fusion2 = FeatureFusionBlock(fusion_dim)
        self.fusion3 = FeatureFusionBlock(fusion_dim)
        self.fusion4 = FeatureFusionBlock(fusion_dim, unit2_only=True)
        self.conv_fuse_conv0 = ConvReLU(fusion_dim + low_level_dim, head_dims[0])
        self.conv_fuse_conv1 = ConvReLU(head_dims[0], head_dims[1])
        self.add_module(prediction_name, nn.Conv2d(head_dims[1], outputs, 1))

    def _stage(self, i: int, x: Tensor) -> Tensor:
        proc: nn.Module = getattr(self, f"linear_c{i}_proc")
        return proc(getattr(self, f"linear_c{i}")(x))  # type: ignore[no-any-return]

    def forward(self, features: list[Tensor], low_level: Tensor) -> Tensor:
        """Backbone maps (strides 4–32) and low-level features (stride 2) to outputs (stride 1).

        Parameters
        ----------
        features : list of 4 Tensor
            ``(B, in_dims[i], H/2^(i+2), W/2^(i+2))``; ``H, W`` multiples of 32.
        low_level : Tensor, shape (B, low_level_dim, H/2, W/2)

        Returns
        -------
        Tensor, shape (B, outputs, H, W)
        """
        c1, c2, c3, c4 = features
        x = self.fusion4(self._stage(4, c4))
        x = self.fusion3(x, self._stage(3, c3))
        x = self.fusion2(x, self._stage(2, c2))
        x = self.fusion1(x, self._stage(1, c1))
        x = self.conv_fuse_conv0(torch.cat([x, low_level], dim=1))
        x = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)
        x = self.conv_fuse_conv1(x)
        prediction: nn.Module = getattr(self, self.prediction_name)
        return prediction(x)  # type: ignore[no-any-return]


class PersformerHeads(nn.Module):
    """The two heads under their checkpoint names ``gravity_head`` and ``latitude_head``."""

    def __init__(self, up_outputs: int, latitude_outputs: int, **widths: Any) -> None:
        super().__init__()
        self.gravity_head = DPTHead(up_outputs, "linear_pred_gravity", **widths)  # type: ignore[arg-type]
        self.latitude_head = DPTHead(latitude_outputs, "linear_pred_latitude", **widths)  # type: ignore[arg-type]
