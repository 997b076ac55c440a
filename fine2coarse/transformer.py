"""A small Vision Transformer over a set of tokens (paper, "Global shape features", "Abstract cuboid features").

Pre-LayerNorm blocks (as in ViT/3DILG): x <- x + Attn(LN(x)); x <- x + MLP(LN(x)); a final LayerNorm.
There is no positional encoding inside: tokens carry their own (the centre embedding of f_l, or the
learnable cuboid latents l_c). Tokens (B, T, D); T = N shape tokens and/or M cuboid tokens.

DECISION: no dropout and no drop-path. The paper gives none; our training sets are small and short.
Attention uses head_dim = D // heads and an inner width head_dim * heads (3DILG), so D need not be a
multiple of the head count.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class Attention(nn.Module):
    """Multi-head self-attention. x (B, T, D) -> (B, T, D)."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.head_dim = max(1, width // heads)
        inner = self.head_dim * heads
        # Biases for q and v only (as 3DILG/BEiT): a key bias shifts every score of a query by the same amount,
        # which the softmax cancels, so its gradient is zero up to rounding (and Adam would amplify that noise).
        self.qkv = nn.Linear(width, 3 * inner, bias=False)
        self.q_bias = nn.Parameter(torch.zeros(inner))
        self.v_bias = nn.Parameter(torch.zeros(inner))
        self.proj = nn.Linear(inner, width)

    def forward(self, x: Tensor, return_weights: bool = False):
        """x (B, T, D) -> (B, T, D); with return_weights also the attention weights softmax(q k^T / sqrt(d)),
        (B, H, T, T), each row summing to 1 (for looking at the network, e.g. course notebook 05).

        Without return_weights the output is computed by scaled_dot_product_attention (training and inference);
        with it, from the explicit weights (the same values up to float rounding).
        """
        B, T, _ = x.shape
        bias = torch.cat([self.q_bias, torch.zeros_like(self.q_bias), self.v_bias])
        qkv = F.linear(x, self.qkv.weight, bias)
        q, k, v = qkv.view(B, T, 3, self.heads, self.head_dim).permute(2, 0, 3, 1, 4)  # (B, H, T, d) each
        if not return_weights:
            out = F.scaled_dot_product_attention(q, k, v)
            return self.proj(out.transpose(1, 2).reshape(B, T, -1))
        w = torch.softmax(q @ k.transpose(-1, -2) / self.head_dim ** 0.5, dim=-1)  # (B, H, T, T)
        return self.proj((w @ v).transpose(1, 2).reshape(B, T, -1)), w


class Block(nn.Module):
    def __init__(self, width: int, heads: int, mlp_ratio: float):
        super().__init__()
        self.norm1 = nn.LayerNorm(width, eps=1e-6)
        self.attn = Attention(width, heads)
        self.norm2 = nn.LayerNorm(width, eps=1e-6)
        hidden = int(round(width * mlp_ratio))
        self.mlp = nn.Sequential(nn.Linear(width, hidden), nn.GELU(), nn.Linear(hidden, width))

    def forward(self, x: Tensor, return_weights: bool = False):
        """(B, T, D) -> (B, T, D), or (output, attention weights (B, H, T, T)) with return_weights."""
        if return_weights:
            a, w = self.attn(self.norm1(x), return_weights=True)
            x = x + a
            return x + self.mlp(self.norm2(x)), w
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class ViT(nn.Module):
    """`layers` pre-LN blocks and a final LayerNorm. (B, T, D) -> (B, T, D); layers = 0 is the identity."""

    def __init__(self, width: int, layers: int, heads: int, mlp_ratio: float):
        super().__init__()
        self.blocks = nn.ModuleList(Block(width, heads, mlp_ratio) for _ in range(layers))
        self.norm = nn.LayerNorm(width, eps=1e-6) if layers > 0 else nn.Identity()
        self.apply(_init)

    def forward(self, x: Tensor, return_weights: bool = False):
        """(B, T, D) -> (B, T, D), or (output, [attention weights (B, H, T, T) of every layer]) with return_weights."""
        if return_weights:
            maps = []
            for blk in self.blocks:
                x, w = blk(x, return_weights=True)
                maps.append(w)
            return self.norm(x), maps
        for blk in self.blocks:
            x = blk(x)
        return self.norm(x)


def _init(m: nn.Module) -> None:
    """ViT initialisation: truncated normal (std 0.02) weights, zero biases, unit LayerNorms."""
    if isinstance(m, nn.Linear):
        nn.init.trunc_normal_(m.weight, std=0.02)
        if m.bias is not None:
            nn.init.zeros_(m.bias)
    elif isinstance(m, nn.LayerNorm):
        nn.init.ones_(m.weight)
        nn.init.zeros_(m.bias)
