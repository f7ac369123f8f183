"""Geometry metrics of the room layer: pairwise room overlap and gap between connected rooms.

Both are single-set statistics (computed for the reference and the generated set separately;
the paper's table shows the generated value):

* Room overlap (IoU): for a scene with ``n >= 2`` rooms, the mean over its ``n (n - 1) / 2``
  room pairs of ``area(P_i & P_j) / area(P_i | P_j)``; then the mean over scenes with at least
  two rooms (every scene weighs the same, whatever its number of rooms). Reported as a fraction
  (raw) and in % (table). Invalid polygons are made valid first (shapely ``make_valid``).
* Connected-room distance: for each connection of a scene, the polygon-to-polygon gap: the
  smallest Euclidean distance in metres between a point of one room's polygon (boundary or
  interior) and a point of the other's, so 0 when the rooms touch or overlap (shapely
  ``distance``); mean over the scene's connections, then over scenes with at least one
  connection. The mean distance between the two polygons' centroids is reported alongside.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..schema import SceneGraph


def room_geometries(scene: SceneGraph) -> list[BaseGeometry]:
    """Valid shapely polygons of the scene's rooms, in file order."""
    geoms = [shapely.Polygon(np.asarray(r.polygon, dtype=np.float64)) for r in scene.rooms]
    return [g if g.is_valid else shapely.make_valid(g) for g in geoms]


def scene_mean_iou(geoms: Sequence[BaseGeometry]) -> float | None:
    """Mean IoU over all room pairs of one scene (None with fewer than two rooms)."""
    n = len(geoms)
    if n < 2:
        return None
    arr = np.asarray(geoms, dtype=object)
    i, j = np.triu_indices(n, k=1)  # (P,), (P,)
    a, b = arr[i], arr[j]
    ious = np.zeros(len(i), dtype=np.float64)
    # Only pairs whose bounding boxes overlap can intersect.
    bounds = shapely.bounds(arr)  # (n, 4) xmin, ymin, xmax, ymax
    bi, bj = bounds[i], bounds[j]
    touch = (
        (bi[:, 0] < bj[:, 2])
        & (bj[:, 0] < bi[:, 2])
        & (bi[:, 1] < bj[:, 3])
        & (bj[:, 1] < bi[:, 3])
    )
    if touch.any():
        inter = shapely.area(shapely.intersection(a[touch], b[touch]))
        union = shapely.area(a[touch]) + shapely.area(b[touch]) - inter
        ious[touch] = np.divide(inter, union, out=np.zeros_like(inter), where=union > 1e-12)
    return float(ious.mean())


def scene_connected_distances(
    scene: SceneGraph, geoms: Sequence[BaseGeometry]
) -> tuple[np.ndarray, np.ndarray]:
    """(gap, centroid distance) in metres, one entry per distinct connection of the scene."""
    index = {room.id: k for k, room in enumerate(scene.rooms)}
    seen: set[frozenset[str]] = set()
    ia, ib = [], []
    for edge in scene.connections:
        key = frozenset((edge.source, edge.target))
        if len(key) != 2 or key in seen or edge.source not in index or edge.target not in index:
            continue
        seen.add(key)
        ia.append(index[edge.source])
        ib.append(index[edge.target])
    if not ia:
        return np.zeros(0), np.zeros(0)
    arr = np.asarray(geoms, dtype=object)
    a, b = arr[ia], arr[ib]
    gaps = shapely.distance(a, b)
    cent = shapely.distance(shapely.centroid(a), shapely.centroid(b))
    return np.asarray(gaps, dtype=np.float64), np.asarray(cent, dtype=np.float64)


@dataclass
class GeometryStats:
    """Geometry statistics of one set of scenes (means over scenes; NaN when undefined)."""

    iou: float  # mean pairwise room IoU, fraction in [0, 1]
    scenes_with_pairs: int
    dist_connected: float  # mean polygon-to-polygon gap of connected rooms, metres
    dist_connected_centroid: float  # mean centroid distance of connected rooms, metres
    scenes_with_connections: int


def geometry_stats(scenes: Sequence[SceneGraph]) -> GeometryStats:
    """Room overlap and connected-room distances of a set of scenes."""
    ious, gaps, cents = [], [], []
    for scene in scenes:
        geoms = room_geometries(scene)
        v = scene_mean_iou(geoms)
        if v is not None:
            ious.append(v)
        g, c = scene_connected_distances(scene, geoms)
        if len(g):
            gaps.append(float(g.mean()))
            cents.append(float(c.mean()))

    def mean(xs: list[float]) -> float:
        return float(np.mean(xs)) if xs else float("nan")

    return GeometryStats(
        iou=mean(ious),
        scenes_with_pairs=len(ious),
        dist_connected=mean(gaps),
        dist_connected_centroid=mean(cents),
        scenes_with_connections=len(gaps),
    )
