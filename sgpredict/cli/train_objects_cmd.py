"""``sgpredict train objects``: train the object-layer diffusion model."""

from __future__ import annotations

from pathlib import Path

import typer

from .train_cmd import (
    CONFIG_OPTION,
    DATA_OPTION,
    DEVICE_OPTION,
    JSON_OPTION,
    RESUME_OPTION,
    SET_OPTION,
    load_train_config,
    loss_text,
    report_run,
    train_app,
)


@train_app.command("objects")
def train_objects_cmd(
    data: Path = DATA_OPTION,
    out: Path = typer.Option(..., "--out", help="Output folder (objects.pt, log, state)."),
    config: Path | None = CONFIG_OPTION,
    overrides: list[str] = SET_OPTION,
    device: str | None = DEVICE_OPTION,
    resume: bool = RESUME_OPTION,
    json_out: bool = JSON_OPTION,
) -> None:
    """Train the MiDiffusion-style object model on the furnished rooms of --data.

    Writes OUT/objects.pt (weights, config, bounds, provenance), OUT/log.jsonl and a resumable
    OUT/train_state.pt. Runs data-parallel under torchrun unchanged.

    Example: sgpredict train objects --data data/synth --out runs/objects
    --config configs/objects.toml --set train.steps=200
    """
    from ..objects.training import ObjectTrainConfig, train_objects

    cfg = load_train_config(config, ObjectTrainConfig, overrides, device)
    summary = train_objects(data, out, cfg, resume=resume)
    report_run(
        summary,
        json_out,
        lambda s: (
            f"trained {s['steps']} steps in {s['wall_seconds']:.0f} s on "
            f"{s.get('train_rooms')} rooms; val loss {loss_text(s['val_loss'])}; "
            f"model -> {s['model']}"
        ),
    )


def register(app: typer.Typer) -> None:
    """Nothing to add to the main app: the command hangs off ``train_app`` (see train_cmd)."""
