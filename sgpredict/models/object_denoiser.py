"""The object-layer denoiser: a transformer over a room's object slots (MiDiffusion's layout).

Given the noisy slots of one room at diffusion step t (classes z_t, possibly ``[MASK]``, and
geometry x_t) and the room (boundary points with normals, room category), it predicts

* logits of p_theta(z_0 | G_t) over the K = 32 non-mask classes (31 objects + empty), and
* the noise epsilon added to the geometry (epsilon-prediction, fixed reverse variance).

Layout (REFERENCE.md section 3), sized for a CPU:

* object token = class embedding(z_t) + MLP(x_t); no slot positional encoding, so the network
  is permutation equivariant over slots;
* floor-plan feature: a PointNet (shared per-point MLP 4 -> 64 -> 64 -> d_pn, max-pool) on
  the room's 256 boundary points (x, y, nx, ny); the context that objects cross-attend to is
  the pooled feature, the room-category embedding and, optionally, a few per-point tokens
  (every (P / n_context_points)-th point's local feature plus the pooled feature) so objects can
  attend to particular walls;
* pre-norm blocks: adaptive LayerNorm whose scale and shift come from the conditioning vector
  c = time embedding + room feature, then self-attention over slots, cross-attention to the
  floor-plan context and a GELU feed-forward, each residual;
* heads: a linear layer for the class logits, a 2-layer MLP for epsilon.

The network reads no files and knows nothing of scene graphs: tensors in, tensors out.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import Tensor, nn


@dataclass
class ObjectDenoiserConfig:
    """Hyper-parameters of :class:`ObjectDenoiser` (stored in the checkpoint)."""

    num_classes: int = 32  # K: object categories + empty; the input vocabulary adds [MASK]
    geometry_dim: int = 8
    num_room_classes: int = 18  # 17 room categories + unknown
    width: int = 96  # d, token width
    cond_width: int = 64  # width of the conditioning vector c that drives the AdaLNs
    layers: int = 4
    heads: int = 4
    ffn: int = 384
    pointnet_width: int = 128
    n_context_points: int = 16  # per-point context tokens (0: pooled feature + room only)
    dropout: float = 0.1

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObjectDenoiserConfig:
        known = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        return cls(**known)


def timestep_embedding(t: Tensor, dim: int, max_period: float = 10000.0) -> Tensor:
    """Sinusoidal embedding (B,) -> (B, dim) of integer or real timesteps."""
    half = dim // 2
    freqs = torch.exp(
        -math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half
    )  # (half,)
    args = t.float()[:, None] * freqs[None]  # (B, half)
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)  # (B, 2 half)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


class AdaLayerNorm(nn.Module):
    """LayerNorm without own affine; scale and shift predicted from the conditioning c."""

    def __init__(self, width: int, cond_width: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(width, elementwise_affine=False)
        self.to_scale_shift = nn.Linear(cond_width, 2 * width)
        nn.init.zeros_(self.to_scale_shift.weight)
        nn.init.zeros_(self.to_scale_shift.bias)

    def forward(self, x: Tensor, c: Tensor) -> Tensor:
        # x (B, M, d), c (B, dc)
        scale, shift = self.to_scale_shift(c).unsqueeze(1).chunk(2, dim=-1)  # (B, 1, d) x 2
        return self.norm(x) * (1.0 + scale) + shift  # (B, M, d)


class DenoiserBlock(nn.Module):
    """Pre-norm block: AdaLN -> self-attention; AdaLN -> cross-attention; AdaLN -> FFN."""

    def __init__(self, cfg: ObjectDenoiserConfig) -> None:
        super().__init__()
        d = cfg.width
        dc = cfg.cond_width
        self.norm1 = AdaLayerNorm(d, dc)
        self.self_attn = nn.MultiheadAttention(d, cfg.heads, dropout=cfg.dropout, batch_first=True)
        self.norm2 = AdaLayerNorm(d, dc)
        self.cross_attn = nn.MultiheadAttention(d, cfg.heads, dropout=cfg.dropout, batch_first=True)
        self.norm3 = AdaLayerNorm(d, dc)
        self.ffn = nn.Sequential(
            nn.Linear(d, cfg.ffn), nn.GELU(), nn.Dropout(cfg.dropout), nn.Linear(cfg.ffn, d)
        )
        self.drop = nn.Dropout(cfg.dropout)

    def forward(self, x: Tensor, c: Tensor, context: Tensor) -> Tensor:
        # x (B, M, d) slots, c (B, dc) conditioning, context (B, C, d) floor-plan tokens
        h = self.norm1(x, c)
        x = x + self.drop(self.self_attn(h, h, h, need_weights=False)[0])  # (B, M, d)
        h = self.norm2(x, c)
        x = x + self.drop(self.cross_attn(h, context, context, need_weights=False)[0])
        x = x + self.drop(self.ffn(self.norm3(x, c)))  # (B, M, d)
        return x


class FloorPlanEncoder(nn.Module):
    """PointNet over boundary points (B, P, 4) -> pooled feature (B, d) and context tokens."""

    def __init__(self, cfg: ObjectDenoiserConfig) -> None:
        super().__init__()
        w = cfg.pointnet_width
        self.point_mlp = nn.Sequential(
            nn.Linear(4, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, w)
        )
        self.pooled = nn.Sequential(nn.ReLU(), nn.Linear(w, cfg.width))
        self.local = nn.Linear(w, cfg.width) if cfg.n_context_points > 0 else None
        self.n_context_points = cfg.n_context_points

    def forward(self, boundary: Tensor) -> tuple[Tensor, Tensor | None]:
        f = self.point_mlp(boundary)  # (B, P, w) per-point features
        pooled = self.pooled(f.max(dim=1).values)  # (B, d)
        if self.local is None:
            return pooled, None
        p = boundary.shape[1]
        stride = max(p // self.n_context_points, 1)
        local = self.local(f[:, ::stride][:, : self.n_context_points])  # (B, Cp, d)
        return pooled, local + pooled.unsqueeze(1)


class ObjectDenoiser(nn.Module):
    """Predicts (class logits (B, M, K), geometry noise (B, M, 8)) from noisy slots and a room."""

    def __init__(self, cfg: ObjectDenoiserConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or ObjectDenoiserConfig()
        d = cfg.width
        self.class_embed = nn.Embedding(cfg.num_classes + 1, d)  # + [MASK]
        self.geometry_mlp = nn.Sequential(
            nn.Linear(cfg.geometry_dim, d), nn.GELU(), nn.Linear(d, d)
        )
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.room_embed = nn.Embedding(cfg.num_room_classes, d)
        self.floor_plan = FloorPlanEncoder(cfg)
        self.cond_mlp = nn.Sequential(nn.SiLU(), nn.Linear(d, cfg.cond_width), nn.SiLU())
        self.blocks = nn.ModuleList(DenoiserBlock(cfg) for _ in range(cfg.layers))
        self.norm_out = AdaLayerNorm(d, cfg.cond_width)
        self.class_head = nn.Linear(d, cfg.num_classes)
        self.geometry_head = nn.Sequential(
            nn.Linear(d, d), nn.GELU(), nn.Linear(d, cfg.geometry_dim)
        )

    def encode_room(self, boundary: Tensor, room_label: Tensor) -> tuple[Tensor, Tensor]:
        """The room's part of the conditioning, independent of t and of the slots (computed
        once per reverse process): boundary (B, P, 4), room_label (B,) ->
        room vector (B, d) (pooled floor-plan feature + room embedding) and the cross-attention
        context (B, 2 + Cp, d)."""
        pooled, local = self.floor_plan(boundary)  # (B, d), (B, Cp, d) | None
        room = self.room_embed(room_label)  # (B, d)
        tokens = [pooled.unsqueeze(1), room.unsqueeze(1)]
        if local is not None:
            tokens.append(local)
        return pooled + room, torch.cat(tokens, dim=1)  # (B, d), (B, 2 + Cp, d)

    def forward(
        self,
        labels_t: Tensor,
        geometry_t: Tensor,
        t: Tensor,
        boundary: Tensor | None = None,
        room_label: Tensor | None = None,
        room_features: tuple[Tensor, Tensor] | None = None,
    ) -> tuple[Tensor, Tensor]:
        """labels_t (B, M) long in 0..K (K = [MASK]); geometry_t (B, M, 8); t (B,) network
        timesteps; the room as boundary (B, P, 4) and room_label (B,), or as precomputed
        ``room_features`` from :meth:`encode_room` -> logits (B, M, K), eps (B, M, 8)."""
        if room_features is None:
            if boundary is None or room_label is None:
                raise ValueError("give boundary and room_label, or room_features")
            room_features = self.encode_room(boundary, room_label)
        room_vec, context = room_features  # (B, d), (B, C, d)
        x = self.class_embed(labels_t) + self.geometry_mlp(geometry_t)  # (B, M, d)
        temb = self.time_mlp(timestep_embedding(t, self.cfg.width))  # (B, d)
        c = self.cond_mlp(temb + room_vec)  # (B, dc)
        for block in self.blocks:
            x = block(x, c, context)  # (B, M, d)
        h = self.norm_out(x, c)  # (B, M, d)
        return self.class_head(h), self.geometry_head(h)  # (B, M, K), (B, M, 8)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
