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
