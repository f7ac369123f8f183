"""``sgpredict validate``."""

from __future__ import annotations

from pathlib import Path

import typer

from ..io.json import check_inputs
from .common import err_console, print_json


def register(app: typer.Typer) -> None:
    @app.command(
        "validate",
        help="Check scene-graph files (JSON, or JSONL: one scene per line) against the format; "
        "print OK or every problem.\n\n"
        "Example: sgpredict validate examples/*.json --json",
    )
    def validate(
        files: list[str] = typer.Argument(
            ..., help="scene-graph JSON or JSONL files, or - for stdin"
        ),
        as_json: bool = typer.Option(False, "--json", help="machine-readable report on stdout"),
    ) -> None:
        report = []
        for f in files:
            for name, problems in check_inputs(f):
                file = "-" if name == "<stdin>" else name
                report.append({"file": file, "ok": not problems, "problems": problems})
        if as_json:
            print_json({"ok": all(r["ok"] for r in report), "files": report})
        else:
            for r in report:
                name = "<stdin>" if r["file"] == "-" else str(Path(r["file"]))
                if r["ok"]:
                    err_console.print(f"{name}: OK", markup=False, highlight=False)
                for p in r["problems"]:
                    err_console.print(p, markup=False, highlight=False, soft_wrap=True)
        if not all(r["ok"] for r in report):
            raise typer.Exit(2)
