"""Recognise an input file's format: the project's JSON or a Hydra (spark_dsg) scene graph."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ..schema import SceneGraph
from .files import STDIO, read_bytes
from .json import parse_scene

FORMATS = ("auto", "sgpredict", "hydra")


def looks_like_hydra(data: bytes) -> bool:
    """True for spark_dsg JSON (top-level ``nodes`` and ``edges``, no sgpredict format)."""
    try:
        head = json.loads(data)
    except (ValueError, UnicodeDecodeError, RecursionError):  # parse_scene says why
        return False
    return isinstance(head, dict) and "nodes" in head and "edges" in head and "format" not in head


def load_any(path: str, fmt: str = "auto") -> SceneGraph:
    """Load ``path`` (``-`` = stdin) as a scene graph, reading Hydra graphs through the
    Hydra importer (every room becomes ``partial``)."""
    if fmt not in FORMATS:
        raise InputError(f"unknown input format {fmt!r}; choose one of {', '.join(FORMATS)}")
    name = "<stdin>" if path == STDIO else path
    is_binary_dsg = path != STDIO and Path(path).suffix == ".sparkdsg"
    if fmt == "sgpredict" or (fmt == "auto" and not is_binary_dsg):
        data = read_bytes(path)
        if fmt == "sgpredict" or not looks_like_hydra(data):
            return parse_scene(data, name=name)
    else:
        data = None
    from . import hydra

    if path == STDIO:
        # spark_dsg reads files: spool stdin to a temporary file.
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            spooled = Path(tmp) / "stdin.json"
            spooled.write_bytes(data if data is not None else read_bytes(path))
            return hydra.load_hydra(spooled)
    return hydra.load_hydra(path)
