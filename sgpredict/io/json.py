"""The project's JSON format: load with exact error positions, dump deterministically."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from pydantic import ValidationError

from ..errors import InputError
from ..schema import SceneGraph, check_scene
from .files import STDIO, atomic_write_text, read_bytes


def _loc_to_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _pydantic_problems(exc: ValidationError) -> list[str]:
    problems = []
    for err in exc.errors(include_url=False):
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if err["type"] == "finite_number":
            msg = "not a finite number"
        where = _loc_to_path(loc)
        problems.append(f"{where}: {msg}" if where else msg)
    return problems


def parse_scene(data: bytes | str, name: str = "<input>", check: bool = True) -> SceneGraph:
    """Parse and validate one scene graph; raise :class:`InputError` listing every problem.

    Each problem line reads ``NAME: WHERE: WHY`` (``NAME:LINE:COL: WHY`` for JSON syntax).
    """
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from exc
    else:
        text = data
    if not text.strip():
        raise InputError(f"{name}: empty input, expected a JSON scene graph")
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{name}:{exc.lineno}:{exc.colno}: {exc.msg}") from exc
    if not isinstance(raw, dict):
        raise InputError(
            f"{name}: expected a JSON object at the top level, got {type(raw).__name__}"
        )
    try:
        scene = SceneGraph.model_validate(raw)
    except ValidationError as exc:
        lines = [f"{name}: {p}" for p in _pydantic_problems(exc)]
        raise InputError(lines[0], lines) from exc
    if check:
        problems = check_scene(scene)
        if problems:
            lines = [f"{name}: {p}" for p in problems]
            raise InputError(lines[0], lines)
    return scene


def load_scene(path: str | Path, check: bool = True) -> SceneGraph:
    """Load one scene graph file (``-`` = stdin)."""
    name = "<stdin>" if str(path) == STDIO else str(path)
    return parse_scene(read_bytes(path), name=name, check=check)


def dumps_scene(scene: SceneGraph, indent: int | None = 2) -> str:
    """Deterministic JSON text of a scene graph."""
    return json.dumps(scene.model_dump(mode="json"), indent=indent) + "\n"


def dump_scene(scene: SceneGraph, path: str | Path) -> None:
    """Write a scene graph atomically (``-`` = stdout)."""
    atomic_write_text(path, dumps_scene(scene))


def iter_scene_files(path: str | Path) -> list[Path]:
    """The scene files of a folder (``*.json``, sorted), or the file itself."""
    p = Path(path)
    if p.is_dir():
        return sorted(q for q in p.glob("*.json") if q.is_file())
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    return [p]


def load_scenes(path: str | Path, check: bool = True) -> Iterator[tuple[str, SceneGraph]]:
    """(name, scene) for every scene in a folder of JSON files, a JSONL file, or a JSON file.

    A JSONL file (``.jsonl``) holds one scene graph per line; its names are ``FILE:LINE``.
    """
    p = Path(path)
    if str(path) != STDIO and p.suffix == ".jsonl" and p.is_file():
        for lineno, line in enumerate(read_bytes(p).decode("utf-8").splitlines(), start=1):
            if line.strip():
                yield f"{p}:{lineno}", parse_scene(line, name=f"{p}:{lineno}", check=check)
        return
    if str(path) == STDIO:
        yield "<stdin>", load_scene(path, check=check)
        return
    for f in iter_scene_files(p):
        yield str(f), load_scene(f, check=check)
