"""Hydra import/export: the real uHumans2 apartment graph, hand-built graphs, round trips."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from sgpredict.errors import InputError
from sgpredict.io.front3d import load_front3d
from sgpredict.io.json import parse_scene
from sgpredict.schema import check_scene

from .conftest import run_cli

dsg = pytest.importorskip("spark_dsg")

from sgpredict.io.hydra import (  # noqa: E402
    load_hydra,
    load_labelspace,
    object_label_from_name,
    room_label_from_name,
    save_hydra,
)

FIXTURES = Path(__file__).resolve().parent / "fixtures"
APARTMENT = FIXTURES / "hydra_apartment_dsg.json"  # Spark-DSG test resource, BSD licence


@pytest.fixture(scope="module")
def apartment():
    return load_hydra(APARTMENT, labelspace="uhumans2_apartment")


def test_apartment_room_is_partial_outline_of_its_places(apartment):
    from shapely.geometry import Point, Polygon

    assert check_scene(apartment) == []
    assert len(apartment.rooms) == 1
    room = apartment.rooms[0]
    assert room.status == "partial" and room.label is None  # the file has no room labelspace
    poly = Polygon(room.polygon)
    assert 40 < poly.area < 60  # measured 49.9 m^2 (union of 135 place discs)
    G = dsg.DynamicSceneGraph.load(str(APARTMENT))
    places = list(G.get_node(dsg.NodeSymbol("R", 0)).children())
    assert len(places) == 135
    grown = poly.buffer(0.06)  # 5 cm simplification tolerance
    for pid in places:
        x, y, _ = G.get_node(pid).attributes.position
        assert grown.contains(Point(x, y))
    assert apartment.connections == []  # one room
    assert apartment.building.id == "B0"


def test_apartment_objects_reattached_through_places(apartment):
    assert len(apartment.objects) == 7
    assert sorted(o.label for o in apartment.objects) == sorted(
        ["chair"] * 3 + ["ceiling_lamp"] * 2 + ["side_table"] * 2
    )
    assert {o.room for o in apartment.objects} == {"R0"}
    first = apartment.objects[0]  # O(0): its AABB centre and dimensions
    assert first.position == pytest.approx((-13.2113, -3.8005, 1.48697), abs=1e-4)
    assert first.size == pytest.approx((1.0182, 1.01833, 0.975479), abs=1e-4)
    warnings = " | ".join(apartment.metadata["import_warnings"])
    assert "4 object(s) hang off places that belong to no room" in warnings
    assert "outdated encoding" in warnings  # spark_dsg's own notice, captured, not printed


def test_without_labelspace_objects_are_skipped_and_counted():
    scene = load_hydra(APARTMENT)
    assert scene.objects == []
    warnings = " | ".join(scene.metadata["import_warnings"])
    assert "no object labelspace" in warnings
    assert "skipped 7 object(s): 7 label we do not map" in warnings
    assert "'label 5' x3" in warnings


def _round_trip(scene, tmp_path, suffix):
    out = tmp_path / f"g{suffix}"
    save_hydra(scene, out)
    G = dsg.DynamicSceneGraph.load(str(out))
    return out, G


@pytest.mark.parametrize("suffix", [".sparkdsg", ".json"])
def test_apartment_round_trip(apartment, tmp_path, suffix):
    out, G = _round_trip(apartment, tmp_path, suffix)
    assert G.get_layer(4).num_nodes() == 1
    assert G.get_layer(2).num_nodes() == 7
    assert G.get_layer(5).num_nodes() == 1
    room = G.get_node(dsg.NodeSymbol("R", 0))
    meta = dict(room.attributes.metadata.get())
    assert [tuple(p) for p in meta["polygon"]] == [tuple(p) for p in apartment.rooms[0].polygon]
    assert room.attributes.is_predicted is False
    assert room.get_parent() == dsg.NodeSymbol("B", 0).value
    for node in G.get_layer(2).nodes:
        assert node.get_parent() == room.id.value  # room-object parent edge
        assert node.attributes.bounding_box.type == dsg.BoundingBoxType.OBB
    back = load_hydra(out)
    assert back.rooms == apartment.rooms
    assert back.objects == apartment.objects
    assert back.connections == apartment.connections
    assert back.metadata["from_sgpredict_export"] is True


def test_round_trip_keeps_predicted_status_labels_and_connections(tmp_path):
    scene = load_front3d(FIXTURES / "front3d_tiny.json")
    scene.rooms[2].status = "predicted"
    scene.connections[1].status = "predicted"
    scene.objects[0].status = "predicted"
    out, G = _round_trip(scene, tmp_path, ".sparkdsg")
    assert G.get_node(dsg.NodeSymbol("R", 2)).attributes.is_predicted is True
    assert G.get_node(dsg.NodeSymbol("R", 0)).attributes.is_predicted is False
    assert G.get_node(dsg.NodeSymbol("O", 0)).attributes.is_predicted is True
    assert G.get_layer(4).num_edges() == 2  # room-room sibling edges
    assert dict(G.get_labelspace(4, 0).labels_to_names)[0] == "living_room"
    back = load_hydra(out)
    assert back.rooms == scene.rooms
    assert back.connections == scene.connections
    assert back.objects == scene.objects
    assert back.building.name == "tiny-house"


def _place(G, i, x, y, radius=0.5, z=1.0):
    attrs = dsg.PlaceNodeAttributes()
    attrs.position = np.array([x, y, z], dtype=float)
    attrs.distance = radius
    G.add_node(3, dsg.NodeSymbol("p", i), attrs)
    return dsg.NodeSymbol("p", i)


def _room(G, i, label=None):
    attrs = dsg.RoomNodeAttributes()
    attrs.position = np.array([0.0, 0.0, 1.0])
    if label is not None:
        attrs.semantic_label = label
    G.add_node(4, dsg.NodeSymbol("R", i), attrs)
    return dsg.NodeSymbol("R", i)


@pytest.fixture
def two_rooms(tmp_path) -> Path:
    """Two rooms of 3 places each, one place edge between them, an empty room, an object."""
    G = dsg.DynamicSceneGraph()
    r0, r1 = _room(G, 0, label=0), _room(G, 1, label=1)
    _room(G, 2)  # a room without places
    a = [_place(G, k, 0.8 * k, 0.0) for k in range(3)]
    b = [_place(G, 10 + k, 3.0 + 0.8 * k, 0.0) for k in range(3)]
    nan_place = _place(G, 20, float("nan"), 0.0)
    for p in a + [nan_place]:
        G.insert_edge(r0, p)
    for p in b:
        G.insert_edge(r1, p)
    for ring in (a, b):
        for u, v in zip(ring, ring[1:], strict=False):
            G.insert_edge(u, v)
    G.insert_edge(a[-1], b[0])  # the only link between the two rooms
    G.set_labelspace(dsg.Labelspace({0: "kitchen", 1: "spaceship"}), 4)
    obj = dsg.ObjectNodeAttributes()
    obj.position = np.array([3.5, 0.0, 0.5])
    obj.semantic_label = 3
    obj.bounding_box = dsg.BoundingBox(
        np.array([0.5, 0.5, 1.0], dtype=np.float32), np.array([3.5, 0.0, 0.5], dtype=np.float32)
    )
    G.add_node(2, dsg.NodeSymbol("O", 0), obj)
    G.insert_edge(b[1], dsg.NodeSymbol("O", 0))
    path = tmp_path / "two_rooms.json"
    G.save(str(path), include_mesh=False)
    return path


def test_hand_built_graph_rooms_connections_objects(two_rooms):
    scene = load_hydra(two_rooms, labelspace="mpcat40")
    assert [(r.id, r.label, r.status) for r in scene.rooms] == [
        ("R0", "kitchen", "partial"),
        ("R1", None, "partial"),
    ]
    assert [(c.source, c.target) for c in scene.connections] == [("R0", "R1")]
    assert [(o.room, o.label) for o in scene.objects] == [("R1", "chair")]  # mpcat40 3 = chair
    warnings = " | ".join(scene.metadata["import_warnings"])
    assert "room R(2): has no places" in warnings and "room skipped" in warnings
    assert "'spaceship' has no sgpredict category" in warnings
    assert "ignored 1 of 4 places with a non-finite position" in warnings


def test_corrupt_and_empty_files_give_one_clear_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"nodes": [1, 2, 3]}')
    with pytest.raises(InputError, match=r"bad\.json: not a readable spark_dsg scene graph"):
        load_hydra(bad)
    empty = tmp_path / "empty.sparkdsg"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty file"):
        load_hydra(empty)
    with pytest.raises(InputError, match="no such file"):
        load_hydra(tmp_path / "missing.json")


def test_graph_without_rooms_is_an_error(tmp_path):
    G = dsg.DynamicSceneGraph()
    _place(G, 0, 0.0, 0.0)
    path = tmp_path / "norooms.json"
    G.save(str(path), include_mesh=False)
    with pytest.raises(InputError, match="no room nodes"):
        load_hydra(path)


def test_missing_spark_dsg_gives_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "spark_dsg", None)
    with pytest.raises(InputError, match=r"pip install sgpredict\[hydra\]"):
        load_hydra(APARTMENT)


def test_export_refuses_unknown_suffix_and_keeps_existing_file(apartment, tmp_path):
    with pytest.raises(InputError, match="must end in .sparkdsg or .json"):
        save_hydra(apartment, tmp_path / "out.txt")
    target = tmp_path / "keep.json"
    target.write_text("old")
    bad = apartment.model_copy(deep=True)
    bad.objects[0].room = "nowhere"
    with pytest.raises(InputError, match="invalid scene graph"):
        save_hydra(bad, target)
    assert target.read_text() == "old"


def test_name_mappings():
    assert room_label_from_name("Living Room") == "living_room"
    assert room_label_from_name("corridor") == "hallway"
    assert room_label_from_name("MasterBedroom") == "master_bedroom"
    assert room_label_from_name("unknown") is None
    assert object_label_from_name("couch") == "sofa"
    assert object_label_from_name("lamp", bottom_above_floor=2.0) == "ceiling_lamp"
    assert object_label_from_name("lamp", bottom_above_floor=0.0) == "floor_lamp"
    assert object_label_from_name("chest_of_drawers") == "dresser"
    assert object_label_from_name("vase") is None


def test_labelspace_from_hydra_yaml_and_json(tmp_path):
    yaml = tmp_path / "ls.yaml"
    yaml.write_text("label_names:\n  - {label: 0, name: unknown}\n  - {label: 7, name: couch}\n")
    assert load_labelspace(yaml) == {0: "unknown", 7: "couch"}
    js = tmp_path / "ls.json"
    js.write_text(json.dumps({"3": "chair"}))
    assert load_labelspace(js) == {3: "chair"}
    with pytest.raises(InputError, match="not a labelspace name"):
        load_labelspace("no-such-space")


def test_cli_pipeline_import_then_export(tmp_path):
    proc = run_cli(
        "import", "hydra", str(APARTMENT), "-o", "-", "--labelspace", "uhumans2_apartment"
    )
    assert proc.returncode == 0, proc.stderr.decode()
    scene = parse_scene(proc.stdout)  # stdout is clean JSON (spark_dsg's notice captured)
    assert len(scene.objects) == 7 and scene.rooms[0].status == "partial"
    assert "hang off places" in proc.stderr.decode()
    out = tmp_path / "out.sparkdsg"
    proc = run_cli("export", "hydra", "-", "-o", str(out), stdin=proc.stdout)
    assert proc.returncode == 0, proc.stderr.decode()
    assert dsg.DynamicSceneGraph.load(str(out)).get_layer(2).num_nodes() == 7
    proc = run_cli("import", "hydra", str(out), "-o", str(tmp_path / "back.json"), "--json")
    assert proc.returncode == 0
    assert json.loads(proc.stdout)["objects"] == 7


def test_cli_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("not json at all")
    proc = run_cli("import", "hydra", str(bad), "-o", str(tmp_path / "o.json"))
    assert proc.returncode == 2
    err = proc.stderr.decode()
    assert err.startswith("error: ") and "Traceback" not in err
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize("group", ["import", "export"])
def test_cli_help_has_example(group):
    proc = run_cli(group, "hydra", "--help")
    assert proc.returncode == 0 and "Example:" in proc.stdout.decode()


def test_tampered_export_metadata_is_skipped_not_a_traceback(apartment, tmp_path):
    out = tmp_path / "g.json"
    save_hydra(apartment, out)
    G = dsg.DynamicSceneGraph.load(str(out))
    obj = G.get_node(dsg.NodeSymbol("O", 0)).attributes
    ometa = dict(obj.metadata.get())
    ometa["size"] = [1.0, -2.0, 0.5]
    obj.metadata.set(ometa)
    G.save(str(out), include_mesh=False)
    scene = load_hydra(out)
    assert len(scene.objects) == 6
    assert any("1 invalid box values" in w for w in scene.metadata["import_warnings"])
    room = G.get_node(dsg.NodeSymbol("R", 0)).attributes
    meta = dict(room.metadata.get())
    meta["floor_height"] = "very low"
    room.metadata.set(meta)
    G.save(str(out), include_mesh=False)
    with pytest.raises(InputError, match="no room with places or a polygon"):
        load_hydra(out)  # the only room's metadata is unusable and it has no places


def _numeric_label_graph(tmp_path, labels, own_labelspace=None) -> Path:
    """One room of three places, one object per label hanging off the middle place."""
    G = dsg.DynamicSceneGraph()
    room = _room(G, 0)
    places = [_place(G, k, 0.8 * k, 0.0) for k in range(3)]
    for p in places:
        G.insert_edge(room, p)
    for u, v in zip(places, places[1:], strict=False):
        G.insert_edge(u, v)
    for j, label in enumerate(labels):
        obj = dsg.ObjectNodeAttributes()
        obj.position = np.array([0.8, 0.0, 0.5])
        obj.semantic_label = label
        obj.bounding_box = dsg.BoundingBox(
            np.array([0.5, 0.5, 1.0], dtype=np.float32),
            np.array([0.8, 0.0, 0.5], dtype=np.float32),
        )
        G.add_node(2, dsg.NodeSymbol("O", j), obj)
        G.insert_edge(places[1], dsg.NodeSymbol("O", j))
    if own_labelspace is not None:
        G.set_labelspace(dsg.Labelspace(own_labelspace), 2)
    path = tmp_path / "numeric.json"
    G.save(str(path), include_mesh=False)
    return path


def test_numeric_object_labels_warn_with_the_labelspace_that_names_them(tmp_path):
    # mpcat40 ids as in Hydra-GNN's Matterport3D graphs: 3 chair, 10 sofa, 25 bathtub, 36 furniture
    path = _numeric_label_graph(tmp_path, [3, 10, 25, 36])
    scene = load_hydra(path)
    assert scene.objects == []
    warnings = " | ".join(scene.metadata["import_warnings"])
    assert "4 object(s) with numeric labels (3, 10, 25, 36) cannot be named" in warnings
    # 36 is beyond uHumans2's table (0-20): only mpcat40 fits
    assert "--labelspace mpcat40 would name them" in warnings
    assert "uhumans2_apartment or" not in warnings
    named = load_hydra(path, labelspace="mpcat40")
    assert [o.label for o in named.objects] == ["chair", "sofa", "bathtub", "cabinet"]
    assert not any("cannot be named" in w for w in named.metadata["import_warnings"])


def test_numeric_labels_outside_every_labelspace_point_to_a_file(tmp_path):
    scene = load_hydra(_numeric_label_graph(tmp_path, [3, 97]))
    warnings = " | ".join(scene.metadata["import_warnings"])
    assert "(3, 97) cannot be named; --labelspace FILE" in warnings


def test_cli_numeric_labels_warning_on_stderr(tmp_path):
    path = _numeric_label_graph(tmp_path, [3, 10])
    proc = run_cli("import", "hydra", str(path), "-o", str(tmp_path / "o.json"))
    assert proc.returncode == 0
    assert b"--labelspace mpcat40" in proc.stderr


def test_given_labelspace_wins_over_the_graph_own(tmp_path):
    path = _numeric_label_graph(tmp_path, [3], own_labelspace={3: "gadget"})
    assert load_hydra(path).objects == []  # the graph's own table: 'gadget' is unmapped
    assert [o.label for o in load_hydra(path, labelspace="mpcat40").objects] == ["chair"]
