"""3D-FRONT importer: a hand-made house, broken variants of it, the CLI and the real houses."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest

from sgpredict.errors import InputError
from sgpredict.io.front3d import (
    filter_reason,
    import_front3d,
    load_front3d,
    load_model_info,
    parse_front3d,
)
from sgpredict.io.json import load_scene
from sgpredict.schema import check_scene, shapely_polygon

from .conftest import run_cli

FIXTURES = Path(__file__).resolve().parent / "fixtures"
TINY = FIXTURES / "front3d_tiny.json"
SHARED = next(
    (
        p
        for p in (
            Path(__file__).resolve().parents[2] / "shared" / "data",
            Path("/work/shared/data"),
        )
        if p.is_dir()
    ),
    Path(__file__).resolve().parents[2] / "shared" / "data",
)


@pytest.fixture
def house() -> dict:
    return json.loads(TINY.read_text())


def _mesh(house: dict, uid: str) -> dict:
    return next(m for m in house["mesh"] if m["uid"] == uid)


def _write(tmp_path: Path, house: dict, name: str = "house.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(house))
    return path


def test_tiny_house_rooms_labels_and_polygons():
    scene = load_front3d(TINY)
    assert check_scene(scene) == []
    assert [(r.id, r.label) for r in scene.rooms] == [
        ("R0", "living_room"),
        ("R1", "master_bedroom"),
        ("R2", "bathroom"),
    ]
    areas = [shapely_polygon(r.polygon).area for r in scene.rooms]
    # The bedroom floor is two halves with a 1 mm crack: cleaned into one 2.8 x 3 rectangle.
    assert areas == pytest.approx([12.0, 8.4, 3.6], abs=1e-3)
    assert len(scene.rooms[1].polygon) == 4
    # (x, z) -> (x, -z): the bathroom (3D-FRONT z in [-5, -3.2]) lies at y in [3.2, 5].
    ys = [p[1] for p in scene.rooms[2].polygon]
    assert min(ys) == pytest.approx(3.2) and max(ys) == pytest.approx(5.0)
    assert scene.rooms[0].ceiling_height == pytest.approx(2.7)
    assert scene.metadata["room_source_ids"]["R1"] == "MasterBedroom-2"


def test_tiny_house_connections_from_door_mesh_and_door_placement():
    scene = load_front3d(TINY)
    pairs = {frozenset((c.source, c.target)) for c in scene.connections}
    # Door mesh between living room and bedroom, door placement between living and bathroom;
    # the window pocket (sill at 0.9 m) on the bedroom's outer wall connects nothing.
    assert pairs == {frozenset(("R0", "R1")), frozenset(("R0", "R2"))}


def test_tiny_house_objects_size_yaw_and_skips_counted():
    scene = load_front3d(TINY)
    by_label = {o.label: o for o in scene.objects}
    assert set(by_label) == {"sofa", "double_bed"}
    bed = by_label["double_bed"]
    assert bed.room == "R1"
    assert bed.yaw == pytest.approx(math.pi / 2, abs=1e-4)
    # size (x, depth, height) = (1.8, 2.0 x z-scale 1.1, 0.5); centre half a height up.
    assert bed.size == pytest.approx((1.8, 2.2, 0.5))
    assert bed.position == pytest.approx((5.6, 1.5, 0.25))
    sofa = by_label["sofa"]
    # a "category" entry's bbox is (x, height, depth): the sofa is 0.9 deep and 0.8 high.
    assert sofa.size == pytest.approx((2.0, 0.9, 0.8))
    assert sofa.position == pytest.approx((2.0, 0.6, 0.4))
    warnings = " | ".join(scene.metadata["import_warnings"])
    assert "OtherRoom" in warnings and "no floor mesh" in warnings
    assert "1 no category we map" in warnings and "'accessory/vase' x1" in warnings
    assert "1 windows" in warnings


def test_missing_key_is_one_clear_error(house):
    del house["scene"]
    with pytest.raises(InputError, match=r"^h\.json: missing key house\.scene$"):
        parse_front3d(house, name="h.json")
    with pytest.raises(InputError, match="house.mesh"):
        parse_front3d({"scene": {"room": []}}, name="h.json")


def test_not_json_names_line_and_column(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"scene": \n  {"room": [}\n')
    with pytest.raises(InputError, match=r"bad\.json:2:13: "):
        load_front3d(path)


def test_nan_vertices_are_skipped_with_a_warning(house):
    floor = _mesh(house, "floor-living")
    floor["xyz"] += [float("nan"), 0.0, 0.0]
    floor["faces"] += [0, 1, 4]
    scene = parse_front3d(json.loads(json.dumps(house)), name="h.json")
    assert len(scene.rooms) == 3
    warning = next(w for w in scene.metadata["import_warnings"] if "non-finite" in w)
    assert "floor-living" in warning and "1 of 3" in warning


def test_empty_floor_mesh_skips_room_with_warning(house):
    floor = _mesh(house, "floor-bath")
    floor["xyz"], floor["faces"] = [], []
    scene = parse_front3d(house, name="h.json")
    assert [r.label for r in scene.rooms] == ["living_room", "master_bedroom"]
    warnings = scene.metadata["import_warnings"]
    assert any("floor-bath" in w and "no triangles" in w for w in warnings)
    assert any("Bathroom-3" in w and "room skipped" in w for w in warnings)


def test_degenerate_floor_polygon_skips_room(house):
    floor = _mesh(house, "floor-bath")
    floor["xyz"] = [0, 0, -3.2, 1, 0, -3.2, 2, 0, -3.2, 3, 0, -3.2]  # all on one line
    scene = parse_front3d(house, name="h.json")
    assert "bathroom" not in [r.label for r in scene.rooms]
    assert any("Bathroom-3" in w for w in scene.metadata["import_warnings"])


def test_face_index_out_of_range_is_named(house):
    _mesh(house, "floor-bath")["faces"] = [0, 1, 99]
    scene = parse_front3d(house, name="h.json")
    assert any("face index out of range" in w for w in scene.metadata["import_warnings"])


def test_no_usable_room_is_an_error(house):
    for m in house["mesh"]:
        if m["type"] == "Floor":
            m["xyz"], m["faces"] = [], []
    with pytest.raises(InputError, match="no room with a usable floor mesh"):
        parse_front3d(house, name="h.json")


def test_unknown_room_type_becomes_other_room_with_warning(house):
    house["scene"]["room"][2]["type"] = "SpaRoom"
    scene = parse_front3d(house, name="h.json")
    assert scene.rooms[2].label == "other_room"
    assert any("SpaRoom" in w for w in scene.metadata["import_warnings"])


def test_model_info_names_furniture_without_category(tmp_path, house):
    house["furniture"].append({"uid": "anon/model", "jid": "jid-42", "size": [0.5, 0.5, 0.9]})
    house["scene"]["room"][0]["children"].append(
        {"ref": "anon/model", "instanceid": "furniture/9", "pos": [1.0, 0, -1.0]}
    )
    scene = parse_front3d(copy.deepcopy(house), name="h.json")
    assert "stool" not in [o.label for o in scene.objects]
    assert any("'(no category or title)' x1" in w for w in scene.metadata["import_warnings"])
    info_path = tmp_path / "model_info.json"
    info_path.write_text(
        json.dumps([{"model_id": "jid-42", "super-category": "Chair", "category": "Barstool"}])
    )
    info = load_model_info(info_path)
    assert info == {"jid-42": "Barstool"}
    scene = parse_front3d(house, name="h.json", model_info=info)
    stool = next(o for o in scene.objects if o.label == "stool")
    assert stool.size == pytest.approx((0.5, 0.5, 0.9)) and stool.room == "R0"
    bad = tmp_path / "bad_info.json"
    bad.write_text("{}")
    with pytest.raises(InputError, match="expected a JSON list"):
        load_model_info(bad)


def test_open_passage_connects_touching_floors_without_a_door(house):
    # move the bathroom down onto the living room's top edge (no wall gap) and drop its door
    house["scene"]["room"][0]["children"] = [
        c for c in house["scene"]["room"][0]["children"] if c["ref"] != "door/model"
    ]
    house["extension"]["door"] = []
    floor = _mesh(house, "floor-bath")
    floor["xyz"] = [0, 0, -3.0, 2, 0, -3.0, 2, 0, -5.0, 0, 0, -5.0]
    scene = parse_front3d(house, name="h.json")
    pairs = {frozenset((c.source, c.target)) for c in scene.connections}
    assert frozenset(("R0", "R2")) in pairs
    assert scene.metadata["connection_sources"]["open"] == 1


def test_filters_unreachable_room_and_long_room(tmp_path, house):
    lonely = copy.deepcopy(house)
    lonely["scene"]["room"][0]["children"] = [
        c for c in lonely["scene"]["room"][0]["children"] if c["ref"] != "door/model"
    ]
    lonely["extension"]["door"] = []
    long = copy.deepcopy(house)
    # the living room stretched to 13 m along x
    _mesh(long, "floor-living")["xyz"] = [-0.5, 0, 0, 12.5, 0, 0, 12.5, 0, -3, -0.5, 0, -3]
    paths = [
        _write(tmp_path, house, "ok.json"),
        _write(tmp_path, lonely, "lonely.json"),
        _write(tmp_path, long, "long.json"),
    ]
    imported, dropped = import_front3d(paths)
    assert [name for name, _ in imported] == ["ok"]
    reasons = dict(dropped)
    assert reasons["lonely"].startswith("filtered: ")
    assert "R2 (bathroom) not reachable" in reasons["lonely"]
    assert reasons["long"].startswith("filtered: ") and "m long" in reasons["long"]
    imported, dropped = import_front3d(paths, filters=False)
    assert len(imported) == 3 and dropped == []


def test_filter_reason_none_for_a_connected_house():
    assert filter_reason(load_front3d(TINY)) is None


def test_batch_goes_on_after_a_bad_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("[1, 2]")
    imported, dropped = import_front3d([bad, TINY, tmp_path / "missing.json"])
    assert [n for n, _ in imported] == ["front3d_tiny"]
    assert [n for n, _ in dropped] == ["broken", "missing"]
    assert all(r.startswith("error: ") for _, r in dropped)
    assert "expected a JSON object" in dropped[0][1]


def test_cli_writes_good_files_and_exits_2_when_one_failed(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("{}")
    out = tmp_path / "out"
    proc = run_cli("import", "front3d", str(TINY), str(bad), "-o", str(out))
    assert proc.returncode == 2
    err = proc.stderr.decode()
    assert "broken.json: missing key house.scene" in err
    assert "imported 1, dropped by filters 0, failed 1" in err
    assert "Traceback" not in err
    scene = load_scene(out / "front3d_tiny.json")
    assert len(scene.rooms) == 3


def test_cli_json_report(tmp_path):
    proc = run_cli("import", "front3d", str(TINY), "-o", str(tmp_path / "o"), "--json")
    assert proc.returncode == 0, proc.stderr.decode()
    report = json.loads(proc.stdout)
    assert report["failed"] == [] and report["filtered"] == []
    item = report["imported"][0]
    assert (item["rooms"], item["connections"], item["objects"]) == (3, 2, 2)
    assert any("OtherRoom" in w for w in item["warnings"])


def test_cli_help_has_example():
    proc = run_cli("import", "front3d", "--help")
    assert proc.returncode == 0 and "Example:" in proc.stdout.decode()


# Expected from the renders checked by eye (see docs/importers.md): rooms per house, and the
# one house the 12 m filter drops.
REAL_ROOMS = {
    "0a17c68b-b74d-4d81-afe4-bc2ed405f0ec": 6,
    "0a25c251-7c80-4808-b609-3d6fbae9efad": 3,
    "0a482eb4-e8fa-4b44-90d0-3623e0a60c71": 2,
    "0a71be67-5024-4b9c-a53f-da0aaa294963": 6,
    "0a9c667d-033d-448c-b17c-dc55e6d3c386": 7,
    "1d481334-3f7f-4a41-8d8c-8c6e05a9ac10": 7,
    "a19c3666-b50b-4d99-971a-224cae36d72e": 5,
}


def test_real_3dfront_houses():
    folder = SHARED / "3dfront"
    if not folder.is_dir():
        pytest.skip("../shared/data/3dfront is not here")
    paths = sorted(folder.glob("*.json"))
    imported, dropped = import_front3d(paths, filters=False)
    assert dropped == []
    rooms = {name: len(scene.rooms) for name, scene in imported}
    assert rooms == REAL_ROOMS
    for name, scene in imported:
        assert check_scene(scene) == [], name
        assert filter_reason(scene) is None or "m long" in filter_reason(scene)
        # every house is one connected group of rooms
        assert len(scene.connections) >= len(scene.rooms) - 1, name
    kept, dropped = import_front3d(paths)
    assert [n for n, _ in dropped] == ["0a482eb4-e8fa-4b44-90d0-3623e0a60c71"]
    assert "12.24 m long" in dropped[0][1]
    labels = {name: sorted(r.label for r in s.rooms) for name, s in imported}
    assert labels["0a17c68b-b74d-4d81-afe4-bc2ed405f0ec"] == sorted(
        ["balcony", "living_dining_room", "kitchen", "storage", "bathroom", "bedroom"]
    )
