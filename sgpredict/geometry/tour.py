"""Boundary ordering by a travelling-salesman tour (paper: "Optimization 1").

The decoded boundary points are unordered. We look for the cyclic order of minimum perimeter
(the paper's sigma minimising sum_i ||p_sigma(i+1) - p_sigma(i)||), in three steps:

1. Downsample: snap the points to a square grid of ``grid`` metres and average each occupied
   cell. Tours double back when neighbouring points are about as far apart as the noise, so
   the spacing must stay well above the noise (3 cm in the synthetic data: a 0.2 m grid).
2. First solution: OR-Tools' routing solver (one vehicle) with the PATH_CHEAPEST_ARC strategy
   on integer costs (metres scaled to 0.1 mm), the matrix registered with
   ``RegisterTransitMatrix`` and the search stopped at the first solution. OR-Tools' own local
   search was measured 15-30x slower than step 3 for the same result.
3. 2-opt: best-improvement 2-opt moves (vectorised over all edge pairs) until none shortens
   the tour. A 2-opt optimum has no two crossing edges, so the tour is a simple ring unless
   points coincide.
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


def _distance_matrix(points: np.ndarray) -> np.ndarray:
    diff = points[:, None, :] - points[None, :, :]  # (T, T, 2)
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))  # (T, T)


def _tour_length(dist: np.ndarray, order: np.ndarray) -> float:
    return float(dist[order, np.roll(order, -1)].sum())


def _ortools_first_solution(dist: np.ndarray, time_limit_s: float) -> np.ndarray | None:
    """A tour by OR-Tools routing (PATH_CHEAPEST_ARC, first solution only), or None."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(dist)
    cost = np.rint(dist * COST_SCALE).astype(np.int64)  # (T, T) integer costs, 0.1 mm
    manager = pywrapcp.RoutingIndexManager(n, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(cost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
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


def two_opt(dist: np.ndarray, order: np.ndarray, max_moves: int = 10_000) -> tuple[np.ndarray, int]:
    """Best-improvement 2-opt on a closed tour until no move shortens it.

    Move (i, j), i < j: replace edges (t_i, t_i+1) and (t_j, t_j+1) by (t_i, t_j) and
    (t_i+1, t_j+1), i.e. reverse t_i+1..t_j. Returns the new order and the number of moves.
    """
    t = np.asarray(order, dtype=np.int64).copy()  # (T,)
    n = len(t)
    if n < 4:
        return t, 0
    pairs = np.triu(np.ones((n, n), dtype=bool), k=2)  # (T, T): j >= i + 2
    pairs[0, n - 1] = False  # those two edges share a vertex
    moves = 0
    while moves < max_moves:
        nxt = np.roll(t, -1)  # (T,)
        edge = dist[t, nxt]  # (T,) length of edge i
        delta = dist[t[:, None], t[None, :]] + dist[nxt[:, None], nxt[None, :]]  # (T, T)
        delta -= edge[:, None] + edge[None, :]
        delta[~pairs] = 0.0
        k = int(np.argmin(delta))
        i, j = divmod(k, n)
        if delta[i, j] >= -1e-9:
            break
        t[i + 1 : j + 1] = t[i + 1 : j + 1][::-1].copy()
        moves += 1
    return t, moves


def or_opt(
    dist: np.ndarray, order: np.ndarray, max_segment: int = 3, max_moves: int = 10_000
) -> tuple[np.ndarray, int]:
    """Best-improvement Or-opt: move a run of 1..``max_segment`` consecutive tour vertices
    (possibly reversed) between two other neighbours while that shortens the tour.

    Returns the new order and the number of moves.
    """
    t = np.asarray(order, dtype=np.int64).copy()  # (T,)
    n = len(t)
    moves = 0
    if n < 5:
        return t, 0
    while moves < max_moves:
        best = (-1e-9, None)
        nxt = np.roll(t, -1)  # (T,)
        edge = dist[t, nxt]  # (T,) edge j: t_j -> t_j+1
        for seg in range(1, min(max_segment, n - 3) + 1):
            i = np.arange(n)  # segment t_i .. t_i+seg-1
            first, last = t[i], t[(i + seg - 1) % n]
            before, after = t[(i - 1) % n], t[(i + seg) % n]
            gain = dist[before, first] + dist[last, after] - dist[before, after]  # (T,)
            # Insert between t_j and t_j+1 (edge j), forward or reversed: (T, T) costs.
            fwd = dist[t[None, :], first[:, None]] + dist[last[:, None], nxt[None, :]]
            rev = dist[t[None, :], last[:, None]] + dist[first[:, None], nxt[None, :]]
            ins = np.minimum(fwd, rev) - edge[None, :]  # (T, T)
            delta = ins - gain[:, None]
            # Edge j must lie outside the segment and not be one of the two edges removed.
            rel = (np.arange(n)[None, :] - i[:, None]) % n  # position of j after i
            delta[(rel >= n - 1) | (rel <= seg - 1)] = np.inf
            k = int(np.argmin(delta))
            if delta.flat[k] < best[0]:
                a, j = divmod(k, n)
                best = (float(delta.flat[k]), (a, j, seg, bool(rev[a, j] < fwd[a, j])))
        if best[1] is None:
            break
        a, j, seg, reverse = best[1]
        idx = (a + np.arange(seg)) % n
        segment = t[idx]
        if reverse:
            segment = segment[::-1]
        target = t[j]
        rest = np.delete(t, idx)
        pos = int(np.flatnonzero(rest == target)[0])
        t = np.concatenate([rest[: pos + 1], segment, rest[pos + 1 :]])
        moves += 1
    return t, moves


def local_search(dist: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, int]:
    """2-opt and Or-opt alternately until neither improves the tour."""
    t, total = two_opt(dist, order)
    while True:
        t, m1 = or_opt(dist, t)
        if m1 == 0:
            break
        t, m2 = two_opt(dist, t)
        total += m1 + m2
        if m2 == 0:
            break
    return t, total


def order_boundary(
    points: np.ndarray,
    grid: float = 0.2,
    use_ortools: bool = True,
    time_limit_s: float = 2.0,
    or_opt_moves: bool = True,
) -> Tour:
    """Order boundary points (N, 2) into a closed tour (see the module doc).

    ``grid``: downsampling cell size in metres (0 = no downsampling). ``use_ortools``: find the
    first tour with OR-Tools (else greedy nearest neighbour). Raises ValueError when fewer than
    3 distinct cells remain.
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    pts = grid_downsample(points, grid)  # (T, 2)
    timings["downsample"] = (time.perf_counter() - t0) * 1e3
    if len(pts) < 3:
        raise ValueError(f"only {len(pts)} distinct point(s) after downsampling to {grid} m")
    t1 = time.perf_counter()
    dist = _distance_matrix(pts)  # (T, T)
    order = None
    solver = "nearest-neighbour"
    if use_ortools and len(pts) >= 4:
        order = _ortools_first_solution(dist, time_limit_s)
        if order is not None:
            solver = "ortools-path-cheapest-arc"
    if order is None:
        order = _nearest_neighbour_tour(dist)
    timings["first"] = (time.perf_counter() - t1) * 1e3
    t2 = time.perf_counter()
    order, moves = local_search(dist, order) if or_opt_moves else two_opt(dist, order)
    timings["two_opt"] = (time.perf_counter() - t2) * 1e3
    return Tour(
        points=pts,
        order=order,
        length=_tour_length(dist, order),
        moves=moves,
        solver=solver + "+2opt",
        time_ms=timings,
    )
