"""Many inputs through one loaded completer: batch runs and a JSON-lines stream.

* :func:`gather_inputs` expands the inputs of ``sgpredict complete``: scene-graph (or Hydra)
  files, folders of ``*.json`` files (sorted by name) and ``.jsonl`` files (one scene graph a
  line), each becoming one :class:`Input` with a name for messages and a stem for its output;
* :func:`complete_inputs` completes them with :meth:`sgpredict.pipeline.Completer.complete_each`
  (network calls batched across inputs);
* :func:`write_outputs` writes the results to a folder (one file per input, same stem; with K
  samples ``STEM_000.json`` ...) or to one JSON-lines file (K lines per input, in input order);
* :func:`stream_completions` completes a JSON-lines stream one line at a time, for a process
  that stays alive and answers each input as soon as it is done.

A failed input never stops the others: in a JSON-lines output it becomes one error record
``{"error": MESSAGE, "input": NAME}`` (see :func:`error_record`), in a folder it gets no file.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from .errors import InputError, SgpredictError
from .io.files import STDIO, atomic_write_text, read_bytes
from .io.json import dumps_scene, parse_scene
from .pipeline import Completer, default_manhattan
from .schema import SceneGraph

#: ``format`` of an error record in a JSON-lines output.
ERROR_FORMAT = "sgpredict.error"


@dataclass
class Input:
    """One input scene: ``name`` for messages and records, ``stem`` for its output file."""

    name: str
    stem: str
    scene: SceneGraph | None = None
    error: SgpredictError | None = None


@dataclass
class BatchResult:
    """What :func:`complete_inputs` returns: per input, its hypotheses or its error."""

    inputs: list[Input]
    results: list[list[SceneGraph] | SgpredictError] = field(default_factory=list)

    @property
    def failed(self) -> list[tuple[Input, SgpredictError]]:
        return [
            (item, res)
            for item, res in zip(self.inputs, self.results, strict=True)
            if isinstance(res, SgpredictError)
        ]


def is_many(sources: list[str]) -> bool:
    """True unless ``sources`` is the single-file form (one file or ``-``, not ``.jsonl``)."""
    if len(sources) != 1:
        return True
    src = sources[0]
    if src == STDIO:
        return False
    p = Path(src)
    return p.is_dir() or p.suffix == ".jsonl"


def gather_inputs(sources: list[str], source_format: str = "auto") -> list[Input]:
    """Every input of ``sources`` (files, folders, ``.jsonl`` files), loaded and validated.

    An input that does not load keeps its error (``Input.error``); a source that does not
    exist, an empty folder, or two inputs with the same stem raise :class:`InputError`.
    """
    from .io.detect import load_any

    items: list[Input] = []
    for src in sources:
        if src == STDIO:
            raise InputError("- (stdin) takes one scene graph; use --stream for JSON lines")
        p = Path(src)
        if p.is_dir():
            files = sorted(q for q in p.glob("*.json") if q.is_file())
            if not files:
                raise InputError(f"{p}: no .json files in the folder")
            for f in files:
                items.append(_load(str(f), f.stem, lambda f=f: load_any(str(f), source_format)))
        elif p.suffix == ".jsonl":
            text = read_bytes(p).decode("utf-8", errors="replace")
            lines = text.splitlines()
            width = max(5, len(str(len(lines))))
            for lineno, line in enumerate(lines, start=1):
                if not line.strip():
                    continue
                name = f"{p}:{lineno}"
                items.append(
                    _load(
                        name,
                        f"{p.stem}_{lineno:0{width}d}",
                        lambda s=line, n=name: parse_scene(s, name=n),
                    )
                )
        elif not p.exists():
            raise InputError(f"{p}: no such file or folder")
        else:
            items.append(_load(str(p), p.stem, lambda p=p: load_any(str(p), source_format)))
    if not items:
        raise InputError("no inputs: every .jsonl input is empty")
    seen: dict[str, str] = {}
    for item in items:
        if item.stem in seen:
            raise InputError(
                f"{item.name} and {seen[item.stem]} would both write {item.stem}.json; "
                "rename one or write a .jsonl output"
            )
        seen[item.stem] = item.name
    return items


def _load(name: str, stem: str, load: Callable[[], SceneGraph]) -> Input:
    try:
        return Input(name=name, stem=stem, scene=load())
    except SgpredictError as exc:
        return Input(name=name, stem=stem, error=exc)


def completer_for(
    base: Completer, scene: SceneGraph, manhattan: bool | None, cache: dict
) -> Completer:
    """``base``, or a copy with the room post-processing ``scene`` needs (Manhattan or not,
    :func:`sgpredict.pipeline.default_manhattan`) when ``manhattan`` is None. Copies share the
    object predictor and are kept in ``cache``."""
    want = default_manhattan(scene) if manhattan is None else manhattan
    if want == base.manhattan:
        return base
    if want not in cache:
        objects = base.objects if base.with_objects else None  # loaded once, shared
        cache[want] = replace(base, manhattan=want, _rooms=None, _objects=objects)
        cache[want].timings = base.timings  # one set of timings for the whole run
    return cache[want]


def complete_inputs(
    completer: Completer,
    inputs: list[Input],
    num_samples: int = 1,
    seed: int = 0,
    batch_size: int = 64,
    manhattan: bool | None = None,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Complete every loaded input; inputs that need different room post-processing (real
    scans next to axis-aligned layouts) are batched separately."""
    results: list[list[SceneGraph] | SgpredictError] = [[] for _ in inputs]
    groups: dict[int, tuple[Completer, list[int]]] = {}
    cache: dict = {}
    for i, item in enumerate(inputs):
        if item.error is not None or item.scene is None:
            results[i] = item.error or InputError(f"{item.name}: not loaded")
            continue
        comp = completer_for(completer, item.scene, manhattan, cache)
        groups.setdefault(id(comp), (comp, []))[1].append(i)
    for comp, indices in groups.values():
        out = comp.complete_each(
            [inputs[i].scene for i in indices],  # type: ignore[misc]
            num_samples=num_samples,
            seed=seed,
            batch_size=batch_size,
            progress=progress,
        )
        for i, res in zip(indices, out, strict=True):
            if isinstance(res, SgpredictError):
                res = InputError(f"{inputs[i].name}: {res}")
            results[i] = res
    return BatchResult(inputs=inputs, results=results)


