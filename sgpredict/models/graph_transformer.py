"""A DiGress-style graph transformer: the room-layer denoiser network.

The network sees a fully connected graph of ``N`` node slots with

* node features ``X`` of shape (B, N, node_in),
* edge features ``E`` of shape (B, N, N, edge_in) (symmetric; the diagonal is ignored),
* a diffusion time ``t`` of shape (B,) in [0, 1] (the step index divided by T), turned into a
  sinusoidal embedding that is the initial global feature ``y`` (B, dy),
* a node mask (B, N) that marks real slots (padding slots take part in nothing),
* optionally, conditioning features per node ``C_x`` (B, N, cond_node_in) and per pair ``C_e``
  (B, N, N, cond_edge_in) (what is known of the graph, for inpainting). They enter through
  their own 2-layer MLPs whose last layer starts at zero, added to the embedded X and E, so a
  network given conditioning inputs computes exactly what it computed without them until
  training moves those weights (the zero-initialised-projection recipe of inpainting
  fine-tunes).

Each block (:class:`GraphTransformerLayer`) does what DiGress's "XEy" layer does, written here
from the description in REFERENCE.md section 3:

1. per-channel attention scores ``Y_ij = Q_i * K_j / sqrt(d_head)`` (element-wise, one score per
   channel, not a dot product), of shape (B, N, N, dx);
2. the scores are modulated by the edge features with FiLM, ``Y <- Y * (W1 E + 1) + W2 E``;
3. the new edge features are the modulated scores, FiLMed by ``y`` and projected back to de;
4. a softmax over ``j`` (per channel, padding excluded) weighs the values ``V_j``; the
   attended node features are FiLMed by ``y``;
5. ``y`` is updated from the masked pooled statistics [mean, min, max, std] of X and E;
6. post-norm residual connections with a feed-forward network for each of X, E and y.

Padding slots are excluded from every softmax and every pooling, and their outputs are zeroed.
The edge output is symmetrised and its diagonal zeroed, so the network is permutation
equivariant in the slots (there is no positional encoding).

The network knows nothing about rooms: :mod:`sgpredict.rooms` decides what the feature
channels mean and what the output heads predict.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional as F


@dataclass
class GraphTransformerConfig:
    """Sizes of the denoiser. The paper's size is 8 layers, dx 256, 8 heads, de 8, dy 64."""

    node_in: int
    edge_in: int
    node_out: int
    edge_out: int
    num_layers: int = 4
    dx: int = 128  # node width
    de: int = 8  # edge width
    dy: int = 64  # global (time) width
    heads: int = 8
    ffn_x: int = 256
    ffn_e: int = 16
    ffn_y: int = 128
    dropout: float = 0.1
    #: Width of the per-channel attention scores (B, N, N, attn_dim); None = dx (DiGress).
    #: A smaller width cuts the cost of the memory-bound pair tensors on a CPU.
    attn_dim: int | None = None
    #: Width of the per-node / per-pair conditioning inputs (0: none).
    cond_node_in: int = 0
    cond_edge_in: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def timestep_embedding(t: Tensor, dim: int, max_period: float = 10000.0) -> Tensor:
    """Sinusoidal embedding of diffusion times ``t`` (B,) in [0, 1] -> (B, dim).

    ``t`` is scaled by 1000 first so that frequencies resolve single steps of a 1,000-step
    schedule.
    """
    half = dim // 2
    freqs = torch.exp(
        -math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half
    )  # (half,)
    args = 1000.0 * t.float()[:, None] * freqs[None, :]  # (B, half)
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)  # (B, 2*half)
    if dim % 2:
        emb = F.pad(emb, (0, 1))
    return emb


def edge_mask_of(node_mask: Tensor) -> Tensor:
    """(B, N) node mask -> (B, N, N) mask of edges between two real, distinct slots."""
    n = node_mask.shape[1]
    pair = node_mask[:, :, None] & node_mask[:, None, :]  # (B, N, N)
    eye = torch.eye(n, dtype=torch.bool, device=node_mask.device)[None]  # (1, N, N)
    return pair & ~eye


