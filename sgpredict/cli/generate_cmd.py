"""``sgpredict generate``: unconditioned generation."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ..io.files import atomic_write_text
from ..io.json import dumps_scene
from .common import err_console


def register(app: typer.Typer) -> None:
    @app.command(
        "generate",
        help="Generate buildings from scratch (no observation), one JSON file per scene.\n\n"
        "Example: sgpredict generate -n 1024 -o generated/ --seed 0",
    )
    def generate(
        output: Path = typer.Option(..., "-o", "--output", help="output folder (or a .jsonl file)"),
        count: int = typer.Option(16, "-n", "--num", help="number of scenes"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
        steps: int = typer.Option(None, "--steps", help="reverse diffusion steps of both layers"),
        object_steps: int = typer.Option(
            None,
            "--object-steps",
            help="reverse steps of the object layer alone (default: --steps)",
        ),
        batch_size: int = typer.Option(64, "--batch-size", help="scenes per batch"),
        device: str = typer.Option("cpu", "--device"),
        checkpoints: Path = typer.Option(None, "--checkpoints", help="folder of checkpoints"),
        no_objects: bool = typer.Option(False, "--no-objects", help="room layer only"),
        raw: bool = typer.Option(
            False, "--raw", help="no clean-up of ours: keep overlapping rooms, objects as decoded"
        ),
        guide: bool = typer.Option(
            None,
            "--guide/--no-guide",
            help="layout guidance while sampling rooms (ours): rooms that fit together before "
            "any clean-up (default: off, the measured better)",
        ),
        candidates: int = typer.Option(
            None,
            "--candidates",
            help="room layouts sampled per scene, the most compact footprint kept (ours; "
            "default: the bundled model card's)",
        ),
    ) -> None:
        from ..pipeline import Completer

        if count < 1:
            raise InputError(f"-n must be at least 1, got {count}")
        if candidates is not None and candidates < 1:
            raise InputError(f"--candidates must be at least 1, got {candidates}")
        completer = Completer(
            checkpoints=checkpoints,
            device=device,
            with_objects=not no_objects,
            steps=steps,
            object_steps=object_steps,
            raw=raw,
            guidance=guide,
        )
        with err_console.status(f"generating {count} scene(s)"):
            scenes = completer.generate(
                count, seed=seed, batch_size=batch_size, candidates=candidates
            )
        if output.suffix == ".jsonl":
            atomic_write_text(output, "".join(dumps_scene(s, indent=None) for s in scenes))
        else:
            for i, scene in enumerate(scenes):
                atomic_write_text(output / f"generated_{i:05d}.json", dumps_scene(scene))
        err_console.print(f"wrote {len(scenes)} scene(s) to {output}", markup=False)
