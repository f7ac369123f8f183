"""``sgpredict train objects``: train the object-layer diffusion model."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import err_console, print_json
from .train_cmd import CONFIG_HELP, DEVICE_HELP, SET_HELP, train_app


@train_app.command("objects")
def train_objects_cmd(
    data: Path = typer.Option(..., "--data", help="Folder with train.jsonl and val.jsonl."),
    out: Path = typer.Option(..., "--out", help="Output folder (objects.pt, log, state)."),
    config: Path | None = typer.Option(None, "--config", help=CONFIG_HELP),
    overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
    device: str | None = typer.Option(None, "--device", help=DEVICE_HELP),
    resume: bool = typer.Option(False, "--resume", help="Continue from out/train_state.pt."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON."),
) -> None:
    """Train the MiDiffusion-style object model on the furnished rooms of --data.

    Writes OUT/objects.pt (weights, config, bounds, provenance), OUT/log.jsonl and a resumable
    OUT/train_state.pt. Runs data-parallel under torchrun unchanged.

    Example: sgpredict train objects --data data/synth --out runs/objects
    --config configs/objects.toml --set train.steps=200
    """
    from ..objects.training import ObjectTrainConfig, train_objects
    from ..train.config import load_config

    sets = list(overrides)
    if device is not None:
        sets.append(f'train.device="{device}"')
    cfg = load_config(config, ObjectTrainConfig, sets)
    summary = train_objects(data, out, cfg, resume=resume)
    if summary.get("rank", 0) != 0:
        return
    if json_out:
        print_json(summary)
    else:
        val = summary["val_loss"]
        err_console.print(
            f"trained {summary['steps']} steps in {summary['wall_seconds']:.0f} s on "
            f"{summary['train_rooms']} rooms; val loss "
            f"{'-' if val is None else f'{val:.4f}'}; model -> {summary['model']}",
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    """Nothing to add to the main app: the command hangs off ``train_app`` (see train_cmd)."""
