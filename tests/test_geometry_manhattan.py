"""Tests of the Manhattan projection: the exact DP against brute force and against the MIQP."""

from __future__ import annotations

import itertools
import os

import numpy as np
import pytest
from shapely.geometry import Polygon

from sgpredict.geometry.manhattan import (
    _solution_from_labels,
    manhattan_project,
    solve_dp,
    solve_miqp,
)


def _brute_force(points: np.ndarray, penalty: float, weights: np.ndarray) -> list[float]:
    """Objectives of every H/V labelling with at least 4 corners, ascending."""
    out = []
    for bits in itertools.product([0, 1], repeat=len(points)):
        labels = np.array(bits)
        if np.sum(labels != np.roll(labels, 1)) >= 4:
            out.append(_solution_from_labels(points, weights, labels, penalty).objective)
    return sorted(out)


def _instance(rng: np.random.Generator, m: int) -> np.ndarray:
    """Half random point sets, half noisy vertices of a rectangle-like ring."""
    if rng.random() < 0.5:
        return rng.uniform(-3, 3, size=(m, 2))
    t = np.sort(rng.uniform(0, 2 * np.pi, size=m))
    ring = np.stack([3 * np.sign(np.cos(t)) * np.abs(np.cos(t)) ** 0.3, 2 * np.sin(t)], axis=1)
    return ring + rng.normal(0, 0.2, size=ring.shape)


def test_dp_k_best_matches_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(40):
        m = int(rng.integers(4, 9))
        p = _instance(rng, m)
        lam = float(rng.choice([0.0, 0.05, 0.5]))
        w = rng.uniform(0.01, 2.0, size=m) if rng.random() < 0.3 else np.ones(m)
        expected = _brute_force(p, lam, w)
        got = [s.objective for s in solve_dp(p, lam, k_best=4, weights=w)]
        assert len(got) == min(4, len(expected))
        np.testing.assert_allclose(got, expected[: len(got)], rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_dp_and_miqp_reach_the_same_optimum():
    """The issue's equivalence test on small random instances (5-8 vertices, about 35 ms CPU
    each in GSCIP). 150 here to keep the suite fast; ``benchmarks/postprocess.py
    --equivalence 300`` runs more, and SGPREDICT_MIQP_INSTANCES overrides the count."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(int(os.environ.get("SGPREDICT_MIQP_INSTANCES", "150"))):
        m = int(rng.integers(5, 9))
        p = _instance(rng, m)
        dp = solve_dp(p, 0.05)[0].objective
        miqp = solve_miqp(p, 0.05)[0].objective
        worst = max(worst, abs(dp - miqp) / max(1.0, abs(dp)))
        assert dp <= miqp + 1e-9 * max(1.0, abs(dp))  # the DP is exact
    assert worst <= 1e-6


def test_solution_is_axis_aligned_and_objective_consistent():
    rng = np.random.default_rng(2)
    p = np.array([[0, 0], [4, 0.1], [4.1, 3], [0.1, 2.9]]) + rng.normal(0, 0.05, (4, 2))
    sol = solve_dp(p, 0.05)[0]
    assert len(sol.polygon) == 4
    edges = np.roll(sol.polygon, -1, axis=0) - sol.polygon
    assert np.all(np.min(np.abs(edges), axis=1) < 1e-12)
    recomputed = float(np.sum((sol.q - p) ** 2)) + 0.05 * len(sol.corners)
    assert sol.objective == pytest.approx(recomputed)


def test_project_rectangle_with_mid_wall_vertex():
    p = np.array([[0, 0], [2, 0.02], [4, 0], [4, 3], [0, 3.03]], dtype=float)
    res = manhattan_project(p)
    assert res.polygon is not None and res.corners == 4
    assert Polygon(res.polygon).area == pytest.approx(12.0, rel=0.02)
    assert Polygon(res.polygon).exterior.is_ccw


def test_fallback_to_next_best_when_optimum_is_not_simple():
    rng = np.random.default_rng(55)  # found by search: the optimum self-intersects here
    m = int(rng.integers(5, 9))
    p = rng.uniform(0, 4, (m, 2))
    res = manhattan_project(p, corner_penalty=0.05)
    assert res.polygon is not None
    assert res.tried >= 2
    assert res.objective > res.optimum
    assert Polygon(res.polygon).is_valid
    assert not Polygon(res.solutions[0].polygon).is_valid
    miqp = manhattan_project(p, solver="miqp", corner_penalty=0.05)
    assert miqp.tried == res.tried
    assert miqp.objective == pytest.approx(res.objective, rel=1e-6)


@pytest.mark.parametrize(
    "vertices",
    [np.zeros((3, 2)), np.array([[0, 0], [1, np.nan], [1, 1], [0, 1]]), np.zeros((4, 3))],
)
def test_degenerate_input_is_a_failure_not_an_exception(vertices):
    res = manhattan_project(vertices)
    assert res.polygon is None and res.reason


def test_all_collinear_vertices_fail_cleanly():
    p = np.stack([np.linspace(0, 5, 6), np.zeros(6)], axis=1)
    res = manhattan_project(p)
    assert res.polygon is None
    assert "simple polygon" in res.reason


def test_unknown_solver():
    with pytest.raises(ValueError):
        manhattan_project(np.zeros((4, 2)), solver="cplex")
