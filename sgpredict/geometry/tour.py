"""Boundary ordering by a travelling-salesman tour (paper: "Optimization 1").

The decoded boundary points are unordered. We look for the cyclic order of minimum perimeter
(the paper's sigma minimising sum_i ||p_sigma(i+1) - p_sigma(i)||), in these steps:

1. Downsample: snap the points to a square grid of ``grid`` metres and average each occupied
   cell. Tours double back when neighbouring points are about as far apart as the noise, so
   the spacing must stay well above the noise (3 cm in the synthetic data: a 0.2 m grid).
2. Costs: Euclidean distances, optionally stretched for edges that cross the local boundary
   direction (:func:`tangent_cost`; keeps sparse tours from zig-zagging between facing walls).
3. First solution: OR-Tools' routing solver (one vehicle), CHRISTOFIDES strategy by default,
   on integer costs (metres scaled to 0.1 mm), the matrix registered with
   ``RegisterTransitMatrix`` and the search stopped at the first solution. OR-Tools' own local
   search was measured 10-20x slower than step 4 for the same tours.
4. Local search (:func:`local_search`): neighbour-list 2-opt and Or-opt, then an exhaustive
   2-opt pass. A 2-opt optimum has no two crossing edges, so the tour is a simple ring unless
   points coincide.
5. :func:`prune_spikes` (called by the pipeline): drop short out-and-back detours.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

#: Routing costs are integers: metres times this factor (0.1 mm resolution).
COST_SCALE = 1e4


@dataclass
class Tour:
    """An ordered boundary.

    ``points``: (T, 2) the downsampled points (cell means). ``order``: (T,) visiting order, a
    permutation of range(T). ``ring``: (T, 2) = points[order]. ``length``: tour length in
    metres (closed). ``moves``: number of improving 2-opt moves applied. ``solver``: how the
    first solution was found. ``time_ms``: dict of stage timings (downsample, first, two_opt).
    """

    points: np.ndarray
    order: np.ndarray
    length: float
    moves: int
    solver: str
    time_ms: dict[str, float]

    @property
    def ring(self) -> np.ndarray:
        return self.points[self.order]


def grid_downsample(points: np.ndarray, grid: float) -> np.ndarray:
    """Mean of the points in each occupied ``grid``-metre square cell: (C, 2), C <= N.

    ``grid <= 0`` returns the points unchanged (a copy).
    """
    pts = np.asarray(points, dtype=np.float64)  # (N, 2)
    if grid <= 0 or len(pts) == 0:
        return pts.copy()
    key = np.floor(pts / grid).astype(np.int64)  # (N, 2) cell indices
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()  # (N,) cell of each point
    count = np.bincount(inv).astype(np.float64)  # (C,)
    sums = np.stack([np.bincount(inv, pts[:, 0]), np.bincount(inv, pts[:, 1])], axis=1)
    return sums / count[:, None]  # (C, 2)


def angular_tour(points: np.ndarray, grid: float = 0.2) -> Tour:
    """The boundary points (N, 2), downsampled to ``grid``, ordered by their angle about the
    mean point: a tour in O(N log N) without a solver. It is the boundary's order where the
    boundary is star-shaped about that point (rectangles, most L-shapes); elsewhere it cuts
    across the part hidden from it (a simple polygon, of the wrong shape). Raises ValueError
    when fewer than 3 distinct cells remain."""
    t0 = time.perf_counter()
    pts = grid_downsample(points, grid)  # (T, 2)
    if len(pts) < 3:
        raise ValueError(f"only {len(pts)} distinct point(s) after downsampling to {grid} m")
    rel = pts - pts.mean(axis=0)  # (T, 2)
    order = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable")  # (T,)
    ring = pts[order]  # (T, 2)
    return Tour(
        points=pts,
        order=order,
        length=float(np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum()),
        moves=0,
        solver="angular",
        time_ms={"first": (time.perf_counter() - t0) * 1e3},
    )


def _distance_matrix(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)  # (T, 2)
    diff = pts[:, None, :] - pts[None, :, :]  # (T, T, 2)
    return np.sqrt((diff * diff).sum(axis=-1))  # (T, T) Euclidean


def _tour_length(dist: np.ndarray, order: np.ndarray) -> float:
    return float(dist[order, np.roll(order, -1)].sum())


def _ortools_first_solution(
    dist: np.ndarray, time_limit_s: float, strategy: str = "CHRISTOFIDES"
) -> np.ndarray | None:
    """A tour by OR-Tools routing (first solution of ``strategy``, an OR-Tools
    FirstSolutionStrategy name), or None when it finds none."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(dist)
    cost = np.rint(dist * COST_SCALE).astype(np.int64)  # (T, T) integer costs, 0.1 mm
    manager = pywrapcp.RoutingIndexManager(n, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(cost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, strategy)
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    params.solution_limit = 1
    params.time_limit.FromMilliseconds(max(1, int(time_limit_s * 1e3)))
    solution = routing.SolveWithParameters(params)
    if solution is None:
        return None
    order = []
    index = routing.Start(0)
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    if len(order) != n:
        return None
    return np.asarray(order, dtype=np.int64)


def _nearest_neighbour_tour(dist: np.ndarray) -> np.ndarray:
    """Greedy nearest-neighbour tour from point 0 (fallback when OR-Tools gives nothing)."""
    n = len(dist)
    seen = np.zeros(n, dtype=bool)
    order = [0]
    seen[0] = True
    for _ in range(n - 1):
        d = np.where(seen, np.inf, dist[order[-1]])
        j = int(np.argmin(d))
        order.append(j)
        seen[j] = True
    return np.asarray(order, dtype=np.int64)


def _apply_disjoint_reversals(t: np.ndarray, moves: list[tuple[int, int]]) -> int:
    """Reverse t[i+1..j] for each accepted (i, j); moves must have disjoint [i, j] spans."""
    for i, j in moves:
        t[i + 1 : j + 1] = t[i + 1 : j + 1][::-1].copy()
    return len(moves)


def _pick_disjoint(i: np.ndarray, j: np.ndarray, delta: np.ndarray, limit: int = 32) -> list:
    """Greedy choice, best first, of improving 2-opt moves with pairwise disjoint [i, j] spans
    (such reversals do not interact, so all of them can be applied in one pass)."""
    improving = np.flatnonzero(delta < -1e-9)
    if len(improving) == 0:
        return []
    if len(improving) > limit:
        improving = improving[np.argpartition(delta[improving], limit - 1)[:limit]]
    improving = improving[np.argsort(delta[improving], kind="stable")]
    chosen: list[tuple[int, int]] = []
    for k in improving:
        a, b = int(i[k]), int(j[k])
        if all(b < c or a > d for c, d in chosen):
            chosen.append((a, b))
    return chosen


def two_opt(
    dist: np.ndarray, order: np.ndarray, max_rounds: int = 10_000
) -> tuple[np.ndarray, int]:
    """Exhaustive 2-opt on a closed tour until no move shortens it.

    Move (i, j), i < j: replace edges (t_i, t_i+1) and (t_j, t_j+1) by (t_i, t_j) and
    (t_i+1, t_j+1), i.e. reverse t_i+1..t_j. Every round evaluates all pairs at once and
    applies the best improving moves that do not overlap. Returns the order and the number of
    moves applied.
    """
    t = np.asarray(order, dtype=np.int64).copy()  # (T,)
    n = len(t)
    if n < 4:
        return t, 0
    pairs = np.triu(np.ones((n, n), dtype=bool), k=2)  # (T, T): j >= i + 2
    pairs[0, n - 1] = False  # those two edges share a vertex
    ii, jj = np.nonzero(pairs)  # (P,) each
    moves = 0
    for _ in range(max_rounds):
        nxt = np.roll(t, -1)  # (T,)
        edge = dist[t, nxt]  # (T,) length of edge i
        delta = dist[t[ii], t[jj]] + dist[nxt[ii], nxt[jj]] - edge[ii] - edge[jj]  # (P,)
        chosen = _pick_disjoint(ii, jj, delta)
        if not chosen:
            break
        moves += _apply_disjoint_reversals(t, chosen)
    return t, moves


def _knn(dist: np.ndarray, k: int) -> np.ndarray:
    """(T, k) indices of each point's k nearest other points."""
    k = min(k, len(dist) - 1)
    d = dist.copy()
    np.fill_diagonal(d, np.inf)
    return np.argpartition(d, k - 1, axis=1)[:, :k]


def two_opt_neighbours(
    dist: np.ndarray, order: np.ndarray, knn: np.ndarray, max_rounds: int = 10_000
) -> tuple[np.ndarray, int]:
    """2-opt restricted to moves whose new edges join near neighbours (``knn``: (T, K)).

    Fast (T x 2K candidates per round instead of T^2); finish with :func:`two_opt` to be sure
    that no improving move is left.
    """
    t = np.asarray(order, dtype=np.int64).copy()
    n = len(t)
    if n < 5:
        return t, 0
    moves = 0
    for _ in range(max_rounds):
        pos = np.empty(n, dtype=np.int64)
        pos[t] = np.arange(n)  # position of each point in the tour
        nxt = np.roll(t, -1)
        edge = dist[t, nxt]
        # New edge (t_i, t_j) with t_j a neighbour of t_i, and new edge (t_i+1, t_j+1) with
        # t_j+1 a neighbour of t_i+1: candidate (i, j) pairs.
        i1 = np.repeat(np.arange(n), knn.shape[1])
        j1 = pos[knn[t].reshape(-1)]
        i2 = (np.repeat(np.arange(n), knn.shape[1]) - 1) % n
        j2 = (pos[knn[nxt].reshape(-1)] - 1) % n
        a = np.concatenate([i1, i2])
        b = np.concatenate([j1, j2])
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        ok = (hi - lo >= 2) & ~((lo == 0) & (hi == n - 1))
        lo, hi = lo[ok], hi[ok]
        delta = dist[t[lo], t[hi]] + dist[nxt[lo], nxt[hi]] - edge[lo] - edge[hi]
        chosen = _pick_disjoint(lo, hi, delta)
        if not chosen:
            break
        moves += _apply_disjoint_reversals(t, chosen)
    return t, moves


def or_opt(
    dist: np.ndarray,
    order: np.ndarray,
    knn: np.ndarray,
    max_segment: int = 3,
    max_moves: int = 10_000,
) -> tuple[np.ndarray, int]:
    """Or-opt: move a run of 1..``max_segment`` consecutive tour vertices (possibly reversed)
    between two other neighbours while that shortens the tour; the new position must be next
    to a near neighbour (``knn``: (T, K)) of one of the run's ends. Best move first.

    Returns the new order and the number of moves.
    """
    t = np.asarray(order, dtype=np.int64).copy()  # (T,)
    n = len(t)
    moves = 0
    if n < 6:
        return t, 0
    kk = knn.shape[1]
    while moves < max_moves:
        pos = np.empty(n, dtype=np.int64)
        pos[t] = np.arange(n)
        nxt = np.roll(t, -1)  # (T,)
        edge = dist[t, nxt]  # (T,) edge j: t_j -> t_j+1
        best = (-1e-9, None)
        for seg in range(1, min(max_segment, n - 4) + 1):
            i = np.arange(n)  # segment t_i .. t_i+seg-1
            first, last = t[i], t[(i + seg - 1) % n]
            before, after = t[(i - 1) % n], t[(i + seg) % n]
            gain = dist[before, first] + dist[last, after] - dist[before, after]  # (T,)
            # Candidate insertion edges j (t_j -> t_j+1): next to a neighbour of either end.
            cand = (
                np.concatenate(
                    [pos[knn[first]], pos[knn[first]] - 1, pos[knn[last]], pos[knn[last]] - 1],
                    axis=1,
                )
                % n
            )  # (T, 4K)
            ii = np.repeat(i, 4 * kk)
            jj = cand.reshape(-1)
            f, la = first[ii], last[ii]
            fwd = dist[t[jj], f] + dist[la, nxt[jj]]
            rev = dist[t[jj], la] + dist[f, nxt[jj]]
            delta = np.minimum(fwd, rev) - edge[jj] - gain[ii]
            rel = (jj - ii) % n  # edge j must lie outside the run and its two edges
            delta[(rel >= n - 1) | (rel <= seg - 1)] = np.inf
            k = int(np.argmin(delta))
            if delta[k] < best[0]:
                best = (float(delta[k]), (int(ii[k]), int(jj[k]), seg, bool(rev[k] < fwd[k])))
        if best[1] is None:
            break
        a, j, seg, reverse = best[1]
        idx = (a + np.arange(seg)) % n
        segment = t[idx]
        if reverse:
            segment = segment[::-1]
        target = t[j]
        rest = np.delete(t, idx)
        at = int(np.flatnonzero(rest == target)[0])
        t = np.concatenate([rest[: at + 1], segment, rest[at + 1 :]])
        moves += 1
    return t, moves


def local_search(
    dist: np.ndarray, order: np.ndarray, neighbours: int = 10, or_opt_moves: bool = True
) -> tuple[np.ndarray, int]:
    """Neighbour-list 2-opt and Or-opt until neither improves, then exhaustive 2-opt (so the
    result has no improving 2-opt move, hence no crossing edges); repeated while it helps."""
    knn = _knn(dist, neighbours)
    t = np.asarray(order, dtype=np.int64)
    total = 0
    while True:
        t, m = two_opt_neighbours(dist, t, knn)
        total += m
        if or_opt_moves:
            t, m1 = or_opt(dist, t, knn)
            total += m1
            if m1:
                continue
        t, m2 = two_opt(dist, t)
        total += m2
        if m2 == 0:
            break
    return t, total


def prune_spikes(
    ring: np.ndarray, max_chunk: int = 2, ratio: float = 2.5, min_gain: float = 0.3
) -> np.ndarray:
    """Drop short out-and-back detours of an ordered ring (T, 2): the outliers that survived the
    nearest-neighbour filter because they came in pairs or sat near a wall.

    A chunk of 1..``max_chunk`` consecutive vertices between p and n is a spike when the path
    p -> chunk -> n is more than ``ratio`` times longer than p -> n (a corner is at most
    sqrt(2) times longer) and more than ``min_gain`` metres longer. The largest spike is
    removed first, until none is left. Returns the kept vertices, in order.
    """
    pts = np.asarray(ring, dtype=np.float64)
    while len(pts) > 4 + max_chunk:
        n = len(pts)
        step = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)  # (T,) edge i -> i+1
        best_gain, best = min_gain, None
        for c in range(1, max_chunk + 1):
            # Chunk i+1 .. i+c between p = i and n = i+c+1.
            path = sum(np.roll(step, -k) for k in range(c + 1))  # (T,)
            direct = np.linalg.norm(np.roll(pts, -(c + 1), axis=0) - pts, axis=1)  # (T,)
            gain = path - direct
            spike = (path > ratio * np.maximum(direct, 1e-9)) & (gain > best_gain)
            if spike.any():
                i = int(np.argmax(np.where(spike, gain, -np.inf)))
                best_gain, best = float(gain[i]), (i, c)
        if best is None:
            break
        i, c = best
        pts = np.delete(pts, (i + 1 + np.arange(c)) % n, axis=0)
    return pts