def error_record(name: str, error: SgpredictError | str) -> str:
    """One JSON line standing for an input that failed."""
    return (
        json.dumps({"format": ERROR_FORMAT, "input": name, "error": str(error)}, indent=None) + "\n"
    )


def jsonl_lines(name: str, result: list[SceneGraph] | SgpredictError) -> str:
    """The JSON lines of one input: one per hypothesis, or one error record."""
    if isinstance(result, SgpredictError):
        return error_record(name, result)
    return "".join(dumps_scene(scene, indent=None) for scene in result)


def output_is_jsonl(output: str) -> bool:
    return output == STDIO or output.endswith(".jsonl")


def write_outputs(batch: BatchResult, output: str, num_samples: int) -> list[str]:
    """Write the results to ``output`` (a folder, a ``.jsonl`` file or ``-``); the paths
    written. Each file is written whole or not at all."""
    if output_is_jsonl(output):
        text = "".join(
            jsonl_lines(item.name, res)
            for item, res in zip(batch.inputs, batch.results, strict=True)
        )
        atomic_write_text(output, text)
        return [output]
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: exists and is not a folder (several inputs need a folder "
                         "or a .jsonl output)")  # fmt: skip
    written = []
    for item, res in zip(batch.inputs, batch.results, strict=True):
        if isinstance(res, SgpredictError):
            continue
        names = (
            [f"{item.stem}.json"]
            if num_samples == 1
            else [f"{item.stem}_{k:03d}.json" for k in range(len(res))]
        )
        for name, scene in zip(names, res, strict=True):
            path = folder / name
            atomic_write_text(path, dumps_scene(scene))
            written.append(str(path))
    return written


def stream_completions(
    completer: Completer,
    lines: Iterable[str],
    num_samples: int = 1,
    seed: int = 0,
    manhattan: bool | None = None,
    name: str = "stdin",
) -> Iterator[tuple[str, list[SceneGraph] | SgpredictError]]:
    """(input name ``NAME line N``, hypotheses or error) for every non-blank line of ``lines``
    (JSON scene graphs), each completed with ``seed`` as soon as it is read, so the same line
    always gives the same answer. A bad line yields its error and the stream goes on; so does
    an unexpected failure inside the completer (reported as an internal error)."""
    cache: dict = {}
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        where = f"{name} line {lineno}"
        try:
            scene = parse_scene(text, name=where)
            comp = completer_for(completer, scene, manhattan, cache)
            yield where, comp.complete(scene, num_samples=num_samples, seed=seed)
        except SgpredictError as exc:
            message = str(exc)
            yield where, InputError(message if message.startswith(where) else f"{where}: {message}")
        except Exception as exc:  # noqa: BLE001 - a long-lived stream outlives one bad input
            yield (
                where,
                SgpredictError(
                    f"{where}: internal error ({type(exc).__name__}: {exc}); please report this "
                    "with the input line"
                ),
            )
