"""The synthetic apartment generator: determinism, validity, geometry and furniture rules."""

from __future__ import annotations

import math
from collections import defaultdict

import pytest
from shapely.geometry import Polygon, box

from sgpredict.data.layout import DOOR_MIN_WALL, shared_wall
from sgpredict.data.synth import generate_scene, generate_scenes, scene_rng
from sgpredict.io.json import dumps_scene, parse_scene
from sgpredict.schema import check_scene
from sgpredict.vocab import OBJECT_LABELS, ROOM_LABELS

N = 200


@pytest.fixture(scope="module")
def scenes():
    return list(generate_scenes(N, seed=7))


def _footprint(o):
    """Axis-aligned footprint of an object whose yaw is a multiple of 90 degrees."""
    c, s = abs(math.cos(o.yaw)), abs(math.sin(o.yaw))
    hx = 0.5 * (o.size[0] * c + o.size[1] * s)
    hy = 0.5 * (o.size[0] * s + o.size[1] * c)
    return box(o.position[0] - hx, o.position[1] - hy, o.position[0] + hx, o.position[1] + hy)


def test_same_seed_same_scenes_and_scene_depends_only_on_seed_and_index():
    a = [dumps_scene(s) for s in generate_scenes(6, seed=3)]
    b = [dumps_scene(s) for s in generate_scenes(6, seed=3)]
    assert a == b
    # scene 4 alone, without generating 0..3 first
    assert dumps_scene(generate_scene(scene_rng(3, 4), index=4, seed=3)) == a[4]
    # resuming from index 2 gives the same scenes 2..5
    assert [dumps_scene(s) for s in generate_scenes(4, seed=3, start=2)] == a[2:]
    # two worker processes give the same scenes in the same order
    assert [dumps_scene(s) for s in generate_scenes(6, seed=3, workers=2)] == a
    other = [dumps_scene(s) for s in generate_scenes(6, seed=4)]
    assert other != a


def test_scenes_are_valid_and_round_trip(scenes):
    for s in scenes:
        assert check_scene(s) == []
        again = parse_scene(dumps_scene(s))
        assert dumps_scene(again) == dumps_scene(s)
        assert s.metadata["source"] == "synth" and s.metadata["seed"] == 7
    assert [s.metadata["index"] for s in scenes] == list(range(N))


def test_ids_labels_counts_and_heights(scenes):
    for s in scenes:
        assert 3 <= len(s.rooms) <= 22
        assert [r.id for r in s.rooms] == [f"R{i}" for i in range(len(s.rooms))]
        assert [o.id for o in s.objects] == [f"O{i}" for i in range(len(s.objects))]
        for r in s.rooms:
            assert r.label in ROOM_LABELS and r.status == "observed"
            assert r.floor_height == 0.0 and 2.6 <= r.ceiling_height <= 3.0
        for o in s.objects:
            assert o.label in OBJECT_LABELS
    labels = {r.label for s in scenes for r in s.rooms}
    assert {"living_dining_room", "kitchen", "bathroom", "master_bedroom", "balcony"} <= labels


def test_rooms_are_manhattan_tile_without_overlap_and_fit_the_window(scenes):
    shapes = defaultdict(int)
    fits = 0
    for s in scenes:
        polys = [Polygon(r.polygon) for r in s.rooms]
        for r, p in zip(s.rooms, polys, strict=True):
            assert p.is_valid
            pts = r.polygon
            for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
                assert x0 == x1 or y0 == y1, "edge not axis-aligned"
            minx, miny, maxx, maxy = p.bounds
            assert max(maxx - minx, maxy - miny) <= 12.0 + 1e-9
            shapes[len(pts)] += 1
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].intersection(polys[j]).area < 1e-6
        xs = [x for r in s.rooms for x, _ in r.polygon]
        ys = [y for r in s.rooms for _, y in r.polygon]
        fits += max(xs) - min(xs) <= 12.0 and max(ys) - min(ys) <= 12.0
    assert fits >= 0.97 * len(scenes)
    assert shapes[4] > 0 and shapes[6] > 0 and sum(v for k, v in shapes.items() if k >= 8) > 0


def test_doors_need_a_shared_wall_and_every_room_is_reachable(scenes):
    for s in scenes:
        polys = {r.id: Polygon(r.polygon) for r in s.rooms}
        adj = defaultdict(set)
        for c in s.connections:
            length, _ = shared_wall(polys[c.source], polys[c.target])
            assert length >= DOOR_MIN_WALL - 1e-9, (c.source, c.target, length)
            adj[c.source].add(c.target)
            adj[c.target].add(c.source)
        seen, stack = {"R0"}, ["R0"]
        while stack:
            for m in adj[stack.pop()]:
                if m not in seen:
                    seen.add(m)
                    stack.append(m)
        assert seen == set(polys)


