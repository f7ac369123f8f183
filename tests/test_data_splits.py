"""Dataset splits (70/10/20) and the ``sgpredict data synth`` / ``split`` commands."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sgpredict.data.splits import split_names, write_splits
from sgpredict.errors import InputError
from sgpredict.io.json import load_scenes

from .conftest import run_cli_inprocess

_cli = run_cli_inprocess


def test_split_proportions_disjoint_and_complete():
    names = [f"scene_{i:05d}.json" for i in range(5000)]
    s = split_names(names, seed=0)
    assert [len(s[k]) for k in ("train", "val", "test")] == [3500, 500, 1000]
    all_names = s["train"] + s["val"] + s["test"]
    assert sorted(all_names) == names and len(set(all_names)) == 5000
    # the paper's 5,107 scenes split 3,572 / 511 / 1,024
    p = split_names([str(i) for i in range(5107)], seed=1)
    assert [len(p[k]) for k in ("train", "val", "test")] == [3575, 511, 1021]


def test_split_is_reproducible_and_independent_of_listing_order():
    names = [f"n{i}" for i in range(100)]
    a = split_names(names, seed=5)
    assert a == split_names(list(reversed(names)), seed=5)
    assert a != split_names(names, seed=6)
    assert a["test"] != sorted(names)[-20:]  # actually shuffled


def test_synth_and_split_commands(tmp_path: Path):
    scenes = tmp_path / "scenes"
    r = _cli(
        "data",
        "synth",
        "-n",
        "20",
        "-o",
        str(scenes),
        "--seed",
        "1",
        "--json",
        "--jsonl",
        str(tmp_path / "all.jsonl"),
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["scenes"] == 20
    files = sorted(p.name for p in scenes.glob("*.json"))
    assert files == [f"scene_{i:05d}.json" for i in range(20)]
    assert len(list(load_scenes(tmp_path / "all.jsonl"))) == 20

    out = tmp_path / "split"
    r = _cli("data", "split", str(scenes), "--seed", "0", "-o", str(out), "--json")
    assert r.returncode == 0, r.stderr
    sizes = json.loads(r.stdout)
    assert (sizes["train"], sizes["val"], sizes["test"]) == (14, 2, 4)
    meta = json.loads((out / "splits.json").read_text())
    assert sorted(meta["train"] + meta["val"] + meta["test"]) == files
    for k in ("train", "val", "test"):
        loaded = list(load_scenes(out / f"{k}.jsonl"))
        assert len(loaded) == len(meta[k])
        assert [f"scene_{s.metadata['index']:05d}.json" for _, s in loaded] == meta[k]


def test_split_bad_input_one_line_and_nothing_written(tmp_path: Path):
    empty = tmp_path / "empty"
    empty.mkdir()
    # the real console entry point, in its own process
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "from sgpredict.cli import main; main()",
            "data",
            "split",
            str(empty),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "no *.json scene files" in r.stderr and "Traceback" not in r.stderr

    scenes = tmp_path / "scenes"
    assert _cli("data", "synth", "-n", "5", "-o", str(scenes)).returncode == 0
    (scenes / "scene_00003.json").write_text('{"rooms": [}')
    with pytest.raises(InputError, match="scene_00003.json"):
        write_splits(scenes, seed=0, out=tmp_path / "out")
    assert not list((tmp_path / "out").glob("*.jsonl")), "no split file half-written"
    r = _cli("data", "split", str(scenes), "-o", str(tmp_path / "out"))
    assert r.returncode == 2 and "scene_00003.json" in r.stderr and "Traceback" not in r.stderr
    assert not list((tmp_path / "out").glob("*"))


def test_synth_help_has_example():
    r = _cli("data", "synth", "--help")
    assert r.returncode == 0 and "Example:" in r.stdout


def test_synth_and_split_refuse_unwritable_outputs(tmp_path: Path):
    (tmp_path / "afile").write_text("keep me")
    r = _cli("data", "synth", "-n", "2", "--jsonl", str(tmp_path / "afile" / "x.jsonl"))
    assert r.returncode == 2 and "cannot write" in r.stderr
    r = _cli("data", "synth", "-n", "2")
    assert r.returncode == 2 and "-o DIR" in r.stderr
    scenes = tmp_path / "scenes"
    assert _cli("data", "synth", "-n", "3", "-o", str(scenes)).returncode == 0
    r = _cli("data", "split", str(scenes), "-o", str(tmp_path / "afile"))
    assert r.returncode == 2 and "not a folder" in r.stderr
    assert (tmp_path / "afile").read_text() == "keep me"
