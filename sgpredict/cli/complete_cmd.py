"""``sgpredict complete``: one scene, many scenes in one process, or a JSON-lines stream."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer

from ..errors import InputError
from .common import err_console, print_json, progress

METHOD_NAMES = "diffusion|retrieval"
FORMAT_NAMES = "auto|sgpredict|hydra"


def register(app: typer.Typer) -> None:
    @app.command(
        "complete",
        help="Complete a partial scene graph: rooms beyond the frontier, then objects.\n\n"
        "Example: sgpredict complete examples/apartment_partial.json -o out.json "
        "--render out.png\n\n"
        "Example: sgpredict import hydra g.json -o - | sgpredict complete - -o - | "
        "sgpredict render - -o g.png\n\n"
        "Many inputs in one process (files, folders of .json, .jsonl files; network calls "
        "batched across inputs), one file per input in a folder, or one .jsonl:\n\n"
        "Example: sgpredict complete data/synth/test_masked/partial -o completed/\n\n"
        "Example: sgpredict complete a.json b.json scenes.jsonl -o completed.jsonl --json\n\n"
        "A process that stays alive: JSON lines in on stdin, one line out per input as soon "
        "as it is done; a bad line gives an error record and the stream goes on:\n\n"
        "Example: cat scenes.jsonl | sgpredict complete --stream > completed.jsonl",
    )
    def complete(
        sources: list[str] = typer.Argument(
            None,
            help="scene-graph file, Hydra graph, or - for stdin; several files, folders of "
            ".json files, or .jsonl files complete in one batch",
            show_default=False,
            metavar="INPUT",
        ),
        output: str = typer.Option(
            None, "-o", "--output", help="output file, .jsonl, folder (many inputs), or -"
        ),
        samples: int = typer.Option(1, "--samples", "-k", help="number of hypotheses K"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
        method: str = typer.Option("diffusion", "--method", help=f"room layer: {METHOD_NAMES}"),
        steps: int = typer.Option(
            None,
            "--steps",
            help="reverse diffusion steps of both layers (default: each model's own; "
            "fewer room steps under observation conditioning)",
        ),
        object_steps: int = typer.Option(
            None,
            "--object-steps",
            help="reverse steps of the object layer alone (default: --steps)",
        ),
        device: str = typer.Option("cpu", "--device", help="cpu, cuda, ..."),
        checkpoints: Path = typer.Option(None, "--checkpoints", help="folder of checkpoints"),
        source_format: str = typer.Option("auto", "--from", help=f"input format: {FORMAT_NAMES}"),
        no_objects: bool = typer.Option(False, "--no-objects", help="complete the room layer only"),
        manhattan: bool = typer.Option(
            None,
            "--manhattan/--no-manhattan",
            help="axis-aligned room post-processing (default: off for Hydra/Matterport3D input)",
        ),
        render: Path = typer.Option(None, "--render", help="also write an overlay PNG (sample 0)"),
        hydra_out: Path = typer.Option(
            None, "--hydra-out", help="also write sample 0 as spark_dsg"
        ),
        raw: bool = typer.Option(
            False, "--raw", help="no clean-up of ours: keep overlapping rooms, objects as decoded"
        ),
        guide: bool = typer.Option(
            None,
            "--guide/--no-guide",
            help="layout guidance while sampling rooms (ours): rooms that fit together, inside "
            "the retrieved layout's footprint, before any clean-up (default: on, the measured "
            "better)",
        ),
        conditioning: str = typer.Option(
            None,
            "--conditioning",
            help="diffusion completion: observation (a conditional room model is told what is "
            "known) or zero-shot (the paper's replacement only); default: observation for a "
            "conditional checkpoint, zero-shot otherwise",
        ),
        cfg_scale: float = typer.Option(
            1.0, "--cfg-scale", help="classifier-free guidance scale of observation conditioning"
        ),
        grow_closed: bool = typer.Option(
            False,
            "--grow-closed",
            help="diffusion: also add rooms around an input whose rooms are all fully observed "
            "(by default such a closed input gets new rooms only in the gaps of its building)",
        ),
        through_walls: bool = typer.Option(
            False,
            "--through-walls",
            help="diffusion: a new room's connections run through shared walls (one to a room "
            "left metres away is dropped and the graph joined through the room between)",
        ),
        footprint_prior: str | None = typer.Option(
            None,
            "--footprint-prior",
            show_default=False,
            help="diffusion: how the footprint of the nearest training layout aligned to the "
            "input bounds the new rooms: guide (default: guidance pulls them into it), bound "
            "(the clean-up also cuts them to it: nearer the truth, less realistic) or off",
        ),
        frame: str | None = typer.Option(
            None,
            "--frame",
            show_default=False,
            help="diffusion: the frame an input with a partly seen room is sampled in: "
            "reference (centred on the nearest training layout aligned to its rooms) or seen "
            "(centred on its seen outlines); default: the one the room model was trained in",
        ),
        candidates: int | None = typer.Option(
            None,
            "--candidates",
            min=1,
            show_default=False,
            help="diffusion: layouts sampled per hypothesis, one kept (best-of-K, see "
            "--selection; default 3; 1: every sample as it comes)",
        ),
        selection: str | None = typer.Option(
            None,
            "--selection",
            show_default=False,
            help="diffusion: which candidate is kept: footprint (the one whose footprint agrees "
            "best with the nearest training layout aligned to the observed rooms; the default "
            "when the checkpoint folder has a retrieval index) or count (the median room count)",
        ),
        stream: bool = typer.Option(
            False,
            "--stream",
            help="read JSON lines on stdin, write one JSON line per input (K with --samples) "
            "to stdout as soon as it is done",
        ),
        batch_size: int = typer.Option(
            64, "--batch-size", min=1, help="many inputs: hypotheses per network batch"
        ),
        as_json: bool = typer.Option(
            False, "--json", help="a JSON report (outputs, failures, timings) on stdout"
        ),
        threads: int = typer.Option(
            1,
            "--threads",
            min=0,
            help="torch CPU threads (0: torch's default; 1 is fastest for these small networks)",
        ),
    ) -> None:
        from ..pipeline import METHODS, Completer
        from ..rooms.conditioning import CONDITIONINGS

        t_start = time.perf_counter()
        sources = list(sources or [])
        if samples < 1:
            raise InputError(f"--samples must be at least 1, got {samples}")
        if method not in METHODS:
            raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if conditioning is not None and conditioning not in CONDITIONINGS:
            raise InputError(
                f"unknown conditioning {conditioning!r}; choose one of {', '.join(CONDITIONINGS)}"
            )
        if stream:
            if sources and sources != ["-"]:
                raise InputError("--stream reads stdin: give no input files (or -)")
            if output not in (None, "-"):
                raise InputError("--stream writes to stdout: leave out -o (or give -o -)")
            if as_json or render is not None or hydra_out is not None:
                raise InputError(
                    "--stream writes scene graphs only: no --json/--render/--hydra-out"
                )
        else:
            if not sources:
                raise InputError("missing input: give a scene-graph file, a folder, a .jsonl, or -")
            if output is None:
                raise InputError("missing -o/--output (a file, a .jsonl, a folder, or -)")
            if as_json and output == "-":
                raise InputError(
                    "--json prints the report on stdout: write the scenes with -o FILE"
                )

        def make(manhattan_value: bool | None) -> Completer:
            return Completer(
                method=method,
                checkpoints=checkpoints,
                device=device,
                with_objects=not no_objects,
                steps=steps,
                object_steps=object_steps,
                manhattan=manhattan_value,
                raw=raw,
                guidance=guide,
                threads=threads or None,
                conditioning=conditioning,
                cfg_scale=cfg_scale,
                candidates=candidates,
                selection=selection,
                grow_closed=grow_closed,
                through_walls=through_walls,
                frame=frame,
                footprint_prior=footprint_prior,
            )

        if stream:
            _stream(make(manhattan), samples, seed, manhattan, t_start)
            return
        from ..batch import is_many

        if is_many(sources):
            if render is not None or hydra_out is not None:
                raise InputError("--render and --hydra-out take one input")
            _many(make(manhattan), sources, source_format, output, samples, seed, manhattan,
                  batch_size, as_json, t_start)  # fmt: skip
            return
        _single(make, sources[0], source_format, output, samples, seed, manhattan, render,
                hydra_out, method, as_json, t_start)  # fmt: skip


def _single(make, source, source_format, output, samples, seed, manhattan, render, hydra_out,
            method, as_json, t_start) -> None:  # fmt: skip
    """One input, K hypotheses: OUT, or OUT_000.json ... (a .jsonl or - holds all K)."""
    from ..io.detect import load_any
    from ..io.files import atomic_write_text
    from ..io.json import dumps_scene
    from ..pipeline import default_manhattan, sample_paths

    scene = load_any(source, source_format)
    completer = make(default_manhattan(scene) if manhattan is None else manhattan)
    _load_predictors(completer)
    t_load = time.perf_counter()
    with err_console.status(f"completing {samples} sample(s) with {method}"):
        results = completer.complete(scene, num_samples=samples, seed=seed)
    t_done = time.perf_counter()
    paths = sample_paths(output, len(results))
    if len(paths) == 1 and len(results) > 1:
        text = "".join(dumps_scene(r, indent=None) for r in results)
        atomic_write_text(paths[0], text)
    else:
        for path, result in zip(paths, results, strict=True):
            atomic_write_text(path, dumps_scene(result))
    if render is not None:
        from ..io.files import atomic_write_bytes
        from ..render import render_png

        atomic_write_bytes(render, render_png(results[0], "overlay"))
    if hydra_out is not None:
        from ..io.hydra import save_hydra

        save_hydra(results[0], hydra_out)
    if output != "-":
        new = sum(r.status == "predicted" and r.observed_polygon is None for r in results[0].rooms)
        err_console.print(
            f"wrote {len(results)} completion(s) to {', '.join(paths[:3])}"
            f"{' ...' if len(paths) > 3 else ''}; sample 0 has {len(results[0].rooms)} rooms "
            f"({new} new) and {len(results[0].objects)} objects "
            f"({t_done - t_load:.2f} s completing)",
            markup=False,
            highlight=False,
        )
    if as_json:
        print_json(
            {
                "inputs": 1,
                "completed": 1,
                "failed": [],
                "samples": samples,
                "outputs": paths,
                "timings_s": _timings(completer.timings, t_start, t_load, t_done),
            }
        )


def _many(completer, sources, source_format, output, samples, seed, manhattan, batch_size,
          as_json, t_start) -> None:  # fmt: skip
    """Many inputs through one completer; per-input failures are reported, the rest written."""
    from ..batch import complete_inputs, gather_inputs, write_outputs

    inputs = gather_inputs(sources, source_format)
    _load_predictors(completer)
    t_load = time.perf_counter()
    total = sum(samples for item in inputs if item.error is None)
    with progress(transient=True) as bar:
        task = bar.add_task(f"completing {len(inputs)} input(s)", total=total)
        batch = complete_inputs(
            completer,
            inputs,
            num_samples=samples,
            seed=seed,
            batch_size=batch_size,
            manhattan=manhattan,
            progress=lambda n: bar.advance(task, n),
        )
    t_done = time.perf_counter()
    written = write_outputs(batch, output, samples)
    failed = batch.failed
    for _, error in failed[:20]:
        err_console.print(f"error: {error}", markup=False, highlight=False, soft_wrap=True)
    if len(failed) > 20:
        err_console.print(f"error: ... and {len(failed) - 20} more failed inputs", markup=False)
    ok = len(inputs) - len(failed)
    seconds = t_done - t_load
    if output != "-":
        err_console.print(
            f"completed {ok} of {len(inputs)} input(s) ({samples} sample(s) each) in "
            f"{seconds:.1f} s ({ok / seconds if seconds > 0 else 0:.2f} inputs/s); wrote "
            f"{output}",
            markup=False,
            highlight=False,
        )
    if as_json:
        print_json(
            {
                "inputs": len(inputs),
                "completed": ok,
                "failed": [{"input": item.name, "error": str(err)} for item, err in failed],
                "samples": samples,
                "outputs": written,
                "timings_s": _timings(completer.timings, t_start, t_load, t_done),
                "inputs_per_s": round(ok / seconds, 4) if seconds > 0 else None,
            }
        )
    if failed:
        raise typer.Exit(code=2)


def _stream(completer, samples, seed, manhattan, t_start) -> None:
    """JSON lines in, JSON lines out, one input at a time; exit 2 at the end if any failed."""
    from ..batch import jsonl_lines, stream_completions

    _load_predictors(completer)  # before the first line arrives
    done = failed = 0
    out = sys.stdout
    for name, result in stream_completions(
        completer,
        iter(sys.stdin.readline, ""),
        num_samples=samples,
        seed=seed,
        manhattan=manhattan,
    ):
        if isinstance(result, Exception):
            failed += 1
            err_console.print(f"error: {result}", markup=False, highlight=False, soft_wrap=True)
        else:
            done += 1
        out.write(jsonl_lines(name, result))
        out.flush()
    err_console.print(
        f"stream: completed {done} input(s), {failed} failed, in "
        f"{time.perf_counter() - t_start:.1f} s",
        markup=False,
        highlight=False,
    )
    if failed:
        raise typer.Exit(code=2)


def _timings(stages: dict, t_start: float, t_load: float, t_done: float) -> dict:
    """Wall-clock seconds: start-up and loading, completing (and its stages), total."""
    out = {"load": t_load - t_start, "complete": t_done - t_load}
    out.update({k: v for k, v in stages.items()})
    out["total"] = time.perf_counter() - t_start
    return {k: round(float(v), 4) for k, v in out.items()}


def _load_predictors(completer) -> None:
    """Load the checkpoints now (not on the first input), so timings separate the two."""
    completer.rooms  # noqa: B018
    if completer.with_objects:
        completer.objects  # noqa: B018
