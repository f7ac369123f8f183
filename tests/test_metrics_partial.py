"""Completion consistency (``evaluate --partial``)."""

from __future__ import annotations

import json

import pytest

from sgpredict.io.json import dump_scene
from sgpredict.metrics.partial import evaluate_partial, scene_key
from sgpredict.schema import Connection, Room, SceneGraph
from tests.conftest import run_cli
from tests.test_metrics_rooms import square


def partial_input() -> SceneGraph:
    return SceneGraph(
        rooms=[
            Room(id="A", label="living_room", polygon=square(0, 0, 4, 4)),
            Room(id="B", label="kitchen", polygon=square(4, 0, 1, 3), status="partial"),
        ],
        connections=[Connection(source="A", target="B")],
    )


def good_completion() -> SceneGraph:
    return SceneGraph(
        rooms=[
            Room(id="A", label="living_room", polygon=square(0, 0, 4, 4)),
            Room(
                id="B",
                label="kitchen",
                polygon=square(4, 0, 3, 3),
                status="predicted",
                observed_polygon=square(4, 0, 1, 3),
            ),
            Room(id="C", label="bedroom", polygon=square(0, 4, 4, 3), status="predicted"),
        ],
        connections=[Connection(source="A", target="B"), Connection(source="A", target="C")],
    )


def bad_completion() -> SceneGraph:
    return SceneGraph(
        rooms=[
            Room(id="A", label="bedroom", polygon=square(0, 0, 4, 4)),  # label changed
            # B moved right by 0.5 m: covers half of the seen 1 x 3 strip
            Room(id="B", label="kitchen", polygon=square(4.5, 0, 3, 3), status="predicted"),
            # C overlaps A over half of its own area
            Room(id="C", label="bedroom", polygon=square(0, 2, 4, 4), status="predicted"),
        ]
    )


def test_good_completion_is_consistent():
    r = evaluate_partial([("in/s1.json", partial_input())], [("out/s1.json", good_completion())])
    assert r["matched_scenes"] == 1 and r["matching"] == "file name"
    assert r["observed_rooms"] == 1 and r["observed_rooms_preserved"] == 1.0
    assert r["partial_rooms"] == 1 and r["partial_coverage_mean"] == pytest.approx(1.0)
    assert r["partial_rooms_covered_99"] == 1.0
    # Observed rooms are the input itself: only the 2 predicted rooms count.
    assert r["generated_rooms"] == 2 and r["overlap_with_observed_mean"] == pytest.approx(0.0)
    assert r["generated_rooms_overlapping_1pct"] == 0.0


def test_bad_completion_is_caught():
    r = evaluate_partial([("in/s1.json", partial_input())], [("out/s1.json", bad_completion())])
    assert r["observed_rooms_preserved"] == 0.0
    assert r["partial_coverage_mean"] == pytest.approx(0.5)
    assert r["partial_rooms_covered_99"] == 0.0
    # A lies in no other room's seen space; B overlaps only its own seen strip (same id,
    # excluded); C has half of its 16 m^2 inside A.
    assert r["overlap_with_observed_mean"] == pytest.approx((0.0 + 0.5) / 2)
    assert r["generated_rooms_overlapping_1pct"] == pytest.approx(1 / 2)


def test_unknown_input_label_may_be_predicted():
    inp = partial_input()
    inp.rooms[0].label = None
    r = evaluate_partial([("in/s1.json", inp)], [("out/s1.json", good_completion())])
    assert r["observed_rooms_preserved"] == 1.0


def test_missing_room_and_unmatched_scenes():
    out = good_completion()
    out.rooms = [r for r in out.rooms if r.id != "B"]
    out.connections = [c for c in out.connections if "B" not in (c.source, c.target)]
    r = evaluate_partial(
        [("in/s1.json", partial_input()), ("in/s2.json", partial_input())],
        [("out/s1.json", out), ("out/zzz.json", out)],
    )
    assert r["matched_scenes"] == 1
    assert r["unmatched_partial_scenes"] == 1 and r["unmatched_generated_scenes"] == 1
    assert r["partial_coverage_mean"] == 0.0


def test_scene_keys():
    assert scene_key("a/b/scene_001.json") == "scene_001"
    assert scene_key("data/x.jsonl:12") == "#12"


def test_cli_partial_block(tmp_path):
    for name, scenes in (("in", [partial_input()]), ("out", [good_completion()])):
        (tmp_path / name).mkdir()
        for i, s in enumerate(scenes):
            dump_scene(s, tmp_path / name / f"s{i}.json")
    res = run_cli(
        "evaluate",
        str(tmp_path / "out"),
        str(tmp_path / "out"),
        "--partial",
        str(tmp_path / "in"),
        "--no-fid",
        "--json",
    )
    assert res.returncode == 0, res.stderr.decode()
    block = json.loads(res.stdout)["partial"]
    assert block["observed_rooms_preserved"] == 1.0 and block["matched_scenes"] == 1
