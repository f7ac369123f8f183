"""``sgpredict furnish``: the object layer alone, on a floor plan given in full."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..errors import InputError
from ..io.detect import FORMATS, load_any
from ..io.files import atomic_write_text
from ..io.json import dumps_scene
from ..pipeline import Completer, furnish_report
from .common import err_console, print_json


def register(app: typer.Typer) -> None:
    @app.command(
        "furnish",
        help="Furnish the rooms of a scene graph: the rooms and connections are kept exactly as "
        "given (none added), the observed objects unchanged, and every room of known category "
        "gets predicted objects around them.\n\n"
        "Example: sgpredict furnish examples/apartment_partial.json -o furnished.json --seed 1\n\n"
        "Example: cat plan.json | sgpredict furnish - -o - | sgpredict render - -o plan.png "
        "--style graph",
    )
    def furnish(
        source: str = typer.Argument(..., help="scene-graph file, Hydra graph, or - for stdin"),
        output: str = typer.Option(..., "-o", "--output", help="output file, or - for stdout"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
        steps: int = typer.Option(
            None, "--steps", help="reverse diffusion steps (default: model's)"
        ),
        device: str = typer.Option("cpu", "--device", help="cpu, cuda, ..."),
        checkpoints: Path = typer.Option(None, "--checkpoints", help="folder of checkpoints"),
        source_format: str = typer.Option(
            "auto", "--from", help=f"input format: {'|'.join(FORMATS)}"
        ),
        raw: bool = typer.Option(
            False, "--raw", help="objects as decoded: no placement clean-up of ours"
        ),
        as_json: bool = typer.Option(
            False, "--json", help="a JSON report (rooms, objects per room, seconds) on stdout"
        ),
    ) -> None:
        if as_json and output == "-":
            raise InputError("--json prints the report on stdout: give -o a file, not -")
        scene = load_any(source, source_format)
        completer = Completer(checkpoints=checkpoints, device=device, steps=steps, raw=raw)
        t = time.perf_counter()
        with err_console.status("furnishing"):
            result = completer.furnish(scene, seed=seed)
        seconds = time.perf_counter() - t
        atomic_write_text(output, dumps_scene(result))
        report = furnish_report(scene, result)
        report.update(output=output, seed=seed, seconds=round(seconds, 3))
        if as_json:
            print_json(report)
        elif output != "-":
            err_console.print(
                f"wrote {output}: {report['rooms']} rooms, {report['observed_objects']} observed "
                f"and {report['predicted_objects']} predicted objects ({seconds:.2f} s)",
                markup=False,
                highlight=False,
            )
