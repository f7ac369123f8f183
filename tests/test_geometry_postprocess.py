"""Tests of the point-cloud to polygon post-processing (sgpredict.geometry.postprocess)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

import sgpredict.geometry.postprocess as postprocess
from sgpredict.geometry.polygons import iou, is_valid_polygon, signed_area
from sgpredict.geometry.postprocess import (
    PostprocessSettings,
    insert_corner_slots,
    nearest_other,
    points_to_polygon,
    refit_walls,
    remove_outliers,
    simplify,
)
from sgpredict.geometry.sampling import sample_boundary
from sgpredict.geometry.shapes import (
    SHAPE_KINDS,
    noisy_boundary_points,
    random_manhattan_polygon,
)

RECT = np.array([[0, 0], [5, 0], [5, 3], [0, 3]], dtype=float)


def test_remove_outliers_drops_isolated_and_nonfinite():
    pts = np.array([[0, 0], [0.1, 0], [0.2, 0], [3, 3], [np.nan, 0]], dtype=float)
    kept, mask = remove_outliers(pts, 0.5)
    assert mask.tolist() == [True, True, True, False, False]
    assert len(kept) == 3


def kd_nearest(pts: np.ndarray) -> np.ndarray:
    dist, _ = cKDTree(pts).query(pts, k=2)
    return dist[:, 1]


@pytest.mark.parametrize("block", [postprocess.NEAREST_BLOCK, 7])  # 7: many blocks, a partial one
def test_nearest_other_is_the_kd_tree_distance_to_the_bit(monkeypatch, block):
    monkeypatch.setattr(postprocess, "NEAREST_BLOCK", block)
    rng = np.random.default_rng(2)
    for trial in range(40):
        n = int(rng.integers(2, 400))
        pts = rng.normal(scale=rng.uniform(0.01, 10), size=(n, 2))
        if trial % 3 == 0:  # duplicates and points on a grid (equal distances)
            pts = np.round(pts * 2) / 2
            pts[rng.integers(0, n, size=n // 4)] = pts[0]
        assert np.array_equal(nearest_other(pts), kd_nearest(pts)), trial
        for radius in (0.05, 0.5):
            finite = np.all(np.isfinite(pts), axis=1)
            _, mask = remove_outliers(pts, radius)
            assert np.array_equal(mask, finite & (kd_nearest(pts) <= radius))
    assert nearest_other(np.zeros((2, 2))).tolist() == [0.0, 0.0]  # duplicates: distance 0


def test_nearest_other_of_a_large_cloud_uses_the_kd_tree(monkeypatch):
    monkeypatch.setattr(postprocess, "KD_TREE_MIN", 50)
    pts = np.random.default_rng(4).normal(size=(120, 2))
    assert np.array_equal(nearest_other(pts), kd_nearest(pts))


def test_simplify_square_ring_to_corners():
    ring = sample_boundary(RECT, 64)  # starts at a corner; shift so it starts mid-wall
    ring = np.roll(ring, 5, axis=0)
    out = simplify(ring, 0.25)
    assert len(out) == 4
    assert Polygon(out).area == pytest.approx(15.0, rel=1e-6)


def test_insert_corner_slots_only_on_diagonals():
    v = np.array([[0, 0], [4, 0], [4, 3], [1, 4]], dtype=float)  # two diagonal edges
    out, w = insert_corner_slots(v, min_offset=0.3)
    assert len(out) == 6 and np.sum(w < 1) == 2


def test_refit_moves_walls_to_the_points():
    rng = np.random.default_rng(0)
    pts = sample_boundary(RECT, 400, rng=rng) + rng.normal(0, 0.02, (400, 2))
    shrunk = np.array([[0.1, 0.1], [4.9, 0.1], [4.9, 2.9], [0.1, 2.9]])
    out = refit_walls(shrunk, pts, band=0.25)
    np.testing.assert_allclose(out, RECT, atol=0.02)


@pytest.mark.parametrize(
    "points, words",
    [
        (np.zeros((0, 2)), "points left"),
        (np.array([[0.0, 0.0], [0.1, 0.0]]), "points left"),
        (np.stack([np.linspace(0, 5, 50), np.zeros(50)], axis=1), "collinear"),
        (np.array([[0, 0], [10, 0], [0, 10], [10, 10]], dtype=float), "outlier"),
        (np.full((20, 2), np.nan), "points left"),
        (np.zeros((5, 3)), "shape"),
        (np.zeros(7), "shape"),
        ([["a", "b"]], "numeric"),
        (np.zeros((30, 2)), "distinct"),
    ],
)
def test_degenerate_input_returns_failure(points, words):
    for manhattan in (True, False):
        res = points_to_polygon(points, manhattan=manhattan)
        assert not res.ok and res.polygon is None
        assert words in res.reason


def test_nan_rows_are_dropped_not_fatal():
    rng = np.random.default_rng(3)
    pts = sample_boundary(RECT, 128, rng=rng) + rng.normal(0, 0.03, (128, 2))
    pts[::10] = np.nan
    res = points_to_polygon(pts)
    assert res.ok and iou(res.polygon, RECT) > 0.97
    assert res.diagnostics["points_nonfinite"] == 13


def test_result_contract_and_diagnostics():
    rng = np.random.default_rng(4)
    poly = random_manhattan_polygon(rng, "L")
    pts, _ = noisy_boundary_points(poly, 256, rng)
    res = points_to_polygon(pts)
    assert res.ok and res.reason is None
    assert is_valid_polygon(res.polygon) and signed_area(res.polygon) > 0
    assert not np.allclose(res.polygon[0], res.polygon[-1])  # not closed
    edges = np.roll(res.polygon, -1, axis=0) - res.polygon
    assert np.all(np.min(np.abs(edges), axis=1) < 1e-9)  # axis-aligned
    d = res.diagnostics
    for key in ("points_dropped", "tour_length", "corners", "objective", "solver"):
        assert key in d
    assert d["solver"] == "dp" and d["corners"] == len(res.polygon) == 6
    for stage in ("outliers", "order", "simplify", "manhattan", "refit", "total"):
        assert stage in d["time_ms"] and stage in d["cpu_ms"]
    assert iou(res.polygon, poly) > 0.97


def test_miqp_solver_gives_the_same_polygon():
    rng = np.random.default_rng(5)
    poly = random_manhattan_polygon(rng, "rectangle")
    pts, _ = noisy_boundary_points(poly, 128, rng)
    a = points_to_polygon(pts)
    b = points_to_polygon(pts, settings=PostprocessSettings(manhattan_solver="miqp"))
    assert a.ok and b.ok and b.diagnostics["solver"] == "miqp"
    assert b.diagnostics["objective"] == pytest.approx(a.diagnostics["objective"], rel=1e-6)
    assert iou(a.polygon, b.polygon) > 0.999


def test_non_manhattan_mode_keeps_diagonal_walls():
    rng = np.random.default_rng(6)
    c, s = np.cos(np.pi / 5), np.sin(np.pi / 5)
    rotated = RECT @ np.array([[c, s], [-s, c]])
    pts = sample_boundary(rotated, 200, rng=rng) + rng.normal(0, 0.03, (200, 2))
    res = points_to_polygon(pts, manhattan=False)
    assert res.ok and res.diagnostics["solver"] is None
    assert iou(res.polygon, rotated) > 0.95
    assert "manhattan" not in res.diagnostics["time_ms"]
    assert "refit" in res.diagnostics["time_ms"]


def test_recovery_on_generated_truth():
    """A fast version of the issue's 1,000-case recovery test (benchmarks/postprocess.py)."""
    rng = np.random.default_rng(7)
    scores = []
    for i in range(40):
        poly = random_manhattan_polygon(rng, SHAPE_KINDS[i % len(SHAPE_KINDS)])
        pts, _ = noisy_boundary_points(poly, (128, 256)[i % 2], rng)
        res = points_to_polygon(pts)
        if res.ok:
            assert is_valid_polygon(res.polygon)
            scores.append(iou(res.polygon, poly))
        else:
            assert res.reason
            scores.append(0.0)
    assert np.mean(np.array(scores) >= 0.95) >= 0.95
    assert np.median(scores) > 0.98


