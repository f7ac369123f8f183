"""``sgpredict examples``: copy the bundled example scene graphs into a folder."""

from __future__ import annotations

import typer

from ..resources import copy_examples
from .common import err_console, print_json


def register(app: typer.Typer) -> None:
    @app.command(
        "examples",
        help="Copy the example scene graphs that ship with sgpredict into a folder "
        "(default: ./examples). Files already there are kept unless --force.\n\n"
        "Example: sgpredict examples && sgpredict complete examples/apartment_partial.json "
        "-o out.json",
    )
    def examples(
        folder: str = typer.Argument("examples", help="folder to copy the examples into"),
        force: bool = typer.Option(False, "--force", help="overwrite files that differ"),
        as_json: bool = typer.Option(False, "--json", help="list the files on stdout as JSON"),
    ) -> None:
        results = copy_examples(folder, force=force)
        if as_json:
            print_json({"files": [{"path": str(p), "status": s} for p, s in results]})
            return
        for path, status in results:
            note = " (differs from the bundled file; --force replaces it)" * (status == "kept")
            err_console.print(f"{status}: {path}{note}", markup=False, highlight=False)
