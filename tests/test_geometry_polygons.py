"""Tests of sgpredict.geometry.polygons."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Polygon

from sgpredict.geometry.polygons import (
    area,
    clean_polygon,
    drop_collinear,
    following,
    iou,
    is_valid_polygon,
    preceding,
    signed_area,
    to_shapely,
    union_polygons,
)

SQUARE = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float)


def test_iou_of_identical_half_overlap_and_disjoint():
    assert iou(SQUARE, SQUARE) == pytest.approx(1.0)
    shifted = SQUARE + [1.0, 0.0]
    # intersection 2, union 6
    assert iou(SQUARE, shifted) == pytest.approx(2.0 / 6.0)
    assert iou(SQUARE, SQUARE + [5.0, 0.0]) == 0.0
    assert iou(np.zeros((0, 2)), np.zeros((0, 2))) == 0.0


def test_iou_accepts_shapely_and_clockwise():
    assert iou(Polygon(SQUARE), SQUARE[::-1]) == pytest.approx(1.0)


def test_signed_area_orientation():
    assert signed_area(SQUARE) == pytest.approx(4.0)
    assert signed_area(SQUARE[::-1]) == pytest.approx(-4.0)


def test_clean_polygon_orients_and_drops_collinear_and_duplicates():
    ring = np.array([[0, 0], [0, 2], [0, 2], [1, 2], [2, 2], [2, 1], [2, 0], [1, 0]], dtype=float)
    out = clean_polygon(ring)  # clockwise, with duplicates and mid-edge vertices
    assert out is not None
    assert len(out) == 4
    assert signed_area(out) == pytest.approx(4.0)
    assert is_valid_polygon(out)


def test_clean_polygon_bowtie_keeps_a_valid_piece():
    bowtie = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], dtype=float)
    assert not is_valid_polygon(bowtie)
    out = clean_polygon(bowtie)
    assert out is not None and is_valid_polygon(out)
    assert abs(signed_area(out)) == pytest.approx(1.0)


def test_clean_polygon_degenerate_is_none():
    assert clean_polygon(np.array([[0, 0], [1, 1], [2, 2]], dtype=float)) is None
    assert clean_polygon(np.array([[0, 0], [1, 1]], dtype=float)) is None
    assert clean_polygon(np.array([[0, 0], [np.nan, 1], [2, 0]], dtype=float)) is None


def test_clean_polygon_largest_piece_of_multipolygon():
    mp = MultiPolygon([Polygon(SQUARE), Polygon(SQUARE * 0.5 + 10)])
    out = clean_polygon(mp)
    assert out is not None and abs(signed_area(out)) == pytest.approx(4.0)


def test_union_polygons_l_shape():
    a = SQUARE
    b = np.array([[2, 0], [4, 0], [4, 1], [2, 1]], dtype=float)
    out = union_polygons(a, b)
    assert out is not None
    assert area(out) == pytest.approx(6.0)
    assert len(out) == 6  # L shape: the shared edge's vertices merge away
    assert signed_area(out) > 0
    assert union_polygons(np.zeros((0, 2)), b) is not None
    assert union_polygons(np.zeros((0, 2)), np.zeros((0, 2))) is None


def test_drop_collinear_spike():
    ring = np.array([[0, 0], [2, 0], [3, 0], [2, 0], [2, 2], [0, 2]], dtype=float)
    out = drop_collinear(ring)
    assert len(out) == 4


def test_to_shapely_shape_error():
    with pytest.raises(ValueError):
        to_shapely(np.zeros((3, 3)))


def test_following_and_preceding_are_the_rolls_of_a_ring():
    rng = np.random.default_rng(0)
    for shape in [(6, 2), (1, 2), (0, 2), (5,), (4, 3, 2)]:
        ring = rng.normal(size=shape)
        assert np.array_equal(following(ring), np.roll(ring, -1, axis=0))
        assert np.array_equal(preceding(ring), np.roll(ring, 1, axis=0))
