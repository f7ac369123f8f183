"""Matterport3D importer: a hand-made .house file, broken variants, the CLI, the real house."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sgpredict.errors import InputError
from sgpredict.io.json import load_scene
from sgpredict.io.mp3d import load_mp3d, parse_mp3d
from sgpredict.schema import check_scene, signed_area

from .conftest import run_cli

FIXTURES = Path(__file__).resolve().parent / "fixtures"
TINY = FIXTURES / "mp3d_tiny.txt"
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
def text() -> str:
    return TINY.read_text()


def _replace_line(text: str, prefix: str, new: str) -> str:
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(prefix))
    lines[i] = new
    return "\n".join(lines) + "\n"


def test_one_scene_per_level_with_labels_and_ccw_polygons():
    level0, level1 = load_mp3d(TINY)
    assert [(r.id, r.label) for r in level0.rooms] == [
        ("R0", "bedroom"),
        ("R1", "hallway"),
        ("R2", "kitchen"),
    ]
    assert [r.label for r in level1.rooms] == ["living_room"]
    assert level1.rooms[0].floor_height == pytest.approx(3.0)
    assert level1.rooms[0].ceiling_height == pytest.approx(5.7)
    for scene in (level0, level1):
        assert check_scene(scene) == []
        # the fixture's floor rings are clockwise: the importer stores them counter-clockwise
        assert all(signed_area(r.polygon) > 0 for r in scene.rooms)
    assert level0.metadata["region_of_room"] == {"R0": 0, "R1": 1, "R2": 3}


def test_skipped_regions_are_named():
    level0, _ = load_mp3d(TINY)
    warnings = level0.metadata["import_warnings"]
    assert any("region 2 (code 'Z')" in w and "junk" in w for w in warnings)
    assert any("region 4 (code '-')" in w and "no label" in w for w in warnings)


def test_door_object_connects_the_two_rooms_it_lies_between():
    level0, _ = load_mp3d(TINY)
    assert level0.metadata["connections_from_doors"] == 1  # bedroom-hallway, through the door
    pairs = [(c.source, c.target) for c in level0.connections]
    assert ("R0", "R1") in pairs


def _with_wall(text: str, *pieces: tuple[float, float]) -> str:
    """The tiny house plus a wall object between the hallway and the kitchen (x 6.0-6.1),
    its mesh segments covering the given y ranges at 0-2.5 m height."""
    cat = "C  6  7 wall  1 wall  0 0 0 0 0\n"
    obj = "O  6 1 6  6.05 1.5 1.25  0 1 0  0 0 1  1.5 1.25 0.05  0 0 0 0 0 0 0 0\n"
    segs = "".join(
        f"E  {k + 1} 6 0  1.0  6.05 {(y0 + y1) / 2} 1.25  6.0 {y0} 0.0  6.1 {y1} 2.5  0 0 0 0 0\n"
        for k, (y0, y1) in enumerate(pieces)
    )
    return text.replace("\nO  0 ", "\n" + cat + "O  0 ", 1).rstrip("\n") + "\n" + obj + segs


def test_doorless_opening_joins_rooms_that_run_alongside_without_a_wall(text):
    # no wall mesh in the file: the 3 m the hallway and kitchen run alongside is an opening
    level0, _ = parse_mp3d(text, name="t.house")
    assert [(c.source, c.target) for c in level0.connections] == [("R0", "R1"), ("R1", "R2")]
    assert level0.metadata["connections_from_openings"] == 1
    assert any("no wall mesh segments" in w for w in level0.metadata["import_warnings"])
    # a wall along the whole shared stretch keeps the kitchen apart
    walled, _ = parse_mp3d(_with_wall(text, (0.0, 3.0)), name="t.house")
    assert [(c.source, c.target) for c in walled.connections] == [("R0", "R1")]
    warnings = walled.metadata["import_warnings"]
    assert any("2 separate groups" in w and "{R2}" in w for w in warnings)
    # a doorway-sized (0.6 m) gap in the wall is not an opening; a 1.4 m gap is
    door_gap, _ = parse_mp3d(_with_wall(text, (0.0, 1.2), (1.8, 3.0)), name="t.house")
    assert len(door_gap.connections) == 1
    wide_gap, _ = parse_mp3d(_with_wall(text, (0.0, 0.8), (2.2, 3.0)), name="t.house")
    assert [(c.source, c.target) for c in wide_gap.connections] == [("R0", "R1"), ("R1", "R2")]


def test_open_boundary_run_is_the_longest_contiguous_wall_free_stretch():
    from shapely.geometry import box

    from sgpredict.io.mp3d import open_boundary_run

    a, b = box(0, 0, 4, 3), box(4.1, 0, 6, 3)  # 3 m side by side, 10 cm apart
    assert open_boundary_run(a, b) == pytest.approx(3.0, abs=0.11)
    wall = np.array([[3.9, 1.0, 4.2, 1.5]])  # splits the stretch into 1 m and 1.5 m
    assert open_boundary_run(a, b, wall) == pytest.approx(1.5, abs=0.11)
    assert open_boundary_run(a, box(4.5, 0, 6, 3)) == 0.0  # 50 cm apart: not alongside


def test_portal_lines_connect_rooms_when_present(text):
    text = text.replace("\nC ", "\nP  0 1 3 door  6.0 0.5 0  6.1 1.5 2  0 0 0 0\nC ", 1)
    level0, _ = parse_mp3d(text, name="t.house")
    pairs = {(c.source, c.target) for c in level0.connections}
    assert pairs == {("R0", "R1"), ("R1", "R2")}


def test_objects_boxes_yaw_and_mpcat40_mapping():
    level0, level1 = load_mp3d(TINY)
    by_label = {o.label: o for o in level0.objects}
    assert set(by_label) == {"double_bed", "chair", "cabinet"}
    bed = by_label["double_bed"]
    assert bed.size == pytest.approx((2.0, 1.6, 0.6)) and bed.yaw == pytest.approx(0.0)
    chair = by_label["chair"]
    # axis a0 is vertical: the height comes from r0, the yaw from a1 (30 degrees)
    assert chair.size == pytest.approx((0.5, 0.6, 0.9))
    assert chair.yaw == pytest.approx(math.pi / 6, abs=1e-5)
    # a category whose raw name has a space ("kitchen cabinet") still reads; the object of the
    # skipped junk region is re-attached to the room containing it
    assert by_label["cabinet"].room == "R0"
    assert level1.objects[0].label == "sofa"
    warnings = " | ".join(level0.metadata["import_warnings"])
    assert "1 doors (used for connectivity)" in warnings and "picture x1" in warnings


def test_not_a_house_file():
    with pytest.raises(InputError, match=r"^x\.house: not a Matterport3D \.house file"):
        parse_mp3d('{"json": true}\n', name="x.house")


def test_no_regions_is_an_error():
    with pytest.raises(InputError, match="no region"):
        parse_mp3d("ASCII 1.1\nH x\n", name="x.house")


def test_bad_lines_are_named_and_skipped(text):
    text = _replace_line(text, "V  13 ", "V  13 3  F  6.1 abc 0.0  0 0 1  0 0 0")
    text = _replace_line(text, "O  2 ", "O  2 1 2  5.0 nan 0.45")
    level0, _ = parse_mp3d(text, name="t.house")
    warnings = " | ".join(level0.metadata["import_warnings"])
    assert "skipped 2 malformed line(s)" in warnings
    assert "V record has a field that is not a number" in warnings
    assert "O record" in warnings
    # the kitchen lost a vertex: still a valid (triangle) room
    assert check_scene(level0) == []
    assert "chair" not in [o.label for o in level0.objects]


def test_nan_vertex_and_degenerate_floor_skip_the_region(text):
    for k in (12, 13, 14, 15):
        text = _replace_line(text, f"V  {k} ", f"V  {k} 3  F  6.1 {k} nan  0 0 1  0 0 0")
    level0, _ = parse_mp3d(text, name="t.house")
    assert [r.label for r in level0.rooms] == ["bedroom", "hallway"]
    warnings = level0.metadata["import_warnings"]
    assert any("region 3 (code 'k')" in w and "region skipped" in w for w in warnings)
    assert any("malformed line" in w and "non-finite" in w for w in warnings)


def test_collinear_floor_is_degenerate_and_skipped(text):
    for k, y in zip((12, 13, 14, 15), (0.0, 1.0, 2.0, 3.0), strict=True):
        text = _replace_line(text, f"V  {k} ", f"V  {k} 3  F  6.1 {y} 0.0  0 0 1  0 0 0")
    level0, _ = parse_mp3d(text, name="t.house")
    assert "kitchen" not in [r.label for r in level0.rooms]
    assert any(
        "region 3 (code 'k')" in w and "skipped" in w for w in level0.metadata["import_warnings"]
    )


def test_self_crossing_floor_is_repaired_with_a_warning(text):
    # swap two vertices of the bedroom: a bow-tie
    text = _replace_line(text, "V  1 ", "V  1 0  F  4.0 3.0 0.0  0 0 1  0 0 0")
    text = _replace_line(text, "V  2 ", "V  2 0  F  0.0 3.0 0.0  0 0 1  0 0 0")
    level0, _ = parse_mp3d(text, name="t.house")
    assert check_scene(level0) == []
    assert any("crosses itself" in w for w in level0.metadata["import_warnings"])


def test_cli_writes_one_file_per_level_and_fails_cleanly(tmp_path):
    bad = tmp_path / "bad.house"
    bad.write_text("hello\n")
    out = tmp_path / "out"
    proc = run_cli("import", "mp3d", str(TINY), str(bad), "-o", str(out), "--json")
    assert proc.returncode == 2
    report = json.loads(proc.stdout)
    assert [i["name"] for i in report["imported"]] == ["mp3d_tiny_level0", "mp3d_tiny_level1"]
    assert "not a Matterport3D .house file" in report["failed"][0]["error"]
    assert len(load_scene(out / "mp3d_tiny_level0.json").rooms) == 3
    assert "Traceback" not in proc.stderr.decode()


def test_cli_help_has_example():
    proc = run_cli("import", "mp3d", "--help")
    assert proc.returncode == 0 and "Example:" in proc.stdout.decode()


def test_real_house_17DRP5sb8fy():
    path = SHARED / "mp3d" / "17DRP5sb8fy.house"
    if not path.is_file():
        pytest.skip("../shared/data/mp3d is not here")
    scenes = load_mp3d(path)
    assert len(scenes) == 1
    scene = scenes[0]
    assert check_scene(scene) == []
    # checked by eye on the graph render (docs/importers.md)
    assert sorted(r.label for r in scene.rooms) == sorted(
        [
            "bedroom",
            "bathroom",
            "toilet",
            "bathroom",
            "other_room",
            "dining_room",
            "hallway",
            "living_room",
            "lounge",
            "kitchen",
        ]
    )
    pairs = {(c.source, c.target) for c in scene.connections}
    doors = {("R0", "R1"), ("R1", "R8"), ("R2", "R7"), ("R3", "R6"), ("R4", "R6")}
    # doorless openings (measured in docs/importers.md): the open-plan dining room, kitchen,
    # living room and entryway, and the bedroom wing
    openings = {("R0", "R7"), ("R0", "R8"), ("R5", "R6"), ("R5", "R9"), ("R7", "R9")}
    assert pairs == doors | openings
    assert scene.metadata["connections_from_doors"] == 6  # door objects between two rooms
    assert scene.metadata["connections_from_openings"] == len(openings)
    # every room of the level is reachable
    from sgpredict.io.mp3d import room_groups

    assert room_groups(scene.rooms, scene.connections) == [[r.id for r in scene.rooms]]
    assert not any("separate groups" in w for w in scene.metadata["import_warnings"])
    assert len(scene.objects) == 61


def test_mpcat40_names_match_the_tsv():
    from sgpredict.vocab import MPCAT40_NAMES

    tsv = SHARED / "mp3d" / "mpcat40.tsv"
    if not tsv.is_file():
        pytest.skip("../shared/data/mp3d/mpcat40.tsv is not here")
    rows = [line.split("\t") for line in tsv.read_text().splitlines()[1:] if line.strip()]
    assert {int(r[0]): r[1] for r in rows} == dict(enumerate(MPCAT40_NAMES))
