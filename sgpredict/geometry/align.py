"""Wall alignment: nearly coincident walls of different rooms are moved onto one line.

Ours, not the paper's. Rooms decoded one by one from their shape codes (each through its own
Manhattan projection) come out with walls a few centimetres to a few decimetres off their
neighbours': thin slivers of void between rooms that share a wall in the building, or thin
overlaps. Encoding the test split and decoding it again shows them (``benchmarks/
codec_ceiling.py``). :func:`align_walls` clusters the coordinates of axis-aligned walls along
each axis (a cluster spans at most ``tolerance`` metres) and moves every wall of a cluster that
holds walls of at least two rooms onto the cluster's line: the length-weighted mean of its
walls, or the wall of a fixed room when it has one (fixed rooms never move). A room whose moved
outline is not a valid polygon keeps its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .polygons import clean_polygon

#: Metres: walls of two rooms closer than this are taken for one wall (a quarter of the
#: narrowest synthetic rooms' 1.2 m width; not tuned).
ALIGN_TOLERANCE = 0.3


@dataclass(frozen=True)
class _Wall:
    room: int
    edge: int  # the edge from vertex ``edge`` to vertex ``edge + 1``
    coord: float
    length: float
    fixed: bool


def _walls(polygons: Sequence[np.ndarray], is_fixed: Sequence[bool], axis: int) -> list[_Wall]:
    """Edges perpendicular to ``axis`` (so at one ``axis`` coordinate) of every polygon."""
    walls = []
    for i, p in enumerate(polygons):
        nxt = np.roll(p, -1, axis=0)
        for k in range(len(p)):
            a, b = p[k], nxt[k]
            length = float(abs(b[1 - axis] - a[1 - axis]))
            if length > 1e-6 and abs(b[axis] - a[axis]) <= 1e-9:
                walls.append(_Wall(i, k, float(a[axis]), length, bool(is_fixed[i])))
    return walls


def _clusters(walls: list[_Wall], tolerance: float) -> list[list[_Wall]]:
    """``walls`` grouped by coordinate: sorted, a new group whenever one would span more than
    ``tolerance``."""
    groups: list[list[_Wall]] = []
    for w in sorted(walls, key=lambda w: w.coord):
        if groups and w.coord - groups[-1][0].coord <= tolerance:
            groups[-1].append(w)
        else:
            groups.append([w])
    return groups


def align_walls(
    polygons: Sequence[np.ndarray],
    fixed: Sequence[bool] | None = None,
    tolerance: float = ALIGN_TOLERANCE,
) -> list[np.ndarray]:
    """``polygons`` (each (V, 2)) with nearly coincident walls of different rooms moved onto
    one line (module docstring). Returns new arrays; fixed ones are returned unchanged."""
    n = len(polygons)
    is_fixed = [False] * n if fixed is None else [bool(x) for x in fixed]
    if len(is_fixed) != n:
        raise ValueError("fixed must have one entry per polygon")
    src = [np.asarray(p, dtype=np.float64) for p in polygons]
    out = [p.copy() for p in src]
    if tolerance <= 0 or n < 2:
        return out
    for axis in (0, 1):
        for group in _clusters(_walls(src, is_fixed, axis), tolerance):
            if len({w.room for w in group}) < 2:
                continue
            anchors = [w for w in group if w.fixed]
            if anchors:
                line = max(anchors, key=lambda w: w.length).coord
            else:
                weights = np.array([w.length for w in group])
                line = float(np.dot(weights, [w.coord for w in group]) / weights.sum())
            for w in group:
                if w.fixed:
                    continue
                ring = out[w.room]
                ring[w.edge, axis] = line
                ring[(w.edge + 1) % len(ring), axis] = line
    result = []
    for i in range(n):
        if is_fixed[i]:
            result.append(src[i].copy())
            continue
        ring = clean_polygon(out[i])
        result.append(src[i].copy() if ring is None else ring)
    return result
