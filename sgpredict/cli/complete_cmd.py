"""``sgpredict complete``."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ..io.detect import FORMATS, load_any
from ..io.files import atomic_write_text
from ..io.json import dumps_scene
from ..pipeline import METHODS, Completer, default_manhattan, sample_paths
from .common import err_console


def register(app: typer.Typer) -> None:
    @app.command(
        "complete",
        help="Complete a partial scene graph: rooms beyond the frontier, then objects.\n\n"
        "Example: sgpredict complete examples/apartment_partial.json -o out.json "
        "--render out.png\n\n"
        "Example: sgpredict import hydra g.json -o - | sgpredict complete - -o - | "
        "sgpredict render - -o g.png",
    )
    def complete(
        source: str = typer.Argument(..., help="scene-graph file, Hydra graph, or - for stdin"),
        output: str = typer.Option(..., "-o", "--output", help="output file, .jsonl, or -"),
        samples: int = typer.Option(1, "--samples", "-k", help="number of hypotheses K"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
        method: str = typer.Option(
            "diffusion", "--method", help=f"room layer: {'|'.join(METHODS)}"
        ),
        steps: int = typer.Option(
            None, "--steps", help="reverse diffusion steps (default: model's)"
        ),
        device: str = typer.Option("cpu", "--device", help="cpu, cuda, ..."),
        checkpoints: Path = typer.Option(None, "--checkpoints", help="folder of checkpoints"),
        source_format: str = typer.Option(
            "auto", "--from", help=f"input format: {'|'.join(FORMATS)}"
        ),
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
            help="layout guidance while sampling rooms (ours): rooms that fit together before "
            "any clean-up (default: on, the measured better)",
        ),
    ) -> None:
        if samples < 1:
            raise InputError(f"--samples must be at least 1, got {samples}")
        scene = load_any(source, source_format)
        completer = Completer(
            method=method,
            checkpoints=checkpoints,
            device=device,
            with_objects=not no_objects,
            steps=steps,
            manhattan=default_manhattan(scene) if manhattan is None else manhattan,
            raw=raw,
            guidance=guide,
        )
        with err_console.status(f"completing {samples} sample(s) with {method}"):
            results = completer.complete(scene, num_samples=samples, seed=seed)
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
            new = sum(
                r.status == "predicted" and r.observed_polygon is None for r in results[0].rooms
            )
            err_console.print(
                f"wrote {len(results)} completion(s) to {', '.join(paths[:3])}"
                f"{' ...' if len(paths) > 3 else ''}; sample 0 has {len(results[0].rooms)} rooms "
                f"({new} new) and {len(results[0].objects)} objects",
                markup=False,
                highlight=False,
            )
