"""Wall alignment: nearly coincident walls of different rooms meet on one line."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.geometry.align import align_walls
from sgpredict.geometry.polygons import to_shapely


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def bounds(p: np.ndarray) -> tuple[float, ...]:
    return tuple(round(v, 6) for v in to_shapely(p).bounds)


def test_a_sliver_between_two_rooms_closes_on_the_length_weighted_line() -> None:
    # left room's right wall at x=4 (3 m long), right room's left wall at x=4.2 (3 m long)
    a, b = align_walls([box(0, 0, 4, 3), box(4.2, 0, 8, 3)], tolerance=0.3)
    assert bounds(a) == (0, 0, 4.1, 3) and bounds(b) == (4.1, 0, 8, 3)
    ga, gb = to_shapely(a), to_shapely(b)
    assert ga.intersection(gb).area == pytest.approx(0.0, abs=1e-9)
    assert shapely.union_all([ga, gb]).area == pytest.approx(8 * 3)


def test_a_thin_overlap_is_resolved_and_walls_meet() -> None:
    # overlap of 0.2 m; the longer wall (6 m) pulls the line towards itself
    a, b = align_walls([box(0, 0, 4, 6), box(3.8, 0, 8, 3)], tolerance=0.3)
    line = (4 * 6 + 3.8 * 3) / 9
    assert bounds(a)[2] == pytest.approx(line, abs=1e-6)
    assert bounds(b)[0] == pytest.approx(line, abs=1e-6)
    assert to_shapely(a).intersection(to_shapely(b)).area == pytest.approx(0.0, abs=1e-9)


def test_walls_further_apart_than_the_tolerance_stay() -> None:
    rooms = [box(0, 0, 4, 3), box(4.5, 0, 8, 3)]
    out = align_walls(rooms, tolerance=0.3)
    for p, q in zip(rooms, out, strict=True):
        assert bounds(p) == bounds(q)
    for p, q in zip(rooms, align_walls(rooms, tolerance=0.0), strict=True):
        assert bounds(p) == bounds(q)


def test_a_fixed_room_is_the_anchor_and_never_moves() -> None:
    seen, new = box(0, 0, 4, 3), box(4.25, 0.1, 8, 3.2)
    a, b = align_walls([seen, new], fixed=[True, False], tolerance=0.3)
    assert np.array_equal(a, seen)
    # x: onto the seen wall at 4; y: bottom 0.1 -> 0, top 3.2 -> 3 (both within 0.3 m)
    assert bounds(b) == (4, 0, 8, 3)


def test_walls_of_one_room_alone_are_not_moved() -> None:
    # an L-shaped room with a 0.2 m step: both walls are its own, so nothing is aligned
    ell = np.array([[0, 0], [4, 0], [4, 2], [4.2, 2], [4.2, 4], [0, 4]], dtype=np.float64)
    (out,) = align_walls([ell], tolerance=0.3)
    assert to_shapely(out).area == pytest.approx(to_shapely(ell).area)
    assert align_walls([ell, box(10, 10, 12, 12)], tolerance=0.3)[0].shape == ell.shape


def test_fixed_must_match_the_rooms() -> None:
    with pytest.raises(ValueError, match="one entry per polygon"):
        align_walls([box(0, 0, 1, 1), box(2, 0, 3, 1)], fixed=[True])


def near_wall_pairs(polygons: list[np.ndarray], tolerance: float) -> int:
    """Pairs of axis-aligned walls of different rooms 1e-6..tolerance m apart."""
    count = 0
    for axis in (0, 1):
        walls = []
        for i, p in enumerate(polygons):
            for a, b in zip(p, np.roll(p, -1, axis=0), strict=True):
                if abs(a[axis] - b[axis]) < 1e-9 and abs(a[1 - axis] - b[1 - axis]) > 1e-6:
                    walls.append((i, float(a[axis])))
        for k, (i, c) in enumerate(walls):
            count += sum(1 for j, d in walls[k + 1 :] if j != i and 1e-6 < abs(c - d) <= tolerance)
    return count


def test_predictor_aligns_the_walls_of_decoded_rooms() -> None:
    from sgpredict.rooms.cleanup import PRESETS, Align
    from sgpredict.rooms.predictor import RoomPredictor

    from .box_codec import BoxCodec, box_points_to_polygon
    from .test_rooms_model import tiny_model

    pred = RoomPredictor(
        tiny_model("disc-label-disc-edge"),
        BoxCodec(4),
        to_polygon=box_points_to_polygon,
        default_steps=8,
    )
    pred.set_cleanup("raw")
    # generation's preset has no alignment (completion's has: tests/test_rooms_cleanup.py)
    assert not any(isinstance(s, Align) for s in PRESETS["generation"])
    before = [[np.asarray(r.polygon) for r in s.rooms] for s in pred.generate(6, seed=3)]
    pred.set_cleanup([Align(), *PRESETS["raw"]])
    after = [[np.asarray(r.polygon) for r in s.rooms] for s in pred.generate(6, seed=3)]
    near_before = sum(near_wall_pairs(ps, 0.1) for ps in before)
    near_after = sum(near_wall_pairs(ps, 0.1) for ps in after)
    assert near_before > 0
    assert near_after < near_before
