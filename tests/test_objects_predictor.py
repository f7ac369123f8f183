"""Tests of ObjectPredictor: completion around observed objects, full rooms, empty rooms,
decoding into valid scene-graph objects, checkpoints."""

from __future__ import annotations

import pytest
import torch

from sgpredict.checkpoints import save_checkpoint
from sgpredict.errors import InputError
from sgpredict.models.object_denoiser import ObjectDenoiserConfig
from sgpredict.objects.encoding import MAX_OBJECTS, ObjectBounds
from sgpredict.objects.model import ObjectLayoutDiffusion, ObjectModelConfig
from sgpredict.objects.predictor import ObjectPredictor, default_checkpoint
from sgpredict.objects.toy import toy_scene, toy_scenes
from sgpredict.schema import Room, SceneGraph, SceneObject, check_scene
from sgpredict.vocab import OBJECT_LABELS


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: the test machine is small and shared (threads would contend)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY = ObjectModelConfig(
    denoiser=ObjectDenoiserConfig(
        width=32, cond_width=16, layers=2, heads=2, ffn=64, pointnet_width=32, dropout=0.0
    ),
    num_steps=100,
    sample_steps=8,
)


@pytest.fixture(scope="module")
def predictor() -> ObjectPredictor:
    torch.manual_seed(0)
    model = ObjectLayoutDiffusion(TINY)
    # Random (untrained) weights, perturbed so that the outputs depend on the inputs.
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return ObjectPredictor(model, ObjectBounds.fit(toy_scenes(4)))


def _valid(scene: SceneGraph) -> None:
    again = SceneGraph.model_validate(scene.model_dump(mode="json"))  # schema round trip
    assert check_scene(again) == []
    rooms = scene.room_by_id()
    for obj in scene.objects:
        assert obj.room in rooms
        assert obj.label in OBJECT_LABELS
        assert min(obj.size) > 0


def test_completion_returns_observed_objects_unchanged(predictor):
    cases = 0
    for seed in range(4):
        scene = toy_scene(4, seed=seed)
        # Observe a varying subset of each room's objects.
        kept = [o for k, o in enumerate(scene.objects) if (k + seed) % 3 != 0]
        partial = scene.model_copy(update={"objects": kept})
        out = predictor.furnish(partial, seed=seed)
        before = [o.model_dump() for o in partial.objects]
        assert [o.model_dump() for o in out.objects[: len(before)]] == before
        new = out.objects[len(before) :]
        assert all(o.status == "predicted" for o in new)
        assert all(o.id.startswith(f"{o.room}_p") for o in new)
        assert len({o.id for o in out.objects}) == len(out.objects)
        for room in partial.rooms:
            assert len(out.objects_in(room.id)) <= MAX_OBJECTS
        _valid(out)
        # The input is not modified in place.
        assert [o.model_dump() for o in partial.objects] == before
        cases += 1
    assert cases == 4


def test_full_room_gets_nothing_new(predictor):
    scene = toy_scene(2, seed=1, furnished=False)
    full_room = scene.rooms[0]
    x0, y0 = full_room.polygon[0]
    objs = [
        SceneObject(
            id=f"f{i}",
            room=full_room.id,
            label="shelf",
            position=(x0 + 0.5, y0 + 0.5, 0.5),
            size=(0.4, 0.4, 1.0),
        )
        for i in range(MAX_OBJECTS)
    ]
    scene = scene.model_copy(update={"objects": objs})
    out = predictor.furnish(scene, seed=0)
    assert [o.model_dump() for o in out.objects_in(full_room.id)] == [o.model_dump() for o in objs]
    assert len(out.objects_in(scene.rooms[1].id)) > 0  # the other (empty) room is furnished


def test_empty_rooms_get_valid_objects_and_results_are_seeded(predictor):
    scene = toy_scene(3, seed=2, furnished=False)
    scene.rooms.append(Room(id="unknown", label=None, polygon=[(0, -5), (3, -5), (3, -2), (0, -2)]))
    out = predictor.furnish(scene, seed=3)
    assert len(out.objects) > 0
    assert out.objects_in("unknown") == []  # no category: not furnished
    for room in scene.rooms[:3]:
        assert len(out.objects_in(room.id)) > 0
    _valid(out)
    again = predictor.furnish(scene, seed=3)
    assert [o.model_dump() for o in again.objects] == [o.model_dump() for o in out.objects]
    other = predictor.furnish(scene, seed=4)
    assert [o.model_dump() for o in other.objects] != [o.model_dump() for o in out.objects]


def test_rooms_argument_limits_furnishing(predictor):
    scene = toy_scene(3, seed=0, furnished=False)
    out = predictor.furnish(scene, seed=0, rooms=[scene.rooms[1].id], steps=4)
    assert {o.room for o in out.objects} == {scene.rooms[1].id}
    with pytest.raises(InputError):
        predictor.furnish(scene, rooms=["nope"])


def test_checkpoint_round_trip(tmp_path, predictor):
    path = tmp_path / "objects.pt"
    config = {"kind": "objects", "model": TINY.to_dict(), "bounds": predictor.bounds.to_dict()}
    save_checkpoint(path, predictor.model.state_dict(), config, {"note": "test"})
    loaded = ObjectPredictor.from_checkpoint(path)
    scene = toy_scene(2, seed=0, furnished=False)
    a = predictor.furnish(scene, seed=1)
    b = loaded.furnish(scene, seed=1)
    assert [o.model_dump() for o in a.objects] == [o.model_dump() for o in b.objects]
    assert loaded.meta == {"note": "test"}
    save_checkpoint(path, predictor.model.state_dict(), {**config, "kind": "rooms"})
    with pytest.raises(InputError):
        ObjectPredictor.from_checkpoint(path)
    with pytest.raises(InputError):
        ObjectPredictor.from_checkpoint(tmp_path / "missing.pt")


def test_bundled_checkpoint_furnishes_a_scene():
    if not default_checkpoint().is_file():
        pytest.skip("bundled checkpoints/objects.pt not present")
    assert default_checkpoint().stat().st_size < 5_000_000
    predictor = ObjectPredictor.from_checkpoint()
    scene = toy_scene(2, seed=0, furnished=False)
    out = predictor.furnish(scene, seed=0, steps=10)
    _valid(out)


def test_furnish_many_matches_furnish_for_one_scene_and_keeps_observed(predictor):
    scenes = [toy_scene(2, seed=s, scene_id=f"s{s}") for s in range(3)]
    scenes[1] = scenes[1].model_copy(update={"objects": scenes[1].objects[:3]})
    one = predictor.furnish(scenes[1], seed=5)
    many = predictor.furnish_many([scenes[1]], seed=5)[0]
    assert [o.model_dump() for o in one.objects] == [o.model_dump() for o in many.objects]
    outs = predictor.furnish_many(scenes, seed=5, batch_rooms=3)
    for scene, out in zip(scenes, outs, strict=True):
        n = len(scene.objects)
        assert [o.model_dump() for o in out.objects[:n]] == [o.model_dump() for o in scene.objects]
        _valid(out)
