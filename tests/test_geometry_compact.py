"""Compaction: connected rooms pulled together until they share a wall, never into overlap."""

from __future__ import annotations

import numpy as np
import pytest

from sgpredict.geometry.compact import (
    DOOR_WIDTH,
    CompactionWeights,
    compact_rooms,
    connected_gaps,
    snap_walls,
)
from sgpredict.geometry.polygons import to_shapely
from sgpredict.geometry.separate import total_overlap
from sgpredict.rooms.cleanup import Compact, FillNotches, SnapWalls, without
from sgpredict.rooms.predictor import RoomPredictor

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_model import tiny_model


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def shared_wall(a: np.ndarray, b: np.ndarray) -> float:
    return (
        to_shapely(a).buffer(1e-6, join_style="mitre").intersection(to_shapely(b).boundary).length
    )


def test_two_connected_rooms_end_up_sharing_a_door_wide_wall():
    a, b = box(0, 0, 4, 4), box(7, 3.5, 10, 6.5)  # 3 m apart, only 0.5 m of common y extent
    out = compact_rooms([a, b], [(0, 1)])
    assert connected_gaps(out, [(0, 1)])[0] == pytest.approx(0.0, abs=1e-4)
    assert shared_wall(*out) >= DOOR_WIDTH - 1e-3
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)
    for p, q in zip([a, b], out, strict=True):  # translated only
        assert np.allclose(q - p, (q - p)[0])


def test_fixed_rooms_stay_and_unconnected_rooms_are_not_pulled_through_others():
    seen = box(0, 0, 4, 4)
    new = box(6, 0, 9, 3)
    far = box(20, 0, 22, 2)  # connected to nothing: only the weak gravity moves it
    out = compact_rooms([seen, new, far], [(0, 1)], fixed=[True, False, False])
    assert np.array_equal(out[0], seen)
    assert out[1][:, 0].min() == pytest.approx(4.0, abs=1e-4)  # against the fixed room
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)
    assert out[2][:, 0].min() >= out[1][:, 0].max() - 1e-6  # kept its order along x


def test_a_chain_behind_a_blocking_room_keeps_every_room_disjoint():
    rng = np.random.default_rng(1)
    rooms, x = [], 0.0
    for _ in range(6):
        w, h = rng.uniform(2, 4, 2)
        y = rng.uniform(-1, 1)
        rooms.append(box(x, y, x + w, y + h))
        x += w + rng.uniform(0.5, 2.0)
    chain = [(i, i + 1) for i in range(5)]
    before = sum(connected_gaps(rooms, chain))
    out = compact_rooms(rooms, chain)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-6)
    assert sum(connected_gaps(out, chain)) < 0.01 * before
    with pytest.raises(ValueError, match="fixed"):
        compact_rooms(rooms, chain, fixed=[True])


def test_gravity_packs_rooms_that_no_connection_pulls():
    rooms = [box(0, 0, 3, 3), box(8, 0, 11, 3)]
    loose = compact_rooms(rooms, [], weights=CompactionWeights(gravity=0.0))
    packed = compact_rooms(rooms, [])
    assert connected_gaps(loose, [(0, 1)])[0] > 4.0
    assert connected_gaps(packed, [(0, 1)])[0] < 0.01


def test_predictor_compaction_shortens_the_gaps_between_connected_rooms():
    model = tiny_model("disc-label-disc-edge")
    pred = RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=8)

    def gap_and_overlap(compact: bool) -> tuple[float, float]:
        # without compaction there is no wall snapping either
        pred.set_cleanup(
            "generation" if compact else without("generation", Compact, SnapWalls, FillNotches)
        )
        gaps, overlap = [], 0.0
        for s in pred.generate(6, seed=3):
            polys = [np.asarray(r.polygon) for r in s.rooms]
            index = {r.id: i for i, r in enumerate(s.rooms)}
            pairs = [(index[c.source], index[c.target]) for c in s.connections]
            gaps += connected_gaps(polys, pairs)
            overlap += total_overlap(polys)
        return float(np.mean(gaps)), overlap

    loose_gap, loose_overlap = gap_and_overlap(False)
    tight_gap, tight_overlap = gap_and_overlap(True)
    assert loose_overlap < 1e-6 and tight_overlap < 1e-6
    assert tight_gap < loose_gap


def test_snap_walls_closes_narrow_gaps_only_and_never_overlaps():
    left, right = box(0, 0, 4, 4), box(4.3, 0, 8, 4)  # 0.3 m gap: closed by the smaller room
    top = box(0, 5.5, 8, 7)  # 1.5 m above both: too far, left alone
    out = snap_walls([left, right, top], max_gap=0.6)
    assert np.array_equal(out[0], left) and np.array_equal(out[2], top)
    assert out[1][:, 0].min() == pytest.approx(4.0)
    assert to_shapely(out[1]).area == pytest.approx(4.0 * 4.0)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-9)
    fixed = snap_walls([left, right], fixed=[True, True])
    assert all(np.array_equal(p, q) for p, q in zip([left, right], fixed, strict=True))


def test_snap_walls_ignores_a_neighbour_that_faces_little_of_the_wall():
    room, sliver = box(0, 0, 4, 4), box(4.2, 3.5, 5, 4)  # covers 0.5 / 4 of the right wall
    out = snap_walls([room, sliver], fixed=[False, True], max_gap=0.6, min_cover=0.5)
    assert np.array_equal(out[0], room)


def test_snap_walls_lines_up_an_outer_wall_with_a_nearby_facade():
    low, tall = box(0, 0, 4, 4), box(4, 0, 8, 4.8)  # touching; low's top 0.8 m short
    out = snap_walls([low, tall], fixed=[False, True], align=1.0)
    assert out[0][:, 1].max() == pytest.approx(4.8)
    assert total_overlap(out) == pytest.approx(0.0, abs=1e-9)
    far = snap_walls([box(0, 0, 4, 3), tall], fixed=[False, True], align=1.0)  # 1.8 m short
    assert far[0][:, 1].max() == pytest.approx(3.0)


def test_snap_walls_gives_an_enclosed_void_to_a_neighbour():
    ring = [box(0, 0, 7, 3), box(0, 4, 7, 7), box(0, 3, 3, 4), box(4, 3, 7, 4)]  # 1 m2 void
    kept = snap_walls(ring, max_gap=1e-4, align=0.0, passes=1, max_hole=0.0)
    filled = snap_walls(ring, max_gap=1e-4, align=0.0, passes=1, max_hole=6.0)
    area = lambda ps: sum(to_shapely(p).area for p in ps)  # noqa: E731
    assert area(kept) == pytest.approx(48.0) and area(filled) == pytest.approx(49.0)
    assert total_overlap(filled) == pytest.approx(0.0, abs=1e-6)
    big_void = [box(0, 0, 9, 3), box(0, 6, 9, 9), box(0, 3, 3, 6), box(6, 3, 9, 6)]  # 9 m2
    assert area(snap_walls(big_void, max_gap=1e-4, align=0.0, max_hole=6.0)) == pytest.approx(72.0)
