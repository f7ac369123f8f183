"""``sgpredict evaluate`` end to end: JSON report keys, table, bad input, --partial."""

from __future__ import annotations

import json

from sgpredict.io.json import dump_scene
from tests.conftest import run_cli
from tests.test_metrics_rooms import base_set, without_edges

ROOM_KEYS = [
    "fid",
    "kid",
    "degree_mmd",
    "clustering_mmd",
    "iou",
    "dist_connected",
    "label_kl",
    "edge_l1",
    "edge_l2",
    "room_count_kl",
]


def write_set(folder, scenes):
    folder.mkdir()
    for i, s in enumerate(scenes):
        dump_scene(s, folder / f"scene_{i:03d}.json")
    return folder


def write_jsonl(path, scenes):
    path.write_text("".join(s.model_dump_json() + "\n" for s in scenes))
    return path


def test_cli_json_report_has_stable_keys(tmp_path):
    ref = write_set(tmp_path / "ref", base_set())
    gen = write_jsonl(tmp_path / "gen.jsonl", [without_edges(s) for s in base_set()])
    out = tmp_path / "report.json"
    res = run_cli("evaluate", str(ref), str(gen), "--no-fid", "--json", "-o", str(out))
    assert res.returncode == 0, res.stderr.decode()
    report = json.loads(res.stdout)
    assert json.loads(out.read_text()) == report
    assert list(report["metrics"]) == ROOM_KEYS
    assert report["protocol"]["reference"]["scenes"] == 6
    assert report["protocol"]["graph"]["kernel"] == "gaussian_tv"
    assert report["protocol"]["seed"] == 0
    deg = report["metrics"]["degree_mmd"]
    assert deg["value"] > 0 and deg["table_value"] == deg["value"] / 0.01
    assert deg["table_unit"] == "x 0.01"
    assert report["metrics"]["fid"]["available"] is False
    assert "disabled" in report["metrics"]["fid"]["reason"]
    assert report["metrics"]["iou"]["reference_value"] == 0.0


def test_cli_table_prints_protocol_and_metrics(tmp_path):
    ref = write_set(tmp_path / "ref", base_set()[:3])
    res = run_cli("evaluate", str(ref), str(ref), "--no-fid")
    assert res.returncode == 0, res.stderr.decode()
    text = res.stdout.decode()
    assert "Gaussian total-variation" in text and "Degree MMD^2" in text
    assert "reference:" in text and "3 scenes" in text


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    ref = write_set(tmp_path / "ref", base_set()[:2])
    res = run_cli("evaluate", str(ref), str(tmp_path / "missing"), "--no-fid")
    assert res.returncode == 2
    lines = res.stderr.decode().strip().splitlines()
    assert len(lines) == 1 and "missing" in lines[0] and "Traceback" not in res.stderr.decode()
    empty = tmp_path / "empty"
    empty.mkdir()
    res = run_cli("evaluate", str(ref), str(empty), "--no-fid")
    assert res.returncode == 2 and "no scene graphs" in res.stderr.decode()
    res = run_cli("evaluate", str(ref), str(ref), "--inception", str(tmp_path / "w.pt"))
    assert res.returncode == 2 and "not found" in res.stderr.decode()
    res = run_cli("evaluate", str(ref), str(ref), "--layer", "walls")
    assert res.returncode == 2 and "unknown layer" in res.stderr.decode()


def test_cli_objects_layer(tmp_path):
    from tests.test_metrics_objects import furnished

    ref = write_jsonl(tmp_path / "ref.jsonl", [furnished(k) for k in range(3)])
    res = run_cli("evaluate", str(ref), str(ref), "--layer", "objects", "--no-fid", "--json")
    assert res.returncode == 0, res.stderr.decode()
    report = json.loads(res.stdout)
    assert report["layer"] == "objects"
    assert list(report["metrics"]) == [
        "fid",
        "kid",
        "category_kl",
        "objects_per_room",
        "objects_per_room_kl",
        "outside_share",
        "object_iou",
        "object_overlap",
        "outside_share_raw",
        "objects_per_category_error",
    ]
    assert report["metrics"]["category_kl"]["value"] == 0.0
    assert report["metrics"]["objects_per_category_error"]["value"] == 0.0
    assert report["metrics"]["outside_share_raw"]["value"] == 0.0
    assert report["protocol"]["render"]["style"] == "room_objects"
