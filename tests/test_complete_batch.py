"""``sgpredict complete`` with many inputs, as a stream, and byte-identical outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import pytest

from sgpredict.checkpoints import bundled_checkpoint_dir

from .conftest import EXAMPLES, REPO, run_cli

pytestmark = pytest.mark.skipif(
    not (bundled_checkpoint_dir() / "rooms.pt").exists(), reason="bundled checkpoints absent"
)

FAST = ("--steps", "3")
PARTIAL = EXAMPLES / "apartment_partial.json"


def one_line(path) -> str:
    return json.dumps(json.loads(path.read_text())) + "\n"


def test_same_seed_same_bytes_and_no_timings_in_the_file(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    res = run_cli("complete", str(PARTIAL), "-o", str(a), *FAST, "--seed", "4")
    assert res.returncode == 0, res.stderr
    res = run_cli("complete", str(PARTIAL), "-o", str(b), *FAST, "--seed", "4", "--json")
    assert res.returncode == 0, res.stderr
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert "seconds" not in text and '_s"' not in text
    assert json.loads(text)["metadata"]["room_predictor"]["steps"] == 3
    report = json.loads(res.stdout)  # the timings went to the report instead
    assert report["timings_s"]["room_network_s"] > 0 and report["timings_s"]["total"] > 0
    assert report["outputs"] == [str(b)]


def test_batch_inputs_to_a_folder_and_to_jsonl(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "one.json").write_text(PARTIAL.read_text())
    (folder / "two.json").write_text(PARTIAL.read_text())
    lines = tmp_path / "more.jsonl"
    lines.write_text(one_line(PARTIAL) + "\n" + '{"rooms": 3}\n' + one_line(PARTIAL))
    out = tmp_path / "out"
    res = run_cli("complete", str(folder), str(lines), str(EXAMPLES / "office_floor.json"),
                  "-o", str(out), *FAST, "--json")  # fmt: skip
    assert res.returncode == 2  # one input failed, the others were written
    assert "more.jsonl:3" in res.stderr.decode() and "rooms" in res.stderr.decode()
    report = json.loads(res.stdout)
    assert report["inputs"] == 6 and report["completed"] == 5
    assert [f["input"] for f in report["failed"]] == [f"{lines}:3"]
    names = sorted(p.name for p in out.iterdir())
    assert names == ["more_00001.json", "more_00004.json", "office_floor.json", "one.json",
                     "two.json"]  # fmt: skip
    for name in names:
        scene = json.loads((out / name).read_text())
        assert scene["format"] == "sgpredict.scene_graph" and scene["objects"]
    # the same inputs again, K = 2, into one JSON-lines file: 2 lines per input, an error
    # record where the bad line was, in input order
    jsonl = tmp_path / "out.jsonl"
    res = run_cli("complete", str(folder), str(lines), "-o", str(jsonl), *FAST, "-k", "2",
                  "--no-objects")  # fmt: skip
    assert res.returncode == 2
    records = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert [r["format"] for r in records] == ["sgpredict.scene_graph"] * 6 + ["sgpredict.error"] + [
        "sgpredict.scene_graph"
    ] * 2
    assert [r["metadata"]["completion"]["sample"] for r in records if "rooms" in r] == [0, 1] * 4
    assert records[6]["input"] == f"{lines}:3"
    assert records[0] != records[1]  # two different hypotheses of one input


def test_batch_is_deterministic(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("a", "b", "c"):
        (folder / f"{name}.json").write_text(PARTIAL.read_text())
    outs = []
    for run in ("x", "y"):
        out = tmp_path / f"{run}.jsonl"
        res = run_cli("complete", str(folder), "-o", str(out), *FAST, "--batch-size", "2",
                      "--no-objects")  # fmt: skip
        assert res.returncode == 0, res.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert len(outs[0].splitlines()) == 3


def test_two_inputs_with_one_stem_are_refused(tmp_path):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "scene.json").write_text(PARTIAL.read_text())
    res = run_cli("complete", str(tmp_path / "a"), str(tmp_path / "b"), "-o", str(tmp_path / "o"))
    assert res.returncode == 2
    assert "would both write scene.json" in res.stderr.decode()
    assert "Traceback" not in res.stderr.decode()
    assert not (tmp_path / "o").exists()


def test_stream_answers_each_line_before_the_next_arrives():
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from sgpredict.cli import main; main()",
            "complete",
            "--stream",
            *FAST,
            "--no-objects",
        ],  # fmt: skip
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=env,
    )
    timer = threading.Timer(240, proc.kill)
    timer.start()
    try:
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(one_line(PARTIAL))
        proc.stdin.flush()
        first = json.loads(proc.stdout.readline())  # stdin is still open
        assert first["format"] == "sgpredict.scene_graph" and first["rooms"]
        proc.stdin.write('{"rooms": [}\n')
        proc.stdin.flush()
        error = json.loads(proc.stdout.readline())
        assert error["format"] == "sgpredict.error" and error["input"] == "stdin line 2"
        proc.stdin.write(one_line(PARTIAL))
        proc.stdin.close()
        third = json.loads(proc.stdout.readline())
        assert third == first  # the same line and seed, the same answer
        assert proc.stdout.read() == ""
        assert proc.wait() == 2  # one line failed
        stderr = proc.stderr.read() if proc.stderr else ""
        assert "error: stdin line 2" in stderr and "Traceback" not in stderr
    finally:
        timer.cancel()
        proc.kill()


def test_stream_refuses_files_and_outputs():
    res = run_cli("complete", "--stream", str(PARTIAL))
    assert res.returncode == 2 and "--stream reads stdin" in res.stderr.decode()
    res = run_cli("complete", str(PARTIAL))
    assert res.returncode == 2 and "missing -o" in res.stderr.decode()
