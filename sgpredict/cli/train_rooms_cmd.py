"""``sgpredict train rooms``: train the room-layer graph diffusion model (one variant)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import err_console, print_json
from .train_cmd import CONFIG_HELP, DEVICE_HELP, SET_HELP, train_app

VARIANT_HELP = (
    "Parameterisation: cont-label-disc-edge (the paper's best, default), disc-label-disc-edge, "
    "disc-label-cont-edge or cont-label-cont-edge."
)


@train_app.command("rooms")
def train_rooms_cmd(
    data: Path = typer.Option(..., "--data", help="Folder with train.jsonl and val.jsonl."),
    out: Path = typer.Option(..., "--out", help="Output folder (model.pt, log, state)."),
    variant: str | None = typer.Option(None, "--variant", help=VARIANT_HELP),
    config: Path | None = typer.Option(None, "--config", help=CONFIG_HELP),
    shape_ae: Path | None = typer.Option(
        None, "--shape-ae", help="Shape autoencoder checkpoint (default: checkpoints/shape_ae.pt)."
    ),
    overrides: list[str] = typer.Option([], "--set", help=SET_HELP),
    device: str | None = typer.Option(None, "--device", help=DEVICE_HELP),
    resume: bool = typer.Option(False, "--resume", help="Continue from out/train_state.pt."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON."),
) -> None:
    """Train the room diffusion model (labels, geometry, traversability) on --data.

    Example: sgpredict train rooms --variant cont-label-disc-edge --data data/synth --out runs/rooms

    Options: --config configs/rooms.toml, --set train.max_minutes=45, --shape-ae PATH.
    """
    from ..rooms.train import RoomsTrainConfig, train_rooms
    from ..rooms.variants import get_variant
    from ..train.config import load_config

    sets = list(overrides)
    if variant is not None:
        get_variant(variant)  # a clear error before anything is loaded
        sets.append(f'model.variant="{variant}"')
    if device is not None:
        sets.append(f'train.device="{device}"')
    cfg = load_config(config, RoomsTrainConfig, sets)
    summary = train_rooms(data, out, cfg, shape_ae=shape_ae, resume=resume)
    if json_out:
        if summary.get("rank", 0) == 0:
            print_json(summary)
    elif summary.get("rank", 0) == 0:
        val = summary["val_loss"]
        err_console.print(
            f"trained {summary['variant']} for {summary['steps']} steps in "
            f"{summary['wall_seconds']:.0f} s; val loss "
            f"{'-' if val is None else f'{val:.4f}'}; model -> {summary['model']}",
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    """Nothing to add at the top level: ``rooms`` hangs off the ``train`` group."""
