"""Accuracy against the truth (``evaluate --partial DIR --truth DIR``) on hand-made scenes.

The truth is a 6 m x 6 m building of four 3 m rooms (36 m^2): A (0, 0), B (3, 0), C (0, 3),
D (3, 3). The input keeps A observed with its category hidden and the left third of B
(1 x 3 m) as a partial room; C and D are unseen. Observed space: 12 m^2; unseen: 24 m^2.
"""

from __future__ import annotations

import json

import pytest

from sgpredict.errors import InputError
from sgpredict.io.json import dump_scene
from sgpredict.metrics.accuracy import (
    aggregate_samples,
    evaluate_accuracy,
    input_accuracy,
    scene_accuracy,
)
from sgpredict.metrics.partial import evaluate_partial, match_samples
from sgpredict.schema import Building, Room, SceneGraph
from tests.conftest import run_cli
from tests.test_metrics_rooms import square

LABELS = {"A": "kitchen", "B": "bedroom", "C": "bathroom", "D": "living_room"}
CORNERS = {"A": (0, 0), "B": (3, 0), "C": (0, 3), "D": (3, 3)}


def truth(name: str | None = None) -> SceneGraph:
    return SceneGraph(
        building=Building(name=name),
        rooms=[Room(id=k, label=LABELS[k], polygon=square(*CORNERS[k])) for k in "ABCD"],
    )


def partial_input(name: str | None = None) -> SceneGraph:
    return SceneGraph(
        building=Building(name=name),
        rooms=[
            Room(id="A", label=None, polygon=square(0, 0)),
            Room(id="B", label="bedroom", polygon=square(3, 0, 1, 3), status="partial"),
        ],
    )


def completion(
    a_label: str = "kitchen",
    b_width: float = 3.0,
    new: tuple[str, ...] = ("C", "D"),
    extra: list[Room] | None = None,
    name: str | None = None,
) -> SceneGraph:
    rooms = [
        Room(id="A", label=a_label, polygon=square(0, 0)),
        Room(
            id="B",
            label="bedroom",
            polygon=square(3, 0, b_width, 3),
            status="predicted",
            observed_polygon=square(3, 0, 1, 3),
        ),
    ]
    for i, k in enumerate(new):  # new rooms get ids of their own
        rooms.append(
            Room(id=f"pred_{i}", label=LABELS[k], polygon=square(*CORNERS[k]), status="predicted")
        )
    return SceneGraph(building=Building(name=name), rooms=rooms + (extra or []))


def test_prediction_equal_to_truth_is_perfect():
    r = scene_accuracy(partial_input(), completion(), truth())
    assert r["footprint_iou"] == pytest.approx(1.0)
    assert r["footprint_precision"] == r["footprint_recall"] == pytest.approx(1.0)
    assert r["unseen_iou"] == pytest.approx(1.0)
    assert r["removed_rooms_iou"] == pytest.approx(1.0)
    assert r["partial_room_iou"] == pytest.approx(1.0)
    assert r["unknown_label_accuracy"] == 1.0
    assert r["room_count_error"] == 0.0 and r["new_rooms"] == 2.0


def test_missing_room_lowers_footprint_by_its_area_share():
    r = scene_accuracy(partial_input(), completion(new=("C",)), truth())
    assert r["footprint_iou"] == pytest.approx(1 - 9 / 36)  # D is a quarter of the building
    assert r["footprint_precision"] == pytest.approx(1.0)  # nothing outside: it stops short
    assert r["footprint_recall"] == pytest.approx(27 / 36)
    assert r["unseen_iou"] == pytest.approx((24 - 9) / 24)  # B's rest + C of the unseen 24 m^2
    assert r["removed_rooms_iou"] == pytest.approx(9 / 18)
    assert r["partial_room_iou"] == pytest.approx(1.0)
    assert r["room_count_error"] == -1.0


def test_wrong_geometry_labels_and_extra_rooms():
    extra = [Room(id="pred_9", label="storage", polygon=square(6, 0), status="predicted")]
    r = scene_accuracy(
        partial_input(), completion(a_label="bedroom", b_width=2.0, extra=extra), truth()
    )
    assert r["partial_room_iou"] == pytest.approx(6 / 9)  # B 2 m wide of its true 3 m
    assert r["unknown_label_accuracy"] == 0.0  # A's hidden category predicted wrong
    # output 9 + 6 + 9 + 9 + 9 = 42 m^2, 33 of them inside the 36 m^2 building: 33 / 45
    assert r["footprint_iou"] == pytest.approx(33 / 45)
    assert r["footprint_precision"] == pytest.approx(33 / 42)  # storage reaches past it
    assert r["footprint_recall"] == pytest.approx(33 / 36)
    assert r["room_count_error"] == 1.0 and r["new_rooms"] == 3.0


def test_missing_partial_room_and_missing_label_count_as_wrong():
    out = completion(a_label="kitchen")
    out.rooms = [r for r in out.rooms if r.id != "B"]
    out.rooms[0].label = None
    r = scene_accuracy(partial_input(), out, truth())
    assert r["partial_room_iou"] == 0.0
    assert r["unknown_label_accuracy"] == 0.0


def test_input_alone_as_prediction():
    r = input_accuracy(partial_input(), truth())
    assert r["footprint_iou"] == pytest.approx(12 / 36)
    assert r["unseen_iou"] == 0.0 and r["removed_rooms_iou"] == 0.0
    assert r["partial_room_iou"] == pytest.approx(3 / 9)
    assert r["unknown_label_accuracy"] == 0.0
    assert r["room_count_error"] == -2.0


