"""Close the gaps of a decoded layout by translation: connected rooms share a wall (ours).

After :func:`sgpredict.geometry.separate.separate_rooms` the rooms of a generated layout no
longer overlap, but the pushes leave gaps: connected rooms stand apart although a
traversability connection means a door in a shared wall, and the rooms no longer tile a
footprint. :func:`compact_rooms` moves every movable room by a translation ``u_i`` (shapes never
change), found by a convex quadratic program solved once per axis (VLSI-style compaction;
:func:`sgpredict.geometry.qp.solve_qp` finds its exact optimum).

Each pair of rooms is given, from the current positions, the axis along which their
axis-aligned bounding boxes are most apart and their order along it; the program keeps that
order (a separation constraint: the gap between the two boxes along that axis may not shrink
below ``min(current gap, 0)``), so boxes that do not overlap now never will. Along axis ``a``
it minimises

    pull   * sum_{connected (i, j) separated along a} gap_ij(u)^2
  + door   * sum_{connected (i, j) separated along the other axis} shortfall_ij(u)^2
  + gravity * sum_i area_i * (c_i + u_i - c)^2
  + anchor * sum_i u_i^2

where ``gap_ij`` is the distance between the two boxes along ``a`` (zero when they touch),
``shortfall_ij`` is how much less than ``door_width`` their extents along ``a`` share (a door
needs that much common wall; soft, through slack variables), ``c_i`` a room's box centre and
``c`` the area-weighted centre of all rooms (gravity packs rooms that no connection pulls).
Fixed rooms (the rooms of a completion's input) take part with ``u_i = 0``.

Only bounding boxes enter the program, so for L-shaped rooms whose boxes already overlap the
result may overlap slightly; the caller separates and clips what is left.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .qp import QPInfeasibleError, solve_qp

#: Metres: the shared wall a connection needs (the synthetic plans' door width).
DOOR_WIDTH = 0.9


@dataclass(frozen=True)
class CompactionWeights:
    """Weights of the compaction objective (see the module docstring)."""

    pull: float = 1.0
    door: float = 1.0
    gravity: float = 0.02
    anchor: float = 1e-3


@dataclass
class _Pair:
    i: int
    j: int  # j follows i along ``axis``
    axis: int
    gap: float  # current gap between the boxes along ``axis`` (< 0: they overlap)


def _pairs(lo: np.ndarray, hi: np.ndarray, fixed: Sequence[bool]) -> list[_Pair]:
    """The separation relation of every pair with at least one movable room."""
    n = len(lo)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            if fixed[i] and fixed[j]:
                continue
            best: _Pair | None = None
            for axis in (0, 1):
                for a, b in ((i, j), (j, i)):
                    gap = float(lo[b, axis] - hi[a, axis])
                    if best is None or gap > best.gap:
                        best = _Pair(a, b, axis, gap)
            assert best is not None
            out.append(best)
    return out


def _solve_axis(
    axis: int,
    lo: np.ndarray,
    hi: np.ndarray,
    area: np.ndarray,
    movable: list[int],
    pairs: list[_Pair],
    connected: set[frozenset[int]],
    weights: CompactionWeights,
    door_width: float,
) -> np.ndarray:
    """Offsets (N,) along ``axis`` (zero for fixed rooms)."""
    n = len(lo)
    var = {room: k for k, room in enumerate(movable)}
    door_pairs = [p for p in pairs if p.axis != axis and frozenset((p.i, p.j)) in connected]
    m = len(movable) + 2 * len(door_pairs)  # offsets, then two slacks per door pair
    H = np.zeros((m, m))  # objective 0.5 z^T H z + f^T z
    f = np.zeros(m)

    def add_square(weight: float, coeffs: dict[int, float], const: float) -> None:
        """Add ``weight * (sum_k coeffs[k] z_k + const)^2``."""
        for a, ca in coeffs.items():
            f[a] += 2.0 * weight * ca * const
            for b, cb in coeffs.items():
                H[a, b] += 2.0 * weight * ca * cb

    def diff(first: int, second: int) -> dict[int, float]:
        """Coefficients of u_second - u_first (fixed rooms contribute nothing)."""
        c: dict[int, float] = {}
        if second in var:
            c[var[second]] = c.get(var[second], 0.0) + 1.0
        if first in var:
            c[var[first]] = c.get(var[first], 0.0) - 1.0
        return c

    total = float(area.sum()) or 1.0
    centre = float((0.5 * (lo[:, axis] + hi[:, axis]) * area).sum() / total)
    for room, k in var.items():
        c_room = 0.5 * (lo[room, axis] + hi[room, axis])
        add_square(weights.gravity * float(area[room]), {k: 1.0}, c_room - centre)
        add_square(weights.anchor, {k: 1.0}, 0.0)
    rows: list[dict[int, float]] = []  # constraints sum coeffs z >= rhs
    rhs: list[float] = []
    for p in pairs:
        if p.axis != axis:
            continue
        coeffs = diff(p.i, p.j)
        if not coeffs:
            continue
        rows.append(coeffs)
        rhs.append(min(p.gap, 0.0) - p.gap)  # gap + (u_j - u_i) >= min(gap, 0)
        if frozenset((p.i, p.j)) in connected:
            add_square(weights.pull, coeffs, p.gap)
    for d, p in enumerate(door_pairs):
        s1, s2 = len(movable) + 2 * d, len(movable) + 2 * d + 1
        need = min(door_width, hi[p.i, axis] - lo[p.i, axis], hi[p.j, axis] - lo[p.j, axis])
        # shared extent >= need:  hi_i + u_i - (lo_j + u_j) >= need  and the mirror
        for a, b, s in ((p.i, p.j, s1), (p.j, p.i, s2)):
            coeffs = diff(b, a)  # u_a - u_b
            coeffs[s] = 1.0
            rows.append(coeffs)
            rhs.append(need - float(hi[a, axis] - lo[b, axis]))
            add_square(weights.door, {s: 1.0}, 0.0)
    if not rows:
        z0 = np.linalg.solve(H + 1e-12 * np.eye(m), -f) if m else np.zeros(0)
        return _scatter(z0, movable, n)
    A = np.zeros((len(rows), m))
    for r, coeffs in enumerate(rows):
        for k, c in coeffs.items():
            A[r, k] += c
    b = np.asarray(rhs)
    slacks = np.eye(m)[len(movable) :]  # (2 D, m): the slack bounds z_s >= 0
    try:
        z = solve_qp(H, f, np.vstack([A, slacks]), np.concatenate([b, np.zeros(len(slacks))])).x
    except (QPInfeasibleError, np.linalg.LinAlgError):
        return np.zeros(n)  # no solution: leave this axis as it was
    return _scatter(z, movable, n)


def _scatter(z: np.ndarray, movable: list[int], n: int) -> np.ndarray:
    u = np.zeros(n)
    for k, room in enumerate(movable):
        u[room] = z[k]
    return u


def compact_rooms(
    polygons: Sequence[np.ndarray],
    connections: Sequence[tuple[int, int]],
    fixed: Sequence[bool] | None = None,
    weights: CompactionWeights | None = None,
    door_width: float = DOOR_WIDTH,
    rounds: int = 3,
) -> list[np.ndarray]:
    """Translate the movable ``polygons`` (each (V, 2) metres) to close the layout's gaps.

    ``connections`` are index pairs into ``polygons``; ``fixed[i]`` marks a room that must not
    move. The pair relations are re-read from the moved rooms and the program solved again,
    ``rounds`` times in all (rooms that slid past each other may then close up further).
    Returns the moved polygons in the same order (fixed ones unchanged).
    """
    n = len(polygons)
    pts = [np.asarray(p, dtype=np.float64) for p in polygons]
    is_fixed = [False] * n if fixed is None else [bool(x) for x in fixed]
    if len(is_fixed) != n:
        raise ValueError("fixed must have one entry per polygon")
    movable = [i for i in range(n) if not is_fixed[i]]
    if not movable or n < 2:
        return [p.copy() for p in pts]
    lo = np.stack([p.min(axis=0) for p in pts])  # (N, 2)
    hi = np.stack([p.max(axis=0) for p in pts])  # (N, 2)
    area = np.prod(hi - lo, axis=1)  # (N,) box areas (m^2)
    connected = {frozenset((int(a), int(b))) for a, b in connections if a != b}
    w = weights or CompactionWeights()
    total = np.zeros((n, 2))
    for _ in range(max(1, rounds)):
        pairs = _pairs(lo, hi, is_fixed)
        u = np.stack(
            [
                _solve_axis(axis, lo, hi, area, movable, pairs, connected, w, door_width)
                for axis in (0, 1)
            ],
            axis=1,
        )  # (N, 2)
        lo, hi, total = lo + u, hi + u, total + u
        if np.abs(u).max(initial=0.0) < 1e-4:
            break
    return [p + total[i][None, :] for i, p in enumerate(pts)]


def connected_gaps(polygons: Sequence[np.ndarray], connections: Sequence[tuple[int, int]]):
    """Distance (m) between the two polygons of every connection, in order."""
    from .polygons import to_shapely

    geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in polygons]
    return [float(geoms[a].distance(geoms[b])) for a, b in connections]


#: Defaults of :func:`snap_walls`, picked on 512 unconditioned samples of the bundled room
#: model (FID against the training split; docs/results.md, "Unconditioned generation"): metres
#: of gap closed, share of a wall the facing room must cover, metres an outer wall moves to
#: line up, passes.
SNAP_GAP = 2.5
SNAP_COVER = 0.3
SNAP_ALIGN = 1.0
SNAP_PASSES = 2
#: m^2: enclosed voids up to this size are given to a neighbouring room by :func:`snap_walls`.
SNAP_MAX_HOLE = 6.0


def snap_walls(
    polygons: Sequence[np.ndarray],
    fixed: Sequence[bool] | None = None,
    max_gap: float = SNAP_GAP,
    min_cover: float = SNAP_COVER,
    align: float = SNAP_ALIGN,
    passes: int = SNAP_PASSES,
    max_hole: float = SNAP_MAX_HOLE,
) -> list[np.ndarray]:
    """Close gaps: a movable room's axis-aligned wall that faces another room less than
    ``max_gap`` m away is moved out to meet it (ours, not the paper's).

    Translation alone cannot make rooms of arbitrary sizes tile (:func:`compact_rooms` leaves
    strips and holes between them), while rooms of a building share their walls: a strip
    between two predicted rooms is an artefact, not a space (corridors are rooms of their own).
    For each wall (edge of the counter-clockwise outline with an axis-aligned outward normal)
    the strip in front of it, ``max_gap`` deep, is intersected with the other rooms; if
    what it hits covers at least ``min_cover`` of the wall's length, the room is grown by the
    strip up to the nearest hit (so nothing overlaps). Rooms are visited smallest first, each
    wall once. A wall that faces nothing (an outer wall) is moved out to line up with the
    outermost parallel outer wall of another room at most ``align`` m further out, when the
    strip it sweeps is free (straight facades; 0 turns this off). The whole is repeated
    ``passes`` times (a grown room may face a new gap). Last, a void the rooms enclose (a hole
    of their union, up to ``max_hole`` m^2; 0 turns this off) is given to the movable room that
    shares most of its boundary, when the two make one hole-free polygon. Returns new polygons
    (V', 2); fixed rooms unchanged.
    """
    out = [np.asarray(p, dtype=np.float64).copy() for p in polygons]
    for _ in range(max(1, passes)):
        out = _snap_pass(out, fixed, max_gap, min_cover, align)
    if max_hole > 0:
        out = _fill_holes(out, fixed, max_hole)
    return out


def _fill_holes(
    polygons: list[np.ndarray], fixed: Sequence[bool] | None, max_hole: float
) -> list[np.ndarray]:
    """Enclosed voids of the union of ``polygons`` merged into a neighbouring movable room."""
    import shapely

    from .polygons import clean_polygon, to_shapely

    n = len(polygons)
    is_fixed = [False] * n if fixed is None else [bool(x) for x in fixed]
    geoms = [to_shapely(p).buffer(0) for p in polygons]
    union = shapely.union_all(geoms)
    parts = getattr(union, "geoms", [union])
    holes = [
        shapely.Polygon(ring)
        for part in parts
        if part.geom_type == "Polygon"
        for ring in part.interiors
    ]
    out = list(polygons)
    for hole in holes:
        if not 1e-6 < hole.area <= max_hole:
            continue
        best = neighbour_sharing_most(
            [g.buffer(1e-6, join_style="mitre") for g in geoms], is_fixed, hole.boundary
        )
        if best < 0:
            continue
        merged = geoms[best].union(hole.buffer(1e-9, join_style="mitre"))
        if merged.geom_type != "Polygon" or merged.interiors:
            continue
        ring = clean_polygon(merged)
        if ring is not None:
            out[best], geoms[best] = ring, to_shapely(ring).buffer(0)
    return out


def neighbour_sharing_most(widened: Sequence, fixed: Sequence[bool], rim) -> int:
    """Index of the movable room whose outline, ``widened`` by a hair (so touching counts),
    covers the longest stretch of ``rim`` (a line geometry); -1 when none touches it."""
    best, best_len = -1, 1e-6
    for i, geom in enumerate(widened):
        if fixed[i]:
            continue
        shared = geom.intersection(rim).length
        if shared > best_len:
            best, best_len = i, shared
    return best


def _snap_pass(
    polygons: Sequence[np.ndarray],
    fixed: Sequence[bool] | None,
    max_gap: float,
    min_cover: float,
    align: float,
) -> list[np.ndarray]:
    """One pass of :func:`snap_walls`."""
    import shapely

    from .polygons import clean_polygon, to_shapely

    n = len(polygons)
    is_fixed = [False] * n if fixed is None else [bool(x) for x in fixed]
    if len(is_fixed) != n:
        raise ValueError("fixed must have one entry per polygon")
    out = [np.asarray(p, dtype=np.float64).copy() for p in polygons]
    geoms = [to_shapely(p).buffer(0) for p in out]
    order = sorted((i for i in range(n) if not is_fixed[i]), key=lambda i: geoms[i].area)
    room_walls = [_axis_walls([p], room=i) if align > 0 else [] for i, p in enumerate(out)]
    for i in order:
        ring = clean_polygon(out[i])
        if ring is None:
            continue
        others = shapely.union_all([g for j, g in enumerate(geoms) if j != i])
        if others.is_empty:
            continue
        grown = geoms[i]
        walls = [w for ws in room_walls for w in ws]  # the rooms as grown so far
        for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
            d = b - a
            length = float(np.hypot(*d))
            if length < 1e-6 or min(abs(d[0]), abs(d[1])) > 1e-9:
                continue  # degenerate or not axis-aligned
            normal = np.array([d[1], -d[0]]) / length  # outward for a CCW ring
            inset = 1e-3 * d / length  # keep corners out of the strip
            strip = shapely.Polygon(
                [a + inset, b - inset, b - inset + max_gap * normal, a + inset + max_gap * normal]
            )
            hit = strip.intersection(others)
            axis = 0 if abs(normal[0]) > 0.5 else 1
            if hit.is_empty or hit.area < 1e-9:
                depth = _facade_depth(i, a, normal, axis, walls, align) if align > 0 else 0.0
                if depth > 1e-6:
                    ext = shapely.Polygon([a, b, b + depth * normal, a + depth * normal])
                    if ext.intersection(others).area <= 1e-6:
                        grown = grown.union(ext)
                continue
            lo, hi = (hit.bounds[axis], hit.bounds[axis + 2])
            wall = float(a[axis])
            depth = (lo - wall) if normal[axis] > 0 else (wall - hi)
            if depth <= 1e-6:
                continue  # already touching
            along = 1 - axis
            cover = (hit.bounds[along + 2] - hit.bounds[along]) / length
            if cover < min_cover:
                continue
            ext = shapely.Polygon([a, b, b + depth * normal, a + depth * normal])
            if ext.intersection(others).area > 1e-6:
                continue
            grown = grown.union(ext)
        if grown is not geoms[i]:
            ring2 = clean_polygon(grown)
            if ring2 is not None:
                out[i], geoms[i] = ring2, to_shapely(ring2).buffer(0)
                if align > 0:
                    room_walls[i] = _axis_walls([ring2], room=i)
    return out


def _axis_walls(
    polygons: Sequence[np.ndarray], room: int = 0
) -> list[tuple[int, int, float, float]]:
    """(room, axis, outward sign, coordinate) of every axis-aligned wall of ``polygons``
    (rooms numbered from ``room``)."""
    from .polygons import clean_polygon

    walls = []
    for i, p in enumerate(polygons, start=room):
        ring = clean_polygon(p)
        if ring is None:
            continue
        for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
            d = b - a
            if np.hypot(*d) < 1e-6 or min(abs(d[0]), abs(d[1])) > 1e-9:
                continue
            normal = np.array([d[1], -d[0]])
            axis = 0 if abs(normal[0]) > abs(normal[1]) else 1
            walls.append((i, axis, float(np.sign(normal[axis])), float(a[axis])))
    return walls


def _facade_depth(room: int, a: np.ndarray, normal: np.ndarray, axis: int, walls, align: float):
    """How far (m, <= ``align``) the wall through ``a`` facing ``normal`` moves out to line up
    with the outermost parallel wall, facing the same way, of another room (0: none)."""
    sign = float(np.sign(normal[axis]))
    here = float(a[axis])
    best = 0.0
    for j, ax, sg, coord in walls:
        if j == room or ax != axis or sg != sign:
            continue
        depth = (coord - here) * sign
        if 1e-6 < depth <= align:
            best = max(best, depth)
    return best
