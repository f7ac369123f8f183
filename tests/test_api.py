"""The Python API: lazy package exports, and the examples of docs/api.md run as written."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from sgpredict.checkpoints import bundled_checkpoint_dir

from .conftest import REPO

DOC = REPO / "docs" / "api.md"
needs_checkpoints = pytest.mark.skipif(
    not (bundled_checkpoint_dir() / "rooms.pt").exists(), reason="bundled checkpoints absent"
)


def python_blocks(text: str) -> list[str]:
    """The ```python fenced blocks of a Markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_import_sgpredict_loads_no_heavy_module():
    code = (
        "import sys, sgpredict\n"
        "heavy = [m for m in ('torch', 'shapely', 'scipy', 'matplotlib', 'ortools', 'pydantic')"
        " if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "from sgpredict import Completer, load_scene, save_scene, render_scene, evaluate\n"
        "from sgpredict import query_scenes\n"
        "assert 'torch' not in sys.modules  # the models load on first use\n"
        "print(Completer.__module__, load_scene.__module__, render_scene.__module__)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["sgpredict.pipeline", "sgpredict.io.json", "sgpredict.api"]


def test_every_export_resolves_and_unknown_names_fail():
    import sgpredict

    for name in sgpredict.__all__:
        assert getattr(sgpredict, name) is not None
    assert set(sgpredict.__all__) - {"__version__"} <= set(dir(sgpredict))
    with pytest.raises(AttributeError, match="no attribute 'complete_scene'"):
        sgpredict.complete_scene  # noqa: B018


def test_docs_have_examples_for_each_part_of_the_api():
    code = "\n".join(python_blocks(DOC.read_text()))
    for name in ("Completer", "load_scene", "save_scene", "render_scene", "query_scenes",
                 "evaluate", "complete_each"):  # fmt: skip
        assert name in code, name


@needs_checkpoints
def test_api_doc_examples_run(tmp_path, monkeypatch, capsys):
    (tmp_path / "examples").symlink_to(REPO / "examples")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__api_doc__"}
    blocks = python_blocks(DOC.read_text())
    assert len(blocks) >= 6
    for i, block in enumerate(blocks):
        try:
            exec(compile(block, f"docs/api.md block {i}", "exec"), namespace)
        except Exception as exc:  # pragma: no cover - the message names the failing block
            raise AssertionError(f"docs/api.md block {i} failed: {exc!r}\n{block}") from exc
    out = capsys.readouterr().out
    assert "same seed, same hypotheses" in out
    assert (tmp_path / "completed.json").read_bytes() == (tmp_path / "again.json").read_bytes()
    assert (tmp_path / "completed.png").read_bytes()[:4] == b"\x89PNG"
    assert namespace["hypotheses"][0].rooms  # validated SceneGraph objects came back


def test_command_line_start_up_loads_no_model_module():
    code = (
        "import sys\n"
        "import sgpredict.cli\n"
        "heavy = [m for m in ('torch', 'scipy', 'matplotlib', 'ortools') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
