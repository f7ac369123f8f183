"""Clean edges of the command line: too-deep JSON, help text as written, capped problem lists."""

from __future__ import annotations

import json

import pytest

from sgpredict.errors import InputError
from sgpredict.io.json import MAX_DEPTH, dumps_scene, nesting_depth, parse_scene

from .conftest import EXAMPLES, run_cli, run_cli_inprocess

DEEP = 100_000


@pytest.fixture
def deep_file(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text('{"rooms": ' + "[" * DEEP + "]" * DEEP + "}")
    return path


def _one_error_line(result) -> str:
    err = result.stderr if isinstance(result.stderr, str) else result.stderr.decode()
    assert "Traceback" not in err and "RecursionError" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err[-2000:]
    return lines[0]


@pytest.mark.parametrize(
    "command",
    [
        ["validate", "{f}"],
        ["render", "{f}", "-o", "{tmp}/x.png"],
        ["complete", "{f}", "-o", "{tmp}/x.json"],
        ["query", "{f}"],
        ["export", "hydra", "{f}", "-o", "{tmp}/x_dsg.json"],
        ["render", "-", "-o", "{tmp}/x.png"],
    ],
)
def test_deep_json_is_one_line_and_exit_2(command, deep_file, tmp_path):
    args = [a.format(f=deep_file, tmp=tmp_path) for a in command]
    stdin = deep_file.read_bytes() if "-" in args else None
    result = run_cli(*args, stdin=stdin)
    assert result.returncode == 2
    line = _one_error_line(result)
    assert "nested more than" in line and ("deep.json" in line or "<stdin>" in line)


def test_deep_json_lines_of_a_jsonl_file(tmp_path):
    good = (EXAMPLES / "apartment_partial.json").read_text().replace("\n", "")
    path = tmp_path / "scenes.jsonl"
    path.write_text(good + "\n" + "[" * DEEP + "]" * DEEP + "\n")
    result = run_cli_inprocess("validate", str(path))
    assert result.returncode == 2
    assert f"{path}:1: OK" in result.stderr
    assert f"{path}:2: JSON nested more than {MAX_DEPTH} levels deep" in result.stderr


def test_depth_limit_sits_below_what_the_writer_handles():
    base = json.loads((EXAMPLES / "apartment_partial.json").read_text())

    def with_metadata(levels: int) -> str:  # top object + metadata object + lists
        return json.dumps({**base, "metadata": {"x": json.loads("[" * levels + "]" * levels)}})

    ok = parse_scene(with_metadata(MAX_DEPTH - 2))
    assert nesting_depth(json.loads(dumps_scene(ok))) == MAX_DEPTH
    with pytest.raises(InputError, match="nested more than"):
        parse_scene(with_metadata(MAX_DEPTH - 1))
    assert nesting_depth({"a": [1, {"b": []}]}) == 4 and nesting_depth(5) == 0


HELP_COMMANDS = [
    ["import", "hydra"],
    ["complete"],
    ["render"],
    ["validate"],
    ["query"],
    ["generate"],
    ["examples"],
    ["import", "mp3d"],
]


@pytest.mark.parametrize("command", HELP_COMMANDS)
def test_help_renders_as_written(command):
    result = run_cli_inprocess(*command, "--help")
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert "Example:" in text
    assert "<bool>" not in text
    assert "--help" in text
    if command == ["complete"]:  # example command lines are not re-wrapped
        line = "Example: sgpredict complete examples/apartment_partial.json -o out.json --render"
        assert line in text
    if command == ["import", "hydra"]:
        assert "pip install sgpredict[hydra]" in " ".join(text.split())


def test_flags_have_no_metavar_but_values_do():
    text = run_cli_inprocess("complete", "--help").stdout
    lines = {line.split()[0]: line for line in text.splitlines() if line.strip()[:2] == "--"}
    assert lines["--no-objects"].split()[1] == "complete"  # the help text, no type first
    assert "<int>" in lines["--seed"]


@pytest.fixture
def many_problems(tiny_scene_dict, write_json):
    obj = tiny_scene_dict["objects"][0]
    tiny_scene_dict["objects"] = [{**obj, "id": f"O{i}", "room": "R9"} for i in range(40)]
    return write_json(tiny_scene_dict, "bad.json")


@pytest.mark.parametrize(
    "command", [["render", "-o", "{tmp}/x.png"], ["complete", "-o", "{tmp}/x.json"]]
)
def test_other_commands_cap_the_problem_list(command, many_problems, tmp_path):
    args = [command[0], str(many_problems), *[a.format(tmp=tmp_path) for a in command[1:]]]
    result = run_cli_inprocess(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 6, result.stderr
    assert all("unknown room 'R9'" in line for line in lines[:5])
    assert lines[5] == f"error: ... and 35 more (sgpredict validate {many_problems} lists them all)"


def test_capped_list_from_stdin_names_dash(many_problems, tmp_path):
    result = run_cli("render", "-", "-o", str(tmp_path / "x.png"), stdin=many_problems.read_bytes())
    assert result.returncode == 2
    last = result.stderr.decode().strip().splitlines()[-1]
    assert last == "error: ... and 35 more (sgpredict validate - lists them all)"


def test_validate_lists_every_problem(many_problems):
    result = run_cli_inprocess("validate", str(many_problems))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 40 and all("unknown room 'R9'" in line for line in lines)
    report = json.loads(run_cli_inprocess("validate", str(many_problems), "--json").stdout)
    assert len(report["files"][0]["problems"]) == 40


def test_render_folder_caps_each_file(many_problems, tmp_path):
    result = run_cli_inprocess("render", str(many_problems.parent), "-o", str(tmp_path / "png"))
    assert result.returncode == 2
    assert "... and 35 more" in result.stderr
    assert result.stderr.count("unknown room 'R9'") == 5
