"""Sampling-time levers of the object layer: the count prior and placement guidance."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sgpredict.objects.counts import POOLED, CountPrior, room_area
from sgpredict.objects.encoding import ObjectBounds
from sgpredict.objects.guidance import ObjectGuidance, room_polygons, signed_distance
from sgpredict.objects.model import ObjectLayoutDiffusion
from sgpredict.objects.predictor import ObjectPredictor
from sgpredict.objects.toy import toy_scenes
from sgpredict.schema import Room, SceneGraph, SceneObject
from tests.test_objects_predictor import TINY


def _room(i: int, side: float, label: str = "bedroom") -> Room:
    return Room(id=f"R{i}", label=label, polygon=[(0, 0), (side, 0), (side, side), (0, side)])


def _scene_with_counts(sides_counts: list[tuple[float, int]]) -> SceneGraph:
    rooms, objs = [], []
    for i, (side, n) in enumerate(sides_counts):
        room = _room(i, side)
        rooms.append(room)
        for j in range(n):
            objs.append(
                SceneObject(
                    id=f"O{i}_{j}",
                    room=room.id,
                    label="nightstand",
                    position=(0.5, 0.5, 0.3),
                    size=(0.4, 0.4, 0.6),
                )  # fmt: skip
            )
    return SceneGraph(rooms=rooms, objects=objs)


def test_count_prior_follows_category_and_area():
    # small bedrooms hold 1 object, large ones 5
    scene = _scene_with_counts([(2.0, 1)] * 30 + [(6.0, 5)] * 30)
    prior = CountPrior.fit([scene], bins=2, min_rooms=10)
    rng = np.random.default_rng(0)
    assert {prior.sample("bedroom", 4.0, 0, rng) for _ in range(20)} == {1}
    assert {prior.sample("bedroom", 36.0, 0, rng) for _ in range(20)} == {5}
    assert prior.sample("bedroom", 4.0, 3, rng) >= 3  # at least the observed objects
    p = prior.distribution("kitchen", 4.0)  # unseen category: the pooled distribution
    assert p.sum() == pytest.approx(1.0) and POOLED in prior.histograms
    again = CountPrior.from_dict(prior.to_dict())
    assert np.array_equal(again.distribution("bedroom", 36.0), prior.distribution("bedroom", 36.0))
    assert room_area(_room(0, 3.0)) == pytest.approx(9.0)


def test_signed_distance_to_a_square():
    polys, _ = room_polygons([_room(0, 4.0)])  # room frame: centred at (2, 2) -> [-2, 2]^2
    pts = torch.tensor([[[0.0, 0.0], [3.0, 0.0], [0.0, -2.5], [1.5, 1.9]]])
    d = signed_distance(pts, polys)[0]
    assert d.tolist() == pytest.approx([-2.0, 1.0, 0.5, -0.1], abs=1e-5)


def _guidance(rooms, movable, obstacles, **kw) -> tuple[ObjectGuidance, ObjectBounds]:
    bounds = ObjectBounds(4.0, 0.0, 2.0, (0.1, 0.1, 0.1), (2.1, 2.1, 2.1))
    polys, _ = room_polygons(rooms)
    g = ObjectGuidance(polys, torch.full((len(rooms),), 4.0), bounds,
                       torch.tensor(movable), torch.tensor(obstacles), **kw)  # fmt: skip
    return g, bounds


def _slot(x: float, y: float, size: float = 1.0) -> list[float]:
    s = (size - 0.1) / 2.0 * 2 - 1  # scaled size in [-1, 1] for bounds 0.1..2.1
    return [x / 4.0, y / 4.0, 0.0, s, s, s, 1.0, 0.0]


def test_guidance_moves_a_box_back_through_the_wall():
    g, _ = _guidance([_room(0, 4.0)], [[True, False]], [[False, False]], overlap=0.0,
                     iterations=20)  # fmt: skip
    x0 = torch.tensor([[_slot(1.9, 0.0), _slot(1.9, 0.0)]])  # a 1 m box 1.4 m past x = 2
    out = g(x0, torch.ones(1, 2))
    assert out[0, 0, 0] * 4.0 + 0.5 <= 2.0 + 1e-2  # inside now
    assert torch.equal(out[0, 1], x0[0, 1])  # a slot that is not movable stays
    assert torch.equal(out[0, 0, 2:], x0[0, 0, 2:])  # only the centre moves


def test_guidance_separates_boxes_and_observed_objects_stay():
    g, _ = _guidance([_room(0, 4.0)], [[True, False]], [[False, True]], wall=0.0,
                     iterations=10)  # fmt: skip
    x0 = torch.tensor([[_slot(0.2, 0.0), _slot(-0.2, 0.0)]])  # 1 m boxes, 0.6 m deep overlap
    out = g(x0, torch.ones(1, 2))
    assert torch.equal(out[0, 1], x0[0, 1])  # the observed one is fixed
    gap = (out[0, 0, 0] - out[0, 1, 0]).abs() * 4.0
    assert gap >= 1.0 - 1e-3  # no overlap left


def _tiny_predictor() -> ObjectPredictor:
    torch.manual_seed(0)
    model = ObjectLayoutDiffusion(TINY)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return ObjectPredictor(model, ObjectBounds.fit(toy_scenes(4)))


def test_count_prior_fixes_the_number_of_objects():
    pred = _tiny_predictor()
    pred.fit_to_room = False  # the raw count: nothing dropped by the clean-up
    scene = _scene_with_counts([(3.0, 2)] * 20 + [(3.0, 2)] * 20)
    pred.count_prior = CountPrior.fit([scene], bins=1, min_rooms=5)  # every bedroom: 2
    empty = toy_scenes(2, seed=7)
    empty = [s.model_copy(update={"objects": s.objects[:1]}, deep=True) for s in empty]
    for s in empty:
        for r in s.rooms:
            r.label = "bedroom"
    outs = pred.furnish_many(empty, seed=1)
    for inp, out in zip(empty, outs, strict=True):
        for room in out.rooms:
            assert len(out.objects_in(room.id)) == max(2, len(inp.objects_in(room.id)))


def test_guided_raw_objects_stay_inside_more_often():
    pred = _tiny_predictor()
    pred.fit_to_room = False
    empty = [s.model_copy(update={"objects": []}, deep=True) for s in toy_scenes(3, seed=11)]

    def outside(scenes) -> float:
        from sgpredict.metrics.objects import object_rooms, single_set_stats

        return single_set_stats(object_rooms(scenes))["outside_share"]

    free = outside(pred.furnish_many(empty, seed=2))
    pred.guidance = {"wall": 0.5, "overlap": 0.5, "iterations": 6}
    guided = outside(pred.furnish_many(empty, seed=2))
    assert free > 0.2 and guided < 0.75 * free  # an untrained model: some boxes fit nowhere


def test_wall_snap_puts_predicted_objects_against_walls_and_keeps_raw_poses():
    import shapely

    from sgpredict.metrics.objects import raw_scene
    from sgpredict.vocab import OBJECT_LABELS

    pred = _tiny_predictor()
    # three objects per room (one observed): room enough at the walls for all of them
    pred.count_prior = CountPrior.fit([_scene_with_counts([(3.0, 3)] * 20)], bins=1, min_rooms=5)
    partial = [s.model_copy(update={"objects": s.objects[:1]}, deep=True) for s in toy_scenes(4)]
    for s in partial:
        for r in s.rooms:
            r.label = "bedroom"
    cats = [c for c in OBJECT_LABELS if c != "ceiling_lamp"]

    def against(outs) -> tuple[float, int]:
        """Share of predicted objects whose back (local -y side) is on a wall."""
        near = []
        for out in outs:
            rooms = out.room_by_id()
            for o in out.objects:
                if o.status == "predicted" and o.label != "ceiling_lamp":
                    ring = shapely.Polygon(rooms[o.room].polygon).exterior
                    front = np.array([-np.sin(o.yaw), np.cos(o.yaw)])
                    back = np.asarray(o.position[:2]) - 0.5 * o.size[1] * front
                    near.append(ring.distance(shapely.Point(back)) <= 0.02)
        return sum(near) / len(near), len(near)

    plain = pred.furnish_many(partial, seed=3)
    pred.wall_snap = {"categories": cats, "max_gap": 10.0, "slide": 0.5}
    snapped = pred.furnish_many(partial, seed=3)
    (share0, n0), (share1, n1) = against(plain), against(snapped)
    assert n0 > 10 and n1 >= n0 and share1 > share0 + 0.3, (share0, share1)
    for inp, a, b in zip(partial, plain, snapped, strict=True):
        k = len(inp.objects)
        assert [o.model_dump() for o in b.objects[:k]] == [o.model_dump() for o in inp.objects]
        # the recorded raw poses are those of the unsnapped sample (same seed, same network)
        ra, rb = raw_scene(a), raw_scene(b)
        pose = lambda s: sorted((o.label, o.position, o.yaw) for o in s.objects)  # noqa: E731
        assert pose(ra) == pose(rb)


def test_checkpoint_snapping_settings_are_read(tmp_path):
    from sgpredict.checkpoints import save_checkpoint

    pred = _tiny_predictor()
    config = {
        "kind": "objects",
        "model": pred.model.cfg.to_dict(),
        "bounds": pred.bounds.to_dict(),
        "wall_snap": {"categories": ["wardrobe"], "max_gap": 0.5, "slide": 0.0},
        "centre_snap": {"categories": ["ceiling_lamp"], "max_distance": 1.0},
    }
    save_checkpoint(tmp_path / "o.pt", pred.model.state_dict(), config, {})
    loaded = ObjectPredictor.from_checkpoint(tmp_path / "o.pt")
    assert loaded.wall_snap == {"categories": ["wardrobe"], "max_gap": 0.5, "slide": 0.0}
    assert loaded.centre_snap == {"categories": ["ceiling_lamp"], "max_distance": 1.0}
    del config["wall_snap"], config["centre_snap"]
    save_checkpoint(tmp_path / "o.pt", pred.model.state_dict(), config, {})
    bare = ObjectPredictor.from_checkpoint(tmp_path / "o.pt")
    assert bare.wall_snap is None and bare.centre_snap is None