def test_fully_observed_input_has_no_unseen_figure():
    full = truth()
    r = scene_accuracy(full, completion(), full)  # B complete, C and D duplicated as new rooms
    assert r["unseen_iou"] is None and r["removed_rooms_iou"] is None
    assert r["partial_room_iou"] is None and r["unknown_label_accuracy"] is None
    assert r["room_count_error"] == 0.0 and r["new_rooms"] == 2.0


def test_truth_without_an_input_room_is_refused():
    other = truth()
    other.rooms = [r for r in other.rooms if r.id != "B"]
    with pytest.raises(InputError, match="no room 'B'"):
        scene_accuracy(partial_input(), completion(), other)


def test_samples_mean_and_best_of_k():
    perfect = scene_accuracy(partial_input(), completion(), truth())
    short = scene_accuracy(partial_input(), completion(new=("C",)), truth())
    agg = aggregate_samples([short, perfect])
    assert agg["samples"] == 2
    assert agg["footprint_iou"] == pytest.approx((0.75 + 1.0) / 2)
    assert agg["best_of_k"]["footprint_iou"] == pytest.approx(1.0)
    assert agg["room_count_error_signed"] == -0.5 and agg["room_count_error_abs"] == 0.5
    assert agg["best_of_k"]["room_count_error_abs"] == 0.0
    over = scene_accuracy(
        partial_input(),
        completion(extra=[Room(id="x", polygon=square(6, 0), status="predicted")]),
        truth(),
    )
    tie = aggregate_samples([over, short])  # errors +1 and -1: the first sample's
    assert tie["room_count_error_signed"] == 0.0 and tie["room_count_error_abs"] == 1.0
    assert tie["best_of_k"]["room_count_error_signed"] == 1.0


def test_samples_grouped_by_file_suffix_and_by_building_name():
    inputs = [("in/s1.json", partial_input()), ("in/s2.json", partial_input())]
    gen = [
        ("out/s1_000.json", completion()),
        ("out/s1_001.json", completion()),
        ("z.json", completion()),
    ]
    groups, method, unmatched = match_samples(inputs, gen)
    assert method == "file name" and groups == {0: [0, 1]} and unmatched == 1
    named = [("in/a.json", partial_input("h1")), ("in/b.json", partial_input("h2"))]
    gen = [(f"out.jsonl:{i}", completion(name=n)) for i, n in enumerate(["h2", "h1", "h2"], 1)]
    groups, method, unmatched = match_samples(named, gen)
    assert method == "building.name" and groups == {1: [0, 2], 0: [1]} and unmatched == 0
    # the consistency block counts every sample
    assert evaluate_partial(named, gen)["matched_scenes"] == 3


def test_block_summary_over_inputs():
    inputs = [
        ("p/s1.json", partial_input()),
        ("p/s2.json", partial_input()),
        ("p/s3.json", truth()),
    ]
    gen = [
        ("g/s1.json", completion()),
        ("g/s2_000.json", completion(new=("C",))),
        ("g/s2_001.json", completion(new=("C", "D"))),
        ("g/s3.json", truth()),
    ]
    truths = [(f"t/s{i}.json", truth()) for i in (1, 2, 3)]
    block = evaluate_accuracy(inputs, gen, truths)
    assert block["evaluated_inputs"] == 3 and block["samples"] == 4
    assert block["samples_per_input"] == {"min": 1, "max": 2}
    fp = block["figures"]["footprint_iou"]
    # s1: 1, s2: mean(0.75, 1), s3 (fully observed, output = truth): 1
    assert fp["mean"] == pytest.approx((1 + 0.875 + 1) / 3)
    assert fp["best_of_k"] == pytest.approx(1.0)
    assert fp["input_only"] == pytest.approx((1 / 3 + 1 / 3 + 1) / 3)
    assert "building outline" in fp["definition"]
    assert block["figures"]["unseen_iou"]["inputs"] == 2  # s3 has nothing unseen
    assert block["figures"]["room_count_error_signed"]["mean"] == pytest.approx(-0.5 / 3)
    assert block["figures"]["room_count_error_abs"]["input_only"] == pytest.approx(4 / 3)
    assert [row["input"] for row in block["per_input"]] == ["s1", "s2", "s3"]
    s1 = block["per_input"][0]
    assert s1["input_only"]["room_count_error_abs"] == 2.0 and s1["input_rooms"] == 2


def test_cli_truth_block(tmp_path):
    for folder, scene in (("in", partial_input()), ("out", completion()), ("full", truth())):
        (tmp_path / folder).mkdir()
        dump_scene(scene, tmp_path / folder / "s1.json")
    args = ["evaluate", str(tmp_path / "full"), str(tmp_path / "out"), "--no-fid", "--json"]
    res = run_cli(*args, "--partial", str(tmp_path / "in"), "--truth", str(tmp_path / "full"))
    assert res.returncode == 0, res.stderr.decode()
    block = json.loads(res.stdout)["accuracy"]
    assert block["truth"]["scenes"] == 1 and block["evaluated_inputs"] == 1
    assert block["figures"]["partial_room_iou"]["mean"] == pytest.approx(1.0)
    assert "definition" in block["figures"]["unknown_label_accuracy"]
    res = run_cli(*args, "--truth", str(tmp_path / "full"))
    assert res.returncode == 2 and b"--truth needs --partial" in res.stderr
    assert b"Traceback" not in res.stderr
    res = run_cli(*args, "--partial", str(tmp_path / "in"), "--truth", str(tmp_path / "nope"))
    assert res.returncode == 2 and b"Traceback" not in res.stderr