def test_quick_settings_recover_rectangles_and_most_l_shapes():
    """The angular order is exact on star-shaped rooms: rectangles as well as the full
    pipeline, L-shapes mostly (an L is star-shaped about its mean unless its arms are thin)."""
    rng = np.random.default_rng(7)
    for kind, share in (("rectangle", 1.0), ("L", 0.5)):
        scores = []
        for _ in range(20):
            poly = random_manhattan_polygon(rng, kind)
            pts, _ = noisy_boundary_points(poly, 128, rng)
            res = points_to_polygon(pts, settings=PostprocessSettings.quick())
            assert res.ok and res.diagnostics["tour_solver"] == "angular"
            scores.append(iou(res.polygon, poly))
        assert np.mean(np.array(scores) >= 0.95) >= share, kind


def test_unknown_order_is_refused():
    with pytest.raises(ValueError, match="order"):
        points_to_polygon(RECT, settings=PostprocessSettings(order="spiral"))


def test_arbitrary_clouds_never_raise():
    rng = np.random.default_rng(8)
    clouds = [
        rng.uniform(0, 10, (1000, 2)),  # a filled blob, not a boundary
        np.concatenate([rng.normal(0, 0.1, (50, 2)), rng.normal(5, 0.1, (50, 2))]),
        np.repeat(rng.uniform(0, 5, (4, 2)), 20, axis=0),  # heavy duplicates
        np.stack([np.linspace(0, 5, 100), 0.001 * rng.normal(size=100)], axis=1),
        rng.normal(0, 1e6, (100, 2)),
        np.array([[0, 0], [1, 0], [0, 1]], dtype=float),
    ]
    for pts in clouds:
        for manhattan, settings in itertools.product(
            (True, False), (None, PostprocessSettings.quick())
        ):
            res = points_to_polygon(pts, manhattan=manhattan, settings=settings)
            if res.ok:
                assert is_valid_polygon(res.polygon) and signed_area(res.polygon) > 0
            else:
                assert res.polygon is None and res.reason


def test_unexpected_stage_error_becomes_a_failure(monkeypatch):
    import sgpredict.geometry.postprocess as pp

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(pp, "manhattan_project", broken)
    rng = np.random.default_rng(9)
    pts = sample_boundary(RECT, 128, rng=rng) + rng.normal(0, 0.03, (128, 2))
    res = points_to_polygon(pts)
    assert not res.ok and res.polygon is None
    assert "simplify" in res.reason and "solver exploded" in res.reason
