"""Random Manhattan room shapes and noisy decoded-like boundary clouds, for tests and benchmarks.

The shapes are the kinds the post-processing must recover: rectangles, L, U, T and combs
(E-like shapes with 3 or 4 teeth, flush with the sides or inset), 4 to 16 corners, bounding box
sides between 2 and 12 m, every edge at least ``min_edge`` metres long (default 1 m; a wall
shorter than the 0.5 m simplification tolerance cannot be recovered by design).
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from sgpredict.geometry.polygons import clean_polygon
from sgpredict.geometry.sampling import sample_boundary

SHAPE_KINDS = ("rectangle", "L", "U", "T", "comb")


def _split(rng: np.random.Generator, total: float, parts: int, min_part: float) -> np.ndarray:
    """``parts`` random lengths, each >= ``min_part``, summing to ``total``."""
    slack = total - parts * min_part
    w = rng.dirichlet(np.ones(parts))  # (parts,)
    return min_part + slack * w


def _shape(rng: np.random.Generator, kind: str, lo: float, hi: float, e: float) -> Polygon:
    """One axis-aligned shape of ``kind`` with its bounding box at the origin."""
    if kind == "rectangle":
        w, h = rng.uniform(lo, hi, size=2)
        return box(0, 0, w, h)
    if kind == "L":
        w, h = rng.uniform(max(lo, 2 * e), hi, size=2)
        cw, ch = rng.uniform(e, w - e), rng.uniform(e, h - e)
        return box(0, 0, w, h).difference(box(w - cw, h - ch, w, h))
    if kind == "U":
        w = rng.uniform(max(lo, 3 * e), hi)
        h = rng.uniform(max(lo, 2 * e), hi)
        left, gap, _ = _split(rng, w, 3, e)
        depth = rng.uniform(e, h - e)
        return box(0, 0, w, h).difference(box(left, h - depth, left + gap, h))
    if kind == "T":
        w = rng.uniform(max(lo, 3 * e), hi)
        h = rng.uniform(max(lo, 2 * e), hi)
        left, stem, _ = _split(rng, w, 3, e)
        bar = rng.uniform(e, h - e)
        return unary_union([box(0, h - bar, w, h), box(left, 0, left + stem, h - bar)])
    if kind == "comb":
        teeth = int(rng.choice([3, 4]))
        inset = bool(rng.random() < 0.5) and teeth == 3  # 3 inset teeth: 16 corners
        segments = 2 * teeth - 1 + (2 if inset else 0)
        w = rng.uniform(max(lo, segments * e), hi)
        h = rng.uniform(max(lo, 3 * e), hi)
        widths = _split(rng, w, segments, e)
        edges = np.concatenate([[0.0], np.cumsum(widths)])  # (segments+1,)
        base = rng.uniform(e, h - 2 * e)
        pieces = [box(0, 0, w, base)]
        first = 1 if inset else 0
        for t in range(teeth):
            a, b = edges[first + 2 * t], edges[first + 2 * t + 1]
            top = rng.uniform(base + e, h) if t else h  # one tooth reaches the full height
            pieces.append(box(a, base - 1e-9, b, top))
        return unary_union(pieces)
    raise ValueError(f"unknown shape kind {kind!r}; choose one of {SHAPE_KINDS}")


def _min_edge(ring: np.ndarray) -> float:
    return float(np.min(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)))


def random_manhattan_polygon(
    rng: np.random.Generator,
    kind: str | None = None,
    size: tuple[float, float] = (2.0, 12.0),
    min_edge: float = 1.0,
    offset: float = 20.0,
) -> np.ndarray:
    """A random axis-aligned room polygon (V, 2), CCW, 4 <= V <= 16.

    ``kind``: one of :data:`SHAPE_KINDS` (random when None). Bounding-box sides are drawn from
    ``size`` (metres); the shape is rotated by a random multiple of 90 degrees and shifted by up
    to ``offset`` metres.
    """
    kind = kind or str(rng.choice(SHAPE_KINDS))
    lo, hi = size
    for _ in range(100):
        ring = clean_polygon(_shape(rng, kind, lo, hi, min_edge))
        if ring is None or not 4 <= len(ring) <= 16 or _min_edge(ring) < min_edge - 1e-6:
            continue
        ring = ring - ring.min(axis=0)
        for _ in range(int(rng.integers(4))):  # 90-degree rotation keeps CCW
            ring = np.stack([-ring[:, 1], ring[:, 0]], axis=1)
        ring = ring - ring.min(axis=0) + rng.uniform(-offset, offset, size=2)
        return np.roll(ring, -int(rng.integers(len(ring))), axis=0)
    raise RuntimeError(f"could not draw a {kind} shape")  # pragma: no cover - never seen


def noisy_boundary_points(
    polygon: np.ndarray,
    n: int,
    rng: np.random.Generator,
    noise: float = 0.03,
    outlier_fraction: float = 0.05,
    outlier_margin: float = 1.0,
    stratified: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """A decoded-like point cloud of ``polygon``: (n, 2) points in random order and an (n,)
    boolean mask of the outliers.

    ``n - round(outlier_fraction * n)`` points are drawn along the boundary (arc length), one
    per equal piece of the perimeter when ``stratified`` (decoder-like even coverage), else
    independently uniform (random gaps of several spacings), with isotropic Gaussian noise of
    ``noise`` metres; the outliers are uniform in the
    bounding box grown by ``outlier_margin`` metres (inside the room, on walls or outside).
    """
    n_out = int(round(outlier_fraction * n))
    on = sample_boundary(polygon, n - n_out, rng=rng, stratified=stratified)  # (n - n_out, 2)
    on = on + rng.normal(0.0, noise, size=on.shape)
    lo = np.min(polygon, axis=0) - outlier_margin
    hi = np.max(polygon, axis=0) + outlier_margin
    out = rng.uniform(lo, hi, size=(n_out, 2))  # (n_out, 2)
    pts = np.concatenate([on, out], axis=0)  # (n, 2)
    mask = np.concatenate([np.zeros(len(on), bool), np.ones(n_out, bool)])
    perm = rng.permutation(n)
    return pts[perm], mask[perm]
