"""The project's JSON format: load with exact error positions, dump deterministically."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from pydantic import ValidationError

from ..errors import InputError
from ..schema import SceneGraph, check_scene
from .files import STDIO, atomic_write_text, missing_file_hint, read_bytes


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


def loads_json(text: str | bytes, name: str = "<input>") -> object:
    """``json.loads`` whose every failure is one :class:`InputError` line naming the input:
    ``NAME:LINE:COL: WHY`` for a syntax error, and a plain message for text nested deeper
    than the parser can follow (which would otherwise end in a ``RecursionError``)."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{name}:{exc.lineno}:{exc.colno}: {exc.msg}") from exc
    except RecursionError:
        raise InputError(f"{name}: {TOO_DEEP}") from None


#: How deep arrays and objects may nest in a scene graph (its own structure needs 5 levels;
#: free-form ``metadata`` gets the rest, and the writer handles a little over 250).
MAX_DEPTH = 200

#: The message for JSON nested deeper than that (or too deep for the parser at all).
TOO_DEEP = f"JSON nested more than {MAX_DEPTH} levels deep"


def nesting_depth(value: object, limit: int = MAX_DEPTH) -> int:
    """How deep lists and dicts nest in ``value`` (a scalar is 0), counted up to ``limit + 1``
    (without recursion, so any depth the parser returned is safe to measure)."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return deepest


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
    raw = loads_json(text, name)
    if not isinstance(raw, dict):
        raise InputError(
            f"{name}: expected a JSON object at the top level, got {type(raw).__name__}"
        )
    if nesting_depth(raw) > MAX_DEPTH:
        raise InputError(f"{name}: {TOO_DEEP}")
    try:
        scene = SceneGraph.model_validate(raw)
    except ValidationError as exc:
        lines = [f"{name}: {p}" for p in _pydantic_problems(exc)]
        raise InputError(lines[0], lines, source=name) from exc
    if check:
        problems = check_scene(scene)
        if problems:
            lines = [f"{name}: {p}" for p in problems]
            raise InputError(lines[0], lines, source=name)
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
        raise InputError(f"{p}: no such file or folder{missing_file_hint(p)}")
    return [p]


def check_inputs(path: str | Path) -> list[tuple[str, list[str]]]:
    """Validate a scene-graph file without stopping at the first bad scene.

    ``(name, problems)`` for the file, or for every scene line of a JSONL file (``.jsonl``,
    names ``FILE:LINE``); an empty list of problems means valid. ``-`` reads one scene from
    stdin.
    """
    name = "<stdin>" if str(path) == STDIO else str(path)
    p = Path(path)
    try:
        if str(path) != STDIO and p.suffix == ".jsonl" and p.is_file():
            data = read_bytes(p)
        else:
            load_scene(path)
            return [(name, [])]
    except InputError as exc:
        return [(name, exc.problems)]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return [(name, [f"{name}: not UTF-8 text (byte {exc.start})"])]
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            where = f"{name}:{lineno}"
            try:
                parse_scene(line, name=where)
                out.append((where, []))
            except InputError as exc:
                out.append((where, exc.problems))
    return out or [(name, [f"{name}: no scene graphs in this JSONL file"])]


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
