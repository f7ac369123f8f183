"""Small polygon helpers shared by the predictors, the metrics and the post-processing.

A *polygon* here is what the scene-graph schema stores for a room: an array of shape (V, 2) of
(x, y) vertices in metres, counter-clockwise, not closed (the first vertex is not repeated), with
V >= 3 and non-zero area. Helpers accept anything array-like of that shape or a shapely geometry.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import GeometryCollection, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

PolygonLike = np.ndarray | Sequence[Sequence[float]] | BaseGeometry

#: Areas below this (m^2) count as zero: a room polygon is never that small.
AREA_EPS = 1e-9


def to_shapely(polygon: PolygonLike) -> BaseGeometry:
    """A shapely geometry for ``polygon`` ((V, 2) vertices, or a shapely geometry as is).

    The result is not made valid: call :func:`clean_polygon` for that. Fewer than 3 vertices
    give an empty polygon.
    """
    if isinstance(polygon, BaseGeometry):
        return polygon
    pts = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"polygon must have shape (V, 2), got {pts.shape}")
    if len(pts) < 3 or not np.all(np.isfinite(pts)):
        return Polygon()
    return Polygon(pts)


def following(ring: np.ndarray) -> np.ndarray:
    """Each vertex's successor around a ring (V, ...): ``np.roll(ring, -1, axis=0)``, without
    its overhead (the post-processing and the clean-up call this thousands of times)."""
    return np.concatenate((ring[1:], ring[:1]))


def preceding(ring: np.ndarray) -> np.ndarray:
    """Each vertex's predecessor around a ring (V, ...): ``np.roll(ring, 1, axis=0)``."""
    return np.concatenate((ring[-1:], ring[:-1]))


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace signed area of a (V, 2) ring: positive when counter-clockwise."""
    pts = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, following(y)) - np.dot(following(x), y))


def _valid(geom: BaseGeometry) -> BaseGeometry:
    """``geom`` made valid (self-intersections split, bow-ties resolved)."""
    if geom.is_empty or geom.is_valid:
        return geom
    return shapely.make_valid(geom)


def _polygon_parts(geom: BaseGeometry) -> list[Polygon]:
    """The polygonal pieces of ``geom`` (lines and points of a collection are dropped)."""
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, (MultiPolygon, GeometryCollection)):
        parts: list[Polygon] = []
        for g in geom.geoms:
            parts.extend(_polygon_parts(g))
        return parts
    return []


def polygon_centre(polygon: np.ndarray) -> np.ndarray:
    """Area centroid (2,) of a simple polygon (V, 2) (the vertex mean if the area is ~0)."""
    p = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    q = following(p)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]  # (V,)
    a = cross.sum() / 2.0
    if abs(a) < 1e-12:
        return p.mean(axis=0)
    cx = ((p[:, 0] + q[:, 0]) * cross).sum() / (6.0 * a)
    cy = ((p[:, 1] + q[:, 1]) * cross).sum() / (6.0 * a)
    return np.array([cx, cy])


def area(polygon: PolygonLike) -> float:
    """Area in m^2 of ``polygon`` after making it valid (a bow-tie counts both lobes)."""
    return float(_valid(to_shapely(polygon)).area)


def iou(a: PolygonLike, b: PolygonLike) -> float:
    """Intersection over union of two polygons, in [0, 1].

    Invalid inputs are made valid first. Two empty (or zero-area) polygons give 0.0.
    """
    ga, gb = _valid(to_shapely(a)), _valid(to_shapely(b))
    union = ga.union(gb).area
    if union <= AREA_EPS:
        return 0.0
    return float(ga.intersection(gb).area / union)


def drop_collinear(ring: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``ring`` (V, 2) without repeated vertices and without vertices on a straight line.

    A vertex is dropped when it lies within ``tol`` metres of the line through its neighbours
    (this also removes zero-length edges and 180-degree spikes). Repeats until stable.
    """
    pts = np.asarray(ring, dtype=np.float64)  # (V, 2)
    while len(pts) >= 2:
        # Consecutive duplicates first (cyclically), one vertex of each pair kept.
        dup = np.linalg.norm(pts - preceding(pts), axis=1) <= tol  # (V,)
        if not dup.any() or dup.all():
            break
        pts = pts[~dup]
    changed = True
    while changed and len(pts) >= 3:
        changed = False
        prev, nxt = preceding(pts), following(pts)  # (V, 2) each
        d1, d2 = pts - prev, nxt - prev  # (V, 2)
        cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])  # (V,) = |d2| * distance
        base = np.linalg.norm(d2, axis=1)  # (V,)
        # A spike (prev == next) has base 0 and cross 0, so it is caught too.
        drop = cross <= tol * np.maximum(base, tol)  # (V,)
        if drop.any():
            # Never two neighbours in one pass: their judgement used each other.
            idx = np.flatnonzero(drop)
            keep_out = [int(idx[0])]
            for i in idx[1:]:
                if i - keep_out[-1] > 1:
                    keep_out.append(int(i))
            if len(keep_out) > 1 and keep_out[0] == 0 and keep_out[-1] == len(pts) - 1:
                keep_out.pop()
            pts = np.delete(pts, keep_out, axis=0)
            changed = True
    return pts


