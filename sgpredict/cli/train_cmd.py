"""``sgpredict train ...``: training commands.

This module owns the ``train`` sub-app (``train_app``); other modules add their commands to it
(``train_rooms_cmd``, ``train_objects_cmd`` do ``from .train_cmd import train_app``). Every
trainer reads a TOML config (``--config``), accepts ``--set key=value`` overrides, shows a
progress bar, can ``--resume`` and runs data-parallel under ``torchrun`` unchanged.
"""

from __future__ import annotations

from pathlib import Path

import typer

from .common import err_console, print_json

train_app = typer.Typer(
    help="Train the networks (shape autoencoder, room model, object model).\n\n"
    "Example: sgpredict train shape-ae --data data/synth --out runs/shape_ae",
    no_args_is_help=True,
)

CONFIG_HELP = "TOML config file (defaults when omitted)."
SET_HELP = "Override a config key, e.g. --set train.steps=500 (repeatable)."
DEVICE_HELP = "cpu, cuda or auto (cuda when available)."


@train_app.command("shape-ae")
def train_shape_ae_cmd(
    data: Path = typer.Option(..., "--data", help="Folder with train.jsonl and val.jsonl."),
    out: Path = typer.Option(..., "--out", help="Output folder (model.pt, log, state)."),
    config: Path | None = typer.Option(None, "--config", help=CONFIG_HELP),
    overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
    device: str | None = typer.Option(None, "--device", help=DEVICE_HELP),
    resume: bool = typer.Option(False, "--resume", help="Continue from out/train_state.pt."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON."),
) -> None:
    """Train the room-shape point-cloud autoencoder (Chamfer loss) on the rooms of --data.

    Example: sgpredict train shape-ae --data data/synth --out runs/shape_ae
    --config configs/shape_ae.toml --set train.steps=200
    """
    from ..train.config import load_config
    from ..train.shape_ae import ShapeAETrainConfig, train_shape_ae

    sets = list(overrides)
    if device is not None:
        sets.append(f'train.device="{device}"')
    cfg = load_config(config, ShapeAETrainConfig, sets)
    summary = train_shape_ae(data, out, cfg, resume=resume)
    if summary.get("rank", 0) != 0:
        return  # under torchrun only rank 0 reports
    if json_out:
        print_json(summary)
    else:
        err_console.print(
            f"trained {summary['steps']} steps in {summary['wall_seconds']:.0f} s; "
            f"val Chamfer {summary['val_loss']:.4f}; model -> {summary['model']}",
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    """Add ``sgpredict train`` to the main app."""
    app.add_typer(train_app, name="train")
