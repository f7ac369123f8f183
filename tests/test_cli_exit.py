"""The ``sgpredict`` executable (:func:`sgpredict.cli.console`): exit codes, and every byte of
stdout and stderr written, when it leaves without the interpreter's teardown."""

from __future__ import annotations

import json
import subprocess
import sys

from .conftest import EXAMPLES, REPO

#: torch imported first, so that console() takes its fast exit; an atexit handler shows
#: whether the interpreter's teardown ran.
PROGRAM = """
import atexit, sys{extra}
atexit.register(lambda: print("teardown ran", file=sys.stderr))
sys.argv = ["sgpredict", *sys.argv[1:]]
from sgpredict.cli import console
console()
"""


def _run(*args: str, torch: bool = True):
    code = PROGRAM.format(extra=", torch" if torch else "")
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=REPO, capture_output=True, text=True
    )


def test_fast_exit_keeps_stdout_and_code():
    res = _run("schema")
    assert res.returncode == 0, res.stderr
    schema = json.loads(res.stdout)  # the whole document arrived
    assert "properties" in schema
    assert "teardown ran" not in res.stderr  # left without the interpreter's teardown


def test_fast_exit_keeps_the_error_code_and_message(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    res = _run("render", str(bad), "-o", str(tmp_path / "x.png"))
    assert res.returncode == 2
    assert res.stderr.startswith("error: ")
    assert "Traceback" not in res.stderr
    assert "teardown ran" not in res.stderr


def test_without_torch_the_usual_exit():
    res = _run("validate", str(EXAMPLES / "apartment_partial.json"), torch=False)
    assert res.returncode == 0, res.stderr
    assert "teardown ran" in res.stderr
