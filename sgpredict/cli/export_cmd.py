"""``sgpredict export hydra``: a scene graph out to a spark_dsg (Hydra) scene graph file."""

from __future__ import annotations

import typer

from ..io.json import load_scene
from .common import err_console

export_app = typer.Typer(
    help="Export scene graphs to other formats (Hydra / spark_dsg).\n\n"
    "Example: sgpredict export hydra completed.json -o completed.sparkdsg",
    no_args_is_help=True,
)


@export_app.command(
    "hydra",
    help="Write a (completed) scene graph as a spark_dsg scene graph that Hydra tools load: "
    "building, rooms (polygon, label and status in the node metadata, is_predicted set for "
    "predicted rooms), objects with oriented bounding boxes, building-room and room-object "
    "parent edges, room-room sibling edges. The suffix of -o picks the encoding: .sparkdsg "
    "(binary) or .json; -o - writes JSON to stdout. Needs the optional extra: "
    "pip install sgpredict[hydra].\n\n"
    "Example: sgpredict complete partial.json -o - | sgpredict export hydra - -o out.sparkdsg",
)
def hydra_cmd(
    source: str = typer.Argument(..., help="scene-graph JSON file, or - for stdin"),
    output: str = typer.Option(..., "-o", "--output", help="OUT.sparkdsg, OUT.json, or -"),
) -> None:
    from ..io.hydra import save_hydra

    scene = load_scene(source)
    save_hydra(scene, output)
    if output != "-":
        err_console.print(
            f"wrote {len(scene.rooms)} rooms, {len(scene.connections)} connections, "
            f"{len(scene.objects)} objects -> {output}",
            markup=False,
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    app.add_typer(export_app, name="export")
