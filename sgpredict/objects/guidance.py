"""Placement guidance: steer the object reverse chain towards objects inside their room that do
not run into each other.

Ours, not MiDiffusion's. The raw objects of a small CPU-trained network often poke through a
wall (the clean-up after sampling moves them back, but the network never sees the result). As
the room layer's layout guidance does (:mod:`sgpredict.rooms.guidance`), at every reverse step
the network's clean estimate x_0 of the object *centres* is moved by a few gradient steps of an
energy, and the step x_t -> x_{t-1} is taken from the moved estimate, so the next network call
adapts classes, sizes and the other objects to it. No retraining. Sizes and yaws are read, not
changed.

Energy, in metres in the room frame, for each slot i that is predicted (``movable``) and
weighted by w_i (the belief that slot i holds an object):

* wall: 1/2 w_i sum_k max(0, d(c_ik) + margin)^2 over the four footprint corners c_ik, d the
  signed distance to the room polygon (positive outside); a step of ``wall`` removes about that
  fraction of the penetration;
* overlap: 1/2 w_i w_j max(0, min_a p_ij^a)^2 over pairs of footprints (``vertical_only``:
  only pairs whose boxes also overlap vertically), with
  p_ij^a the penetration depth of their axis-aligned footprint bounds along axis a (the room
  layer's term); observed objects are fixed obstacles (only the predicted one moves) that
  repel at any height, so nothing is placed on top of observed furniture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from ..schema import Room
from .encoding import ObjectBounds, room_origin

#: The setting trained checkpoints carry (config ``guidance``, read into
#: ``ObjectPredictor.guidance``): overlap between every pair of footprints (2D), half of each
#: penetration removed per gradient step, 4 steps per reverse step (chosen on the validation
#: split, checkpoints/objects.md).
DEFAULT_OBJECT_GUIDANCE: dict[str, float | bool] = {
    "wall": 0.5,
    "overlap": 0.5,
    "iterations": 4,
    "vertical_only": False,
}


def room_polygons(rooms: list[Room], pad_to: int | None = None) -> tuple[Tensor, Tensor]:
    """Room-frame polygons (B, V, 2) float32, padded by repeating the last vertex, and the
    valid-edge mask (B, V) (edge v joins vertex v and v + 1; padded edges are zero-length)."""
    polys = []
    for room in rooms:
        ox, oy, _ = room_origin(room)
        polys.append(np.asarray(room.polygon, dtype=np.float64) - [ox, oy])
    v = max(pad_to or 0, max(len(p) for p in polys) + 1)
    out = np.zeros((len(polys), v, 2), dtype=np.float32)
    valid = np.zeros((len(polys), v), dtype=bool)
    for b, p in enumerate(polys):
        closed = np.concatenate([p, p[:1]])  # (V0 + 1, 2)
        out[b, : len(closed)] = closed
        out[b, len(closed) :] = closed[-1]
        valid[b, : len(p)] = True
    return torch.from_numpy(out), torch.from_numpy(valid)


def signed_distance(points: Tensor, poly: Tensor, with_gradient: bool = False):
    """Signed distance (positive outside) of points (B, N, 2) to closed polygons (B, V, 2)
    (the pad repeats the closing vertex, so padded edges have zero length).

    With ``with_gradient`` also returns its gradient (B, N, 2) with respect to the points (the
    unit vector from the nearest boundary point, flipped inside)."""
    return _signed_distance(points, polygon_edges(poly), with_gradient)


def polygon_edges(poly: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Edge starts (B, 1, E, 2), edge vectors, squared lengths (B, 1, E) and the safe inverse
    slope dx/dy (B, 1, E) of closed polygons (B, V, 2): what :func:`signed_distance` reuses."""
    a = poly[:, None, :-1, :]  # (B, 1, E, 2)
    ab = poly[:, None, 1:, :] - a
    denom = (ab * ab).sum(-1).clamp_min(1e-12)  # (B, 1, E)
    inv_slope = ab[..., 0] / torch.where(ab[..., 1] == 0, 1e-12, ab[..., 1])
    return a, ab, denom, inv_slope


def _signed_distance(points: Tensor, edges, with_gradient: bool = False):
    a, ab, denom, inv_slope = edges
    p = points[:, :, None, :]  # (B, N, 1, 2)
    u = (((p - a) * ab).sum(-1) / denom).clamp(0.0, 1.0)  # (B, N, E)
    away = p - (a + u[..., None] * ab)  # (B, N, E, 2) from the nearest point of each edge
    dist2, k = away.pow(2).sum(-1).min(dim=-1)  # (B, N)
    dist = (dist2 + 1e-12).sqrt()
    # even-odd rule; zero-length pad edges never cross
    ay = a[..., 1]
    py, px = p[..., 1], p[..., 0]
    crosses = (ay > py) != (ay + ab[..., 1] > py)
    x_at = a[..., 0] + (py - ay) * inv_slope
    inside = (crosses & (px < x_at)).sum(-1) % 2 == 1  # (B, N)
    sd = torch.where(inside, -dist, dist)
    if not with_gradient:
        return sd
    nearest = away.gather(2, k[..., None, None].expand(-1, -1, 1, 2)).squeeze(2)  # (B, N, 2)
    grad = nearest / dist[..., None]
    return sd, torch.where(inside[..., None], -grad, grad)