def tangent_cost(points: np.ndarray, dist: np.ndarray, weight: float, k: int = 2) -> np.ndarray:
    """Distances (T, T) stretched for edges that run across the local boundary direction.

    Each point's tangent is the principal direction of itself and its ``k`` nearest
    neighbours; an edge i-j costs d_ij * (1 + weight * (|sin a_i| + |sin a_j|) / 2), a_i the
    angle between the edge and the tangent at i. A jump between two parallel walls is then
    dearer than walking along a wall, which keeps sparse tours from zig-zagging across narrow
    gaps. ``weight = 0`` gives the plain Euclidean TSP of the paper.
    """
    if weight <= 0 or len(points) < k + 1:
        return dist
    nn = _knn(dist, k)  # (T, k)
    nb = np.concatenate([points[:, None, :], points[nn]], axis=1)  # (T, k+1, 2)
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("tki,tkj->tij", nb, nb)  # (T, 2, 2)
    _, vecs = np.linalg.eigh(cov)
    tangent = vecs[:, :, 1]  # (T, 2) principal direction
    dx = points[None, :, 0] - points[:, None, 0]  # (T, T) edge i -> j
    dy = points[None, :, 1] - points[:, None, 1]
    # |sin| of the angle between edge i -> j and the tangent at i: |cross(edge, t_i)| / |edge|.
    sin_i = np.abs(dx * tangent[:, None, 1] - dy * tangent[:, None, 0])  # (T, T), times d_ij
    # d_ij * (1 + w * (|sin a_i| + |sin a_j|) / 2) = d_ij + w * (cross_i + cross_j) / 2
    return dist + (0.5 * weight) * (sin_i + sin_i.T)


