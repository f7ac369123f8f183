"""Tests of the object-layer encoding (room frame, slots, scaling, augmentation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sgpredict.objects.encoding import (
    EMPTY,
    MAX_OBJECTS,
    NUM_BOUNDARY_POINTS,
    ObjectBounds,
    augment_batch,
    collate,
    decode_slots,
    encode_room,
    room_origin,
)
from sgpredict.objects.toy import toy_scene, toy_scenes
from sgpredict.schema import Room, SceneObject
from sgpredict.vocab import OBJECT_INDEX, ROOM_INDEX


@pytest.fixture(scope="module")
def bounds() -> ObjectBounds:
    return ObjectBounds.fit(toy_scenes(6))


def test_bounds_cover_training_rooms_and_round_trip(bounds):
    scenes = toy_scenes(6)
    for scene in scenes:
        for room in scene.rooms:
            enc = encode_room(room, scene.objects_in(room.id), bounds)
            assert np.abs(enc.geometry).max() <= 1.0 + 1e-5
            assert np.abs(enc.boundary[:, :2]).max() <= 1.0 + 1e-5
    again = ObjectBounds.from_dict(bounds.to_dict())
    assert again == bounds
    with pytest.raises(ValueError):
        ObjectBounds.fit([toy_scene(2, furnished=False)])


def test_encode_layout_and_decode_round_trip(bounds):
    scene = toy_scene(2, seed=3)
    room = scene.rooms[0]
    objs = scene.objects_in(room.id)
    enc = encode_room(room, objs, bounds)
    k = len(objs)
    assert enc.labels.shape == (MAX_OBJECTS,) and enc.geometry.shape == (MAX_OBJECTS, 8)
    assert enc.boundary.shape == (NUM_BOUNDARY_POINTS, 4)
    assert enc.present[:k].all() and not enc.present[k:].any()
    assert (enc.labels[k:] == EMPTY).all() and (enc.geometry[k:] == 0).all()
    assert list(enc.labels[:k]) == [OBJECT_INDEX[o.label] for o in objs]
    assert enc.room_label == ROOM_INDEX[room.label]
    # The room frame puts the polygon centroid at the origin (a rectangle's boundary points
    # average to its centroid).
    ox, oy, _ = room_origin(room)
    assert (ox, oy) != (0.0, 0.0)
    assert np.abs(enc.boundary[:, :2].mean(axis=0) * bounds.xy_extent).max() < 0.05
    # Decoding (by labels) gives back the objects in the world frame.
    decoded = decode_slots(None, enc.labels, enc.geometry, room, bounds)
    assert len(decoded) == k
    for (label, pos, size, yaw), obj in zip(decoded, objs, strict=True):
        assert label == obj.label
        assert np.allclose(pos, obj.position, atol=1e-4)
        assert np.allclose(size, obj.size, atol=1e-4)
        assert math.isclose(math.cos(yaw), math.cos(obj.yaw), abs_tol=1e-5)
        assert math.isclose(math.sin(yaw), math.sin(obj.yaw), abs_tol=1e-5)


def test_decode_empty_rule_and_positive_sizes(bounds):
    room = Room(id="R", label="bedroom", polygon=[(0, 0), (4, 0), (4, 3), (0, 3)])
    probs = np.full((3, 32), 0.01)
    probs[0, EMPTY] = 0.5  # empty beats every class -> dropped
    probs[1, OBJECT_INDEX["sofa"]] = 0.5  # sofa
    probs[2, EMPTY] = 0.3
    probs[2, OBJECT_INDEX["desk"]] = 0.3  # tie: empty wins (empty >= every class)
    geometry = np.zeros((3, 8), dtype=np.float32)
    geometry[:, 3:6] = -5.0  # far below the size range: clipped, stays positive
    geometry[:, 6] = 0.0
    geometry[:, 7] = 1.0  # yaw = 90 degrees
    labels = np.array([EMPTY, 0, 0])
    out = decode_slots(probs, labels, geometry, room, bounds)
    assert [o[0] for o in out] == ["sofa"]
    assert all(s > 0 for s in out[0][2])
    assert math.isclose(out[0][3], math.pi / 2, abs_tol=1e-6)


def test_more_than_m_objects_are_truncated(bounds):
    room = Room(id="R", label="storage", polygon=[(0, 0), (6, 0), (6, 6), (0, 6)])
    objs = [
        SceneObject(id=f"o{i}", room="R", label="shelf", position=(1, 1, 0.5), size=(1, 1, 1))
        for i in range(MAX_OBJECTS + 4)
    ]
    enc = encode_room(room, objs, bounds)
    assert enc.present.all()


def test_augment_batch_permutes_and_rotates_consistently(bounds):
    scene = toy_scene(4, seed=1)
    rooms = [encode_room(r, scene.objects_in(r.id), bounds) for r in scene.rooms]
    batch = collate(rooms)
    g = torch.Generator().manual_seed(0)
    out = augment_batch(batch, g)
    for b in range(len(rooms)):
        # Same multiset of classes; padding stays zero; shapes unchanged.
        assert sorted(out["labels"][b].tolist()) == sorted(batch["labels"][b].tolist())
        assert (out["geometry"][b][~out["present"][b]] == 0).all()
        assert out["present"][b].sum() == batch["present"][b].sum()
        # Rotation preserves distances to the origin, sizes and unit (cos, sin).
        pb = batch["present"][b]
        po = out["present"][b]
        r_in = sorted(batch["geometry"][b][pb][:, :2].norm(dim=1).tolist())
        r_out = sorted(out["geometry"][b][po][:, :2].norm(dim=1).tolist())
        assert np.allclose(r_in, r_out, atol=1e-5)
        assert np.allclose(
            sorted(batch["geometry"][b][pb][:, 3].tolist()),
            sorted(out["geometry"][b][po][:, 3].tolist()),
        )
        assert torch.allclose(out["geometry"][b][po][:, 6:8].norm(dim=1), torch.ones(int(po.sum())))
    # With 4 rooms and a fixed seed at least one room is turned: boundaries differ.
    assert not torch.allclose(out["boundary"], batch["boundary"])


def test_room_scaling_spans_the_room_and_round_trips(bounds):
    from sgpredict.objects.encoding import room_extent

    per_room = bounds.with_xy_mode("room")
    assert ObjectBounds.from_dict(per_room.to_dict()) == per_room
    with pytest.raises(ValueError):
        bounds.with_xy_mode("world")
    scene = toy_scene(2, seed=3)
    room = scene.rooms[0]
    objs = scene.objects_in(room.id)
    a = encode_room(room, objs, bounds)
    b = encode_room(room, objs, per_room)
    k = len(objs)
    # floor positions are divided by the room's half-extent instead of the dataset's
    ratio = bounds.xy_extent / room_extent(room)
    assert ratio > 1.0
    assert np.allclose(b.geometry[:k, :2], a.geometry[:k, :2] * ratio, atol=1e-4)
    assert np.allclose(b.geometry[:k, 2:], a.geometry[:k, 2:], atol=1e-6)
    assert np.allclose(b.boundary, a.boundary)  # the network still sees the room's size
    assert np.abs(b.geometry[:k, :2]).max() <= 1.25
    decoded = decode_slots(None, b.labels, b.geometry, room, per_room)
    for (_, pos, _, _), obj in zip(decoded, objs, strict=True):
        assert np.allclose(pos, obj.position, atol=1e-4)
