"""Placement clean-up of predicted objects (sgpredict.objects.placement)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from sgpredict.objects.placement import place_inside, snap_yaw, wall_direction
from sgpredict.objects.predictor import fit_decoded
from sgpredict.schema import Room

L_ROOM = [(0, 0), (4, 0), (4, 2), (2, 2), (2, 4), (0, 4)]


def test_wall_direction_of_axis_aligned_and_rotated_rooms():
    square = np.array([(0, 0), (3, 0), (3, 2), (0, 2)], dtype=float)
    assert wall_direction(square) == pytest.approx(0.0, abs=1e-9)
    c, s = math.cos(0.3), math.sin(0.3)
    turned = square @ np.array([[c, -s], [s, c]]).T
    assert wall_direction(turned) == pytest.approx(0.3, abs=1e-9)


def test_snap_yaw_within_tolerance_only():
    assert snap_yaw(math.radians(85), 0.0) == (pytest.approx(math.pi / 2), True)
    yaw = snap_yaw(math.radians(-178), 0.0)[0]
    assert (math.cos(yaw), math.sin(yaw)) == (pytest.approx(-1.0), pytest.approx(0.0, abs=1e-9))
    yaw, snapped = snap_yaw(math.radians(45), 0.0)
    assert yaw == pytest.approx(math.radians(45)) and not snapped


def test_object_inside_is_left_alone():
    room = shapely.Polygon(L_ROOM)
    p = place_inside(room, (1.0, 1.0, 0.4), (0.8, 0.6, 0.8), 0.0, wall=0.0)
    assert p is not None and not p.moved and p.position == (1.0, 1.0, 0.4)


def test_object_through_a_wall_is_moved_fully_inside():
    room = shapely.Polygon(L_ROOM)
    # a 1.0 x 0.6 box centred on the outer wall x = 4, and one in the missing quadrant
    for pos in [(4.0, 1.0, 0.3), (3.0, 3.0, 0.3)]:
        p = place_inside(room, pos, (1.0, 0.6, 0.6), math.radians(5), wall=0.0)
        assert p is not None and p.moved and p.snapped
        assert p.yaw == pytest.approx(0.0)
        hx, hy = 0.5, 0.3
        x, y, _ = p.position
        foot = shapely.box(x - hx, y - hy, x + hx, y + hy)
        assert foot.difference(room).area < 1e-9
        assert math.hypot(x - pos[0], y - pos[1]) < 2.0  # moved to the nearest fit, not far


def test_object_larger_than_room_is_dropped():
    room = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    assert place_inside(room, (0.5, 0.5, 0.5), (2.0, 0.5, 1.0), 0.0, wall=0.0) is None


def test_fit_decoded_keeps_order_labels_and_sizes():
    room = Room(id="r", label="bedroom", polygon=L_ROOM)
    decoded = [
        ("double_bed", (1.0, 1.0, 0.3), (1.6, 2.0, 0.6), 0.1),
        ("wardrobe", (4.2, 0.5, 1.0), (1.0, 0.6, 2.0), 0.0),
        ("desk", (0.5, 0.5, 0.4), (9.0, 9.0, 0.8), 0.0),  # fits nowhere: dropped
    ]
    out = fit_decoded(room, decoded)
    assert [d[0] for d in out] == ["double_bed", "wardrobe"]
    assert out[1][2] == (1.0, 0.6, 2.0)
    assert out[0][3] == pytest.approx(0.0)  # snapped to the walls
    assert out[1][1][0] <= 4.0 - 0.5 + 1e-6


def test_rotated_object_near_a_reflex_corner_ends_fully_inside():
    room = shapely.Polygon(L_ROOM)
    # 45 degrees from the walls (not snapped), centred on the reflex corner (2, 2)
    p = place_inside(room, (2.0, 2.0, 0.3), (0.8, 0.5, 0.6), math.radians(45), wall=0.0)
    assert p is not None and p.moved and not p.snapped
    from sgpredict.objects.placement import corner_offsets

    foot = shapely.Polygon(corner_offsets((0.8, 0.5, 0.6), p.yaw) + np.array(p.position[:2]))
    assert foot.difference(room).area <= 0.02 * foot.area


# ------------------------------------------------------------------ wall snapping


def test_snap_to_wall_puts_the_back_on_the_nearest_wall_facing_in():
    from sgpredict.objects.placement import WALL_GAP, snap_to_wall

    room = shapely.Polygon(L_ROOM)
    # a 1.0 x 0.5 cabinet 0.2 m off the south wall y = 0, turned to face the wall
    got = snap_to_wall(room, (1.0, 0.45, 0.4), (1.0, 0.5, 0.8), math.pi)
    assert got is not None
    (x, y, z), yaw = got
    assert (x, z) == (pytest.approx(1.0), 0.4)  # slid along the wall's normal only
    assert y == pytest.approx(0.25 + WALL_GAP)
    assert yaw == pytest.approx(0.0)  # front (+y) into the room


def test_snap_to_wall_leaves_far_objects_and_respects_obstacles():
    from sgpredict.objects.placement import snap_to_wall

    room = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)])
    assert snap_to_wall(room, (2.0, 2.0, 0.4), (1.0, 0.5, 0.8), 0.0, max_gap=0.3) is None
    blocker = shapely.box(0.5, 0.0, 1.5, 0.3)  # already on the wall where it would go
    got = snap_to_wall(room, (1.0, 0.6, 0.4), (1.0, 0.5, 0.8), 0.0, [blocker], max_gap=0.4)
    assert got is None
    # allowed to slide along the wall: the nearest free spot, clear of the blocker
    got = snap_to_wall(
        room, (1.0, 0.6, 0.4), (1.0, 0.5, 0.8), 0.0, [blocker], max_gap=0.4, slide=1.0
    )
    assert got is not None
    (x, y, _), yaw = got
    assert y == pytest.approx(0.26) and yaw == pytest.approx(0.0)
    assert 1.9 <= x <= 2.1  # slid about 1 m east, just clear of the blocker's 5 % allowance
    # a free wall that the object stands sideways to: a quarter turn to face into the room
    got = snap_to_wall(room, (3.6, 2.0, 0.4), (1.0, 0.5, 0.8), 0.0, max_gap=0.3)
    assert got is not None
    (x, y, _), yaw = got
    assert yaw == pytest.approx(math.pi / 2)  # front (-1, 0): away from the east wall x = 4
    assert x == pytest.approx(4 - 0.25 - 0.01) and y == pytest.approx(2.0)


def _one_room_scene(polygon, objects, z: float = 0.4, size=(0.6, 0.4, 0.8)):
    """A scene of one bedroom ``polygon`` holding ``objects`` (label, x, y) at height ``z``."""
    from sgpredict.schema import SceneGraph, SceneObject

    return SceneGraph(
        rooms=[Room(id="R0", label="bedroom", polygon=polygon)],
        objects=[
            SceneObject(id=f"O{i}", room="R0", label=label, position=(x, y, z), size=size)
            for i, (label, x, y) in enumerate(objects)
        ],
    )


def test_wall_categories_are_those_standing_against_walls():
    from sgpredict.objects.placement import wall_categories

    scene = _one_room_scene(
        [(0, 0), (4, 0), (4, 4), (0, 4)],
        [
            ("wardrobe", 1.0, 0.21),  # back 0.01 m off the south wall
            ("wardrobe", 3.0, 0.23),
            ("dining_table", 2.0, 2.0),  # free-standing
            ("ceiling_lamp", 2.0, 0.21),  # never counted
        ],
    )
    assert wall_categories([scene]) == ["wardrobe"]


def test_fit_decoded_snaps_only_the_wall_categories():
    room = Room(id="r", label="bedroom", polygon=[(0, 0), (4, 0), (4, 4), (0, 4)])
    decoded = [
        ("wardrobe", (2.0, 0.5, 1.0), (1.2, 0.6, 2.0), 0.0),  # 0.2 m off the south wall
        ("dining_table", (2.0, 3.3, 0.4), (1.2, 0.8, 0.75), 0.0),  # 0.3 m off the north wall
    ]
    snap = {"categories": ["wardrobe"], "max_gap": 0.4}
    out = fit_decoded(room, decoded, wall_snap=snap)
    assert out[0][1][1] == pytest.approx(0.31) and out[0][3] == pytest.approx(0.0)
    assert out[1][1] == decoded[1][1] and out[1][3] == pytest.approx(0.0)
    plain = fit_decoded(room, decoded)  # no snapping without the setting
    assert [p[1] for p in plain] == [d[1] for d in decoded]


def test_fit_decoded_snaps_the_largest_object_first():
    room = Room(id="r", label="bedroom", polygon=[(0, 0), (4, 0), (4, 4), (0, 4)])
    decoded = [
        ("nightstand", (3.47, 1.2, 0.3), (0.5, 0.4, 0.5), 0.0),  # 0.02 m east of the bed
        ("double_bed", (2.4, 1.6, 0.5), (1.6, 2.0, 1.0), 0.0),  # 0.6 m off the south wall
    ]
    snap = {"categories": ["double_bed", "nightstand"], "max_gap": 1.2}
    stand, bed = fit_decoded(room, decoded, wall_snap=snap)
    # the larger object first: the bed's back on the south wall
    assert bed[1][:2] == (pytest.approx(2.4), pytest.approx(1.01))
    # then the nightstand, on its own nearest wall (east), turned to face into the room
    assert stand[3] == pytest.approx(math.pi / 2) and stand[1][0] == pytest.approx(3.79)


# ------------------------------------------------------------------ centre snapping


def test_centre_categories_are_those_hanging_at_the_centroid():
    from sgpredict.objects.placement import centre_categories

    scene = _one_room_scene(
        [(0, 0), (4, 0), (4, 2), (0, 2)],
        [
            ("ceiling_lamp", 2.0, 1.0),  # at the centroid
            ("ceiling_lamp", 2.02, 1.01),
            ("ceiling_lamp", 3.0, 1.0),  # one of three off it: still two thirds
            ("dining_table", 2.0, 1.0),  # one of two at the centre: half
            ("dining_table", 1.0, 1.0),
            ("wardrobe", 0.5, 0.3),
        ],
        z=2.4,
        size=(0.5, 0.5, 0.3),
    )
    assert centre_categories([scene]) == ["ceiling_lamp", "dining_table"]
    assert centre_categories([scene], share=0.6) == ["ceiling_lamp"]


def test_centre_snapping_moves_the_nearest_object_of_the_category_only():
    room = Room(id="r", label="bedroom", polygon=[(0, 0), (4, 0), (4, 4), (0, 4)])
    decoded = [
        ("ceiling_lamp", (2.6, 2.3, 2.4), (0.5, 0.5, 0.3), 0.0),  # 0.67 m off the centre
        ("ceiling_lamp", (1.0, 3.0, 2.4), (0.5, 0.5, 0.3), 0.0),  # farther: stays
        ("wardrobe", (2.3, 2.1, 1.0), (1.2, 0.6, 2.0), 0.0),  # not a centre category
    ]
    snap = {"categories": ["ceiling_lamp"], "max_distance": 1.0}
    near, far, wardrobe = fit_decoded(room, decoded, centre_snap=snap)
    assert near[1] == (pytest.approx(2.0), pytest.approx(2.0), 2.4)  # height kept
    assert far[1] == decoded[1][1] and wardrobe[1] == decoded[2][1]
    # beyond max_distance nothing moves
    tight = fit_decoded(room, decoded, centre_snap={**snap, "max_distance": 0.5})
    assert [o[1] for o in tight] == [d[1] for d in decoded]


def test_centre_snapping_skips_a_centre_already_taken():
    from sgpredict.objects.placement import snap_to_centre

    room = shapely.Polygon([(0, 0), (4, 0), (4, 4), (0, 4)])
    lamp = ("ceiling_lamp", (2.5, 2.0, 2.4), (0.5, 0.5, 0.3), 0.0)
    snap = {"categories": ["ceiling_lamp"], "max_distance": 1.0}
    assert snap_to_centre(room, [lamp], snap)[0][1] == (2.0, 2.0, 2.4)
    taken = [("ceiling_lamp", (2.01, 2.0, 2.4))]  # an observed lamp hangs there
    assert snap_to_centre(room, [lamp], snap, taken) == [lamp]
    # a room whose centroid lies outside it (a U shape) has no centre to snap to
    u = shapely.Polygon([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)])
    assert snap_to_centre(u, [lamp], snap) == [lamp]
