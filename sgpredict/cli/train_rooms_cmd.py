"""``sgpredict train rooms``: train the room-layer graph diffusion model (one variant)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..errors import InputError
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

VARIANT_HELP = (
    "Parameterisation: cont-label-disc-edge (the paper's best, default), disc-label-disc-edge, "
    "disc-label-cont-edge or cont-label-cont-edge."
)


@train_app.command("rooms")
def train_rooms_cmd(
    data: Path = DATA_OPTION,
    out: Path = typer.Option(..., "--out", help="Output folder (model.pt, log, state)."),
    variant: str | None = typer.Option(None, "--variant", help=VARIANT_HELP),
    config: Path | None = CONFIG_OPTION,
    shape_ae: Path | None = typer.Option(
        None, "--shape-ae", help="Shape autoencoder checkpoint (default: checkpoints/shape_ae.pt)."
    ),
    init: Path | None = typer.Option(
        None,
        "--init",
        help="Room checkpoint to fine-tune from (e.g. checkpoints/rooms.pt; config key init).",
    ),
    overrides: list[str] = SET_OPTION,
    device: str | None = DEVICE_OPTION,
    resume: bool = RESUME_OPTION,
    json_out: bool = JSON_OPTION,
) -> None:
    """Train the room diffusion model (labels, geometry, traversability) on --data.

    Example: sgpredict train rooms --variant cont-label-disc-edge --data data/synth --out runs/rooms

    Options: --config configs/rooms.toml, --set train.max_minutes=45, --shape-ae PATH.

    Conditional denoiser, fine-tuned from the bundled model: sgpredict train rooms --data
    data/synth --out runs/rooms_cond --config configs/rooms_cond.toml --init checkpoints/rooms.pt
    """
    from ..rooms.train import RoomsTrainConfig, train_rooms
    from ..rooms.variants import get_variant

    extra = []
    if variant is not None:
        get_variant(variant)  # a clear error before anything is loaded
        extra.append(f'model.variant="{variant}"')
    if init is not None:
        if not init.is_file():
            raise InputError(f"{init}: checkpoint not found")
        extra.append(f"init={json.dumps(str(init))}")
    cfg = load_train_config(config, RoomsTrainConfig, overrides, device, extra)
    source = None
    if cfg.model.reference:  # reference inputs: leave-one-out retrieval over the training split
        from ..pipeline import training_retrieval

        source = training_retrieval(
            data / "train.jsonl", cfg.model.max_rooms, cfg.masking.reference_candidates
        )
    summary = train_rooms(data, out, cfg, shape_ae=shape_ae, resume=resume, reference_source=source)
    report_run(
        summary,
        json_out,
        lambda s: (
            f"trained {s['variant']} for {s['steps']} steps in "
            f"{s['wall_seconds']:.0f} s; val loss {loss_text(s['val_loss'])}; "
            f"model -> {s['model']}"
        ),
    )


def register(app: typer.Typer) -> None:
    """Nothing to add at the top level: ``rooms`` hangs off the ``train`` group."""
