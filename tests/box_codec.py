"""A tiny exact "shape codec" for tests and development without a trained autoencoder.

:class:`BoxCodec` encodes a room by its axis-aligned bounding box: code = (w / 6 - 1,
h / 6 - 1, 0, ...) for a box of w x h metres (so 0..12 m maps to [-1, 1]), centre = the box
centre. Decoding gives evenly spaced points on the box boundary. It implements the interface
the room layer needs (:class:`sgpredict.rooms.encoding.ShapeCodecLike`); rotating a room by 90
degrees swaps w and h, so the rotation augmentation is exercised too. It is not a model of
room shapes: L- or U-shaped rooms come back as their bounding boxes.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

BOX_SCALE = 6.0


class BoxCodec:
    """Bounding-box codec with ``latent_dim`` channels (the first two carry w and h)."""

    def __init__(self, latent_dim: int = 4, num_points: int = 64) -> None:
        if latent_dim < 2:
            raise ValueError("latent_dim must be >= 2")
        self.latent_dim = latent_dim
        self.num_points = num_points

    def encode_polygons(self, polygons: list[np.ndarray]) -> tuple[Tensor, Tensor]:
        codes = torch.zeros(len(polygons), self.latent_dim)
        centres = torch.zeros(len(polygons), 2)
        for k, poly in enumerate(polygons):
            pts = np.asarray(poly, dtype=np.float64)  # (V, 2)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            size = np.clip((hi - lo) / BOX_SCALE - 1.0, -1.0, 1.0)
            codes[k, :2] = torch.as_tensor(size, dtype=torch.float32)
            centres[k] = torch.as_tensor(0.5 * (lo + hi), dtype=torch.float32)
        return codes, centres

    def decode(self, codes: Tensor) -> Tensor:
        size = (codes[:, :2].clamp(-1, 1) + 1.0) * BOX_SCALE  # (M, 2) metres
        size = size.clamp_min(0.2)
        n = self.num_points
        s = torch.arange(n, dtype=torch.float32) / n  # (n,) arc position in [0, 1)
        # Unit square perimeter walk from (-0.5, -0.5) counter-clockwise.
        side = (s * 4).floor()
        f = s * 4 - side
        x = torch.where(side == 0, f - 0.5, torch.where(side == 1, torch.full_like(f, 0.5),
                        torch.where(side == 2, 0.5 - f, torch.full_like(f, -0.5))))  # fmt: skip
        y = torch.where(side == 0, torch.full_like(f, -0.5), torch.where(side == 1, f - 0.5,
                        torch.where(side == 2, torch.full_like(f, 0.5), 0.5 - f)))  # fmt: skip
        unit = torch.stack([x, y], dim=-1)  # (n, 2)
        return unit[None] * size[:, None, :]  # (M, n, 2)


def box_points_to_polygon(points: np.ndarray) -> np.ndarray | None:
    """The bounding box of a point cloud as a CCW polygon (a post-processing for BoxCodec)."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 3 or not np.all(np.isfinite(pts)):
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if np.any(hi - lo < 1e-3):
        return None
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
