"""A dense, strictly convex quadratic program with inequality constraints, solved exactly.

:func:`solve_qp` finds

    min_z  0.5 z^T H z + f^T z     subject to   A z >= b

for a symmetric positive definite ``H`` (m, m), ``f`` (m,), ``A`` (k, m), ``b`` (k,) (bounds
such as ``z_s >= 0`` are rows of ``A``), by the dual active-set method of Goldfarb and Idnani
(Math. Programming 27, 1983). It starts at the unconstrained minimum ``-H^-1 f`` with no active
constraint; each outer step takes the most violated constraint ``p`` and moves, along the
direction that keeps the active constraints satisfied with equality, until either ``p`` holds
(it joins the active set) or an active constraint's multiplier reaches zero first (it leaves).
Every iterate is the optimum of the problem restricted to its active set, so the objective
only grows and the method ends after finitely many steps at the optimum, where the
Karush-Kuhn-Tucker conditions hold to rounding error:

    H z + f = A^T lam,   lam >= 0,   A z >= b,   lam_i (A z - b)_i = 0.

It is meant for small problems (a few hundred variables and constraints): the active normals'
Gram matrix in the ``H^-1`` metric is formed and solved afresh each step (O(k_active^3)), with
no factor updates; ``H^-1 a_i`` is computed only for the constraints the method meets, and
variables that ``H`` couples to no other (slacks) are inverted on their own. Plain numpy, so
that loading it costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["QPInfeasibleError", "QPResult", "solve_qp"]


class QPInfeasibleError(ValueError):
    """No point satisfies the constraints (or the method exceeded its step limit)."""


@dataclass(frozen=True)
class QPResult:
    """The optimum of :func:`solve_qp`.

    ``x`` (m,): the minimiser. ``multipliers`` (k,): the Lagrange multiplier of each
    constraint (>= 0; zero for the inactive ones). ``active``: indices of the constraints held
    with equality by the method, in the order they joined. ``steps``: primal and dual steps
    taken. ``objective``: ``0.5 x^T H x + f^T x``.
    """

    x: np.ndarray
    multipliers: np.ndarray
    active: tuple[int, ...]
    steps: int
    objective: float


def _inverse(H: np.ndarray):
    """``v -> H^-1 v`` for a symmetric positive definite ``H`` (m, m): the variables that ``H``
    couples to no other (a zero row off the diagonal, such as the compaction's slacks) are
    divided by their diagonal entry, the rest go through the Cholesky factor of their block.
    Raises ``numpy.linalg.LinAlgError`` when ``H`` is not positive definite."""
    diag = np.diag(H).copy()  # (m,)
    off = H - np.diag(diag)  # (m, m)
    coupled = np.flatnonzero(np.any(off != 0.0, axis=0))  # (c,)
    alone = np.flatnonzero(~np.any(off != 0.0, axis=0))  # (m - c,)
    if np.any(diag[alone] <= 0.0):
        raise np.linalg.LinAlgError("H is not positive definite")
    L_inv = np.linalg.inv(np.linalg.cholesky(H[np.ix_(coupled, coupled)]))  # (c, c)
    block_inv = L_inv.T @ L_inv  # (c, c) the inverse of the coupled block

    def apply(v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v, dtype=np.float64)  # (m,)
        out[alone] = v[alone] / diag[alone]
        out[coupled] = block_inv @ v[coupled]
        return out

    return apply


def solve_qp(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    tol: float = 1e-10,
    max_steps: int | None = None,
) -> QPResult:
    """Minimise ``0.5 z^T H z + f^T z`` subject to ``A z >= b`` (see the module docstring).

    ``H`` (m, m) symmetric positive definite, ``f`` (m,), ``A`` (k, m), ``b`` (k,). A
    constraint counts as satisfied when it is violated by at most ``tol * (1 + |b_i|)``
    (metres, for the compaction programs); the optimum's constraints hold to that tolerance and
    its stationarity to rounding error. Raises :class:`QPInfeasibleError` when the constraints
    admit no point (or after ``max_steps`` steps, by default ``10 (k + m) + 100``), and
    ``numpy.linalg.LinAlgError`` when ``H`` is not positive definite.
    """
    H = np.asarray(H, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    m = f.shape[0]
    A = np.asarray(A, dtype=np.float64).reshape(-1, m)  # (k, m)
    b = np.asarray(b, dtype=np.float64).reshape(-1)  # (k,)
    k = A.shape[0]
    if H.shape != (m, m) or b.shape[0] != k:
        raise ValueError(f"shapes do not agree: H {H.shape}, f {f.shape}, A {A.shape}, b {b.shape}")
    h_inv = _inverse(0.5 * (H + H.T))  # v -> H^-1 v
    columns: dict[int, np.ndarray] = {}  # i -> (m,) H^-1 a_i, for the constraints met so far

    def h_inv_a(i: int) -> np.ndarray:
        if i not in columns:
            columns[i] = h_inv(A[i])
        return columns[i]

    slack_tol = tol * (1.0 + np.abs(b))  # (k,)
    limit = 10 * (k + m) + 100 if max_steps is None else max_steps

    z = -h_inv(f)  # (m,) the unconstrained minimum
    active: list[int] = []  # indices into the rows of A
    lam = np.zeros(0)  # (len(active),) their multipliers, >= 0
    steps = 0
    while True:
        slack = A @ z - b  # (k,)
        slack[active] = np.inf  # active constraints hold by construction
        p = int(np.argmin(slack)) if k else -1
        if p < 0 or slack[p] >= -slack_tol[p]:
            break  # every constraint holds: z is optimal
        lam_p = 0.0  # the multiplier of p, grown as p is pushed towards feasibility
        while True:  # move towards satisfying p; dropping active constraints on the way
            steps += 1
            if steps > limit:
                raise QPInfeasibleError(f"no optimum after {limit} steps")
            n_p = A[p]  # (m,)
            Hn = h_inv_a(p)  # (m,) H^-1 n_p
            if active:
                N = A[active].T  # (m, q) active normals
                HiN = np.stack([h_inv_a(i) for i in active], axis=1)  # (m, q)
                r = np.linalg.solve(N.T @ HiN, HiN.T @ n_p)  # (q,) dual step direction
                d = Hn - HiN @ r  # (m,) primal direction; N^T d = 0 keeps the active ones tight
            else:
                r = np.zeros(0)
                d = Hn
            curvature = float(n_p @ d)  # = d^T H d >= 0: how fast p's violation shrinks
            # dual step limit: the first active multiplier to reach zero
            shrink = r > 0
            t_dual, drop = np.inf, -1
            if shrink.any():
                ratios = np.where(shrink, lam / np.where(shrink, r, 1.0), np.inf)  # (q,)
                drop = int(np.argmin(ratios))
                t_dual = float(ratios[drop])
            # primal step length that makes p hold with equality (none when n_p lies in the
            # span of the active normals: d = 0 up to rounding)
            t_full = np.inf
            if curvature > 1e-12 * float(n_p @ Hn):
                t_full = -float(n_p @ z - b[p]) / curvature
            if not np.isfinite(t_full) and not np.isfinite(t_dual):
                raise QPInfeasibleError(f"constraint {p} cannot be satisfied with the others")
            t = min(t_full, t_dual)
            if np.isfinite(t_full):
                z = z + t * d
            lam = lam - t * r
            lam_p += t
            if t_full <= t_dual:  # p now holds: it joins the active set
                active.append(p)
                lam = np.append(lam, lam_p)
                break
            del active[drop]  # a multiplier hit zero: that constraint leaves
            lam = np.delete(lam, drop)
    multipliers = np.zeros(k)
    if active:
        multipliers[active] = np.maximum(lam, 0.0)
    objective = float(0.5 * z @ H @ z + f @ z)
    return QPResult(z, multipliers, tuple(active), steps, objective)