@dataclass
class ObjectGuidance:
    """The placement energy's gradient step on a clean estimate x_0 (B, M, 8) of the slots."""

    polygons: Tensor  # (B, V, 2) room-frame polygons (room_polygons)
    xy_scale: Tensor  # (B,) metres per scaled floor unit
    bounds: ObjectBounds
    movable: Tensor  # (B, M) bool: predicted slots (observed and forced-empty ones stay)
    obstacles: Tensor  # (B, M) bool: observed objects (fixed, still repel)
    wall: float = 0.5
    overlap: float = 0.5
    iterations: int = 4
    margin: float = 0.01
    #: overlap term only between boxes that overlap vertically (False: every pair, in 2D)
    vertical_only: bool = True
    #: gradient steps at the last reverse step (whose estimate is the output); 0 = iterations
    final_iterations: int = 0

    def __post_init__(self) -> None:
        self._edges = polygon_edges(self.polygons)

    def _metric(self, x0: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Centres (B, M, 2), half sizes (B, M, 2), z intervals (B, M, 2), yaw (cos, sin)."""
        lo = torch.tensor([self.bounds.z_min, *self.bounds.size_min], dtype=x0.dtype)
        hi = torch.tensor([self.bounds.z_max, *self.bounds.size_max], dtype=x0.dtype)
        hi = torch.maximum(hi, lo + 1e-6)
        zs = lo + (x0[..., 2:6].clamp(-1, 1) + 1.0) * 0.5 * (hi - lo)  # (B, M, 4) z, sx, sy, sz
        centre = x0[..., 0:2] * self.xy_scale[:, None, None]
        half = 0.5 * zs[..., 1:3].clamp_min(0.01)
        z = torch.stack([zs[..., 0] - 0.5 * zs[..., 3], zs[..., 0] + 0.5 * zs[..., 3]], -1)
        cs = x0[..., 6:8]
        cs = cs / cs.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        return centre, half, z, cs

    def __call__(self, x0: Tensor, weight: Tensor, step: int = 1) -> Tensor:
        """x_0 with the centres of the movable slots moved; ``weight`` (B, M) in [0, 1];
        ``step``: the reverse step (0 = the last)."""
        iterations = self.final_iterations if step == 0 and self.final_iterations else None
        iterations = iterations or self.iterations
        if iterations <= 0 or (self.wall <= 0 and self.overlap <= 0):
            return x0
        _, half, z, cs = self._metric(x0.detach())
        centre = x0[..., 0:2].detach() * self.xy_scale[:, None, None]  # (B, M, 2)
        sign = torch.tensor([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=x0.dtype)  # (4, 2)
        local = sign[None, None] * half[:, :, None, :]  # (B, M, 4, 2)
        c, s = cs[..., 0:1], cs[..., 1:2]  # (B, M, 1)
        rot = torch.stack(
            [local[..., 0] * c - local[..., 1] * s, local[..., 0] * s + local[..., 1] * c], -1
        )  # (B, M, 4, 2) corner offsets
        ext = rot.abs().amax(dim=2)  # (B, M, 2) half extents of the axis-aligned bounds
        w = (weight * self.movable).detach()  # (B, M)
        occ = torch.maximum(w, self.obstacles.to(x0.dtype))  # (B, M) who repels
        move = self.movable.to(x0.dtype)[..., None]  # (B, M, 1)
        vert = (
            torch.minimum(z[:, :, None, 1], z[:, None, :, 1])
            - torch.maximum(z[:, :, None, 0], z[:, None, :, 0])
        ) > 0  # (B, M, M)
        if not self.vertical_only:
            vert = torch.ones_like(vert)
        eye = torch.eye(x0.shape[1], dtype=torch.bool)[None]
        fixed = self.obstacles[:, :, None] | self.obstacles[:, None, :]  # (B, M, M)
        # predicted objects keep clear of observed ones at any height (nothing on top of them)
        pair_w = (occ[:, :, None] * occ[:, None, :]) * ((vert | fixed) & ~eye)  # (B, M, M)
        for _ in range(iterations):
            centre = centre - self._gradient(centre, rot, ext, w, pair_w) * move
        out = x0.clone()
        out[..., 0:2] = torch.where(
            self.movable[..., None], centre / self.xy_scale[:, None, None], x0[..., 0:2]
        )
        return out

    def _gradient(
        self, centre: Tensor, rot: Tensor, ext: Tensor, w: Tensor, pair_w: Tensor
    ) -> Tensor:
        """Gradient of the energy with respect to the centres (B, M, 2), in metres (closed
        form: the energy is a sum of squared hinges of distances)."""
        b, m = centre.shape[:2]
        grad = torch.zeros_like(centre)
        if self.wall > 0:
            corners = centre[:, :, None, :] + rot  # (B, M, 4, 2)
            d, n = _signed_distance(corners.reshape(b, m * 4, 2), self._edges, True)
            hinge = (d.view(b, m, 4) + self.margin).clamp_min(0) * w[..., None]  # (B, M, 4)
            grad = grad + self.wall * (hinge[..., None] * n.view(b, m, 4, 2)).sum(dim=2)
        if self.overlap > 0:
            diff = centre[:, :, None, :] - centre[:, None, :, :]  # (B, M, M, 2)
            pen = ext[:, :, None, :] + ext[:, None, :, :] - diff.abs()  # (B, M, M, 2)
            depth, axis = pen.min(dim=-1)  # (B, M, M): depth along the axis of least depth
            push = self.overlap * pair_w * depth.clamp_min(0)  # (B, M, M)
            along = torch.stack([axis == 0, axis == 1], dim=-1).to(centre.dtype)  # (B, M, M, 2)
            grad = grad - (push[..., None] * torch.sign(diff) * along).sum(dim=2)
        return grad
