"""``sgpredict evaluate``: compare a generated set of scene graphs with a reference set."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..io.files import atomic_write_text
from .common import err_console, print_json, progress


def register(app: typer.Typer) -> None:
    @app.command(
        "evaluate",
        help="The paper's metrics between a reference set and a generated set of scene graphs "
        "(each a folder of .json files or a .jsonl file): FID/KID of layout renders, degree and "
        "clustering MMD, room overlap, connected-room distance, label/edge/room-count "
        "divergences; --layer objects for the object layer; --partial for completion "
        "consistency; --partial with --truth for accuracy against the full scenes. The "
        "protocol is printed with the numbers.\n\n"
        "Example: sgpredict evaluate data/synth/test.jsonl generated/ --json > report.json\n\n"
        "Example: sgpredict evaluate data/synth/test_masked/full completed/ --no-fid "
        "--partial data/synth/test_masked/partial --truth data/synth/test_masked/full",
    )
    def evaluate(
        ref: str = typer.Argument(..., help="reference scenes: folder of .json or a .jsonl"),
        gen: str = typer.Argument(..., help="generated scenes: folder of .json or a .jsonl"),
        layer: str = typer.Option("rooms", "--layer", help="rooms (paper's table) or objects"),
        partial: str | None = typer.Option(
            None, "--partial", help="partial inputs GEN was completed from (folder or .jsonl)"
        ),
        truth: str | None = typer.Option(
            None,
            "--truth",
            help="with --partial: the full scenes the inputs were cut from (folder or .jsonl, "
            "e.g. the full/ folder of sgpredict data mask), for accuracy against the truth",
        ),
        inception: str | None = typer.Option(
            None, "--inception", help="local TorchScript FID Inception weights file"
        ),
        no_fid: bool = typer.Option(False, "--no-fid", help="skip FID/KID (no Inception pass)"),
        cache: str | None = typer.Option(
            None, "--cache", help="feature cache folder (default ~/.cache/sgpredict/features)"
        ),
        no_cache: bool = typer.Option(False, "--no-cache", help="neither read nor write the cache"),
        seed: int = typer.Option(0, "--seed", help="seed of KID subsets and room sampling"),
        threads: int | None = typer.Option(
            None, "--threads", help="torch threads for Inception (default: all cores)"
        ),
        batch_size: int = typer.Option(32, "--batch-size", min=1, help="Inception batch size"),
        max_rooms: int = typer.Option(
            2000, "--max-rooms", min=2, help="objects layer: rooms per set for object FID/KID"
        ),
        output: str | None = typer.Option(
            None, "-o", "--output", help="also write the JSON report to this file"
        ),
        as_json: bool = typer.Option(False, "--json", help="JSON report on stdout"),
    ) -> None:
        from ..metrics.fid import default_cache_dir
        from ..metrics.report import EvaluateOptions
        from ..metrics.report import evaluate as run_evaluate
        from ..metrics.table import print_report

        cache_dir = None if no_cache else (Path(cache) if cache else default_cache_dir())
        options = EvaluateOptions(
            fid=not no_fid,
            inception=inception,
            cache_dir=cache_dir,
            seed=seed,
            threads=threads,
            batch_size=batch_size,
            max_rooms=max_rooms,
        )
        with progress() as bar:
            tasks: dict[str, int] = {}

            def on_progress(task: str, advance: int, total: int) -> None:
                if task not in tasks:
                    tasks[task] = bar.add_task(task, total=total)
                bar.advance(tasks[task], advance)

            report = run_evaluate(
                ref,
                gen,
                options,
                layer=layer,
                partial_path=partial,
                progress=on_progress,
                truth_path=truth,
            )
        if output:
            atomic_write_text(output, json.dumps(report, indent=2) + "\n")
        if as_json:
            print_json(report)
        else:
            print_report(report)
        for key in ("fid", "kid"):
            entry = report["metrics"].get(key)
            if as_json and entry and not entry["available"] and not no_fid:
                err_console.print(
                    f"note: {key.upper()} unavailable: {entry['reason']}",
                    markup=False,
                    highlight=False,
                    soft_wrap=True,
                )
