"""The Python API: what the ``sgpredict`` commands do, as functions for robots and notebooks.

Everything here is re-exported by the package (``from sgpredict import Completer, load_scene``)
and imported only when first used, so ``import sgpredict`` stays light (no torch). Scenes are
:class:`sgpredict.schema.SceneGraph` objects (pydantic models, validated on the way in and
out); files are the project's JSON format (docs/format.md). See docs/api.md for examples.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import InputError
from .io.files import atomic_write_bytes
from .io.json import dump_scene, dumps_scene, load_scene, load_scenes, parse_scene
from .pipeline import Completer
from .schema import SceneGraph, check_scene

__all__ = [
    "Completer",
    "SceneGraph",
    "check_scene",
    "dumps_scene",
    "evaluate",
    "load_scene",
    "load_scenes",
    "parse_scene",
    "query_scenes",
    "render_scene",
    "save_scene",
]


def save_scene(scene: SceneGraph, path: str | Path) -> None:
    """Write ``scene`` as a JSON file (``-`` = stdout), whole or not at all; the same scene
    always gives the same bytes."""
    if not isinstance(scene, SceneGraph):
        raise InputError(f"save_scene needs a SceneGraph, got {type(scene).__name__}")
    dump_scene(scene, path)


def render_scene(
    scene: SceneGraph,
    path: str | Path | None = None,
    style: str = "layout",
    size: int | None = None,
    **options: Any,
) -> bytes:
    """PNG bytes of ``scene`` drawn in ``style`` (``layout``, ``overlay``, ``graph`` or
    ``layered``, as ``sgpredict render --style``); also written to ``path`` when given."""
    from .render import render_png

    data = render_png(scene, style, size=size, **options)
    if path is not None:
        atomic_write_bytes(path, data)
    return data


def query_scenes(scenes: Sequence[SceneGraph], object_label: str | None = None, **options: Any):
    """Statistics over K completed hypotheses of one building (``sgpredict query``): per room
    category the probability that such a room lies beyond the frontier, an occupancy grid, and
    for ``object_label`` where that object is likely to be. Returns a
    :class:`sgpredict.query.QueryResult` (``.to_json()`` gives the command's ``--json``).
    ``options`` go to :func:`sgpredict.query.query` (``cell=`` the grid's cell in metres)."""
    from .query import query

    return query(list(scenes), object_label=object_label, **options)


def evaluate(
    reference: str | Path | Sequence[SceneGraph],
    generated: str | Path | Sequence[SceneGraph],
    *,
    layer: str = "rooms",
    partial: str | Path | Sequence[SceneGraph] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """The report of ``sgpredict evaluate --json`` between a reference and a generated set.

    Each set is a folder of ``.json`` files, a ``.jsonl`` file, or a list of scene graphs.
    ``options`` are the fields of :class:`sgpredict.metrics.report.EvaluateOptions`
    (``fid=False`` skips FID/KID, ``seed=``, ...). ``partial``: the inputs ``generated`` was
    completed from, for the completion-consistency figures.
    """
    from .metrics.report import EvaluateOptions
    from .metrics.report import evaluate as run_evaluate

    try:
        settings = EvaluateOptions(**options)
    except TypeError as exc:
        raise InputError(f"evaluate: {exc}") from exc
    with tempfile.TemporaryDirectory(prefix="sgpredict-api-") as tmp:
        ref = _as_set(reference, Path(tmp) / "reference.jsonl")
        gen = _as_set(generated, Path(tmp) / "generated.jsonl")
        part = None if partial is None else _as_set(partial, Path(tmp) / "partial.jsonl")
        return run_evaluate(ref, gen, settings, layer=layer, partial_path=part)


def _as_set(scenes: str | Path | Sequence[SceneGraph], spill: Path) -> str | Path:
    """A path for a set of scenes: the path itself, or ``spill`` holding the listed scenes."""
    if isinstance(scenes, (str, Path)):
        return scenes
    scenes = list(scenes)
    bad = [type(s).__name__ for s in scenes if not isinstance(s, SceneGraph)]
    if bad:
        raise InputError(f"evaluate: expected scene graphs, got {bad[0]}")
    spill.write_text("".join(dumps_scene(s, indent=None) for s in scenes), encoding="utf-8")
    return spill
