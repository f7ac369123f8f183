"""The room-shape autoencoder: 2D boundary point cloud <-> latent shape code in [-1, 1]^d.

The paper's f_E: R^{N_in x 2} -> H and f_D: H -> R^{N_out x 2} with H = [-1, 1]^{d}; the room
model diffuses the code s = f_E(points) next to the room centre.

Coordinates are metric and room-centred (the room's polygon centroid at the origin); inside the
network they are divided by a fixed ``scale`` (metres, default 6: half of the largest room
length), never by a per-room size, so the code keeps the room's absolute size.

Encoder (PointNet): a shared per-point MLP 2 -> w1 -> ... -> wk, max- and mean-pooled over the
points (permutation invariant), then an MLP to ``latent_dim`` and tanh. Decoder: an MLP from
the code to ``num_output_points`` x 2 coordinates (an unordered point set).

Networks only: see :mod:`sgpredict.rooms.shape_codec` for the polygon-level API and
:mod:`sgpredict.train.shape_ae` for training.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch
from torch import Tensor, nn

#: The ``kind`` recorded in a shape-autoencoder checkpoint.
CHECKPOINT_KIND = "shape_ae"


@dataclass
class ShapeAEConfig:
    """Network hyper-parameters (stored in the checkpoint's ``config``)."""

    latent_dim: int = 32
    num_output_points: int = 256
    scale: float = 6.0
    point_widths: list[int] = field(default_factory=lambda: [64, 128, 256])
    encoder_head: int = 256
    decoder_widths: list[int] = field(default_factory=lambda: [256, 512])

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ShapeAEConfig:
        known = {f: data[f] for f in cls.__dataclass_fields__ if f in data}
        return cls(**known)


def _mlp(widths: list[int], final_activation: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(widths) - 1):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if i < len(widths) - 2 or final_activation:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ShapeEncoder(nn.Module):
    """f_E: points (B, N, 2) in room-centred metres -> codes (B, latent_dim) in [-1, 1]."""

    def __init__(self, cfg: ShapeAEConfig) -> None:
        super().__init__()
        self.scale = cfg.scale
        self.point_mlp = _mlp([2, *cfg.point_widths], final_activation=True)
        pooled = 2 * cfg.point_widths[-1]  # max and mean pooling, concatenated
        self.head = _mlp([pooled, cfg.encoder_head, cfg.latent_dim], final_activation=False)

    def forward(self, points: Tensor, mask: Tensor | None = None) -> Tensor:
        """``mask`` (B, N) bool marks real points when rows are padded (optional)."""
        h = self.point_mlp(points / self.scale)  # (B, N, C)
        if mask is None:
            pooled = torch.cat([h.max(dim=1).values, h.mean(dim=1)], dim=-1)  # (B, 2C)
        else:
            m = mask[..., None].to(h.dtype)  # (B, N, 1)
            hmax = h.masked_fill(m == 0, float("-inf")).max(dim=1).values  # (B, C)
            hmean = (h * m).sum(dim=1) / m.sum(dim=1).clamp_min(1.0)  # (B, C)
            pooled = torch.cat([hmax, hmean], dim=-1)
        return torch.tanh(self.head(pooled))  # (B, latent_dim) in [-1, 1]


class ShapeDecoder(nn.Module):
    """f_D: codes (B, latent_dim) -> boundary points (B, num_output_points, 2), metres."""

    def __init__(self, cfg: ShapeAEConfig) -> None:
        super().__init__()
        self.scale = cfg.scale
        self.num_points = cfg.num_output_points
        widths = [cfg.latent_dim, *cfg.decoder_widths, 2 * cfg.num_output_points]
        self.mlp = _mlp(widths, final_activation=False)

    def forward(self, codes: Tensor) -> Tensor:
        out = self.mlp(codes)  # (B, 2 P)
        return out.view(codes.shape[0], self.num_points, 2) * self.scale  # (B, P, 2)


class ShapeAutoencoder(nn.Module):
    """Encoder + decoder; ``forward`` reconstructs a point cloud (B, P, 2)."""

    def __init__(self, cfg: ShapeAEConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or ShapeAEConfig()
        self.encoder = ShapeEncoder(self.cfg)
        self.decoder = ShapeDecoder(self.cfg)

    @property
    def latent_dim(self) -> int:
        return self.cfg.latent_dim

    def encode(self, points: Tensor, mask: Tensor | None = None) -> Tensor:
        return self.encoder(points, mask)

    def decode(self, codes: Tensor) -> Tensor:
        return self.decoder(codes)

    def forward(self, points: Tensor) -> Tensor:
        return self.decoder(self.encoder(points))


def chamfer_distance(a: Tensor, b: Tensor, squared: bool = True) -> Tensor:
    """Symmetric Chamfer distance between point sets a (B, P, 2) and b (B, Q, 2), shape (B,).

    mean_p min_q d(a_p, b_q) + mean_q min_p d(a_p, b_q), with d the squared Euclidean distance
    (``squared=True``, m^2) or the Euclidean distance (m).
    """
    # Nearest neighbours are found without autograd; the loss (and its gradient) then only
    # involves the matched pairs, (B, P) + (B, Q) distances instead of a (B, P, Q) graph.
    with torch.no_grad():
        sq = a.pow(2).sum(-1)[:, :, None] + b.pow(2).sum(-1)[:, None, :]  # (B, P, Q)
        d = torch.baddbmm(sq, a, b.transpose(1, 2), alpha=-2.0)  # (B, P, Q) squared distances
        nn_ab = d.argmin(dim=2)  # (B, P): nearest b of each a
        nn_ba = d.argmin(dim=1)  # (B, Q): nearest a of each b
    b_near = torch.gather(b, 1, nn_ab[..., None].expand(-1, -1, 2))  # (B, P, 2)
    a_near = torch.gather(a, 1, nn_ba[..., None].expand(-1, -1, 2))  # (B, Q, 2)
    d_ab = (a - b_near).pow(2).sum(-1)  # (B, P)
    d_ba = (b - a_near).pow(2).sum(-1)  # (B, Q)
    if not squared:
        d_ab, d_ba = (d_ab + 1e-12).sqrt(), (d_ba + 1e-12).sqrt()
    return d_ab.mean(dim=1) + d_ba.mean(dim=1)
