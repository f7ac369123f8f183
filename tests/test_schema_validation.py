"""Each validation rule of the scene-graph format, with a bad file, through the CLI."""

from __future__ import annotations

import copy
import json

import pytest

from sgpredict.errors import InputError
from sgpredict.io.json import load_scene, parse_scene

from .conftest import EXAMPLES, run_cli


def problems_of(data: dict | str) -> list[str]:
    text = data if isinstance(data, str) else json.dumps(data)
    with pytest.raises(InputError) as info:
        parse_scene(text, name="in.json")
    return info.value.problems


def test_examples_validate():
    for path in sorted(EXAMPLES.glob("*.json")):
        scene = load_scene(path)
        assert scene.rooms, path


def test_valid_scene_round_trips(tiny_scene_dict):
    scene = parse_scene(json.dumps(tiny_scene_dict))
    assert [r.id for r in scene.rooms] == ["R0", "R1"]
    assert scene.objects[0].size == (2.0, 0.9, 0.8)


def test_json_syntax_error_names_line_and_column():
    problems = problems_of('{\n  "rooms": [\n    {"id": "R0" "label": null}\n  ]\n}')
    assert problems == ["in.json:3:17: Expecting ',' delimiter"]


def test_duplicate_room_id(tiny_scene_dict):
    tiny_scene_dict["rooms"][1]["id"] = "R0"
    tiny_scene_dict["connections"] = []
    tiny_scene_dict["objects"] = []
    assert problems_of(tiny_scene_dict) == [
        "in.json: rooms[1].id: duplicate room id 'R0' (first used by rooms[0])"
    ]


def test_connection_to_missing_room_self_loop_and_duplicate(tiny_scene_dict):
    tiny_scene_dict["connections"] = [
        {"source": "R0", "target": "R9"},
        {"source": "R1", "target": "R1"},
        {"source": "R0", "target": "R1"},
        {"source": "R1", "target": "R0"},
    ]
    problems = problems_of(tiny_scene_dict)
    assert "in.json: connections[0].target: unknown room 'R9'" in problems
    assert "in.json: connections[1]: self-loop on room 'R1'" in problems
    assert any(p.startswith("in.json: connections[3]: duplicate connection") for p in problems)
    assert len(problems) == 3


def test_object_in_missing_room(tiny_scene_dict):
    tiny_scene_dict["objects"][0]["room"] = "R5"
    assert problems_of(tiny_scene_dict) == ["in.json: objects[0].room: unknown room 'R5'"]


def test_self_intersecting_polygon_reports_where(tiny_scene_dict):
    tiny_scene_dict["rooms"][0]["polygon"] = [[0, 0], [4, 0], [0, 3], [4, 3]]  # a bow tie
    problems = problems_of(tiny_scene_dict)
    assert problems == ["in.json: rooms[0].polygon: self-intersection near (2.00, 1.50)"]


def test_zero_area_and_too_few_vertices(tiny_scene_dict):
    bad = copy.deepcopy(tiny_scene_dict)
    bad["rooms"][0]["polygon"] = [[0, 0], [1, 1], [2, 2], [3, 3]]
    assert any("rooms[0].polygon" in p for p in problems_of(bad))
    bad["rooms"][0]["polygon"] = [[0, 0], [1, 1]]
    assert problems_of(bad) == [
        "in.json: rooms[0].polygon: List should have at least 3 items after validation, not 2"
    ]


def test_non_finite_numbers(tiny_scene_dict):
    text = json.dumps(tiny_scene_dict).replace("[2, 1, 0.4]", "[2, NaN, 0.4]")
    assert problems_of(text) == ["in.json: objects[0].position[1]: not a finite number"]


def test_non_positive_size(tiny_scene_dict):
    tiny_scene_dict["objects"][0]["size"] = [2, 0, 0.8]
    problems = problems_of(tiny_scene_dict)
    assert problems == ["in.json: objects[0].size[1]: Input should be greater than 0"]


def test_unknown_labels_list_close_ones(tiny_scene_dict):
    tiny_scene_dict["rooms"][0]["label"] = "livingroom"
    tiny_scene_dict["objects"][0]["label"] = "sofaa"
    problems = problems_of(tiny_scene_dict)
    assert problems[0].startswith(
        "in.json: rooms[0].label: unknown label 'livingroom'; did you mean"
    )
    assert "'living_room'" in problems[0]
    assert "'sofa'" in problems[1]


def test_unknown_field_and_wrong_format(tiny_scene_dict):
    tiny_scene_dict["rooms"][0]["colour"] = "red"
    assert problems_of(tiny_scene_dict) == [
        "in.json: rooms[0].colour: Extra inputs are not permitted"
    ]
    assert "not an sgpredict scene graph" in problems_of({"format": "other"})[0]


def test_clockwise_polygon_is_stored_counter_clockwise(tiny_scene_dict):
    tiny_scene_dict["rooms"][0]["polygon"] = [[0, 0], [0, 3], [4, 3], [4, 0]]
    scene = parse_scene(json.dumps(tiny_scene_dict))
    from sgpredict.schema import signed_area

    assert signed_area(scene.rooms[0].polygon) > 0


def test_cli_validate_reports_every_problem_and_exit_2(tiny_scene_dict, write_json):
    tiny_scene_dict["objects"][0]["room"] = "R5"
    tiny_scene_dict["connections"].append({"source": "R0", "target": "R0"})
    bad = write_json(tiny_scene_dict, "bad.json")
    result = run_cli("validate", str(bad), str(EXAMPLES / "office_floor.json"))
    assert result.returncode == 2
    err = result.stderr.decode()
    assert "office_floor.json: OK" in err
    assert f"{bad}: objects[0].room: unknown room 'R5'" in err
    assert f"{bad}: connections[1]: self-loop on room 'R0'" in err
    assert "Traceback" not in err


def test_cli_validate_json(tiny_scene_dict, write_json):
    good = write_json(tiny_scene_dict, "good.json")
    result = run_cli("validate", str(good), "--json")
    assert result.returncode == 0
    report = json.loads(result.stdout)
    assert report == {"ok": True, "files": [{"file": str(good), "ok": True, "problems": []}]}


def test_cli_missing_file_is_one_line_error():
    result = run_cli("render", "does-not-exist.json", "-o", "x.png")
    assert result.returncode == 2
    assert result.stderr.decode().strip() == "error: does-not-exist.json: no such file"
