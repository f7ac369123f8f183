"""``sgpredict train retrieval``: build the retrieval baseline's index of training scenes."""

from __future__ import annotations

from pathlib import Path

import typer  # noqa: E402  (after train_app, so the import order stays obvious)

from ..errors import InputError
from .common import err_console
from .train_cmd import train_app


@train_app.command("retrieval")
def train_retrieval_cmd(
    data: Path = typer.Option(
        ..., "--data", help="Training scenes: folder, .jsonl, or a folder with train.jsonl."
    ),
    out: Path = typer.Option(..., "-o", "--out", help="Index file (.jsonl.gz)."),
) -> None:
    """Index the room layers of the training scenes for `complete --method retrieval`.

    Example: sgpredict train retrieval --data data/synth -o checkpoints/retrieval_index.jsonl.gz
    """
    from ..baselines.retrieval import RetrievalIndex
    from ..io.json import load_scenes

    source = data / "train.jsonl" if (data / "train.jsonl").is_file() else data
    if not source.exists():
        raise InputError(f"{source}: no such file or folder")
    index = RetrievalIndex(scene for _, scene in load_scenes(source))
    index.save(out)
    err_console.print(f"indexed {len(index)} scenes from {source} into {out}", highlight=False)


def register(app: typer.Typer) -> None:
    """Nothing to add to the top-level app: the command lives on ``train_app``."""
    del app
