"""Tests of ``sgpredict train objects`` (tiny config, a few steps) and its resume."""

from __future__ import annotations

import json

from sgpredict.io.json import dumps_scene
from sgpredict.objects.predictor import ObjectPredictor
from sgpredict.objects.toy import toy_scene, toy_scenes
from tests.conftest import run_cli

TINY_SETS = [
    "--set", "model.width=16", "--set", "model.cond_width=8", "--set", "model.layers=1",
    "--set", "model.heads=2", "--set", "model.ffn=32", "--set", "model.pointnet_width=16",
    "--set", "model.num_steps=50", "--set", "model.sample_steps=5",
    "--set", "train.batch_size=8", "--set", "train.val_every=0", "--set", "train.log_every=1",
]  # fmt: skip


def _write_data(folder):
    for split, seed in (("train", 0), ("val", 50)):
        lines = "".join(dumps_scene(s, indent=None) for s in toy_scenes(3, seed=seed))
        (folder / f"{split}.jsonl").write_text(lines)


def test_train_objects_writes_a_loadable_checkpoint_and_resumes(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    _write_data(data)
    out = tmp_path / "run"
    args = ["train", "objects", "--data", str(data), "--out", str(out), *TINY_SETS, "--json"]
    res = run_cli(*args, "--set", "train.steps=3")
    assert res.returncode == 0, res.stderr.decode()
    summary = json.loads(res.stdout)
    assert summary["steps"] == 3 and summary["train_rooms"] == 12
    res = run_cli(*args, "--set", "train.steps=5", "--resume")
    assert res.returncode == 0, res.stderr.decode()
    assert json.loads(res.stdout)["steps"] == 5
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [row["step"] for row in log if "loss" in row] == [1, 2, 3, 4, 5]
    predictor = ObjectPredictor.from_checkpoint(out / "objects.pt")
    assert predictor.meta["steps"] == 5
    furnished = predictor.furnish(toy_scene(1, furnished=False), seed=0)
    assert all(o.status == "predicted" for o in furnished.objects)


def test_train_objects_bad_input_is_one_line(tmp_path):
    res = run_cli("train", "objects", "--data", str(tmp_path), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    err = res.stderr.decode().strip().splitlines()
    assert len(err) == 1 and "train.jsonl" in err[0]
    res = run_cli(
        "train", "objects", "--data", str(tmp_path), "--out", str(tmp_path / "o"),
        "--set", "model.widht=3",
    )  # fmt: skip
    assert res.returncode == 2 and "widht" in res.stderr.decode()
