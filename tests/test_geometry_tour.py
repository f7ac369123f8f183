"""Tests of the TSP boundary ordering."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from sgpredict.geometry.sampling import sample_boundary
from sgpredict.geometry.tour import (
    _distance_matrix,
    _tour_length,
    angular_tour,
    grid_downsample,
    order_boundary,
    prune_spikes,
    two_opt,
)

L_SHAPE = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 5], [0, 5]], dtype=float)


def test_grid_downsample_means_cells():
    pts = np.array([[0.01, 0.01], [0.03, 0.05], [1.0, 1.0]])
    out = grid_downsample(pts, 0.1)
    assert len(out) == 2
    assert any(np.allclose(o, [0.02, 0.03]) for o in out)
    assert len(grid_downsample(pts, 0.0)) == 3


def test_two_opt_uncrosses_a_bow_tie():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    dist = _distance_matrix(square)
    crossed = np.array([0, 2, 1, 3])
    order, moves = two_opt(dist, crossed)
    assert moves >= 1
    assert _tour_length(dist, order) < _tour_length(dist, crossed)
    assert Polygon(square[order]).is_valid


def _shuffled_l_shape(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = sample_boundary(L_SHAPE, 200, rng=rng) + rng.normal(0, 0.03, (200, 2))
    return rng.permutation(pts)


def _assert_traces_the_l_shape(tour) -> None:
    """A permutation of the points whose ring is a simple polygon of the L-shape's area."""
    assert sorted(tour.order.tolist()) == list(range(len(tour.points)))
    ring = Polygon(tour.ring)
    assert ring.is_valid
    assert abs(ring.area - Polygon(L_SHAPE).area) / Polygon(L_SHAPE).area < 0.05


def test_order_boundary_recovers_a_shuffled_l_shape():
    tour = order_boundary(_shuffled_l_shape(0))
    _assert_traces_the_l_shape(tour)
    assert tour.length < 1.1 * Polygon(L_SHAPE).length
    assert tour.solver.startswith("ortools")


def test_order_boundary_without_ortools_still_simple():
    rng = np.random.default_rng(1)
    pts = sample_boundary(L_SHAPE, 150, rng=rng) + rng.normal(0, 0.03, (150, 2))
    tour = order_boundary(rng.permutation(pts), use_ortools=False)
    assert tour.solver.startswith("nearest-neighbour")
    assert Polygon(tour.ring).is_valid


def test_prune_spikes_drops_detours_keeps_corners():
    side = np.linspace(0, 4, 21)[:-1]
    square = np.concatenate(
        [
            np.stack([side, np.zeros(20)], 1),
            np.stack([np.full(20, 4.0), side], 1),
            np.stack([4 - side, np.full(20, 4.0)], 1),
            np.stack([np.zeros(20), 4 - side], 1),
        ]
    )
    spiked = np.insert(square, 10, [[2.05, 1.5], [1.95, 1.5]], axis=0)  # pair 1.5 m inside
    out = prune_spikes(spiked)
    assert len(out) == len(square)
    np.testing.assert_allclose(out, square)
    assert len(prune_spikes(square)) == len(square)  # corners are not spikes


def test_angular_tour_orders_a_star_shaped_boundary_and_zigzags_elsewhere():
    """The L-shape is star-shaped about its points' mean: the angular order is its boundary.
    A U-shape is not: the order cuts across its notch (a simple polygon of the wrong shape,
    much longer than the TSP tour)."""
    tour = angular_tour(_shuffled_l_shape(2))
    _assert_traces_the_l_shape(tour)
    assert tour.solver == "angular" and tour.moves == 0
    assert tour.length == pytest.approx(Polygon(tour.ring).length)
    rng = np.random.default_rng(2)
    u_shape = np.array([[0, 0], [6, 0], [6, 5], [4, 5], [4, 1], [2, 1], [2, 5], [0, 5]], float)
    pts = sample_boundary(u_shape, 300, rng=rng)
    angular, tsp = angular_tour(pts), order_boundary(pts)
    truth = Polygon(u_shape)

    def iou(ring: np.ndarray) -> float:
        p = Polygon(ring).buffer(0)
        return p.intersection(truth).area / p.union(truth).area

    assert iou(tsp.ring) > 0.95
    assert iou(angular.ring) < 0.8
    assert angular.length > 2 * tsp.length
