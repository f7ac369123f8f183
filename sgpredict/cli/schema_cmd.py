"""``sgpredict schema``: print or write the JSON Schema of the format."""

from __future__ import annotations

import typer

from ..io.files import atomic_write_text
from ..schema_export import schema_text


def register(app: typer.Typer) -> None:
    @app.command(
        "schema",
        help="Write the JSON Schema of the scene-graph format.\n\n"
        "Example: sgpredict schema -o schemas/scene_graph.schema.json",
    )
    def schema(output: str = typer.Option("-", "-o", "--output", help="file, or - for stdout")):
        atomic_write_text(output, schema_text())
