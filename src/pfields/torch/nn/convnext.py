"""ConvNeXt (the ParamNet backbone), with the module names of the official checkpoints.

``downsample_layers.{0..3}`` (stem conv 4×4/4 + LayerNorm; then LayerNorm + conv 2×2/2),
``stages.{0..3}.{j}`` (depth-wise 7×7 → LayerNorm → Linear ×4 → GELU → Linear, layer scale
``gamma``, residual), a final LayerNorm on the global average and a linear ``head``. Every
LayerNorm has eps 1e-6.

References
----------
Z. Liu et al., "A ConvNet for the 2020s", CVPR 2022.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from .mit import DropPath

__all__ = ["ConvNeXt", "convnext_tiny"]

EPS = 1e-6


class ChannelsFirstLayerNorm(nn.Module):
    """LayerNorm over the channel axis of ``(B, C, H, W)`` (parameters ``weight``, ``bias``)."""

    def __init__(self, channels: int, eps: float = EPS) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(channels))
        self.bias = nn.Parameter(torch.zeros(channels))
        self.eps = eps

    def forward(self, x: Tensor) -> Tensor:
        """Normalise each pixel's channel vector."""
        mean = x.mean(1, keepdim=True)
        var = (x - mean).pow(2).mean(1, keepdim=True)
        x = (x - mean) / torch.sqrt(var + self.eps)
        return self.weight[:, None, None] * x + self.bias[:, None, None]


class ConvNeXtBlock(nn.Module):
    """Depth-wise 7×7 → LayerNorm → 4× MLP with GELU → layer scale → residual."""

    def __init__(self, dim: int, drop_path: float = 0.0, layer_scale: float = 1e-6) -> None:
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, 7, padding=3, groups=dim)
        self.norm = nn.LayerNorm(dim, eps=EPS)
        self.pwconv1 = nn.Linear(dim, 4 * dim)
        self.act = nn.GELU()
        self.pwconv2 = nn.Linear(4 * dim, dim)
        self.gamma = nn.Parameter(torch.full((dim,), layer_scale))
        self.drop_path = DropPath(drop_path)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, C, H, W)`` to the same shape."""
        y = self.dwconv(x).permute(0, 2, 3, 1)
        y = self.pwconv2(self.act(self.pwconv1(self.norm(y))))
        return x + self.drop_path((self.gamma * y).permute(0, 3, 1, 2))


class ConvNeXt(nn.Module):
    """ConvNeXt classifier / regressor.

    Parameters
    ----------
    in_channels : int, optional
        Input channels (3 for ParamNet: up x, up y, sin latitude).
    outputs : int, optional
        Width of the linear head.
    depths, dims : sequence of 4 int, optional
        Blocks and channels per stage (ConvNeXt-T: 3/3/9/3 and 96/192/384/768).
    drop_path_rate : float, optional
        Stochastic depth rate (training only).
    """

    def __init__(
        self,
        in_channels: int = 3,
        outputs: int = 5,
        depths: Sequence[int] = (3, 3, 9, 3),
        dims: Sequence[int] = (96, 192, 384, 768),
        drop_path_rate: float = 0.0,
    ) -> None:
        super().__init__()
        stem = nn.Sequential(
            nn.Conv2d(in_channels, dims[0], 4, stride=4), ChannelsFirstLayerNorm(dims[0])
        )
        self.downsample_layers = nn.ModuleList([stem])
        for i in range(3):
            self.downsample_layers.append(
                nn.Sequential(
                    ChannelsFirstLayerNorm(dims[i]), nn.Conv2d(dims[i], dims[i + 1], 2, stride=2)
                )
            )
        rates = torch.linspace(0, drop_path_rate, sum(depths)).tolist()
        self.stages = nn.ModuleList()
        start = 0
        for i in range(4):
            blocks = [ConvNeXtBlock(dims[i], rates[start + j]) for j in range(depths[i])]
            self.stages.append(nn.Sequential(*blocks))
            start += depths[i]
        self.norm = nn.LayerNorm(dims[-1], eps=EPS)
        self.head = nn.Linear(dims[-1], outputs)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, C, H, W)`` (H, W multiples of 32) to ``(B, outputs)``."""
        for down, stage in zip(self.downsample_layers, self.stages, strict=True):
            x = stage(down(x))
        return self.head(self.norm(x.mean(dim=(-2, -1))))


def convnext_tiny(outputs: int = 5, in_channels: int = 3) -> ConvNeXt:
    """ConvNeXt-T (depths 3/3/9/3, dims 96/192/384/768) with an ``outputs``-wide head."""
    return ConvNeXt(in_channels=in_channels, outputs=outputs)