def test_connectivity_follows_home_conventions(scenes):
    label_pairs = defaultdict(int)
    balcony_ok = bath_ok = baths = balconies = 0
    for s in scenes:
        lab = {r.id: r.label for r in s.rooms}
        nb = defaultdict(set)
        for c in s.connections:
            nb[c.source].add(lab[c.target])
            nb[c.target].add(lab[c.source])
            label_pairs[frozenset((lab[c.source], lab[c.target]))] += 1
        for r in s.rooms:
            if r.label == "bathroom":
                baths += 1
                bath_ok += bool(nb[r.id] & {"hallway", "master_bedroom", "bedroom", "kids_room"})
            if r.label == "balcony":
                balconies += 1
                balcony_ok += bool(
                    nb[r.id]
                    & {"living_room", "living_dining_room", "lounge", "master_bedroom", "bedroom"}
                )
    assert balcony_ok >= 0.9 * balconies
    assert bath_ok >= 0.6 * baths
    # kitchens open onto dining areas far more often than onto bedrooms
    kd = sum(
        label_pairs[frozenset(("kitchen", x))]
        for x in ("dining_room", "living_dining_room", "living_room")
    )
    kb = sum(label_pairs[frozenset(("kitchen", x))] for x in ("bedroom", "master_bedroom"))
    assert kd > 10 * max(1, kb)


def test_furniture_inside_rooms_not_overlapping_and_standing_on_the_floor(scenes):
    counts = []
    for s in scenes:
        rooms = {r.id: r for r in s.rooms}
        by_room = defaultdict(list)
        for o in s.objects:
            by_room[o.room].append(o)
            assert abs(math.sin(2 * o.yaw)) < 1e-9, "yaw must be a multiple of 90 degrees"
            fp = _footprint(o)
            assert Polygon(rooms[o.room].polygon).buffer(1e-6).contains(fp), o
            if o.label == "ceiling_lamp":
                top = o.position[2] + o.size[2] / 2
                assert rooms[o.room].ceiling_height - 0.1 < top <= rooms[o.room].ceiling_height
            else:
                assert o.position[2] == pytest.approx(o.size[2] / 2, abs=1e-3)
        for r in s.rooms:
            objs = [o for o in by_room[r.id] if o.label != "ceiling_lamp"]
            counts.append(len(by_room[r.id]))
            for i in range(len(objs)):
                for j in range(i + 1, len(objs)):
                    assert _footprint(objs[i]).intersection(_footprint(objs[j])).area < 1e-6
    assert max(counts) <= 21 and min(counts) == 0
    assert sum(counts) / len(counts) > 2


def test_beds_have_nightstands_and_face_into_the_room(scenes):
    beds = with_stand = 0
    for s in scenes:
        for r in s.rooms:
            objs = [o for o in s.objects if o.room == r.id]
            poly = Polygon(r.polygon)
            for o in objs:
                if o.label != "double_bed":
                    continue
                beds += 1
                with_stand += any(x.label == "nightstand" for x in objs)
                # the bed's back (local -y) touches a wall: its front points into the room
                fx, fy = -math.sin(o.yaw), math.cos(o.yaw)
                back = (
                    o.position[0] - fx * (o.size[1] / 2 + 0.02),
                    o.position[1] - fy * (o.size[1] / 2 + 0.02),
                )
                front = (
                    o.position[0] + fx * (o.size[1] / 2 - 0.02),
                    o.position[1] + fy * (o.size[1] / 2 - 0.02),
                )
                assert poly.exterior.distance(_pt(back)) < 0.05
                assert poly.contains(_pt(front))
                # and the back, not the front, is the side on the wall
                assert poly.exterior.distance(_pt(back)) < poly.exterior.distance(_pt(front)) or (
                    poly.exterior.distance(_pt(front)) < 0.05
                )
    assert beds > 50 and with_stand >= 0.7 * beds


def _pt(p):
    from shapely.geometry import Point

    return Point(p)


def test_wet_rooms_and_kitchens_have_their_fixtures(scenes):
    need = {
        "bathroom": ({"toilet"}, {"bathtub", "shower"}),
        "kitchen": ({"kitchen_cabinet", "stove", "sink", "refrigerator"},),
    }
    total = ok = 0
    for s in scenes:
        for r in s.rooms:
            if r.label not in need:
                continue
            have = {o.label for o in s.objects if o.room == r.id}
            total += 1
            ok += all(have & group for group in need[r.label])
    assert ok >= 0.8 * total


# SHA-256 of scenes 0-2 of seed 0 as in the shared dataset data/synth (generator version 2).
# If a change to the generator alters them, bump GENERATOR_VERSION, regenerate and update these.
GOLDEN_V2 = {
    0: "83897f27fed786e096430e0bb29879ca3e2175ebb77ecc901c4a279e49d74c24",
    1: "b8d80e6908323bed7c5ad179e8895ec6774ccae65760450f30c6de604f3b294e",
    2: "7b05e4e578dee5b1be07e336dbad5b0e883d4beabf4a28b1122d7a394042c505",
}


def test_generator_output_is_stable():
    import hashlib

    from sgpredict.data.synth import GENERATOR_VERSION

    assert GENERATOR_VERSION == "2"
    for s in generate_scenes(3, seed=0):
        digest = hashlib.sha256(dumps_scene(s).encode()).hexdigest()
        assert digest == GOLDEN_V2[s.metadata["index"]]
