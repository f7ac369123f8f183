"""Shared test fixtures and helpers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SHARED_DATA = REPO.parent / "shared" / "data"


def run_cli(*args: str, stdin: bytes | None = None, cwd: Path | None = None):
    """Run the real console entry point in a subprocess (as a user would)."""
    return subprocess.run(
        [sys.executable, "-c", "from sgpredict.cli import main; main()", *args],
        input=stdin,
        capture_output=True,
        cwd=cwd or REPO,
        timeout=300,
    )


@pytest.fixture
def tiny_scene_dict() -> dict:
    return {
        "format": "sgpredict.scene_graph",
        "version": "1.0",
        "rooms": [
            {"id": "R0", "label": "living_room", "polygon": [[0, 0], [4, 0], [4, 3], [0, 3]]},
            {"id": "R1", "label": "kitchen", "polygon": [[4, 0], [6, 0], [6, 3], [4, 3]]},
        ],
        "connections": [{"source": "R0", "target": "R1"}],
        "objects": [
            {
                "id": "O0",
                "room": "R0",
                "label": "sofa",
                "position": [2, 1, 0.4],
                "size": [2, 0.9, 0.8],
                "yaw": 0.0,
            }
        ],
    }


@pytest.fixture
def write_json(tmp_path):
    def _write(data, name="scene.json") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else json.dumps(data, indent=2))
        return path

    return _write


def run_cli_inprocess(*args: str):
    """Run ``sgpredict ARGS`` in this process (the console entry point, output captured):
    faster than :func:`run_cli` when a test calls the CLI many times."""
    import contextlib
    import io
    from types import SimpleNamespace

    from sgpredict.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    argv = sys.argv
    sys.argv = ["sgpredict", *args]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = argv
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())