def order_boundary(
    points: np.ndarray,
    grid: float = 0.2,
    use_ortools: bool = True,
    time_limit_s: float = 2.0,
    or_opt_moves: bool = True,
    first_solution: str = "CHRISTOFIDES",
    tangent_weight: float = 0.0,
    max_points: int = 300,
) -> Tour:
    """Order boundary points (N, 2) into a closed tour (see the module doc).

    ``grid``: downsampling cell size in metres (0 = no downsampling). ``use_ortools``: find the
    first tour with OR-Tools (else greedy nearest neighbour). The grid is coarsened while more
    than ``max_points`` cells remain (the tour costs O(T^2) memory). Raises ValueError when
    fewer than 3 distinct cells remain.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    pts = grid_downsample(points, grid)  # (T, 2)
    cell = grid
    while len(pts) > max_points:  # a filled blob, not a boundary: keep the tour affordable
        cell = max(cell, 0.05) * 1.5
        pts = grid_downsample(points, cell)
    timings["downsample"] = (time.perf_counter() - t0) * 1e3
    if len(pts) < 3:
        raise ValueError(f"only {len(pts)} distinct point(s) after downsampling to {grid} m")
    t1 = time.perf_counter()
    euclid = _distance_matrix(pts)  # (T, T)
    dist = tangent_cost(pts, euclid, tangent_weight)  # (T, T), = euclid when weight is 0
    order = None
    solver = "nearest-neighbour"
    if use_ortools and len(pts) >= 4:
        order = _ortools_first_solution(dist, time_limit_s, first_solution)
        if order is not None:
            solver = f"ortools-{first_solution.lower()}"
    if order is None:
        order = _nearest_neighbour_tour(dist)
    timings["first"] = (time.perf_counter() - t1) * 1e3
    t2 = time.perf_counter()
    order, moves = local_search(dist, order, or_opt_moves=or_opt_moves)
    timings["two_opt"] = (time.perf_counter() - t2) * 1e3
    return Tour(
        points=pts,
        order=order,
        length=_tour_length(euclid, order),
        moves=moves,
        solver=solver + "+2opt",
        time_ms=timings,
    )
