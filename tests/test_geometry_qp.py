"""The dense convex QP solver: its optimum against SciPy's SLSQP, its KKT conditions, the
degenerate and infeasible cases, and the programs compaction builds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

import sgpredict.geometry.compact as compact
from sgpredict.geometry.qp import QPInfeasibleError, solve_qp


def slsqp(H, f, A, b, x0):
    """SciPy's optimum of the same program, run to a tight tolerance (near it SLSQP may stop
    with "positive directional derivative": at its precision limit, still feasible)."""
    cons = [{"type": "ineq", "fun": lambda z: A @ z - b, "jac": lambda z: A}] if len(b) else []
    res = minimize(
        lambda z: 0.5 * z @ H @ z + f @ z,
        x0,
        jac=lambda z: H @ z + f,
        constraints=cons,
        method="SLSQP",
        options={"maxiter": 1000, "ftol": 1e-13},
    )
    assert res.success or res.status == 8, res.message
    assert (A @ res.x - b).min(initial=0.0) > -1e-7
    return res.x, float(0.5 * res.x @ H @ res.x + f @ res.x)


def assert_kkt(H, f, A, b, result, tol=1e-8):
    x, lam = result.x, result.multipliers
    assert np.all(lam >= 0)
    assert (A @ x - b).min(initial=0.0) >= -1e-9  # feasible
    assert np.abs(H @ x + f - A.T @ lam).max() < tol  # stationary
    assert np.abs(lam * (A @ x - b)).max(initial=0.0) < tol  # complementary
    assert result.objective == pytest.approx(0.5 * x @ H @ x + f @ x, abs=1e-12)


def random_program(rng, m, k, degenerate=False):
    M = rng.normal(size=(m, m))
    H = M @ M.T + 0.1 * np.eye(m)  # positive definite
    f = rng.normal(size=m)
    A = rng.normal(size=(k, m))
    if degenerate and k >= 4:
        A[1] = A[0]  # a duplicate
        A[2] = 2.0 * A[0]  # a multiple
        A[3] = -A[0]  # with A[0]: an equality
    x_feasible = rng.normal(size=m)
    slack = rng.uniform(0, 1, size=k) * (rng.random(k) < 0.5)  # half of them tight there
    if degenerate and k >= 4:
        slack[0] = 0.0  # so that x_feasible satisfies the equality A[0] x = b[0]
    b = A @ x_feasible - slack
    if degenerate and k >= 4:
        b[1], b[2], b[3] = b[0], 2.0 * b[0], -b[0]
    return H, f, A, b, x_feasible


@pytest.mark.parametrize("degenerate", [False, True])
def test_the_optimum_matches_slsqp_and_satisfies_kkt(degenerate):
    rng = np.random.default_rng(7 if degenerate else 3)
    for _ in range(60):
        m, k = int(rng.integers(1, 20)), int(rng.integers(0, 50))
        H, f, A, b, x0 = random_program(rng, m, k, degenerate)
        result = solve_qp(H, f, A, b)
        assert_kkt(H, f, A, b, result)
        x_ref, obj_ref = slsqp(H, f, A, b, x0)
        assert (
            result.objective <= obj_ref + 1e-7
        )  # not worse than SciPy's (up to its infeasibility)
        assert result.objective == pytest.approx(obj_ref, abs=1e-6)
        assert np.abs(x_ref - result.x).max() < 1e-4  # strictly convex: one minimiser


def test_simple_cases_by_hand():
    H, f = np.eye(2), np.array([-2.0, -2.0])  # unconstrained minimum (2, 2)
    free = solve_qp(H, f, np.zeros((0, 2)), np.zeros(0))
    assert np.allclose(free.x, [2.0, 2.0]) and free.active == ()
    inactive = solve_qp(H, f, np.array([[1.0, 0.0]]), np.array([-5.0]))  # x0 >= -5: holds
    assert np.allclose(inactive.x, [2.0, 2.0]) and inactive.multipliers[0] == 0.0
    # x0 + x1 <= 1 (-x0 - x1 >= -1): the minimum moves onto the line, multiplier 1.5
    cut = solve_qp(H, f, np.array([[-1.0, -1.0]]), np.array([-1.0]))
    assert np.allclose(cut.x, [0.5, 0.5]) and cut.multipliers[0] == pytest.approx(1.5)
    # x0 >= 3 and x0 <= 3: an equality written as two inequalities
    eq = solve_qp(H, f, np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([3.0, -3.0]))
    assert np.allclose(eq.x, [3.0, 2.0])


def test_infeasible_constraints_and_indefinite_objective_raise():
    H, f = np.eye(2), np.zeros(2)
    with pytest.raises(QPInfeasibleError):  # x0 >= 1 and x0 <= 0
        solve_qp(H, f, np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([1.0, 0.0]))
    with pytest.raises(np.linalg.LinAlgError):
        solve_qp(np.diag([1.0, -1.0]), f, np.zeros((0, 2)), np.zeros(0))
    with pytest.raises(ValueError, match="shapes"):
        solve_qp(np.eye(3), f, np.zeros((1, 2)), np.zeros(1))


def test_compaction_programs_match_slsqp(monkeypatch):
    """The programs compaction builds (random layouts, some rooms fixed): same optimum."""
    seen = []

    def spy(H, f, A, b, **kw):
        result = solve_qp(H, f, A, b, **kw)
        seen.append((H, f, A, b, result))
        return result

    monkeypatch.setattr(compact, "solve_qp", spy)
    rng = np.random.default_rng(11)
    for _ in range(8):
        n = int(rng.integers(3, 9))
        lo = rng.uniform(0, 12, size=(n, 2))
        hi = lo + rng.uniform(1.5, 4.0, size=(n, 2))
        rooms = [
            np.array([(a, b), (c, b), (c, d), (a, d)])
            for (a, b), (c, d) in zip(lo, hi, strict=True)
        ]
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.4]
        compact.compact_rooms(rooms, pairs, fixed=list(rng.random(n) < 0.3))
    assert len(seen) >= 8
    for H, f, A, b, result in seen:
        assert_kkt(H, f, A, b, result, tol=1e-7)
        _, obj_ref = slsqp(H, f, A, b, np.zeros(len(f)) + np.maximum(0.0, b.max(initial=0.0)))
        assert result.objective == pytest.approx(obj_ref, abs=1e-6)
