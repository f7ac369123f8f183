"""Room slots: encoding, rotation augmentation, padding, edges."""

from __future__ import annotations

import numpy as np
import torch

from sgpredict.rooms.encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    MAX_ROOMS,
    collate,
    encode_scene,
    rotate90,
    symmetric_from_upper,
    upper_triangle,
)
from sgpredict.schema import Connection, Room, SceneGraph
from sgpredict.vocab import ROOM_INDEX

from .box_codec import BoxCodec


def small_scene() -> SceneGraph:
    rooms = [
        Room(id="a", label="kitchen", polygon=[(0, 0), (4, 0), (4, 3), (0, 3)]),
        Room(id="b", label="bedroom", polygon=[(4, 0), (10, 0), (10, 5), (4, 5)]),
        Room(id="c", label="hallway", polygon=[(0, 3), (4, 3), (4, 5), (0, 5)]),
    ]
    conns = [Connection(source="a", target="c"), Connection(source="b", target="c")]
    return SceneGraph(rooms=rooms, connections=conns)


def test_encode_centres_scene_and_scales_centres():
    enc = encode_scene(small_scene(), BoxCodec(4))
    assert np.allclose(enc.origin, [5.0, 2.5])  # bounding-box centre of all rooms
    # Room a's box centre (2, 1.5) relative to the origin, divided by the metric scale.
    assert np.allclose(enc.centres[0, 0], np.array([-3.0, -1.0]) / CENTRE_SCALE)
    assert enc.labels.tolist() == [
        ROOM_INDEX["kitchen"],
        ROOM_INDEX["bedroom"],
        ROOM_INDEX["hallway"],
    ]
    assert enc.edges.tolist() == [[0, 0, 1], [0, 0, 1], [1, 1, 0]]


def test_rotations_rotate_centres_and_re_encode_shapes():
    enc = encode_scene(small_scene(), BoxCodec(4), rotations=(0, 1, 2, 3))
    for r in range(4):
        assert np.allclose(enc.centres[r], rotate90(enc.centres[0], r), atol=1e-6)
    # A 90-degree turn swaps the box's width and height codes.
    assert np.allclose(enc.codes[1, :, 0], enc.codes[0, :, 1])
    assert np.allclose(enc.codes[1, :, 1], enc.codes[0, :, 0])
    assert np.allclose(enc.codes[2], enc.codes[0])


def test_collate_pads_with_empty_slots_and_zero_geometry():
    enc = encode_scene(small_scene(), BoxCodec(4), rotations=(0, 1))
    batch = collate([enc, enc], rotation_index=[0, 1])
    assert batch.labels.shape == (2, MAX_ROOMS)
    assert torch.all(batch.labels[:, 3:] == EMPTY_LABEL)
    assert torch.all(batch.centres[:, 3:] == 0) and torch.all(batch.codes[:, 3:] == 0)
    assert torch.all(batch.edges[:, 3:] == 0) and torch.all(batch.edges[:, :, 3:] == 0)
    assert batch.occupied.sum(dim=1).tolist() == [3, 3]
    assert torch.equal(batch.edges, batch.edges.transpose(1, 2))
    assert not torch.allclose(batch.centres[0], batch.centres[1])  # second one rotated


def test_collate_permutation_moves_everything_together():
    enc = encode_scene(small_scene(), BoxCodec(4))
    perm = np.random.default_rng(0).permutation(MAX_ROOMS)
    plain, shuffled = collate([enc]), collate([enc], permutations=[perm])
    assert torch.equal(shuffled.labels[0], plain.labels[0, perm])
    assert torch.equal(shuffled.edges[0], plain.edges[0][perm][:, perm])
    assert torch.equal(shuffled.occupied[0], plain.occupied[0, perm])


def test_upper_triangle_round_trip():
    n = 5
    rows, cols = upper_triangle(n)
    vals = torch.arange(1, len(rows) + 1)[None]  # (1, 10)
    full = symmetric_from_upper(vals, n)
    assert torch.equal(full[0], full[0].T)
    assert torch.all(torch.diagonal(full[0]) == 0)
    assert torch.equal(full[0, rows, cols], vals[0])