def masked_stats(values: Tensor, mask: Tensor) -> Tensor:
    """Pooled [mean, min, max, std] over the masked entries of ``values``.

    ``values`` has shape (B, M, d) and ``mask`` (B, M) (True = counts). Returns (B, 4d). Rows
    with no masked entry pool to zeros.
    """
    m = mask[..., None].to(values.dtype)  # (B, M, 1)
    count = m.sum(dim=1).clamp_min(1.0)  # (B, 1)
    mean = (values * m).sum(dim=1) / count  # (B, d)
    big = torch.finfo(values.dtype).max
    vmin = values.masked_fill(~mask[..., None], big).amin(dim=1)  # (B, d)
    vmax = values.masked_fill(~mask[..., None], -big).amax(dim=1)  # (B, d)
    var = (((values - mean[:, None, :]) ** 2) * m).sum(dim=1) / count  # (B, d)
    std = torch.sqrt(var + 1e-8)
    any_mask = mask.any(dim=1, keepdim=True)  # (B, 1)
    vmin = torch.where(any_mask, vmin, torch.zeros_like(vmin))
    vmax = torch.where(any_mask, vmax, torch.zeros_like(vmax))
    std = torch.where(any_mask, std, torch.zeros_like(std))
    return torch.cat([mean, vmin, vmax, std], dim=-1)  # (B, 4d)


class _PoolToGlobal(nn.Module):
    """Masked [mean, min, max, std] pooling of a set of features, projected to dy."""

    def __init__(self, d_in: int, dy: int) -> None:
        super().__init__()
        self.lin = nn.Linear(4 * d_in, dy)

    def forward(self, values: Tensor, mask: Tensor) -> Tensor:
        return self.lin(masked_stats(values, mask))  # (B, dy)


def _ffn(d: int, hidden: int, dropout: float) -> nn.Sequential:
    """The feed-forward network of a block: d -> hidden -> d with ReLU and dropout."""
    return nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, d))


def _zero_last_mlp(d_in: int, hidden: int, d_out: int) -> nn.Sequential:
    """d_in -> hidden -> d_out with ReLU; the last layer's weight and bias are zero."""
    mlp = nn.Sequential(nn.Linear(d_in, hidden), nn.ReLU(), nn.Linear(hidden, d_out))
    nn.init.zeros_(mlp[2].weight)
    nn.init.zeros_(mlp[2].bias)
    return mlp


