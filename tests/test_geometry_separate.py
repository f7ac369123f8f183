"""Pushing overlapping rooms apart: shapes kept, overlaps gone, fixed rooms and obstacles stay."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.geometry.polygons import to_shapely
from sgpredict.geometry.separate import separate_rooms, total_overlap
from sgpredict.rooms.cleanup import Compact, Connect, FillNotches, Separate, SnapWalls, without
from sgpredict.rooms.predictor import RoomPredictor

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_model import tiny_model


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def test_two_overlapping_rooms_end_up_touching_with_their_shapes():
    big, small = box(0, 0, 4, 3), box(3, 1, 5, 2)  # overlap 1 x 1, thinner along x
    (a, b), sweeps = separate_rooms([big, small])
    assert total_overlap([a, b]) == pytest.approx(0.0, abs=1e-9)
    assert to_shapely(a).distance(to_shapely(b)) == pytest.approx(0.0, abs=1e-9)  # touching
    # translated only, along x, the smaller room (2 m2 vs 12 m2) taking 12/14 of the push
    assert np.allclose(a - big, (a - big)[0]) and np.allclose(b - small, (b - small)[0])
    assert (b - small)[0, 0] == pytest.approx(12 / 14) and (a - big)[0, 0] == pytest.approx(-2 / 14)
    assert np.allclose((a - big)[:, 1], 0) and sweeps >= 1


def test_fixed_rooms_and_obstacles_do_not_move():
    seen, new = box(0, 0, 4, 4), box(3, 0.5, 6, 3.5)
    (a, b), _ = separate_rooms([seen, new], fixed=[True, False])
    assert np.array_equal(a, seen)
    assert b[:, 0].min() == pytest.approx(4.0) and total_overlap([a, b]) == pytest.approx(0.0)
    obstacle = shapely.Polygon(box(-1, -1, 1, 5))
    (c,), _ = separate_rooms([box(0.5, 1, 3, 2)], obstacles=obstacle)
    assert c[:, 0].min() == pytest.approx(1.0)  # pushed out of the obstacle, along x
    assert not to_shapely(c).intersection(obstacle).area > 1e-9


def test_disjoint_rooms_are_returned_unchanged():
    rooms = [box(0, 0, 2, 2), box(2, 0, 4, 2), box(0, 3, 1, 4)]
    out, sweeps = separate_rooms(rooms)
    assert sweeps == 0 and all(np.array_equal(p, q) for p, q in zip(rooms, out, strict=True))


def test_a_pile_of_rooms_is_spread_out_without_changing_any_area():
    rng = np.random.default_rng(0)
    rooms = []
    for _ in range(10):
        x, y = rng.uniform(0, 3, 2)
        rooms.append(box(x, y, x + rng.uniform(1, 3), y + rng.uniform(1, 3)))
    before = total_overlap(rooms)
    out, _ = separate_rooms(rooms, sweeps=30)
    assert total_overlap(out) < 0.02 * before
    for p, q in zip(rooms, out, strict=True):
        assert to_shapely(q).area == pytest.approx(to_shapely(p).area)
    with pytest.raises(ValueError, match="fixed"):
        separate_rooms(rooms, fixed=[True])


def test_predictor_separation_keeps_more_room_area_than_clipping_alone():
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)

    def area_and_overlap(separate: bool) -> tuple[float, float]:
        # without separation there is no compaction or wall snapping either
        steps = without("generation", Separate, Connect, Compact, SnapWalls, FillNotches)
        pred.set_cleanup("generation" if separate else steps)
        scenes = pred.generate(6, seed=3)
        polys = [[np.asarray(r.polygon) for r in s.rooms] for s in scenes]
        area = sum(to_shapely(p).area for ps in polys for p in ps)
        return area, sum(total_overlap(ps) for ps in polys)

    clipped_area, clipped_overlap = area_and_overlap(False)
    moved_area, moved_overlap = area_and_overlap(True)
    assert clipped_overlap < 1e-6 and moved_overlap < 1e-6
    assert moved_area > clipped_area


def test_slight_overlaps_are_left_for_clipping_with_min_push_fraction() -> None:
    # the 3 x 0.2 m overlap is 5 % of the smaller room: pushed by default, left with 0.1
    rooms = [box(0, 0, 4, 3), box(3.8, 0, 7.8, 3)]
    pushed, _ = separate_rooms(rooms)
    assert total_overlap(pushed) == pytest.approx(0.0, abs=1e-6)
    kept, _ = separate_rooms(rooms, min_push_fraction=0.1)
    for p, q in zip(rooms, kept, strict=True):
        assert np.allclose(p, q)
    # a deep overlap (half the smaller room) is still pushed apart
    deep = [box(0, 0, 4, 3), box(2, 0, 6, 3)]
    out, _ = separate_rooms(deep, min_push_fraction=0.1)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)