def clean_polygon(polygon: PolygonLike, collinear_tol: float = 1e-6) -> np.ndarray | None:
    """A valid room polygon made from ``polygon``, or None when nothing with area is left.

    Makes the geometry valid, keeps the largest polygonal piece, drops its holes, orients it
    counter-clockwise and removes duplicate and collinear vertices (within ``collinear_tol``
    metres). Returns an array of shape (V, 2), not closed, V >= 3.
    """
    try:
        geom = _valid(to_shapely(polygon))
    except (ValueError, shapely.errors.GEOSException):
        return None
    parts = [p for p in _polygon_parts(geom) if p.area > AREA_EPS]
    if not parts:
        return None
    largest = max(parts, key=lambda p: p.area)
    ring = np.asarray(largest.exterior.coords, dtype=np.float64)[:-1]  # (V, 2), unclosed
    ring = drop_collinear(ring, tol=collinear_tol)
    if len(ring) < 3:
        return None
    if signed_area(ring) < 0:
        ring = ring[::-1].copy()
    if abs(signed_area(ring)) <= AREA_EPS or not Polygon(ring).is_valid:
        return None
    return ring


def union_polygons(a: PolygonLike, b: PolygonLike) -> np.ndarray | None:
    """The union of two polygons as one cleaned polygon (see :func:`clean_polygon`).

    When the union falls apart (the two do not touch) the largest piece is kept. Either input
    may be empty or degenerate; None when neither has area.
    """
    ga, gb = _valid(to_shapely(a)), _valid(to_shapely(b))
    return clean_polygon(ga.union(gb))


def is_valid_polygon(polygon: PolygonLike) -> bool:
    """True when ``polygon`` is a simple ring (no self-intersection) with non-zero area."""
    try:
        geom = to_shapely(polygon)
    except ValueError:
        return False
    return bool(
        isinstance(geom, Polygon) and not geom.is_empty and geom.is_valid and geom.area > AREA_EPS
    )


def hole_free_piece(geom: BaseGeometry) -> Polygon:
    """The largest hole-free polygonal piece of ``geom``.

    A room outline cannot have holes, so a region with holes (e.g. a room minus a room it
    encloses) is cut by a vertical line through each hole, and the largest piece is kept.
    Taking the exterior instead would cover the enclosed room again. Empty when ``geom`` has
    no area.
    """
    from shapely.geometry import LineString
    from shapely.ops import split

    pieces = [g for g in _polygon_parts(_valid(geom)) if g.area > AREA_EPS]
    out: list[Polygon] = []
    while pieces:
        piece = pieces.pop()
        if not piece.interiors:
            out.append(piece)
            continue
        x = piece.interiors[0].centroid.x
        _, y0, _, y1 = piece.bounds
        cut = split(piece, LineString([(x, y0 - 1.0), (x, y1 + 1.0)]))
        pieces.extend(g for g in cut.geoms if isinstance(g, Polygon) and g.area > AREA_EPS)
    return max(out, key=lambda g: g.area) if out else Polygon()


def closed_outline(
    geom: BaseGeometry, close_radius: float, simplify_tol: float
) -> tuple[Polygon | None, list[float], list[float]]:
    """One simple outline of a union of floor pieces: morphological closing by
    ``close_radius`` (seals cracks), the largest piece, its holes filled, Douglas-Peucker
    simplification by ``simplify_tol``.

    Returns ``(outline | None, dropped piece areas, filled hole areas)`` (m^2, so callers can
    say what was lost); None when nothing valid is left.
    """
    closed = geom.buffer(close_radius, join_style="mitre").buffer(-close_radius, join_style="mitre")
    if closed.is_empty:
        return None, [], []
    pieces = sorted(_polygon_parts(closed), key=lambda p: p.area, reverse=True)
    if not pieces:
        return None, [], []
    main = pieces[0]
    holes = [Polygon(r).area for r in main.interiors]
    outline = Polygon(main.exterior).simplify(simplify_tol, preserve_topology=True)
    dropped = [p.area for p in pieces[1:]]
    if not outline.is_valid or outline.is_empty or outline.area <= 0:
        return None, dropped, holes
    return outline, dropped, holes
