"""The clean-up steps of the room layer on hand-made layouts."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sgpredict.errors import InputError
from sgpredict.geometry.polygons import to_shapely
from sgpredict.rooms import cleanup
from sgpredict.rooms.cleanup import (
    PRESETS,
    THROUGH_WALLS_JOIN_RULE,
    BeliefFilter,
    Clip,
    ClosedInput,
    Compact,
    Confine,
    Dock,
    FillNotches,
    JoinGraph,
    Layout,
    Reroute,
    Separate,
    without,
)


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def layout(polygons, fixed=None, edges=None, scores=None) -> Layout:
    n = len(polygons)
    fixed = fixed or [False] * n
    edges = np.zeros((n, n), dtype=np.int64) if edges is None else np.asarray(edges)
    scores = np.ones((n, n), dtype=np.float32) if scores is None else np.asarray(scores)
    return Layout(
        polygons=[np.asarray(p, dtype=np.float64) for p in polygons],
        fixed=list(fixed),
        slots=list(range(n)),
        labels=[None if f else "bedroom" for f in fixed],
        sampled=edges.copy(),
        scores=scores,
        edges=edges.copy(),
    )


def overlap(polys) -> float:
    geoms = [to_shapely(p) for p in polys]
    return sum(
        geoms[i].intersection(geoms[j]).area
        for i in range(len(geoms))
        for j in range(i + 1, len(geoms))
    )


def test_clip_places_the_smaller_room_first_and_drops_what_is_mostly_covered():
    big, small, inside = box(0, 0, 6, 4), box(5, 0, 8, 3), box(1, 1, 2.5, 2)
    lay = layout([big, small, inside])
    Clip(each_other=True)(lay)
    assert overlap(lay.polygons) == pytest.approx(0.0, abs=1e-9)
    kept = sorted(round(to_shapely(p).area, 3) for p in lay.polygons)
    assert kept[:2] == [1.5, 9.0]  # the smaller rooms stay whole: the big one gives way
    assert 0.25 * 24.0 < kept[2] <= 24.0 - 3.0 - 1.5  # (cut free of the hole around "inside")
    assert all(not to_shapely(p).interiors for p in lay.polygons)
    assert lay.dropped == []
    lay = layout([box(0, 0, 4, 4), box(0.1, 0.1, 3.9, 3.9)])  # one room almost covers the other
    Clip(each_other=True)(lay)
    assert len(lay.polygons) == 1 and lay.dropped[0]["reason"] == "inside observed space"


def test_steps_never_move_fixed_rooms_and_separation_removes_overlap():
    observed, new = box(0, 0, 4, 4), box(3, 0, 7, 4)
    lay = layout([observed, new], fixed=[True, False])
    lay.observed = shapely.box(0, 0, 4, 4)
    cleanup.run(PRESETS["completion"], lay)
    assert np.array_equal(lay.polygons[0], observed)
    assert to_shapely(lay.polygons[1]).area == pytest.approx(16.0)  # pushed, not cut
    assert overlap(lay.polygons) == pytest.approx(0.0, abs=1e-9)


def test_closed_input_keeps_new_rooms_only_in_the_gaps_of_the_observed_building():
    # an L-shaped building of three rooms seen whole: its bounding box (0..8 x 0..6) has a free
    # notch 4..8 x 3..6
    left, upper, bottom = box(0, 0, 4, 3), box(0, 3, 4, 6), box(4, 0, 8, 3)
    whole = [left, upper, bottom]
    in_notch, outside, straddling = box(4, 3, 8, 6), box(9, 0, 12, 3), box(7, 3, 11, 6)
    lay = layout(whole + [in_notch, outside, straddling], fixed=[True] * 3 + [False] * 3)
    lay.observed = shapely.union_all([to_shapely(p) for p in whole])
    lay.closed = True
    ClosedInput()(lay)
    assert [to_shapely(p).area for p in lay.polygons[3:]] == [12.0, 12.0]  # notch, 25 % in
    assert [d["reason"] for d in lay.dropped] == ["closed input"]
    assert lay.fixed == [True] * 3 + [False] * 2
    strict = layout(whole + [straddling], fixed=[True] * 3 + [False])
    strict.observed, strict.closed = lay.observed, True
    ClosedInput(min_inside=0.5)(strict)
    assert len(strict.polygons) == 3
    # a completion with a partly seen room has a frontier: nothing is dropped
    open_lay = layout(whole + [outside], fixed=[True] * 3 + [False])
    open_lay.observed = lay.observed
    ClosedInput()(open_lay)
    assert len(open_lay.polygons) == 4 and open_lay.dropped == []
    # one or two whole rooms are a part of a building (no training apartment is so small)
    pair = layout([left, bottom, outside], fixed=[True, True, False])
    pair.observed, pair.closed = shapely.union_all([to_shapely(left), to_shapely(bottom)]), True
    ClosedInput(min_rooms=3)(pair)
    assert len(pair.polygons) == 3 and pair.dropped == []
    assert type(PRESETS["completion"][0]) is ClosedInput
    assert cleanup.find(PRESETS["generation"], ClosedInput) is None


def test_belief_filter_and_graph_joining():
    a, b, c = box(0, 0, 3, 3), box(3, 0, 6, 3), box(6, 0, 9, 3)
    edges = np.ones((3, 3), dtype=np.int64) - np.eye(3, dtype=np.int64)
    scores = np.full((3, 3), 0.3, dtype=np.float32)
    lay = layout([a, b, c], edges=edges, scores=scores)
    BeliefFilter(min_belief=0.5)(lay)
    assert lay.edges.sum() == 0 and lay.output_pairs() == []
    JoinGraph()(lay)
    assert sorted(lay.added) == [(0, 1), (1, 2)]  # rooms sharing walls, the fewest edges
    tree = layout([a, b, c], edges=edges, scores=scores)
    JoinGraph(break_cycles=True)(tree)
    assert len(tree.output_pairs()) == 2 and tree.added == []  # the triangle became a path


def test_presets_and_compositions():
    assert [type(s) for s in PRESETS["raw"]] == [Clip]
    assert cleanup.resolve("generation") == PRESETS["generation"]
    wide = cleanup.replace("generation", FillNotches(max_area=20.0), Separate(0.1))
    assert cleanup.find(wide, FillNotches).max_area == 20.0
    assert [s.min_push_fraction for s in wide if isinstance(s, Separate)] == [0.1, 0.1]
    assert cleanup.find(cleanup.without("generation", FillNotches), FillNotches) is None
    with pytest.raises(InputError, match="preset"):
        cleanup.resolve("tidy")
    with pytest.raises(InputError, match="not a clean-up step"):
        cleanup.resolve([object()])


def test_completion_fills_larger_notches_than_generation():
    # an L of two new rooms beside an observed one: the free corner of the bounding box is
    # 3 x 4 = 12 m^2, above generation's notch area and within completion's
    observed, a, b = box(0, 0, 4, 4), box(4, 0, 7, 4), box(0, 4, 4, 8)
    filled = {}
    for preset in ("completion", "generation"):
        lay = layout([observed, a, b], fixed=[True, False, False])
        cleanup.find(PRESETS[preset], FillNotches)(lay)
        assert np.array_equal(lay.polygons[0], observed)
        filled[preset] = sum(to_shapely(p).area for p in lay.polygons)
    assert filled["generation"] == pytest.approx(16 + 12 + 16)
    assert filled["completion"] == pytest.approx(16 + 12 + 16 + 12)  # the corner given away


def test_confine_moves_new_rooms_into_the_reference_footprint_or_cuts_them_to_it():
    observed, across, beyond = box(0, 0, 4, 4), box(3, 4, 9, 7), box(20, 0, 24, 4)
    lay = layout([observed, across, beyond], fixed=[True, False, False])
    Confine()(lay)  # no reference: nothing happens
    assert len(lay.polygons) == 3 and lay.dropped == []
    lay.reference = shapely.box(0, 0, 6, 7)
    outside_observed = box(-3, 0, 0, 4)  # a fixed room outside the reference stays as it is
    lay.polygons.append(outside_observed), lay.fixed.append(True), lay.slots.append(3)
    lay.labels.append(None)
    Confine(margin=0.5)(lay)
    assert lay.slots == [0, 1, 2, 3] and lay.dropped == []
    assert np.array_equal(lay.polygons[0], observed)
    assert np.array_equal(lay.polygons[3], outside_observed)
    allowed = shapely.box(-0.5, -0.5, 6.5, 7.5)
    # 58 % inside: cut to the margin
    cut = to_shapely(lay.polygons[1])
    assert cut.area == pytest.approx(10.5) and cut.bounds == pytest.approx((3, 4, 6.5, 7))
    # far outside: moved, whole, to the largest free part of the reference (beside the cut
    # room, above the observed one), then cut to the margin
    moved = to_shapely(lay.polygons[2])
    assert moved.within(allowed.buffer(1e-6))
    assert moved.area == pytest.approx(3.5 * 3.5, abs=0.5)
    assert moved.bounds == pytest.approx((-0.5, 4.0, 3.0, 7.5), abs=0.11)
    assert overlap(lay.polygons) == pytest.approx(0.0, abs=0.05)
    # the margin is the one given: with none, the cut stops at the reference itself
    lay = layout([observed, across], fixed=[True, False])
    lay.reference = shapely.box(0, 0, 6, 7)
    Confine(margin=0.0)(lay)
    assert to_shapely(lay.polygons[1]).bounds == pytest.approx((3, 4, 6, 7))
    # no free space left inside the reference: the room is dropped
    lay = layout([observed, beyond], fixed=[True, False])
    lay.reference = shapely.box(0, 0, 4, 4)
    Confine(margin=0.0)(lay)
    assert len(lay.polygons) == 1 and [d["reason"] for d in lay.dropped] == ["outside reference"]
    assert cleanup.uses_reference(PRESETS["completion"])
    assert not cleanup.uses_reference(cleanup.without("completion", Confine, FillNotches))


def test_notch_filling_stays_inside_the_reference_footprint():
    # the free corner (4..7 x 4..8, 12 m^2) of an L; the reference covers half of it
    observed, a, b = box(0, 0, 4, 4), box(4, 0, 7, 4), box(0, 4, 4, 8)
    areas = {}
    for within in (True, False):
        lay = layout([observed, a, b], fixed=[True, False, False])
        lay.reference = shapely.box(0, 0, 7, 6)
        FillNotches(max_area=16.0, within_reference=within)(lay)
        areas[within] = sum(to_shapely(p).area for p in lay.polygons)
    assert areas[False] == pytest.approx(16 + 12 + 16 + 12)
    assert areas[True] == pytest.approx(16 + 12 + 16 + 6)


def test_completion_aligns_new_walls_with_the_observed_rooms_before_clipping():
    # a new room whose walls stand 0.15-0.2 m off the observed rooms' wall lines: aligned first,
    # it is clipped to a clean rectangle (unaligned, the clean-up leaves it a 0.2 m strip under
    # the observed rooms)
    whole = [box(0, 0, 4, 4), box(0, 4, 4, 6)]
    new = box(3.85, -0.2, 7, 4.2)
    names = [s.name for s in PRESETS["completion"]]
    assert names.index("align") == names.index("confine") - 1 == names.index("clip") - 2
    lay = layout(whole + [new], fixed=[True, True, False])
    lay.observed = shapely.union_all([to_shapely(p) for p in whole])
    cleanup.run(without(PRESETS["completion"], Separate, Compact), lay)
    assert all(np.array_equal(a, b) for a, b in zip(lay.polygons[:2], whole, strict=True))
    moved = to_shapely(lay.polygons[2])
    assert moved.symmetric_difference(shapely.box(4, 0, 7, 6)).area < 1e-9  # notch filled too
    assert overlap(lay.polygons) == pytest.approx(0.0, abs=1e-9)


def test_dock_moves_a_room_against_the_rooms_it_connects_to():
    observed, far, blocker = box(0, 0, 4, 4), box(6, 0, 9, 3), box(4, 0, 6, 4)
    edges = np.zeros((3, 3), dtype=np.int64)
    edges[0, 1] = edges[1, 0] = 1
    lay = layout([observed, far], fixed=[True, False], edges=edges[:2, :2])
    Dock()(lay)
    assert np.array_equal(lay.polygons[0], observed)
    assert to_shapely(lay.polygons[1]).equals(shapely.box(4, 0, 7, 3))  # the nearest spot
    # with the near side taken by an unconnected room it goes to the nearest free side
    lay = layout([observed, far, blocker], fixed=[True, False, False], edges=edges)
    Dock()(lay)
    moved = to_shapely(lay.polygons[1])
    assert moved.symmetric_difference(shapely.box(3.1, -3, 6.1, 0)).area < 1e-6
    assert overlap(lay.polygons) == pytest.approx(0.0, abs=1e-9)
    assert np.array_equal(lay.polygons[2], blocker)  # it touches nothing it connects to
    # a room that touches one room it connects to moves only to where it touches both
    edges[1, 2] = edges[2, 1] = 1
    lay = layout([observed, far, blocker], fixed=[True, False, False], edges=edges)
    Dock()(lay)
    moved = to_shapely(lay.polygons[1])
    assert moved.symmetric_difference(shapely.box(3.1, -3, 6.1, 0)).area < 1e-6
    assert np.array_equal(lay.polygons[2], blocker)
    # rooms that touch every room they connect to stay
    edges[0, 1] = edges[1, 0] = 0
    lay = layout([observed, far, blocker], fixed=[True, False, False], edges=edges)
    Dock()(lay)
    assert np.array_equal(lay.polygons[1], far) and np.array_equal(lay.polygons[2], blocker)


def test_dock_and_wall_snapping_keep_new_rooms_inside_the_reference_footprint():
    observed, far, blocker = box(0, 0, 4, 4), box(6, 0, 9, 3), box(4, 0, 6, 4)
    edges = np.zeros((3, 3), dtype=np.int64)
    edges[0, 1] = edges[1, 0] = 1
    # with the near side taken, the free side below the observed room lies outside the
    # reference: the room stays where it is
    lay = layout([observed, far, blocker], fixed=[True, False, False], edges=edges)
    lay.reference = shapely.box(0, 0, 9, 4)
    Dock()(lay)
    assert np.array_equal(lay.polygons[1], far)
    # a wall that would snap out to a facade beyond the reference stops at the margin
    room, neighbour = box(0, 0, 4, 4), box(4.6, -3, 8, 6)
    for reference, right in ((None, 4.6), (shapely.box(0, 0, 4, 4), 4.5)):
        lay = layout([neighbour, room], fixed=[True, False])
        lay.reference = reference
        cleanup.SnapWalls()(lay)
        assert to_shapely(lay.polygons[1]).bounds[2] == pytest.approx(right)
    # the margin is the step's own: 0.2 m stops the wall at 4.2
    lay = layout([neighbour, room], fixed=[True, False])
    lay.reference = shapely.box(0, 0, 4, 4)
    cleanup.SnapWalls(margin=0.2)(lay)
    assert to_shapely(lay.polygons[1]).bounds[2] == pytest.approx(4.2)
    # and Dock's: with a margin that takes in the free side below, the room docks there
    lay = layout([observed, far, blocker], fixed=[True, False, False], edges=edges)
    lay.reference = shapely.box(0, 0, 9, 4)
    Dock(margin=4.0)(lay)
    assert not np.array_equal(lay.polygons[1], far)
    assert to_shapely(lay.polygons[1]).distance(to_shapely(observed)) < 0.05


def test_dock_meets_a_room_that_is_no_box_by_the_shortest_move():
    # an explored room with a bump in the wall the new room faces, 0.2 m out: no position
    # against its box shares a door's width of wall on that side
    scanned = np.array([(0, 0), (4, 0), (4, 1.8), (4.2, 1.8), (4.2, 2.2), (4, 2.2), (4, 4),
                        (0, 4)], dtype=np.float64)  # fmt: skip
    new = box(4.5, 2.5, 7.5, 5.5)
    edges = np.zeros((2, 2), dtype=np.int64)
    edges[0, 1] = edges[1, 0] = 1
    lay = layout([scanned, new], fixed=[True, False], edges=edges)
    Dock()(lay)
    assert np.array_equal(lay.polygons[0], scanned)
    moved = to_shapely(lay.polygons[1])  # against the bump, not on top of the room 1.6 m away
    assert moved.symmetric_difference(shapely.box(4.2, 2.2, 7.2, 5.2)).area < 1e-6
    assert moved.intersection(to_shapely(scanned)).area < 1e-9


def test_reroute_moves_a_far_connection_through_the_room_between():
    # a partly seen room (0), a new room beside it (1) and one beyond that (2), the network
    # having connected 2 to 0: the door can only be in the wall 2 shares with 1
    seen, beside, beyond = box(0, 0, 4, 4), box(4, 0, 7, 4), box(7, 0, 10, 4)
    edges = np.zeros((3, 3), dtype=np.int64)
    edges[0, 2] = edges[2, 0] = 1
    lay = layout([seen, beside, beyond], fixed=[True, False, False], edges=edges)
    for step in (Reroute(), JoinGraph(rule=THROUGH_WALLS_JOIN_RULE)):
        step(lay)
    assert lay.edges[0, 2] == 0 and lay.edges[1, 2] == 0
    joined = {frozenset(p) for p in lay.added}
    assert joined == {frozenset((0, 1)), frozenset((1, 2))}  # through the room between
    for moved, given in zip(lay.polygons, [seen, beside, beyond], strict=True):
        assert np.array_equal(moved, given)  # no room moves
    # a new room that touches no room keeps its connection, however far
    alone = box(12, 0, 14, 4)
    edges = np.zeros((3, 3), dtype=np.int64)
    edges[0, 2] = edges[2, 0] = 1
    lay = layout([seen, beside, alone], fixed=[True, False, False], edges=edges)
    Reroute()(lay)
    assert lay.edges[0, 2] == 1
    # rooms within reach keep their connection, and the input's are never dropped
    edges = np.zeros((3, 3), dtype=np.int64)
    edges[0, 1] = edges[1, 0] = edges[0, 2] = edges[2, 0] = 1
    near = box(7.2, 0, 10, 4)
    lay = layout([seen, beside, near], fixed=[True, False, False], edges=edges)
    lay.input_pairs = [(0, 2)]
    Reroute()(lay)
    assert lay.edges[0, 1] == 1 and lay.edges[0, 2] == 1
    lay = layout([seen, beside, beyond], fixed=[True, False, False], edges=edges)
    lay.input_pairs = [(0, 2)]
    Reroute()(lay)
    assert lay.edges[0, 2] == 1


def test_through_walls_reroutes_before_the_last_joining():
    assert Reroute not in {type(s) for p in PRESETS.values() for s in p}
    steps = cleanup.through_walls("completion")
    assert steps[:-2] == PRESETS["completion"][:-1]
    assert steps[-2:] == (Reroute(), JoinGraph(rule=THROUGH_WALLS_JOIN_RULE))
    assert cleanup.through_walls(steps) == steps  # once only
    forest = cleanup.through_walls("generation")[-1]
    assert forest.break_cycles and forest.rule == THROUGH_WALLS_JOIN_RULE == "wall-hubs"
    assert cleanup.through_walls("raw") == PRESETS["raw"]  # nothing to join
