"""``sgpredict query``: statistics over K completed hypotheses."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from ..errors import InputError
from ..io.files import atomic_write_bytes
from ..io.json import load_scenes
from ..query import heatmap_png, query
from .common import err_console, print_json


def register(app: typer.Typer) -> None:
    @app.command(
        "query",
        help="Statistics over K completions of the same input: which room categories exist "
        "beyond the frontier, where predicted space is, where an object category most likely "
        "is. By default only what lies beyond the frontier counts (predicted rooms, the "
        "predicted parts of completed rooms, predicted objects); --include-observed counts "
        "the observed ones too. -o draws the heat map over the completed layouts; --json "
        "prints the grid (origin, cell size, shape, values) for a planner.\n\n"
        "Example: sgpredict query out_*.json --object refrigerator -o heat.png\n\n"
        "Example: sgpredict query samples.jsonl --object double_bed --json > grid.json",
    )
    def query_cmd(
        files: list[str] = typer.Argument(..., help="completed scene files, folders or .jsonl"),
        object_label: str = typer.Option(None, "--object", help="object category to locate"),
        output: Path = typer.Option(None, "-o", "--output", help="heat-map PNG"),
        cell: float = typer.Option(0.25, "--cell", help="grid cell size in metres"),
        include_observed: bool = typer.Option(
            False,
            "--include-observed",
            help="count observed rooms and objects too (default: beyond the frontier only)",
        ),
        as_json: bool = typer.Option(False, "--json", help="machine-readable report on stdout"),
    ) -> None:
        scenes = [scene for f in files for _, scene in load_scenes(f)]
        if not scenes:
            raise InputError("no scenes found in the given files")
        result = query(
            scenes, object_label=object_label, cell=cell, include_observed=include_observed
        )
        if output is not None:
            atomic_write_bytes(output, heatmap_png(result, scenes))
        report = result.to_json()
        if as_json:
            print_json(report)
            return
        scope = "rooms" if include_observed else "rooms beyond the frontier"
        table = Table(title=f"{scope} ({len(scenes)} samples)")
        table.add_column("category")
        table.add_column("P(exists)", justify="right")
        table.add_column("expected count", justify="right")
        for label, p in sorted(result.room_probability.items(), key=lambda kv: -kv[1]):
            if p > 0:
                table.add_row(label, f"{p:.2f}", f"{result.room_expected_count[label]:.2f}")
        err_console.print(table)
        if "object" in report:
            obj = report["object"]
            cellinfo = obj["most_likely_cell"]
            if cellinfo is not None:
                rooms = ", ".join(f"{rid} {p:.2f}" for rid, p in list(obj["rooms"].items())[:5])
                where = (
                    f"most likely at ({cellinfo['x']:.2f}, {cellinfo['y']:.2f}) with "
                    f"probability {cellinfo['probability']:.2f}; rooms: {rooms}"
                )
            elif include_observed:
                where = "in no sample"
            else:
                where = (
                    "none predicted beyond the frontier (--include-observed counts observed ones)"
                )
            err_console.print(f"{obj['label']}: {where}", markup=False, highlight=False)
