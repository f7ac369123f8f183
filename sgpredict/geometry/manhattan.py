"""Manhattan projection of a simplified room boundary (paper: "Optimization 2").

Given the M simplified, ordered vertices p_1..p_M of a closed boundary (the paper's
:math:`\\tilde{\\mathcal{P}}`), find q_1..q_M (the paper's :math:`\\mathcal{Q}`) minimising

    sum_i ||q_i - p_i||^2  +  lambda * (number of corners)

subject to every edge q_i -> q_{i+1} (cyclic) being horizontal (y_{i+1} = y_i, the paper's
b_i = 1) or vertical (x_{i+1} = x_i, b_i = 0). The corner penalty lambda (m^2 per corner, our
addition to the paper) suppresses tiny jogs; at least 4 corners are required.

Corners. A vertex is a *corner* when its two edges have different orientations; a vertex
between two edges of the same orientation lies on a straight wall and is merged away (it is
collinear with its neighbours). The corners are exactly the vertices of the output polygon, so
"number of corners" = number of orientation changes around the cycle = number of output
vertices (always even). The objective counts every vertex, corner or not, in the squared
distance term.

Two exact solvers of the same problem:

* ``"dp"``: for a fixed H/V assignment the problem separates. Consecutive vertices joined by
  horizontal edges (a *horizontal run*) share y, those joined by vertical edges share x, and the
  optimum is each run's mean; a vertex inside a run keeps its other coordinate. The cost is
  therefore a sum over runs of within-run squared deviations (plus lambda per run, one corner
  ends each run), and the exact optimum over all cyclic run structures is found by dynamic
  programming over (smallest corner s, first orientation, last corner, orientation, run count
  capped at 4). Keeping the k best values per state gives the exact k best assignments (each
  assignment has exactly one representation because s is its smallest corner index), which
  the validity fallback walks through. O(k M^3) with M the number of vertices.
* ``"miqp"``: the paper's mixed-integer quadratic program with one binary per edge and big-M
  constraints, solved by OR-Tools math_opt with GSCIP; next-best assignments by no-good cuts.

Both return the same optimum (tested); ``"dp"`` is orders of magnitude faster and the default.
"""

from __future__ import annotations

import datetime
import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from sgpredict.geometry.polygons import AREA_EPS, drop_collinear, signed_area

#: Orientation codes of an edge or run.
HORIZONTAL = 0
VERTICAL = 1

SOLVERS = ("dp", "miqp")


class ManhattanError(RuntimeError):
    """The projection could not produce a valid polygon (the message says why)."""


@dataclass
class ManhattanSolution:
    """One H/V assignment and its optimal vertex positions.

    ``corners``: indices (into the input vertices) of the corner vertices, in cyclic order.
    ``labels``: (M,) edge orientation, labels[i] for the edge from vertex i to vertex i+1
    (0 = horizontal, the paper's b_i = 1; 1 = vertical, b_i = 0).
    ``q``: (M, 2) optimal positions of all input vertices. ``polygon``: (2K, 2) corner positions.
    ``objective``: squared distance sum plus corner penalty.
    """

    corners: np.ndarray
    labels: np.ndarray
    q: np.ndarray
    polygon: np.ndarray
    objective: float


@dataclass
class ManhattanResult:
    """Outcome of :func:`manhattan_project`.

    ``polygon``: (V, 2) CCW axis-aligned polygon without collinear vertices, or None on failure.
    ``tried``: how many assignments were checked before a valid one (1 = the optimum was valid).
    """

    polygon: np.ndarray | None
    objective: float
    optimum: float
    corners: int
    solver: str
    tried: int
    time_ms: float
    reason: str | None = None
    solutions: list[ManhattanSolution] = field(default_factory=list, repr=False)


