"""Tests of the frequency baseline of the object layer."""

from __future__ import annotations

from shapely.geometry import Point, Polygon

from sgpredict.objects.baseline import FrequencyBaseline
from sgpredict.objects.toy import toy_scene, toy_scenes
from sgpredict.schema import check_scene


def test_baseline_samples_training_classes_inside_rooms():
    train = toy_scenes(5)
    base = FrequencyBaseline.fit(train)
    seen = {
        room.label: {
            o.label
            for s in train
            for o in s.objects
            if o.room in {r.id for r in s.rooms if r.label == room.label}
        }
        for room in train[0].rooms
    }
    scene = toy_scene(4, seed=9, furnished=False)
    out = base.furnish(scene, seed=0)
    assert check_scene(out) == []
    rooms = out.room_by_id()
    for room in scene.rooms:
        objs = out.objects_in(room.id)
        assert len(objs) in set(base.counts[room.label])
        assert {o.label for o in objs} <= seen[room.label]
        for o in objs:
            assert Polygon(rooms[o.room].polygon).contains(Point(o.position[:2]))
            assert o.status == "predicted"
    again = base.furnish(scene, seed=0)
    assert [o.model_dump() for o in again.objects] == [o.model_dump() for o in out.objects]
    restored = FrequencyBaseline.from_dict(base.to_dict())
    same = restored.furnish(scene, seed=0)
    assert [o.model_dump() for o in same.objects] == [o.model_dump() for o in out.objects]


def test_baseline_keeps_observed_objects():
    base = FrequencyBaseline.fit(toy_scenes(3))
    scene = toy_scene(2, seed=4)
    out = base.furnish(scene, seed=1)
    assert [o.model_dump() for o in out.objects[: len(scene.objects)]] == [
        o.model_dump() for o in scene.objects
    ]
    # Toy rooms hold as many objects as training rooms: nothing to add.
    assert len(out.objects) == len(scene.objects)
