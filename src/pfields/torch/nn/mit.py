"""SegFormer's Mix Transformer (MiT) encoder, written for the PerspectiveNet backbone.

The module names match the official checkpoints (``patch_embed{1..4}``, ``block{1..4}``,
``norm{1..4}``; attention with a fused ``kv`` linear and a spatial-reduction conv ``sr``).

References
----------
E. Xie et al., "SegFormer: Simple and Efficient Design for Semantic Segmentation with
Transformers", NeurIPS 2021.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["MixTransformer", "mit_b3"]

#: LayerNorm eps of the blocks and stage norms (the patch-embedding and SR norms use 1e-5).
BLOCK_EPS = 1e-6


class DropPath(nn.Module):
    """Stochastic depth: drop whole residual branches per sample while training."""

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = p

    def forward(self, x: Tensor) -> Tensor:
        """Identity at inference; Bernoulli(1 − p) / (1 − p) per sample in training."""
        if not self.training or self.p == 0.0:
            return x
        keep = 1.0 - self.p
        mask = x.new_empty((x.shape[0],) + (1,) * (x.ndim - 1)).bernoulli_(keep)
        return x * mask / keep


class PatchEmbed(nn.Module):
    """Overlapping patch embedding: strided conv + LayerNorm (eps 1e-5)."""

    def __init__(self, in_channels: int, dim: int, kernel: int, stride: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(in_channels, dim, kernel, stride=stride, padding=kernel // 2)
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: Tensor) -> tuple[Tensor, int, int]:
        """``(B, C, H, W)`` to tokens ``(B, H'·W', dim)`` and the new ``H', W'``."""
        x = self.proj(x)
        h, w = x.shape[-2:]
        return self.norm(x.flatten(2).transpose(1, 2)), h, w


class Attention(nn.Module):
    """Efficient self-attention: keys and values from a grid reduced by ``sr_ratio``."""

    def __init__(self, dim: int, heads: int, sr_ratio: int) -> None:
        super().__init__()
        self.heads = heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)  # rows [0, dim) key, [dim, 2 dim) value
        self.proj = nn.Linear(dim, dim)
        self.sr_ratio = sr_ratio
        if sr_ratio > 1:
            self.sr = nn.Conv2d(dim, dim, sr_ratio, stride=sr_ratio)
            self.norm = nn.LayerNorm(dim)

    def forward(self, x: Tensor, h: int, w: int) -> Tensor:
        """Tokens ``(B, N, C)`` on an ``h × w`` grid to tokens of the same shape."""
        b, n, c = x.shape
        d = c // self.heads
        q = self.q(x).reshape(b, n, self.heads, d).transpose(1, 2)
        if self.sr_ratio > 1:
            grid = x.transpose(1, 2).reshape(b, c, h, w)
            x = self.norm(self.sr(grid).flatten(2).transpose(1, 2))
        kv = self.kv(x).reshape(b, -1, 2, self.heads, d).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, kv[0], kv[1])  # scale 1/sqrt(d)
        return self.proj(out.transpose(1, 2).reshape(b, n, c))


class DWConv(nn.Module):
    """3×3 depth-wise conv on the token grid (the Mix-FFN's positional mixing)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, 3, padding=1, groups=dim)

    def forward(self, x: Tensor, h: int, w: int) -> Tensor:
        """Tokens ``(B, N, C)`` to tokens."""
        b, _, c = x.shape
        y = self.dwconv(x.transpose(1, 2).reshape(b, c, h, w))
        return y.flatten(2).transpose(1, 2)


class MixFFN(nn.Module):
    """fc1 → depth-wise conv → GELU → fc2."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.dwconv = DWConv(hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: Tensor, h: int, w: int) -> Tensor:
        """Tokens to tokens."""
        return self.fc2(self.act(self.dwconv(self.fc1(x), h, w)))


class Block(nn.Module):
    """Pre-norm transformer block (LayerNorm eps 1e-6) with stochastic depth."""

    def __init__(self, dim: int, heads: int, mlp_ratio: int, sr_ratio: int, drop_path: float):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=BLOCK_EPS)
        self.attn = Attention(dim, heads, sr_ratio)
        self.drop_path = DropPath(drop_path)
        self.norm2 = nn.LayerNorm(dim, eps=BLOCK_EPS)
        self.mlp = MixFFN(dim, dim * mlp_ratio)

    def forward(self, x: Tensor, h: int, w: int) -> Tensor:
        """Tokens to tokens."""
        x = x + self.drop_path(self.attn(self.norm1(x), h, w))
        return x + self.drop_path(self.mlp(self.norm2(x), h, w))


class MixTransformer(nn.Module):
    """Four-stage MiT encoder returning feature maps at strides 4, 8, 16, 32.

    Parameters
    ----------
    dims : sequence of 4 int
        Channels per stage.
    heads : sequence of 4 int
        Attention heads per stage.
    depths : sequence of 4 int
        Blocks per stage.
    sr_ratios : sequence of 4 int
        Spatial-reduction ratios of the keys and values.
    mlp_ratio : int, optional
        Hidden width of the Mix-FFN over the channels.
    drop_path_rate : float, optional
        Stochastic depth, rising linearly from 0 over the blocks (training only).
    in_channels : int, optional
        Input channels.
    """

    def __init__(
        self,
        dims: Sequence[int] = (64, 128, 320, 512),
        heads: Sequence[int] = (1, 2, 5, 8),
        depths: Sequence[int] = (3, 4, 18, 3),
        sr_ratios: Sequence[int] = (8, 4, 2, 1),
        mlp_ratio: int = 4,
        drop_path_rate: float = 0.1,
        in_channels: int = 3,
    ) -> None:
        super().__init__()
        self.dims = tuple(dims)
        chans = [in_channels, *dims]
        for i in range(4):
            kernel, stride = (7, 4) if i == 0 else (3, 2)
            self.add_module(f"patch_embed{i + 1}", PatchEmbed(chans[i], dims[i], kernel, stride))
        rates = torch.linspace(0, drop_path_rate, sum(depths)).tolist()
        start = 0
        for i in range(4):
            blocks = nn.ModuleList(
                Block(dims[i], heads[i], mlp_ratio, sr_ratios[i], rates[start + j])
                for j in range(depths[i])
            )
            start += depths[i]
            self.add_module(f"block{i + 1}", blocks)
            self.add_module(f"norm{i + 1}", nn.LayerNorm(dims[i], eps=BLOCK_EPS))

    def forward(self, x: Tensor) -> list[Tensor]:
        """Image ``(B, C, H, W)`` to four maps ``(B, dims[i], H/2^(i+2), W/2^(i+2))``."""
        outs = []
        for i in range(1, 5):
            tokens, h, w = getattr(self, f"patch_embed{i}")(x)
            for block in getattr(self, f"block{i}"):
                tokens = block(tokens, h, w)
            tokens = getattr(self, f"norm{i}")(tokens)
            x = tokens.reshape(x.shape[0], h, w, -1).permute(0, 3, 1, 2).contiguous()
            outs.append(x)
        return outs


def mit_b3(drop_path_rate: float = 0.1) -> MixTransformer:
    """MiT-B3: dims 64/128/320/512, heads 1/2/5/8, depths 3/4/18/3, SR 8/4/2/1."""
    return MixTransformer(drop_path_rate=drop_path_rate)
