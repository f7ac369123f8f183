"""Push overlapping rooms apart by translation, keeping their shapes (ours, not the paper's).

The room diffusion decodes every room on its own, so two decoded rooms may overlap. Clipping
one by the other (:class:`sgpredict.rooms.cleanup.Clip`) removes the
overlap but cuts notches into the larger room. :func:`separate_rooms` moves rooms instead: for
each overlapping pair the intersection's bounding box gives the cheaper axis (its thinner
side) and the distance that makes the two rooms touch along it; the pair is pushed apart along
that axis by that distance, the smaller room taking the larger share (a fixed room, e.g. an
observed one, does not move, and an obstacle is a fixed room). Pairs are resolved one at a
time (Gauss-Seidel), largest overlap first, for a few sweeps; what overlap is left after the
last sweep is for the caller to clip. For axis-aligned rectangles one push makes a pair touch
exactly, which is what connected rooms do in the data.

Shapes never change, only positions: a room keeps its area, outline and label.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from shapely import affinity
from shapely.geometry.base import BaseGeometry

from .polygons import to_shapely

#: Overlaps below this area (m^2) are left alone (numerical contact, not overlap).
MIN_OVERLAP_AREA = 1e-4


def _geom(polygon: np.ndarray) -> BaseGeometry:
    return to_shapely(polygon).buffer(0)


def separate_rooms(
    polygons: Sequence[np.ndarray],
    fixed: Sequence[bool] | None = None,
    obstacles: BaseGeometry | None = None,
    sweeps: int = 8,
    min_push_fraction: float = 0.0,
) -> tuple[list[np.ndarray], int]:
    """Translate the movable ``polygons`` (each (V, 2) metres) so that fewer of them overlap.

    ``fixed[i]`` marks a polygon that must not move; ``obstacles`` (a shapely geometry, e.g. the
    observed space of a completion) is a fixed region every movable room is pushed out of.
    Two rooms that share no more than ``min_push_fraction`` of the smaller one's area are left
    as they are, for the caller to clip: a push moves a whole room, opening a gap on its far
    side, and re-decoding the test split showed slight overlaps better clipped (docs/results.md,
    "What the decoding costs").
    Returns the moved polygons (same order, fixed ones unchanged) and the number of sweeps run
    (fewer than ``sweeps`` when no overlap was left).
    """
    n = len(polygons)
    pts = [np.asarray(p, dtype=np.float64).copy() for p in polygons]
    is_fixed = [False] * n if fixed is None else [bool(f) for f in fixed]
    if len(is_fixed) != n:
        raise ValueError("fixed must have one entry per polygon")
    geoms = [_geom(p) for p in pts]
    areas = [max(float(g.area), 1e-9) for g in geoms]
    offsets = [np.zeros(2) for _ in range(n)]
    obstacle_parts: list[BaseGeometry] = []
    if obstacles is not None and not obstacles.is_empty:
        obstacle_parts = [g for g in getattr(obstacles, "geoms", [obstacles]) if g.area > 0]
    done = 0
    for sweep in range(sweeps):
        done = sweep + 1
        moved_any = False
        pairs: list[tuple[float, int, int]] = []  # (overlap area, i, j); j < 0: obstacle -j-1
        for i in range(n):
            if geoms[i].is_empty:
                continue
            for j in range(i + 1, n):
                if (is_fixed[i] and is_fixed[j]) or geoms[j].is_empty:
                    continue
                if not geoms[i].intersects(geoms[j]):
                    continue
                a = float(geoms[i].intersection(geoms[j]).area)
                if a > MIN_OVERLAP_AREA:
                    pairs.append((a, i, j))
            if not is_fixed[i]:
                for k, obs in enumerate(obstacle_parts):
                    if geoms[i].intersects(obs):
                        a = float(geoms[i].intersection(obs).area)
                        if a > MIN_OVERLAP_AREA:
                            pairs.append((a, i, -k - 1))
        if not pairs:
            done = sweep
            break
        pairs.sort(key=lambda p: -p[0])
        for _, i, j in pairs:
            other = geoms[j] if j >= 0 else obstacle_parts[-j - 1]
            inter = geoms[i].intersection(other)
            if inter.is_empty or inter.area <= MIN_OVERLAP_AREA:
                continue
            x0, y0, x1, y1 = inter.bounds
            axis = 0 if (x1 - x0) <= (y1 - y0) else 1
            depth = (x1 - x0) if axis == 0 else (y1 - y0)
            if j >= 0 and inter.area <= min_push_fraction * min(areas[i], areas[j]):
                continue  # a slight overlap: clipping it changes less than a push
            ci = np.asarray(geoms[i].centroid.coords[0])
            co = np.asarray(other.centroid.coords[0])
            side = np.sign(ci[axis] - co[axis]) or 1.0  # i goes to its own side of the pair
            if j < 0 or is_fixed[j]:
                share_i = 1.0
            elif is_fixed[i]:
                share_i = 0.0
            else:  # the smaller room moves more
                share_i = areas[j] / (areas[i] + areas[j])
            step = np.zeros(2)
            step[axis] = side * depth
            for idx, share, sign in ((i, share_i, 1.0), (j, 1.0 - share_i, -1.0)):
                if idx < 0 or share <= 0:
                    continue
                delta = sign * share * step
                offsets[idx] += delta
                geoms[idx] = affinity.translate(geoms[idx], delta[0], delta[1])
            moved_any = True
        if not moved_any:
            break
    out = [p + offsets[i][None, :] for i, p in enumerate(pts)]
    return out, done


def total_overlap(polygons: Sequence[np.ndarray]) -> float:
    """Sum over pairs of the area (m^2) two polygons share."""
    geoms = [_geom(np.asarray(p, dtype=np.float64)) for p in polygons]
    total = 0.0
    for i in range(len(geoms)):
        for j in range(i + 1, len(geoms)):
            if geoms[i].intersects(geoms[j]):
                total += float(geoms[i].intersection(geoms[j]).area)
    return total
