"""Zero-shot completion: observed rooms unchanged, partial rooms covered, masks respected."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import torch
from shapely.geometry import Polygon

from sgpredict.errors import InputError
from sgpredict.rooms.conditioning import (
    covering_union,
    fit_to_seen,
    known_edge_mask,
    prepare_condition,
)
from sgpredict.rooms.encoding import upper_triangle
from sgpredict.rooms.predictor import RoomPredictor
from sgpredict.schema import Connection, Room, SceneGraph, SceneObject, check_scene
from sgpredict.vocab import ROOM_INDEX

from .box_codec import BoxCodec, box_points_to_polygon
from .test_rooms_model import tiny_model


def partial_scene() -> SceneGraph:
    rooms = [
        Room(id="k", label="kitchen", polygon=[(0, 0), (4, 0), (4, 3), (0, 3)], floor_height=0.0),
        Room(id="b", label=None, polygon=[(4, 0), (10, 0), (10, 5), (4, 5)]),
        Room(id="h", label="hallway", polygon=[(0, 3), (2, 3), (2, 5), (0, 5)], status="partial"),
        Room(id="p", label=None, polygon=[(10, 0), (11, 0), (11, 2), (10, 2)], status="partial"),
    ]
    conns = [Connection(source="k", target="h"), Connection(source="b", target="p")]
    objects = [
        SceneObject(id="o1", room="k", label="stove", position=(1, 1, 0.4), size=(0.6, 0.6, 0.8))
    ]
    return SceneGraph(rooms=rooms, connections=conns, objects=objects, metadata={"src": "t"})


@pytest.fixture(params=["cont-label-disc-edge", "disc-label-cont-edge"])
def predictor(request) -> RoomPredictor:
    torch.set_num_threads(1)
    model = tiny_model(request.param)
    return RoomPredictor(model, BoxCodec(4), to_polygon=box_points_to_polygon, default_steps=12)


def test_completion_keeps_observed_and_covers_partial(predictor):
    scene = partial_scene()
    outs = predictor.complete(scene, num_samples=3, seed=1)
    assert len(outs) == 3
    for out in outs:
        assert not check_scene(out)
        by_id = out.room_by_id()
        # Observed rooms: verbatim (a null label is filled with a real category).
        assert by_id["k"] == scene.rooms[0]
        b = by_id["b"]
        assert b.polygon == scene.rooms[1].polygon and b.status == "observed"
        assert b.label in ROOM_INDEX
        # Partial rooms: cover what was seen, keep ids and known labels, status predicted.
        for i, rid in ((2, "h"), (3, "p")):
            room = by_id[rid]
            seen = Polygon(scene.rooms[i].polygon)
            final = Polygon(room.polygon)
            assert final.intersection(seen).area >= 0.99 * seen.area
            assert room.status == "predicted"
            assert room.observed_polygon == scene.rooms[i].polygon
        assert by_id["h"].label == "hallway"
        assert by_id["p"].label in ROOM_INDEX
        # Observed connections kept as they were; new ones are predicted.
        assert out.connections[:2] == scene.connections
        assert all(c.status == "predicted" for c in out.connections[2:])
        # Objects pass through untouched; metadata kept and extended.
        assert out.objects == scene.objects
        assert out.metadata["src"] == "t" and "room_predictor" in out.metadata
        new = [r for r in out.rooms if r.id not in {"k", "b", "h", "p"}]
        assert all(r.status == "predicted" and r.label in ROOM_INDEX for r in new)


def test_predicted_rooms_stay_out_of_observed_space(predictor):
    scene = partial_scene()
    seen = {r.id: Polygon(r.polygon) for r in scene.rooms}
    for out in predictor.complete(scene, num_samples=4, seed=2):
        for room in out.rooms:
            if room.status != "predicted":
                continue
            g = Polygon(room.polygon)
            for rid, other in seen.items():
                if rid != room.id:
                    assert g.intersection(other).area <= 1e-6 * max(g.area, 1.0)


def test_complete_many_batches_scenes_with_the_same_guarantees(predictor):
    a, b = partial_scene(), partial_scene()
    b.rooms = b.rooms[:2]  # a second scene without partial rooms
    b.connections = []
    outs = predictor.complete_many([a, b, a], seed=0, batch_size=2)
    assert len(outs) == 3
    for inp, out in zip([a, b, a], outs, strict=True):
        by_id = out.room_by_id()
        assert by_id["k"] == inp.rooms[0]
        for room in inp.rooms:
            if room.status == "partial":
                seen = Polygon(room.polygon)
                got = Polygon(by_id[room.id].polygon)
                assert got.intersection(seen).area >= 0.99 * seen.area
        assert not check_scene(out)


def test_completion_is_seeded(predictor):
    a = predictor.complete(partial_scene(), num_samples=2, seed=5)
    b = predictor.complete(partial_scene(), num_samples=2, seed=5)
    for x, y in zip(a, b, strict=True):
        assert x.rooms == y.rooms and x.connections == y.connections


def test_known_parts_are_fixed_in_the_final_sample(predictor):
    prep = prepare_condition(partial_scene(), predictor.codec, predictor.max_rooms,
                             predictor.model.geometry_dim)  # fmt: skip
    cond = prep.condition(4, predictor.codec, predictor.to_polygon, predictor.rho_steps)
    out = predictor.model.sample(4, steps=8, generator=torch.Generator().manual_seed(0),
                                 condition=cond)  # fmt: skip
    known = cond.known_rooms
    assert torch.allclose(out.geometry[known], cond.geometry0[known])
    lab = cond.known_labels
    assert torch.equal(out.labels[lab], cond.labels0[lab])
    rows, cols = upper_triangle(predictor.max_rooms)
    sampled = out.edges[:, rows, cols]
    assert torch.equal(sampled[cond.known_edges], cond.edges0[cond.known_edges])


def test_covering_union_always_contains_the_seen_part():
    seen = [(0, 0), (2, 0), (2, 2), (0, 2)]
    far = [(10, 10), (14, 10), (14, 13), (10, 13)]  # disjoint: moved onto the seen part
    out = Polygon(covering_union(far, seen))
    assert out.contains(Polygon(seen).buffer(-1e-6))
    assert out.area > 4.0
    assert Polygon(covering_union(None, seen)).equals(Polygon(seen))


def test_covering_union_shifts_a_decoded_rectangle_onto_the_seen_part():
    seen = [(0, 0), (2, 0), (2, 2), (0, 2)]
    # 4 x 2, misplaced by (1, 1): shifted back, not grown into an L-shape
    out = Polygon(covering_union([(1, 1), (5, 1), (5, 3), (1, 3)], seen))
    assert abs(out.area - 8.0) < 1e-6
    assert out.equals(Polygon([(0, 0), (4, 0), (4, 2), (0, 2)]))
    # narrower than the seen part along x: centred on it there, the union covers the rest
    out = Polygon(covering_union([(5, 0.5), (6, 0.5), (6, 1.5), (5, 1.5)], seen))
    assert out.contains(Polygon(seen).buffer(-1e-6))
    assert abs(out.area - 4.0) < 1e-6


def test_covering_union_continues_a_partial_room_away_from_the_rooms_beside_it():
    # a 2 x 2 seen part at the left wall of a 2 x 2 observed room; the decoded room is 4 m
    # wide and placed over the observed room: it goes to the other side of the seen part
    seen = [(0, 0), (2, 0), (2, 2), (0, 2)]
    beside = shapely.box(2, 0, 4, 2)
    decoded = [(0.5, 0), (4.5, 0), (4.5, 2), (0.5, 2)]
    assert _same(Polygon(covering_union(decoded, seen)), Polygon([(0, 0), (4, 0), (4, 2), (0, 2)]))
    out = Polygon(covering_union(decoded, seen, avoid=beside))
    assert _same(out, Polygon([(-2, 0), (2, 0), (2, 2), (-2, 2)]))
    # with room on neither side it stays where the least shift puts it
    boxed = shapely.union_all([beside, shapely.box(-4, 0, 0, 2)])
    least = Polygon(covering_union(decoded, seen))
    assert _same(Polygon(covering_union(decoded, seen, avoid=boxed)), least)


def test_prepared_condition_gives_each_partial_room_the_other_input_rooms():
    scene = partial_scene()
    prep = prepare_condition(scene, BoxCodec(4), 12, 6)
    partial = [i for i, r in enumerate(scene.rooms) if r.status == "partial"]
    assert sorted(prep.others_local) == partial
    for i in partial:
        others = [Polygon(np.asarray(r.polygon) - prep.origin) for j, r in enumerate(scene.rooms)
                  if j != i]  # fmt: skip
        assert prep.others_local[i].symmetric_difference(shapely.union_all(others)).area < 1e-9


def _same(a: Polygon, b: Polygon) -> bool:
    return a.symmetric_difference(b).area < 1e-9


def test_fit_to_seen_stretches_a_room_narrower_than_its_seen_part():
    seen = [(0, 0), (3, 0), (3, 2), (0, 2)]
    # 2.6 m wide (narrower than the 3 m seen) and 4 m tall, far away: shifted, then stretched
    # along x to the seen part's extent, so the union adds no steps on either side
    out = Polygon(fit_to_seen(np.array([(5, 5), (7.6, 5), (7.6, 9), (5, 9)], float), seen))
    assert _same(out, Polygon([(0, 0), (3, 0), (3, 4), (0, 4)]))
    assert _same(Polygon(covering_union([(5, 5), (7.6, 5), (7.6, 9), (5, 9)], seen)), out)


def test_fit_to_seen_snaps_walls_near_the_seen_walls_only():
    seen = [(0, 0), (3, 0), (3, 2), (0, 2)]
    decoded = np.array([(-0.2, -0.1), (4.5, -0.1), (4.5, 2.25), (-0.2, 2.25)])
    out = Polygon(fit_to_seen(decoded, seen))
    # walls 0.1-0.25 m off the seen walls move onto them; the 1.5 m extension stays
    assert _same(out, Polygon([(0, 0), (4.5, 0), (4.5, 2), (0, 2)]))
    # without snapping the decoded rectangle is only shifted (it already holds the seen part)
    assert _same(Polygon(fit_to_seen(decoded, seen, snap=0)), Polygon(decoded))
    # a slanted (non-rectilinear) outline is only shifted: neither snapped nor stretched
    slanted = np.array([(-0.2, -0.1), (4.5, -0.1), (4.5, 2.25), (-0.2, 2.6)])
    assert _same(Polygon(fit_to_seen(slanted, seen)), Polygon(slanted))
    narrow_slanted = np.array([(0.5, -0.1), (2.5, -0.1), (2.5, 2.25), (0.5, 2.6)])
    assert _same(Polygon(fit_to_seen(narrow_slanted, seen)), Polygon(narrow_slanted))


def test_fit_to_seen_keeps_every_union_covering_the_seen_part():
    rng = np.random.default_rng(0)
    seen = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])  # an L
    for _ in range(50):
        lo = rng.uniform(-3, 3, 2)
        box = np.array([lo, lo + (rng.uniform(0.5, 4), 0), lo + rng.uniform(0.5, 4, 2)])
        decoded = np.array([box[0], (box[2][0], box[0][1]), box[2], (box[0][0], box[2][1])])
        out = Polygon(covering_union(decoded, list(seen.exterior.coords)[:-1]))
        assert out.is_valid and out.contains(seen.buffer(-1e-6))


def test_known_edge_mask_rules():
    status = ["observed", "observed", "partial", "free"]
    known, value = known_edge_mask(status, {frozenset((1, 2))}, 4)
    rows, cols = upper_triangle(4)
    table = {
        (int(r), int(c)): (bool(k), int(v))
        for r, c, k, v in zip(rows, cols, known, value, strict=True)
    }
    assert table[(0, 1)] == (True, 0)  # two observed rooms, not connected: known absent
    assert table[(1, 2)] == (True, 1)  # observed connection to a partial room: known present
    assert table[(0, 2)][0] is False  # observed-partial without connection: predicted
    assert table[(2, 3)][0] is False and table[(0, 3)][0] is False


def test_too_many_rooms_is_an_input_error(predictor):
    rooms = [
        Room(id=f"r{i}", label="bedroom", polygon=[(i, 0), (i + 1, 0), (i + 1, 1), (i, 1)])
        for i in range(predictor.max_rooms + 1)
    ]
    with pytest.raises(InputError, match="at most 22"):
        predictor.complete(SceneGraph(rooms=rooms))


def test_empty_input_completes_like_generation(predictor):
    out = predictor.complete(SceneGraph(), num_samples=1, seed=0)[0]
    assert not check_scene(out)
    assert all(r.status == "predicted" for r in out.rooms)


def test_works_with_the_shape_autoencoder_codec():
    # Interface check with the real codec class (an untrained tiny autoencoder, box outlines).
    from sgpredict.models.shape_ae import ShapeAEConfig, ShapeAutoencoder
    from sgpredict.rooms.shape_codec import ShapeCodec

    torch.manual_seed(0)
    ae = ShapeAutoencoder(
        ShapeAEConfig(
            latent_dim=4,
            num_output_points=32,
            point_widths=[8, 16],
            encoder_head=16,
            decoder_widths=[16],
        )  # fmt: skip
    )
    codec = ShapeCodec(ae, num_input_points=32)
    pred = RoomPredictor(tiny_model("disc-label-disc-edge"), codec, default_steps=4)
    pred.to_polygon = pred.union_polygon = (
        box_points_to_polygon  # keep the test fast: no MIQP on random shapes
    )
    out = pred.complete(partial_scene(), num_samples=1, seed=0)[0]
    by_id = out.room_by_id()
    assert by_id["k"] == partial_scene().rooms[0]
    seen = Polygon(partial_scene().rooms[2].polygon)
    assert Polygon(by_id["h"].polygon).intersection(seen).area >= 0.99 * seen.area