class GraphTransformerLayer(nn.Module):
    """One post-norm graph transformer block updating X (B,N,dx), E (B,N,N,de) and y (B,dy)."""

    def __init__(self, cfg: GraphTransformerConfig) -> None:
        super().__init__()
        dx, de, dy, h = cfg.dx, cfg.de, cfg.dy, cfg.heads
        da = cfg.attn_dim or dx
        if da % h:
            raise ValueError(f"attention width {da} must be divisible by heads={h}")
        self.dx, self.da, self.heads = dx, da, h
        self.q = nn.Linear(dx, da)
        self.k = nn.Linear(dx, da)
        self.v = nn.Linear(dx, da)
        # Edge FiLM of the scores: Y * (W1 E + 1) + W2 E, as one Linear de -> 2 dx whose first
        # half's bias starts at 1 (so "W1 E + 1" is a plain affine map: one fused multiply-add).
        self.e_film = nn.Linear(de, 2 * da)
        with torch.no_grad():
            self.e_film.bias[:da] += 1.0
        # Global FiLM of the new edges and of the attended nodes.
        self.y_e_mul = nn.Linear(dy, da)
        self.y_e_add = nn.Linear(dy, da)
        self.y_x_mul = nn.Linear(dy, da)
        self.y_x_add = nn.Linear(dy, da)
        self.x_out = nn.Linear(da, dx)
        self.e_out = nn.Linear(da, de)
        # Global update from the pooled node and edge features.
        self.y_self = nn.Linear(dy, dy)
        self.x_to_y = _PoolToGlobal(dx, dy)
        self.e_to_y = _PoolToGlobal(de, dy)
        self.y_out = nn.Sequential(nn.Linear(dy, dy), nn.ReLU(), nn.Linear(dy, dy))

        self.norm_x1, self.norm_x2 = nn.LayerNorm(dx), nn.LayerNorm(dx)
        self.norm_e1, self.norm_e2 = nn.LayerNorm(de), nn.LayerNorm(de)
        self.norm_y1, self.norm_y2 = nn.LayerNorm(dy), nn.LayerNorm(dy)
        self.ffn_x = _ffn(dx, cfg.ffn_x, cfg.dropout)
        self.ffn_e = _ffn(de, cfg.ffn_e, cfg.dropout)
        self.ffn_y = _ffn(dy, cfg.ffn_y, cfg.dropout)
        self.drop = nn.Dropout(cfg.dropout)

    def _attention(
        self, X: Tensor, E: Tensor, y: Tensor, node_mask: Tensor, edge_mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        B, N, _ = X.shape
        da = self.da
        dh = da // self.heads
        xm = node_mask[..., None].to(X.dtype)  # (B, N, 1)
        em = edge_mask[..., None].to(X.dtype)  # (B, N, N, 1)
        Q = self.q(X) * xm  # (B, N, da)
        K = self.k(X) * xm  # (B, N, da)
        V = self.v(X) * xm  # (B, N, da)
        # Per-channel scores: (B, N, 1, da) * (B, 1, N, da) -> (B, N, N, da).
        scores = (Q / math.sqrt(dh))[:, :, None, :] * K[:, None, :, :]
        # Edge FiLM: (B, N, N, de) -> two (B, N, N, da) maps, one fused multiply-add.
        w_film, b_film = self.e_film.weight, self.e_film.bias  # (2da, de), (2da,)
        e_mul = F.linear(E, w_film[:da], b_film[:da])  # (B, N, N, da)
        e_add = F.linear(E, w_film[da:], b_film[da:])  # (B, N, N, da)
        scores = torch.addcmul(e_add, scores, e_mul)  # (B, N, N, da)
        # New edge features from the scores, FiLMed by y, projected to de. The FiLM is a
        # per-sample channel scaling followed by the linear e_out, so it is folded into a
        # per-sample weight: e_out(a + m * S) = S @ (m * W^T) + (W a + b).
        y_mul = self.y_e_mul(y) + 1.0  # (B, da)
        y_add = self.y_e_add(y)  # (B, da)
        w = self.e_out.weight  # (de, da)
        w_b = y_mul[:, :, None] * w.t()[None]  # (B, da, de)
        b_b = y_add @ w.t() + self.e_out.bias  # (B, de)
        new_e = torch.bmm(scores.reshape(B, N * N, da), w_b).view(B, N, N, -1)
        new_e = (new_e + b_b[:, None, None, :]) * em  # (B, N, N, de)
        # Softmax over j per channel, only over real slots j (self included, as in DiGress).
        if not bool(node_mask.all()):
            key_ok = node_mask[:, None, :, None]  # (B, 1, N, 1)
            # A large negative (not -inf): an all-padding graph gets a harmless uniform row.
            scores = scores.masked_fill(~key_ok, -1e9)
        attn = torch.softmax(scores, dim=2)  # (B, N, N, da)
        attended = (attn * V[:, None, :, :]).sum(dim=2)  # (B, N, da)
        new_x = self.y_x_add(y)[:, None, :] + (self.y_x_mul(y)[:, None, :] + 1.0) * attended
        new_x = self.x_out(new_x) * xm  # (B, N, dx)
        # Global update from masked pooled statistics of the (input) X and E.
        e_flat = E.reshape(B, N * N, -1)  # (B, N*N, de)
        new_y = (
            self.y_self(y)
            + self.x_to_y(X, node_mask)
            + self.e_to_y(e_flat, edge_mask.reshape(B, N * N))
        )  # (B, dy)
        new_y = self.y_out(new_y)  # (B, dy)
        return new_x, new_e, new_y

    def forward(
        self, X: Tensor, E: Tensor, y: Tensor, node_mask: Tensor, edge_mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        xm = node_mask[..., None].to(X.dtype)  # (B, N, 1)
        em = edge_mask[..., None].to(X.dtype)  # (B, N, N, 1)
        new_x, new_e, new_y = self._attention(X, E, y, node_mask, edge_mask)
        X = self.norm_x1(X + self.drop(new_x))
        E = self.norm_e1(E + self.drop(new_e))
        y = self.norm_y1(y + self.drop(new_y))
        X = self.norm_x2(X + self.drop(self.ffn_x(X))) * xm  # (B, N, dx)
        E = self.norm_e2(E + self.drop(self.ffn_e(E))) * em  # (B, N, N, de)
        y = self.norm_y2(y + self.drop(self.ffn_y(y)))  # (B, dy)
        return X, E, y


class GraphTransformer(nn.Module):
    """Input MLPs, a stack of :class:`GraphTransformerLayer` and output MLP heads.

    ``forward(X, E, t, node_mask)`` returns ``(X_out (B,N,node_out), E_out (B,N,N,edge_out))``;
    ``E_out`` is symmetric with a zero diagonal, both are zero on padding.
    """

    def __init__(self, cfg: GraphTransformerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        dx, de, dy = cfg.dx, cfg.de, cfg.dy
        # Continuous inputs go through 2-layer MLPs (the paper's feature encoder).
        self.in_x = nn.Sequential(nn.Linear(cfg.node_in, dx), nn.ReLU(), nn.Linear(dx, dx))
        self.in_e = nn.Sequential(nn.Linear(cfg.edge_in, de), nn.ReLU(), nn.Linear(de, de))
        self.in_y = nn.Sequential(nn.Linear(dy, dy), nn.ReLU(), nn.Linear(dy, dy))
        # Conditioning inputs (optional): 2-layer MLPs whose last layer is zero at initialisation.
        self.cond_x = _zero_last_mlp(cfg.cond_node_in, dx, dx) if cfg.cond_node_in else None
        self.cond_e = _zero_last_mlp(cfg.cond_edge_in, cfg.ffn_e, de) if cfg.cond_edge_in else None
        self.layers = nn.ModuleList(GraphTransformerLayer(cfg) for _ in range(cfg.num_layers))
        self.out_x = nn.Sequential(nn.Linear(dx, dx), nn.ReLU(), nn.Linear(dx, cfg.node_out))
        self.out_e = nn.Sequential(nn.Linear(de, de), nn.ReLU(), nn.Linear(de, cfg.edge_out))

    def forward(
        self,
        X: Tensor,
        E: Tensor,
        t: Tensor,
        node_mask: Tensor | None = None,
        cond_x: Tensor | None = None,
        cond_e: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """``cond_x`` (B, N, cond_node_in) and ``cond_e`` (B, N, N, cond_edge_in): the
        conditioning inputs of a network built with them (None: the branch is skipped, which
        equals all-zero inputs only while its last layers are still zero)."""
        B, N, _ = X.shape
        if node_mask is None:
            node_mask = torch.ones(B, N, dtype=torch.bool, device=X.device)
        node_mask = node_mask.bool()
        edge_mask = edge_mask_of(node_mask)  # (B, N, N)
        xm = node_mask[..., None].to(X.dtype)  # (B, N, 1)
        em = edge_mask[..., None].to(X.dtype)  # (B, N, N, 1)
        E = 0.5 * (E + E.transpose(1, 2))  # (B, N, N, edge_in): symmetric input
        h_x = self.in_x(X) * xm  # (B, N, dx)
        h_e = self.in_e(E) * em  # (B, N, N, de)
        if self.cond_x is not None and cond_x is not None:
            h_x = h_x + self.cond_x(cond_x) * xm  # (B, N, cond_node_in) -> (B, N, dx)
        if self.cond_e is not None and cond_e is not None:
            h_e = h_e + self.cond_e(cond_e) * em  # (B, N, N, cond_edge_in) -> (B, N, N, de)
        h_e = 0.5 * (h_e + h_e.transpose(1, 2))
        y = self.in_y(timestep_embedding(t, self.cfg.dy))  # (B, dy)
        for layer in self.layers:
            h_x, h_e, y = layer(h_x, h_e, y, node_mask, edge_mask)
        out_x = self.out_x(h_x) * xm  # (B, N, node_out)
        out_e = self.out_e(h_e)  # (B, N, N, edge_out)
        out_e = 0.5 * (out_e + out_e.transpose(1, 2)) * em  # symmetric, zero diagonal/padding
        return out_x, out_e

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