def _run_sse_tables(points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sse[o, a, b] = weighted sum of squared deviations from their weighted mean of the
    coordinate (y if o is horizontal, x if vertical) over vertices a..b (inclusive) of the
    doubled cycle.

    Shape (2, 2M, 2M); entries with b <= a are +inf (a run has at least one edge).
    """
    m = len(points)
    dbl = np.concatenate([points, points], axis=0)  # (2M, 2)
    w = np.concatenate([weights, weights])  # (2M,)
    coords = np.stack([dbl[:, 1], dbl[:, 0]], axis=0)  # (2, 2M): o=0 -> y, o=1 -> x
    # Centre for numerical stability of the prefix-sum formula.
    coords = coords - coords.mean(axis=1, keepdims=True)
    zero = np.zeros((2, 1))
    s0 = np.concatenate([[0.0], np.cumsum(w)])  # (2M+1,)
    s1 = np.concatenate([zero, np.cumsum(w * coords, axis=1)], axis=1)  # (2, 2M+1)
    s2 = np.concatenate([zero, np.cumsum(w * coords**2, axis=1)], axis=1)  # (2, 2M+1)
    a = np.arange(2 * m)[:, None]  # (2M, 1)
    b = np.arange(2 * m)[None, :]  # (1, 2M)
    with np.errstate(divide="ignore", invalid="ignore"):
        sum0 = s0[b + 1] - s0[a]  # (2M, 2M)
        sum1 = s1[:, b + 1] - s1[:, a]  # (2, 2M, 2M)
        sum2 = s2[:, b + 1] - s2[:, a]
        sse = sum2 - sum1**2 / sum0[None]
    sse = np.where(np.isfinite(sse), np.maximum(sse, 0.0), 0.0)
    sse[:, ~(b > a)] = np.inf
    return sse


def _assignment_from_corners(
    points: np.ndarray, weights: np.ndarray, corners: list[int], first: int, penalty: float
) -> ManhattanSolution:
    """Optimal positions for the run structure given by ``corners`` (sorted vertex indices)
    and the orientation ``first`` of the run that starts at corners[0]."""
    m = len(points)
    n_runs = len(corners)
    labels = np.empty(m, dtype=np.int64)  # (M,)
    q = points.copy()  # (M, 2)
    corner_xy = np.empty((n_runs, 2))  # (2K, 2)
    for j in range(n_runs):
        a = corners[j]
        b = corners[(j + 1) % n_runs]
        if b <= a:
            b += m
        o = first if j % 2 == 0 else 1 - first
        idx = np.arange(a, b + 1) % m  # vertices of the run
        labels[np.arange(a, b) % m] = o
        coord = 1 if o == HORIZONTAL else 0  # horizontal runs share y
        w = weights[idx]
        mean = float(np.sum(w * points[idx, coord]) / max(float(np.sum(w)), 1e-300))
        q[idx, coord] = mean
        corner_xy[j, coord] = mean
        corner_xy[(j + 1) % n_runs, coord] = mean
    objective = float(np.sum(weights[:, None] * (q - points) ** 2)) + penalty * n_runs
    return ManhattanSolution(
        corners=np.asarray(corners, dtype=np.int64),
        labels=labels,
        q=q,
        polygon=corner_xy,
        objective=objective,
    )


def _weights(weights: np.ndarray | None, m: int) -> np.ndarray:
    """Per-vertex weights w_i > 0 of the squared distance term (default all 1)."""
    if weights is None:
        return np.ones(m)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if len(w) != m or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ManhattanError("weights must be one positive finite number per vertex")
    return w


def solve_dp(
    points: np.ndarray,
    corner_penalty: float = 0.05,
    k_best: int = 1,
    weights: np.ndarray | None = None,
) -> list[ManhattanSolution]:
    """The ``k_best`` best H/V assignments (ascending objective) by exact dynamic programming.

    ``points``: (M, 2) ordered vertices, M >= 4; ``weights``: (M,) positive weights of the
    squared distances (default 1). Returns fewer than ``k_best`` solutions only when fewer
    assignments with >= 4 corners exist.
    """
    p = np.asarray(points, dtype=np.float64)  # (M, 2)
    m = len(p)
    if m < 4:
        raise ManhattanError(f"need at least 4 vertices for 4 corners, got {m}")
    k = max(1, int(k_best))
    lam = float(corner_penalty)
    w = _weights(weights, m)  # (M,)
    sse = _run_sse_tables(p, w)  # (2, 2M, 2M)
    inf = np.inf
    n_c = 4  # run-count states: 1, 2, 3, >= 4 runs
    s_idx = np.arange(m)  # (S,) smallest corner
    # f[s, o0, r, o, c, k]: best costs with the last corner at s + r, the run ending there of
    # orientation o, c+1 runs so far (capped), first run of orientation o0.
    f = np.full((m, 2, m, 2, n_c, k), inf)
    bp_u = np.full(f.shape, -1, dtype=np.int32)  # previous corner (relative), -1 = start
    bp_c = np.full(f.shape, -1, dtype=np.int8)
    bp_k = np.full(f.shape, -1, dtype=np.int16)
    # allowed[s, r]: an intermediate corner at s + r must not wrap past M-1 (s is the smallest).
    r_idx = np.arange(m)
    allowed = (s_idx[:, None] + r_idx[None, :]) <= m - 1  # (S, R)
    for r in range(1, m):
        # The first run: corner s to corner s + r with orientation o0 (only c = 0, k = 0).
        first = sse[:, s_idx, s_idx + r].T + lam  # (S, 2): first[s, o0]
        cand_vals = []
        cand_src = []
        if r >= 2:
            u = np.arange(1, r)  # (U,) previous corner positions
            prev = f[:, :, 1:r][:, :, :, ::-1]  # (S, O0, U, O, C, K): run before has 1 - o
            step = sse[:, s_idx[:, None] + u[None, :], s_idx[:, None] + r]  # (O, S, U)
            step = np.transpose(step, (1, 2, 0))  # (S, U, O)
            tot = prev + step[:, None, :, :, None, None] + lam  # (S, O0, U, O, C, K)
            cand_vals.append(tot)
            cand_src.append(u)
        for c_new in range(n_c):
            if c_new == 0:
                vals = np.full((m, 2, 2, k), inf)  # (S, O0, O, K)
                vals[:, 0, HORIZONTAL, 0] = first[:, HORIZONTAL]
                vals[:, 1, VERTICAL, 0] = first[:, VERTICAL]
                vals[~allowed[:, r]] = inf
                f[:, :, r, :, 0, :] = vals
                continue
            if r < 2:
                continue
            tot = cand_vals[0]  # (S, O0, U, O, C, K)
            src_c = [c_new - 1] if c_new < n_c - 1 else [n_c - 2, n_c - 1]
            parts = tot[:, :, :, :, src_c, :]  # (S, O0, U, O, Cs, K)
            parts = np.transpose(parts, (0, 1, 3, 2, 4, 5))  # (S, O0, O, U, Cs, K)
            flat = parts.reshape(m, 2, 2, -1)  # (S, O0, O, U*Cs*K)
            kk = min(k, flat.shape[-1])
            order = np.argsort(flat, axis=-1, kind="stable")[..., :kk]  # (S, O0, O, kk)
            best = np.take_along_axis(flat, order, axis=-1)
            ui, ci, ki = np.unravel_index(order, (r - 1, len(src_c), k))
            best[~allowed[:, r]] = inf
            f[:, :, r, :, c_new, :kk] = best
            bp_u[:, :, r, :, c_new, :kk] = ui + 1
            bp_c[:, :, r, :, c_new, :kk] = np.asarray(src_c)[ci]
            bp_k[:, :, r, :, c_new, :kk] = ki
    # Closing run: from the last corner s + u back to s (= s + M) with orientation 1 - o0; the
    # run before it has orientation o0 and there were at least 3 runs before (c index 2 or 3).
    u = np.arange(1, m)  # (U,)
    close = sse[:, s_idx[:, None] + u[None, :], s_idx[:, None] + m]  # (O, S, U)
    close = np.transpose(close, (1, 0, 2))  # (S, O, U): close[s, o, u]
    finals = []
    for o0 in (HORIZONTAL, VERTICAL):
        last = f[:, o0, 1:, o0][:, :, 2:, :]  # (S, U, 2, K)
        tot = last + close[:, 1 - o0, :, None, None] + lam  # (S, U, 2, K)
        finals.append(tot)
    allv = np.stack(finals, axis=1)  # (S, O0, U, 2, K)
    flat = allv.reshape(-1)
    order = np.argsort(flat, kind="stable")
    out: list[ManhattanSolution] = []
    for idx in order:
        if len(out) >= k or not np.isfinite(flat[idx]):
            break
        s, o0, ui, cj, kj = np.unravel_index(idx, allv.shape)
        r, c, kk_ = int(ui) + 1, int(cj) + 2, int(kj)
        rel = [r]
        o = int(o0)
        while True:
            pu = int(bp_u[s, o0, r, o, c, kk_])
            if pu < 0:
                break
            pc, pk = int(bp_c[s, o0, r, o, c, kk_]), int(bp_k[s, o0, r, o, c, kk_])
            r, c, kk_, o = pu, pc, pk, 1 - o
            rel.append(r)
        corners = [int(s)] + [int(s) + x for x in reversed(rel)]
        sol = _assignment_from_corners(p, w, corners, int(o0), lam)
        out.append(sol)
    return out


def _solution_from_labels(
    points: np.ndarray, weights: np.ndarray, labels: np.ndarray, penalty: float
) -> ManhattanSolution:
    """The optimal positions for a given edge labelling (0 = H, 1 = V) with >= 4 changes."""
    change = np.flatnonzero(labels != np.roll(labels, 1))  # vertex i is a corner
    if len(change) < 4:
        raise ManhattanError("assignment has fewer than 4 corners")
    corners = [int(i) for i in change]
    return _assignment_from_corners(points, weights, corners, int(labels[corners[0]]), penalty)


def solve_miqp(
    points: np.ndarray,
    corner_penalty: float = 0.05,
    k_best: int = 1,
    time_limit_s: float = 30.0,
    weights: np.ndarray | None = None,
) -> list[ManhattanSolution]:
    """The ``k_best`` best assignments by the paper's MIQP (see :func:`iter_miqp`)."""
    it = iter_miqp(points, corner_penalty, time_limit_s, weights=weights)
    return list(itertools.islice(it, max(1, int(k_best))))


def iter_miqp(
    points: np.ndarray,
    corner_penalty: float = 0.05,
    time_limit_s: float = 30.0,
    weights: np.ndarray | None = None,
) -> Iterator[ManhattanSolution]:
    """Assignments in ascending objective by the paper's MIQP (big-M, one binary per edge),
    solved with OR-Tools math_opt GSCIP; each next one excludes the previous assignments by a
    no-good cut and re-solves (so only the ones asked for are computed).

    Raises :class:`ManhattanError` with the solver's own message when GSCIP refuses the model
    or finds no optimal solution.
    """
    from ortools.math_opt.python import mathopt

    p = np.asarray(points, dtype=np.float64)  # (M, 2)
    m = len(p)
    if m < 4:
        raise ManhattanError(f"need at least 4 vertices for 4 corners, got {m}")
    lam = float(corner_penalty)
    w = _weights(weights, m)
    lo = p.min(axis=0)
    hi = p.max(axis=0)
    # Every optimal q_i lies in the bounding box of the p_i (coordinates are group means), so
    # the box bounds q and its sides are valid big-M constants, one per axis.
    big_mx, big_my = (float(v) for v in (hi - lo))
    model = mathopt.Model(name="manhattan")
    xs = [model.add_variable(lb=lo[0], ub=hi[0], name=f"x{i}") for i in range(m)]
    ys = [model.add_variable(lb=lo[1], ub=hi[1], name=f"y{i}") for i in range(m)]
    bs = [model.add_binary_variable(name=f"b{i}") for i in range(m)]  # 1 = horizontal edge i
    zs = [model.add_variable(lb=0.0, ub=1.0, name=f"z{i}") for i in range(m)]  # vertex i corner
    for i in range(m):
        j = (i + 1) % m
        # b_i = 1 (horizontal): y_j = y_i;  b_i = 0 (vertical): x_j = x_i.
        model.add_linear_constraint(ys[j] - ys[i] <= big_my * (1 - bs[i]))
        model.add_linear_constraint(ys[i] - ys[j] <= big_my * (1 - bs[i]))
        model.add_linear_constraint(xs[j] - xs[i] <= big_mx * bs[i])
        model.add_linear_constraint(xs[i] - xs[j] <= big_mx * bs[i])
        # z_i = b_{i-1} XOR b_i exactly (vertex i is a corner).
        h = (i - 1) % m
        model.add_linear_constraint(zs[i] >= bs[i] - bs[h])
        model.add_linear_constraint(zs[i] >= bs[h] - bs[i])
        model.add_linear_constraint(zs[i] <= bs[i] + bs[h])
        model.add_linear_constraint(zs[i] <= 2 - bs[i] - bs[h])
    model.add_linear_constraint(sum(zs) >= 4)
    obj = 0
    for i in range(m):
        wi = float(w[i])
        obj += wi * (xs[i] - float(p[i, 0])) * (xs[i] - float(p[i, 0]))
        obj += wi * (ys[i] - float(p[i, 1])) * (ys[i] - float(p[i, 1]))
        obj += lam * zs[i]
    model.minimize(obj)
    params = mathopt.SolveParameters(
        time_limit=datetime.timedelta(seconds=time_limit_s),
        relative_gap_tolerance=0.0,
        absolute_gap_tolerance=1e-10,
        threads=1,
        random_seed=0,
        # Measured: SCIP's cutting planes and primal heuristics only slow these tiny models
        # down (about 5x); the result stays the proven optimum.
        cuts=mathopt.Emphasis.OFF,
        heuristics=mathopt.Emphasis.OFF,
    )
    while True:
        try:
            result = mathopt.solve(model, mathopt.SolverType.GSCIP, params=params)
        except AttributeError as e:  # math_opt hides the real refusal message here
            real = e.__context__ if e.__context__ is not None else e
            raise ManhattanError(f"GSCIP refused the MIQP: {real}") from e
        except Exception as e:  # noqa: BLE001 - any solver failure becomes one clear error
            raise ManhattanError(f"GSCIP failed: {e}") from e
        term = result.termination.reason
        if term == mathopt.TerminationReason.INFEASIBLE:
            break
        if term != mathopt.TerminationReason.OPTIMAL:
            raise ManhattanError(f"GSCIP stopped without an optimum: {result.termination}")
        bval = np.array([result.variable_values(b) for b in bs]) > 0.5  # (M,) True = H
        labels = np.where(bval, HORIZONTAL, VERTICAL)
        yield _solution_from_labels(p, w, labels, lam)
        # No-good cut: at least one binary differs from this assignment.
        ones = [bs[i] for i in range(m) if bval[i]]
        zeros = [bs[i] for i in range(m) if not bval[i]]
        model.add_linear_constraint(sum(1 - b for b in ones) + sum(zeros) >= 1)


def _valid_polygon(corner_xy: np.ndarray) -> np.ndarray | None:
    """The corner polygon oriented CCW without duplicate/collinear vertices, or None when it is
    not simple, has zero area, or has fewer than 4 corners after merging."""
    if len(corner_xy) < 4 or not np.all(np.isfinite(corner_xy)):
        return None
    poly = Polygon(corner_xy)
    if not poly.is_valid or poly.area <= AREA_EPS:
        return None
    ring = drop_collinear(corner_xy, tol=1e-9)
    if len(ring) < 4:
        return None
    if signed_area(ring) < 0:
        ring = ring[::-1].copy()
    if not Polygon(ring).is_valid:
        return None
    return ring


def _iter_dp(
    p: np.ndarray, corner_penalty: float, max_alternatives: int, weights: np.ndarray | None
) -> Iterator[ManhattanSolution]:
    """The optimum first (cheap, k = 1); the k-best list only when the optimum is rejected."""
    best = solve_dp(p, corner_penalty, k_best=1, weights=weights)
    yield from best
    if max_alternatives > 1 and best:
        yield from solve_dp(p, corner_penalty, k_best=max_alternatives, weights=weights)[1:]


def manhattan_project(
    vertices: np.ndarray,
    solver: str = "dp",
    corner_penalty: float = 0.05,
    max_alternatives: int = 8,
    weights: np.ndarray | None = None,
) -> ManhattanResult:
    """Project ordered vertices (M, 2) onto the nearest axis-aligned polygon (see module doc).

    Walks through the best assignments in ascending objective until one gives a simple polygon
    with non-zero area; at most ``max_alternatives`` are tried. Never raises for bad input: a
    failed projection returns ``polygon=None`` with ``reason`` set.
    """
    t0 = time.perf_counter()
    if solver not in SOLVERS:
        raise ValueError(f"unknown Manhattan solver {solver!r}; choose one of {SOLVERS}")
    p = np.asarray(vertices, dtype=np.float64)

    def fail(reason: str, optimum: float = math.nan, sols=None) -> ManhattanResult:
        return ManhattanResult(
            polygon=None,
            objective=math.nan,
            optimum=optimum,
            corners=0,
            solver=solver,
            tried=len(sols or []),
            time_ms=(time.perf_counter() - t0) * 1e3,
            reason=reason,
            solutions=sols or [],
        )

    if p.ndim != 2 or p.shape[1] != 2:
        return fail(f"vertices must have shape (M, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        return fail("vertices contain NaN or infinity")
    if len(p) < 4:
        return fail(f"need at least 4 vertices for a Manhattan polygon, got {len(p)}")
    sols: list[ManhattanSolution] = []
    try:
        if solver == "dp":
            candidates: Iterator[ManhattanSolution] = _iter_dp(
                p, corner_penalty, max_alternatives, weights
            )
        else:
            candidates = itertools.islice(
                iter_miqp(p, corner_penalty, weights=weights), max_alternatives
            )
        for sol in candidates:
            sols.append(sol)
            ring = _valid_polygon(sol.polygon)
            if ring is None:
                continue
            i = len(sols) - 1
            return ManhattanResult(
                polygon=ring,
                objective=sol.objective,
                optimum=sols[0].objective,
                corners=len(ring),
                solver=solver,
                tried=i + 1,
                time_ms=(time.perf_counter() - t0) * 1e3,
                solutions=sols,
            )
    except ManhattanError as e:
        return fail(str(e), sols=sols)
    if not sols:
        return fail("no assignment with at least 4 corners")
    return fail(
        f"none of the {len(sols)} best Manhattan assignments is a simple polygon",
        optimum=sols[0].objective,
        sols=sols,
    )
