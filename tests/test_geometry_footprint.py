"""Footprint notches: small free regions of a layout's bounding box handed to its rooms."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.geometry.footprint import fill_notches
from sgpredict.geometry.polygons import is_valid_polygon, to_shapely
from sgpredict.geometry.separate import total_overlap


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def union_area(polys) -> float:
    return float(shapely.union_all([to_shapely(p) for p in polys]).area)


def test_a_small_corner_notch_is_filled_and_nothing_overlaps():
    rooms = [box(0, 0, 4, 3), box(0, 3, 2, 5)]  # bounding box 4 x 5, 4 m2 notch at (2..4, 3..5)
    out = fill_notches(rooms, max_area=6.0)
    assert union_area(out) == pytest.approx(20.0)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)
    assert all(is_valid_polygon(p) for p in out)
    kept = fill_notches(rooms, max_area=3.0)  # the notch is larger than allowed: an L flat
    assert all(np.array_equal(p, q) for p, q in zip(rooms, kept, strict=True))


def test_the_notch_goes_to_the_room_sharing_the_longest_wall_with_it():
    a, b = box(0, 0, 2, 3), box(2, 0, 4, 2)  # notch (2..4, 2..3): 1 m beside a, 2 m above b
    out = fill_notches([a, b], max_area=6.0)
    assert np.array_equal(out[0], a)
    assert to_shapely(out[1]).area == pytest.approx(6.0)
    assert to_shapely(out[1]).bounds == pytest.approx((2.0, 0.0, 4.0, 3.0), abs=1e-6)


def test_a_strip_along_two_rooms_is_split_at_their_common_wall():
    a, b, tall = box(0, 0, 2, 2), box(2, 0, 5, 2), box(5, 0, 6, 3)  # 1 m strip above a and b
    out = fill_notches([a, b, tall], max_area=6.0)
    # each grows up by its own strip
    assert to_shapely(out[0]).bounds == pytest.approx((0.0, 0.0, 2.0, 3.0), abs=1e-6)
    assert to_shapely(out[1]).bounds == pytest.approx((2.0, 0.0, 5.0, 3.0), abs=1e-6)
    assert np.array_equal(out[2], tall)
    assert union_area(out) == pytest.approx(18.0)


def test_fixed_rooms_never_change_and_an_all_fixed_layout_is_left_alone():
    a, b = box(0, 0, 2, 3), box(2, 0, 4, 2)
    out = fill_notches([a, b], fixed=[False, True], max_area=6.0)
    assert np.array_equal(out[1], b)
    assert to_shapely(out[0]).area == pytest.approx(8.0)  # a takes the notch instead
    both = fill_notches([a, b], fixed=[True, True], max_area=6.0)
    assert all(np.array_equal(p, q) for p, q in zip([a, b], both, strict=True))
    with pytest.raises(ValueError):
        fill_notches([a, b], fixed=[True])


def test_an_enclosed_void_is_filled_too():
    ring = [box(0, 0, 7, 3), box(0, 4, 7, 7), box(0, 3, 3, 4), box(4, 3, 7, 4)]  # 1 m2 void
    out = fill_notches(ring, max_area=6.0)
    assert union_area(out) == pytest.approx(49.0)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)


def test_a_room_that_is_not_one_polygon_is_left_as_it_is():
    bow_tie = np.array([(0, 0), (2, 2), (2, 0), (0, 2)], dtype=np.float64)  # self-crossing
    rooms = [box(0, 0, 4, 3), box(0, 3, 2, 5), bow_tie + [5.0, 0.0]]
    out = fill_notches(rooms, max_area=6.0)
    assert np.array_equal(out[2], rooms[2])
    assert all(is_valid_polygon(p) for p in out[:2])


def test_predictor_fills_notches_of_generated_layouts_and_keeps_their_connections():
    from sgpredict.geometry.footprint import footprint_compactness
    from sgpredict.rooms.cleanup import FillNotches, replace
    from sgpredict.rooms.predictor import RoomPredictor

    from .box_codec import BoxCodec, box_points_to_polygon
    from .test_rooms_model import tiny_model

    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)

    def run(area: float):
        pred.set_cleanup(replace("generation", FillNotches(max_area=area)))
        return pred.generate(6, seed=3)

    plain, filled = run(0.0), run(40.0)
    assert [s.connections for s in plain] == [s.connections for s in filled]
    polys = [[np.asarray(r.polygon) for r in s.rooms] for s in filled]
    assert all(total_overlap(p) == pytest.approx(0.0, abs=1e-6) for p in polys)
    before = [footprint_compactness([np.asarray(r.polygon) for r in s.rooms]) for s in plain]
    after = [footprint_compactness(p) for p in polys]
    assert all(a >= b - 1e-9 for a, b in zip(after, before, strict=True))
    assert sum(after) > sum(before)  # at least one notch filled


def test_a_room_that_rounding_would_pinch_stays_a_valid_polygon():
    # a slit 0.3 nm wide: valid as given, a self-touching ring on the nanometre grid
    slit = np.array([(0, 0), (3, 0), (3, 3), (1.5 + 4e-10, 3), (1.5 + 4e-10, 1),
                     (1.5 + 1e-10, 1), (1.5 + 1e-10, 3), (0, 3)])  # fmt: skip
    other = np.array([(3, 0), (5, 0), (5, 2), (3, 2)], dtype=np.float64)
    out = fill_notches([slit, other], fixed=[False, False], max_area=16)
    assert all(to_shapely(p).is_valid for p in out)
