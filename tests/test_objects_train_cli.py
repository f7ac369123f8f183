"""Tests of ``sgpredict train objects`` (tiny config, a few steps), its resume and its errors.

Run in-process through the console entry point (``sgpredict.cli.main``) to keep them fast.
"""

from __future__ import annotations

import json
import sys

import pytest
import torch

from sgpredict.io.json import dumps_scene
from sgpredict.objects.predictor import ObjectPredictor
from sgpredict.objects.toy import toy_scene, toy_scenes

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


def _run(monkeypatch, args: list[str]) -> int:
    from sgpredict.cli import main

    monkeypatch.setattr(sys, "argv", ["sgpredict", *args])
    with pytest.raises(SystemExit) as exc:
        main()
    return int(exc.value.code or 0)


def test_train_objects_writes_a_loadable_checkpoint_and_resumes(tmp_path, monkeypatch, capsys):
    data = tmp_path / "data"
    data.mkdir()
    _write_data(data)
    out = tmp_path / "run"
    args = ["train", "objects", "--data", str(data), "--out", str(out), *TINY_SETS, "--json"]
    assert _run(monkeypatch, [*args, "--set", "train.steps=3"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 3 and summary["train_rooms"] == 12
    assert _run(monkeypatch, [*args, "--set", "train.steps=5", "--resume"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 5
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [row["step"] for row in log if "loss" in row] == [1, 2, 3, 4, 5]
    predictor = ObjectPredictor.from_checkpoint(out / "objects.pt")
    assert predictor.meta["steps"] == 5
    # the sampling settings travel with the checkpoint
    from sgpredict.objects.guidance import DEFAULT_OBJECT_GUIDANCE

    assert predictor.count_prior is not None and "*" in predictor.count_prior.histograms
    assert predictor.guidance == DEFAULT_OBJECT_GUIDANCE
    furnished = predictor.furnish(toy_scene(1, furnished=False), seed=0)
    assert all(o.status == "predicted" for o in furnished.objects)


def test_train_objects_bad_input_is_one_line(tmp_path, monkeypatch, capsys):
    base = ["train", "objects", "--data", str(tmp_path), "--out", str(tmp_path / "o")]
    assert _run(monkeypatch, base) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "train.jsonl" in err[0] and err[0].startswith("error:")
    assert _run(monkeypatch, [*base, "--set", "model.widht=3"]) == 2
    err = capsys.readouterr().err
    assert "widht" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_train_objects_with_per_room_scaling(tmp_path, monkeypatch, capsys):
    data = tmp_path / "data"
    data.mkdir()
    _write_data(data)
    out = tmp_path / "run"
    args = ["train", "objects", "--data", str(data), "--out", str(out), *TINY_SETS, "--json",
            "--set", "train.steps=2", "--set", 'data.xy_scaling="room"']  # fmt: skip
    assert _run(monkeypatch, args) == 0
    capsys.readouterr()
    predictor = ObjectPredictor.from_checkpoint(out / "objects.pt")
    assert predictor.bounds.xy_mode == "room"
    bad = [*args[:-1], 'data.xy_scaling="world"']
    assert _run(monkeypatch, bad) == 2
    assert "xy_scaling" in capsys.readouterr().err


def test_train_objects_init_from_starts_at_the_checkpoint_weights(tmp_path, monkeypatch, capsys):
    data = tmp_path / "data"
    data.mkdir()
    _write_data(data)
    first, second = tmp_path / "a", tmp_path / "b"
    base = ["train", "objects", "--data", str(data), *TINY_SETS, "--json"]
    assert _run(monkeypatch, [*base, "--out", str(first), "--set", "train.steps=2"]) == 0
    capsys.readouterr()
    init = ["--set", f"model.init_from={first / 'objects.pt'}", "--set", "train.lr=1e-12"]
    assert _run(monkeypatch, [*base, "--out", str(second), "--set", "train.steps=1", *init]) == 0
    capsys.readouterr()
    a = ObjectPredictor.from_checkpoint(first / "objects.pt").model.state_dict()
    b = ObjectPredictor.from_checkpoint(second / "objects.pt").model.state_dict()
    # a vanishing learning rate: the weights are the initial checkpoint's
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)
    wider = ["--set", "model.width=24", *init]
    assert _run(monkeypatch, [*base, "--out", str(tmp_path / "c"), *wider]) == 2
    assert "differs" in capsys.readouterr().err
