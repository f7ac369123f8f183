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


DATA_OPTION = typer.Option(..., "--data", help="Folder with train.jsonl and val.jsonl.")
CONFIG_OPTION = typer.Option(None, "--config", help=CONFIG_HELP)
SET_OPTION = typer.Option([], "--set", help=SET_HELP)
DEVICE_OPTION = typer.Option(None, "--device", help=DEVICE_HELP)
RESUME_OPTION = typer.Option(False, "--resume", help="Continue from out/train_state.pt.")
JSON_OPTION = typer.Option(False, "--json", help="Print the run summary as JSON.")


def load_train_config(
    config: Path | None, cls, overrides: list[str], device: str | None, extra: list[str] = ()
):
    """The trainer config: the TOML file, then ``--set`` overrides, then ``extra`` and
    ``--device`` (which win)."""
    from ..train.config import load_config

    sets = [*overrides, *extra]
    if device is not None:
        sets.append(f'train.device="{device}"')
    return load_config(config, cls, sets)


def report_run(summary: dict, json_out: bool, line) -> None:
    """Rank 0 only (under torchrun): the summary as JSON, or ``line(summary)`` on stderr."""
    if summary.get("rank", 0) != 0:
        return
    if json_out:
        print_json(summary)
    else:
        err_console.print(line(summary), highlight=False)


def loss_text(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


@train_app.command("shape-ae")
def train_shape_ae_cmd(
    data: Path = DATA_OPTION,
    out: Path = typer.Option(..., "--out", help="Output folder (model.pt, log, state)."),
    config: Path | None = CONFIG_OPTION,
    overrides: list[str] = SET_OPTION,
    device: str | None = DEVICE_OPTION,
    resume: bool = RESUME_OPTION,
    json_out: bool = JSON_OPTION,
) -> None:
    """Train the room-shape point-cloud autoencoder (Chamfer loss) on the rooms of --data.

    Example: sgpredict train shape-ae --data data/synth --out runs/shape_ae
    --config configs/shape_ae.toml --set train.steps=200
    """
    from ..train.shape_ae import ShapeAETrainConfig, train_shape_ae

    cfg = load_train_config(config, ShapeAETrainConfig, overrides, device)
    summary = train_shape_ae(data, out, cfg, resume=resume)
    report_run(
        summary,
        json_out,
        lambda s: (
            f"trained {s['steps']} steps in {s['wall_seconds']:.0f} s; "
            f"val Chamfer {loss_text(s['val_loss'])}; model -> {s['model']}"
        ),
    )


def register(app: typer.Typer) -> None:
    """Add ``sgpredict train`` to the main app."""
    app.add_typer(train_app, name="train")
