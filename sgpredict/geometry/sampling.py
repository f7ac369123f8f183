"""Sampling points on a room's boundary (for the shape autoencoder and the object layer)."""

from __future__ import annotations

import numpy as np


def _ring(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edge starts (V,2), edge vectors (V,2) and cumulative arc length (V+1,) of a closed ring."""
    pts = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
        raise ValueError("polygon must be an array of at least 3 (x, y) vertices")
    edges = np.roll(pts, -1, axis=0) - pts  # (V, 2)
    lengths = np.linalg.norm(edges, axis=1)  # (V,)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])  # (V+1,)
    if cum[-1] <= 0:
        raise ValueError("polygon has zero perimeter")
    return pts, edges, cum


def sample_boundary(
    polygon: np.ndarray | list,
    n: int,
    rng: np.random.Generator | None = None,
    with_normals: bool = False,
    stratified: bool = False,
) -> np.ndarray:
    """``n`` points on the closed boundary of ``polygon``, uniform in arc length.

    With ``rng`` the arc-length positions are uniform random draws; without, they are evenly
    spaced from the first vertex (deterministic). With ``rng`` and ``stratified`` the perimeter
    is cut into ``n`` equal pieces and one position is drawn uniformly in each (even coverage
    with random positions, as a decoder trained with a Chamfer loss tends to produce: no gap is
    longer than two spacings). With ``with_normals`` each row is
    ``(x, y, nx, ny)``, the outward unit normal of the edge the point lies on (for a
    counter-clockwise polygon, the edge direction rotated by -90 degrees).

    Returns an array of shape (n, 2) or (n, 4).
    """
    pts, edges, cum = _ring(np.asarray(polygon))
    perimeter = cum[-1]
    if rng is None:
        s = np.arange(n, dtype=np.float64) * (perimeter / n)  # (n,)
    elif stratified:
        s = (np.arange(n, dtype=np.float64) + rng.uniform(0.0, 1.0, size=n)) * (perimeter / n)
    else:
        s = np.sort(rng.uniform(0.0, perimeter, size=n))
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(pts) - 1)  # (n,) edge index
    lengths = np.diff(cum)
    frac = np.where(lengths[idx] > 0, (s - cum[idx]) / np.maximum(lengths[idx], 1e-12), 0.0)
    xy = pts[idx] + frac[:, None] * edges[idx]  # (n, 2)
    if not with_normals:
        return xy
    direction = edges[idx] / np.maximum(lengths[idx], 1e-12)[:, None]  # (n, 2)
    # Outward normal depends on orientation: signed area > 0 means CCW -> (dy, -dx).
    x, y = pts[:, 0], pts[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    sign = 1.0 if area2 >= 0 else -1.0
    normals = sign * np.stack([direction[:, 1], -direction[:, 0]], axis=1)  # (n, 2)
    return np.concatenate([xy, normals], axis=1)
