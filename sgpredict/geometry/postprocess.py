"""From a decoded, noisy, unordered 2D boundary point cloud to a clean room polygon.

The paper's pipeline (appendix "Room Layout Processing from Decoded Point Clouds"):

1. :func:`remove_outliers`: drop points whose nearest neighbour is farther than 0.5 m
   (the paper's tau_out), giving P'.
2. :func:`order_boundary`: a minimum-perimeter cyclic order of P' (a TSP tour), on points
   downsampled to a grid well above the noise (see :mod:`sgpredict.geometry.tour`).
3. :func:`simplify`: Ramer-Douglas-Peucker at 0.5 m (tau_rdp), giving the M vertices P~.
4. Manhattan data only, :func:`manhattan_project`: the nearest axis-aligned polygon Q with
   one corner penalty per corner (see :mod:`sgpredict.geometry.manhattan`).
5. :func:`refit_walls` (Manhattan) or :func:`refit_edges` (otherwise), our addition: every
   wall moved to the inlier points along it (median, or a line fit whose intersections give the
   corners). Steps 2-4 only see cell means near the corners, which sit a few cm inside the true
   walls; the refit uses all points and removes that bias.

:func:`points_to_polygon` runs them all and returns a :class:`PostprocessResult`; it never
raises for degenerate input (too few points, collinear points, all outliers, NaN) but returns
``ok=False`` with the reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from sgpredict.geometry.manhattan import SOLVERS, ManhattanResult, manhattan_project
from sgpredict.geometry.polygons import (
    AREA_EPS,
    clean_polygon,
    drop_collinear,
    following,
    preceding,
    signed_area,
)
from sgpredict.geometry.tour import Tour, angular_tour, order_boundary, prune_spikes

__all__ = [
    "PostprocessSettings",
    "PostprocessResult",
    "remove_outliers",
    "order_boundary",
    "simplify",
    "manhattan_project",
    "refit_walls",
    "refit_edges",
    "insert_corner_slots",
    "prune_spikes",
    "points_to_polygon",
]


#: The ways :func:`points_to_polygon` orders the boundary (:attr:`PostprocessSettings.order`).
ORDERS: tuple[str, ...] = ("tour", "angle")


@dataclass(frozen=True)
class PostprocessSettings:
    """Stage parameters (metres unless said otherwise).

    ``outlier_radius``: tau_out, nearest-neighbour distance above which a point is dropped.
    ``adaptive_outlier_radius``: raise tau_out to 3x the cloud's median nearest-neighbour
    distance, at most ``max_outlier_radius`` (a sparse cloud of a large room has its boundary
    points farther apart than 0.5 m, and the paper's fixed radius would drop the boundary).
    ``tangent_weight``: stretch of tour edges that cross the local boundary direction (see
    :func:`sgpredict.geometry.tour.tangent_cost`; 0 = the paper's Euclidean TSP).
    ``first_solution``: OR-Tools first-solution strategy of the tour.
    ``or_opt``: Or-opt moves besides 2-opt. ``prune_spikes``: drop out-and-back detours of the
    tour (outlier pairs, see :func:`sgpredict.geometry.tour.prune_spikes`).
    ``grid``: downsampling cell before the tour (well above the noise; 0 = none).
    ``rdp_tolerance``: tau_rdp. ``manhattan_solver``: "dp" (exact dynamic programme, fast) or
    "miqp" (the paper's MIQP with GSCIP). ``corner_penalty``: lambda, m^2 per corner.
    ``max_alternatives``: how many assignments, best first, the validity check may try.
    ``refit``: move walls to the points along them (median per wall in Manhattan mode, a line
    fit per edge otherwise).
    ``refit_band``: a point counts for a wall when it is this close to it.
    ``corner_slots``: offer a free vertex on diagonal edges (see :func:`insert_corner_slots`).
    ``max_vertices``: the RDP tolerance grows (x1.5 steps) until at most this many vertices
    remain (room boundaries have far fewer; a filled blob would make the projection slow).
    ``order``: one of :data:`ORDERS`, ``"tour"`` (the TSP above) or ``"angle"`` (the cells
    sorted by angle about their mean, :func:`sgpredict.geometry.tour.angular_tour`: exact for
    star-shaped boundaries; see :meth:`quick`).
    """

    outlier_radius: float = 0.5
    grid: float = 0.2
    rdp_tolerance: float = 0.25
    manhattan_solver: str = "dp"
    corner_penalty: float = 0.05
    max_alternatives: int = 8
    refit: bool = True
    refit_band: float = 0.25
    or_opt: bool = True
    corner_slots: bool = False
    first_solution: str = "CHRISTOFIDES"
    tangent_weight: float = 1.0
    adaptive_outlier_radius: bool = True
    max_outlier_radius: float = 1.5
    prune_spikes: bool = True
    max_vertices: int = 48
    order: str = "tour"

    @classmethod
    def quick(cls) -> PostprocessSettings:
        """The stages without the TSP: the boundary ordered by angle about its centroid and no
        spike pruning. The union steps of completion polygonise every partly seen room at
        each of several reverse steps, where the re-encoded shape only steers the next
        network call: completions with it are level with the full pipeline's (docs/results.md,
        "Reverse steps of a completion"). The angular order is right for boundaries that are
        star-shaped about their centroid, as a room grown from its seen part mostly is, not
        for general outlines: on the random U, T and comb rooms of
        ``benchmarks/postprocess.py --preset quick`` it recovers 47.9 % of the cases, the
        full pipeline 100 %."""
        return cls(order="angle", prune_spikes=False)

    @classmethod
    def paper(cls) -> PostprocessSettings:
        """The paper's pipeline as written: fixed 0.5 m outlier radius, Euclidean TSP, RDP at
        0.5 m, Manhattan projection of the RDP vertices, no spike pruning and no refit."""
        return cls(
            rdp_tolerance=0.5,
            refit=False,
            tangent_weight=0.0,
            adaptive_outlier_radius=False,
            prune_spikes=False,
        )


@dataclass
class PostprocessResult:
    """Outcome of :func:`points_to_polygon`.

    ``polygon``: (V, 2) CCW, simple, non-zero area, not closed; None when ``ok`` is False.
    ``reason``: why it failed (None on success). ``diagnostics``: points_in, points_dropped,
    points_after_downsample, tour_length (m), two_opt_moves, tour_solver, simplified_vertices,
    corners, objective (Manhattan objective of the chosen assignment), optimum (best objective),
    assignments_tried, solver, manhattan (bool), time_ms: {stage: wall-clock milliseconds} and
    cpu_ms: {stage: CPU milliseconds of the calling thread} (stages: outliers, order, spikes,
    simplify, manhattan, refit, total).
    """

    polygon: np.ndarray | None
    ok: bool
    reason: str | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)


#: Entries of the (rows, N) block of squared distances :func:`nearest_other` computes at once
#: (8 bytes each: 2 MB, so that a block stays in the cache).
NEAREST_BLOCK = 1 << 18
#: From this many points on :func:`nearest_other` builds a k-d tree (SciPy, about 0.5 s to
#: import) instead: there the brute force takes longer than that (20,000 points: about 3 s).
KD_TREE_MIN = 8192


def nearest_other(points: np.ndarray) -> np.ndarray:
    """(N,) distance from each of ``points`` (N >= 2, finite) to its nearest other point.

    Below :data:`KD_TREE_MIN` points (the decoded boundaries have a few hundred), brute force
    over all pairs, a block of rows of the distance matrix at a time, numpy only; the same
    distances as ``scipy.spatial.cKDTree`` to the last bit. A duplicate point is at distance 0.
    """
    pts = np.asarray(points, dtype=np.float64)  # (N, 2)
    n = len(pts)
    if n >= KD_TREE_MIN:
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(pts).query(pts, k=2)  # (N, 2): self, nearest other
        return dist[:, 1]
    x, y = pts[:, 0], pts[:, 1]  # (N,), (N,)
    rows = max(1, NEAREST_BLOCK // max(n, 1))
    out = np.empty(n)  # (N,)
    for start in range(0, n, rows):
        stop = min(start + rows, n)
        dx = x[start:stop, None] - x[None, :]  # (r, N)
        dy = y[start:stop, None] - y[None, :]  # (r, N)
        sq = dx * dx + dy * dy  # (r, N) squared distances
        r = np.arange(stop - start)
        sq[r, start + r] = np.inf  # not itself
        out[start:stop] = sq.min(axis=1)
    return np.sqrt(out)  # sqrt is monotonic: the root of the least square is the least root


def remove_outliers(points: np.ndarray, radius: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) whose nearest other point is within ``radius`` metres, and the (N,) mask of
    the kept ones. Non-finite rows are always dropped."""
    pts = np.asarray(points, dtype=np.float64)  # (N, 2)
    keep = np.all(np.isfinite(pts), axis=1)  # (N,)
    finite = pts[keep]
    if len(finite) < 2:
        keep[:] = False
        return pts[keep], keep
    near = nearest_other(finite) <= radius  # (N',)
    idx = np.flatnonzero(keep)
    keep[idx[~near]] = False
    return pts[keep], keep


def _median_spacing(points: np.ndarray) -> float:
    """Median nearest-neighbour distance of the finite points (0 when fewer than 2)."""
    pts = points[np.all(np.isfinite(points), axis=1)]
    if len(pts) < 2:
        return 0.0
    return float(np.median(nearest_other(pts)))


def _rdp_closed(ring: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer-Douglas-Peucker (shapely, topology not preserved) of a closed ring, unclosed."""
    closed = np.concatenate([ring, ring[:1]], axis=0)  # (T+1, 2)
    simp = shapely.simplify(LineString(closed), tolerance, preserve_topology=False)
    coords = np.asarray(simp.coords, dtype=np.float64)
    if len(coords) > 1 and np.allclose(coords[0], coords[-1]):
        coords = coords[:-1]
    return coords


def simplify(ring: np.ndarray, tolerance: float = 0.5) -> np.ndarray:
    """Ramer-Douglas-Peucker simplification of a closed ordered ring (T, 2) -> (M, 2).

    RDP always keeps its start point; so the ring is simplified once, rotated to start at the
    sharpest kept vertex (a true corner) and simplified again, so that the arbitrary first
    point of the tour does not survive as a vertex in the middle of a wall. Duplicate and
    exactly collinear vertices are removed. May return fewer than 3 vertices.
    """
    pts = np.asarray(ring, dtype=np.float64)
    if len(pts) < 3:
        return pts.copy()
    first = _rdp_closed(pts, tolerance)
    if len(first) >= 3:
        prev, nxt = preceding(first), following(first)
        a, b = first - prev, nxt - first  # (M, 2) incoming and outgoing edges
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12
        )
        sharpest = first[int(np.argmin(cos))]
        start = int(np.argmin(np.linalg.norm(pts - sharpest, axis=1)))
        first = _rdp_closed(np.roll(pts, -start, axis=0), tolerance)
    return drop_collinear(first, tol=1e-9)


def insert_corner_slots(
    vertices: np.ndarray, min_offset: float = 0.3, weight: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """Add a free vertex in the middle of every diagonal edge: (M', 2) vertices, (M',) weights.

    The paper's projection keeps the vertex count, so a corner that the sparse points or the
    simplification cut off (an edge whose both |dx| and |dy| exceed ``min_offset``) can only
    be restored by dragging a real vertex across. The inserted vertex has a tiny ``weight`` in
    the squared-distance term, so the projection may place a corner there at almost no cost.
    Original vertices have weight 1.
    """
    v = np.asarray(vertices, dtype=np.float64)  # (M, 2)
    nxt = following(v)
    d = np.abs(nxt - v)  # (M, 2)
    diagonal = np.minimum(d[:, 0], d[:, 1]) > min_offset  # (M,)
    out, w = [], []
    for i in range(len(v)):
        out.append(v[i])
        w.append(1.0)
        if diagonal[i]:
            out.append(0.5 * (v[i] + nxt[i]))
            w.append(weight)
    return np.asarray(out), np.asarray(w)


def refit_walls(
    polygon: np.ndarray, points: np.ndarray, band: float = 0.25, min_points: int = 3
) -> np.ndarray:
    """Move every wall of an axis-aligned polygon (V, 2) to the median coordinate of the
    points (N, 2) along it; the H/V structure is kept.

    A point belongs to its nearest wall when it is within ``band`` metres of it and its
    projection falls inside the wall, away from the wall's ends by ``band`` (points near a
    corner are ambiguous). Walls with fewer than ``min_points`` points keep their position.
    Returns the new (V, 2) polygon, or the input when the refit one is not valid.
    """
    poly = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    pts = np.asarray(points, dtype=np.float64)  # (N, 2)
    v = len(poly)
    if v < 4 or len(pts) == 0:
        return poly
    start, end = poly, following(poly)  # (V, 2) wall endpoints
    horizontal = np.abs(end[:, 1] - start[:, 1]) <= np.abs(end[:, 0] - start[:, 0])  # (V,)
    # along[w]: coordinate along wall w; across[w]: the wall's constant coordinate.
    along_axis = np.where(horizontal, 0, 1)  # (V,)
    lo = np.minimum(start, end)[np.arange(v), along_axis]  # (V,)
    hi = np.maximum(start, end)[np.arange(v), along_axis]
    level = start[np.arange(v), 1 - along_axis]  # (V,)
    p_along = pts[:, along_axis]  # (N, V)
    p_across = pts[:, 1 - along_axis]  # (N, V)
    gap = np.maximum(np.maximum(lo - p_along, p_along - hi), 0.0)  # (N, V) outside the span
    dist = np.hypot(gap, p_across - level)  # (N, V) point-to-wall distance
    nearest = np.argmin(dist, axis=1)  # (N,)
    new_level = level.copy()
    for w in range(v):
        sel = (nearest == w) & (dist[:, w] <= band)
        sel &= (p_along[:, w] >= lo[w] + band) & (p_along[:, w] <= hi[w] - band)
        if int(sel.sum()) >= min_points:
            new_level[w] = float(np.median(p_across[sel, w]))
    # Corner i joins wall i-1 (incoming) and wall i (outgoing): one is H, the other V.
    out = poly.copy()
    for i in range(v):
        for w in (i - 1) % v, i:
            out[i, 1 - along_axis[w]] = new_level[w]
    cleaned = clean_polygon(out, collinear_tol=1e-9)
    if cleaned is None or len(cleaned) != v or abs(signed_area(out)) <= AREA_EPS:
        return poly
    if not Polygon(out).is_valid:
        return poly
    return out if signed_area(out) > 0 else out[::-1].copy()


def _now() -> tuple[float, float]:
    """Wall-clock and this thread's CPU time, in seconds. The solvers run in the calling
    thread (OR-Tools routing is single-threaded, GSCIP is given threads=1). ``thread_time``
    costs 0.5 us per call here, ``process_time`` 34 us (measured with the solvers loaded)."""
    return time.perf_counter(), time.thread_time()


def _lap(diag: dict[str, Any], stage: str, start: tuple[float, float]) -> None:
    """Record the wall (``time_ms``) and CPU (``cpu_ms``) milliseconds since ``start``."""
    wall, cpu = _now()
    diag["time_ms"][stage] = (wall - start[0]) * 1e3
    diag["cpu_ms"][stage] = (cpu - start[1]) * 1e3


def refit_edges(
    polygon: np.ndarray, points: np.ndarray, band: float = 0.25, min_points: int = 3
) -> np.ndarray:
    """General (non-Manhattan) version of :func:`refit_walls`: fit a straight line (total
    least squares) to the points along each edge of ``polygon`` (V, 2) and move every vertex to
    the intersection of its two edges' lines.

    Point selection as in :func:`refit_walls`. A vertex whose two lines are within 10 degrees
    of parallel, or whose edges have too few points, keeps its position; the input is returned
    when the refit polygon is not valid.
    """
    poly = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    pts = np.asarray(points, dtype=np.float64)  # (N, 2)
    v = len(poly)
    if v < 3 or len(pts) == 0:
        return poly
    a, b = poly, following(poly)  # (V, 2) edge endpoints
    d = b - a
    length = np.linalg.norm(d, axis=1)  # (V,)
    u = d / np.maximum(length, 1e-12)[:, None]  # (V, 2) unit directions
    rel = pts[:, None, :] - a[None, :, :]  # (N, V, 2)
    along = np.einsum("nvk,vk->nv", rel, u)  # (N, V)
    across = rel[..., 0] * u[None, :, 1] - rel[..., 1] * u[None, :, 0]  # (N, V)
    gap = np.maximum(np.maximum(-along, along - length[None]), 0.0)
    dist = np.hypot(gap, across)  # (N, V)
    nearest = np.argmin(dist, axis=1)
    lines: list[tuple[np.ndarray, np.ndarray] | None] = []
    for w in range(v):
        sel = (nearest == w) & (dist[:, w] <= band)
        sel &= (along[:, w] >= band) & (along[:, w] <= length[w] - band)
        if int(sel.sum()) < min_points:
            lines.append(None)
            continue
        q = pts[sel]
        centre = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - centre, full_matrices=False)
        lines.append((centre, vt[0]))  # a point on the line and its direction
    out = poly.copy()
    for i in range(v):
        l1, l2 = lines[(i - 1) % v], lines[i]
        if l1 is None or l2 is None:
            continue
        (p1, d1), (p2, d2) = l1, l2
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(cross) < np.sin(np.radians(10.0)):
            continue
        t = ((p2 - p1)[0] * d2[1] - (p2 - p1)[1] * d2[0]) / cross
        out[i] = p1 + t * d1
    if not Polygon(out).is_valid or abs(signed_area(out)) <= AREA_EPS:
        return poly
    if np.max(np.linalg.norm(out - poly, axis=1)) > 2 * band + 0.5:
        return poly  # a far jump means the lines were fitted to the wrong points
    return out if signed_area(out) > 0 else out[::-1].copy()


def points_to_polygon(
    points: np.ndarray,
    manhattan: bool = True,
    settings: PostprocessSettings | None = None,
) -> PostprocessResult:
    """The room polygon of a decoded boundary point cloud (N, 2), by the stages above.

    ``manhattan=False`` (real scans: Matterport3D, Hydra) stops after simplification.
    Never raises for bad points: returns ``ok=False`` with ``reason``. An unexpected error
    inside a stage (a solver or library failure) is also returned as a failure whose reason
    names the stage and the error. Raises ValueError only for an unknown solver or order
    name.
    """
    s = settings or PostprocessSettings()
    if s.manhattan_solver not in SOLVERS:
        raise ValueError(f"unknown Manhattan solver {s.manhattan_solver!r}; choose from {SOLVERS}")
    if s.order not in ORDERS:
        raise ValueError(f"unknown boundary order {s.order!r}; choose from {ORDERS}")
    t_all = _now()
    diag: dict[str, Any] = {"manhattan": manhattan, "solver": None, "time_ms": {}, "cpu_ms": {}}
    try:
        return _stages(points, manhattan, s, diag, t_all)
    except Exception as e:  # noqa: BLE001 - the contract is a failure result, never a raise
        stage = next(reversed(diag["time_ms"]), "input")  # the last stage that finished
        _lap(diag, "total", t_all)
        return PostprocessResult(
            polygon=None,
            ok=False,
            reason=f"internal error after stage {stage!r}: {type(e).__name__}: {e}",
            diagnostics=diag,
        )


def _stages(
    points: np.ndarray,
    manhattan: bool,
    s: PostprocessSettings,
    diag: dict[str, Any],
    t_all: tuple[float, float],
) -> PostprocessResult:
    """The body of :func:`points_to_polygon` (which guards it)."""

    def finish(polygon: np.ndarray | None, reason: str | None) -> PostprocessResult:
        _lap(diag, "total", t_all)
        return PostprocessResult(
            polygon=polygon, ok=polygon is not None, reason=reason, diagnostics=diag
        )

    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as e:
        return finish(None, f"points are not a numeric array: {e}")
    if pts.ndim != 2 or pts.shape[1] != 2:
        return finish(None, f"points must have shape (N, 2), got {pts.shape}")
    diag["points_in"] = len(pts)
    n_bad = int((~np.all(np.isfinite(pts), axis=1)).sum())
    if n_bad:
        diag["points_nonfinite"] = n_bad

    # 1. Outlier removal.
    t = _now()
    radius = s.outlier_radius
    if s.adaptive_outlier_radius:
        radius = max(radius, min(s.max_outlier_radius, 3.0 * _median_spacing(pts)))
        diag["outlier_radius_used"] = radius
    kept, _ = remove_outliers(pts, radius)
    _lap(diag, "outliers", t)
    diag["points_dropped"] = len(pts) - len(kept)
    if len(kept) < 3:
        return finish(
            None,
            f"only {len(kept)} of {len(pts)} points left after outlier removal "
            f"(radius {radius:.2f} m)",
        )

    # 2. Ordering.
    t = _now()
    try:
        if s.order == "angle":
            tour: Tour = angular_tour(kept, grid=s.grid)
        else:
            tour = order_boundary(
                kept,
                grid=s.grid,
                or_opt_moves=s.or_opt,
                first_solution=s.first_solution,
                tangent_weight=s.tangent_weight,
            )
    except ValueError as e:
        _lap(diag, "order", t)
        return finish(None, f"cannot order the boundary: {e}")
    _lap(diag, "order", t)
    diag.update(
        points_after_downsample=len(tour.points),
        tour_length=tour.length,
        two_opt_moves=tour.moves,
        tour_solver=tour.solver,
    )
    ring = tour.ring  # (T, 2)
    if s.prune_spikes:
        t = _now()
        ring = prune_spikes(ring)
        _lap(diag, "spikes", t)
        diag["spike_points_dropped"] = len(tour.ring) - len(ring)
    if abs(signed_area(ring)) <= AREA_EPS:
        return finish(None, "the boundary points are collinear (tour has zero area)")

    # 3. Simplification (retry with a smaller tolerance when too little is left).
    t = _now()
    need = 4 if manhattan else 3
    tol = s.rdp_tolerance
    simple = simplify(ring, tol)
    while len(simple) < need and tol > s.rdp_tolerance / 8:
        tol /= 2
        simple = simplify(ring, tol)
    while len(simple) > s.max_vertices:  # not a room boundary; keep the O(M^3) DP affordable
        tol *= 1.5
        simple = simplify(ring, tol)
    _lap(diag, "simplify", t)
    diag["simplified_vertices"] = len(simple)
    diag["rdp_tolerance_used"] = tol
    if len(simple) < 3 or abs(signed_area(simple)) <= AREA_EPS:
        return finish(None, "the boundary collapses to a line when simplified (no area)")

    if not manhattan:
        poly = clean_polygon(simple)
        if poly is None:
            return finish(None, "the simplified boundary has no valid polygon")
        if s.refit:
            t = _now()
            poly = refit_edges(poly, kept, band=s.refit_band)
            _lap(diag, "refit", t)
        diag["corners"] = len(poly)
        return finish(poly, None)

    # 4. Manhattan projection.
    t = _now()
    verts, weights = insert_corner_slots(simple) if s.corner_slots else (simple, None)
    diag["corner_slots"] = len(verts) - len(simple)
    res: ManhattanResult = manhattan_project(
        verts,
        solver=s.manhattan_solver,
        corner_penalty=s.corner_penalty,
        max_alternatives=s.max_alternatives,
        weights=weights,
    )
    _lap(diag, "manhattan", t)
    diag.update(
        solver=res.solver, objective=res.objective, optimum=res.optimum, assignments_tried=res.tried
    )
    if res.polygon is None:
        return finish(None, f"Manhattan projection failed: {res.reason}")
    poly = res.polygon

    # 5. Wall refit.
    if s.refit:
        t = _now()
        poly = refit_walls(poly, kept, band=s.refit_band)
        _lap(diag, "refit", t)
    diag["corners"] = len(poly)
    return finish(poly, None)
