"""``sgpredict render``."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import InputError
from ..io.files import STDIO, atomic_write_bytes
from ..io.json import iter_scene_files, load_scene
from ..render import STYLES, render_png
from .common import err_console, print_problems, progress


def register(app: typer.Typer) -> None:
    @app.command(
        "render",
        help="Render scene graphs to PNG. A folder renders one PNG per file into the -o folder."
        f"\n\nStyles: {', '.join(STYLES)}.\n\n"
        "Example: sgpredict render examples/apartment_partial.json -o partial.png --style overlay"
        "\n\nExample: cat a.json | sgpredict render - -o - > a.png",
    )
    def render(
        source: str = typer.Argument(..., help="scene-graph file, folder of files, or - for stdin"),
        output: str = typer.Option(..., "-o", "--output", help="PNG file, folder, or - for stdout"),
        style: str = typer.Option("layout", "--style", "-s", help=f"one of {', '.join(STYLES)}"),
        size: int = typer.Option(
            None, "--size", help="image size in pixels (default 256 for layout/overlay, 900 else)"
        ),
        observed: str = typer.Option(
            None, "--observed", help="overlay only: the partial input whose outline to draw"
        ),
    ) -> None:
        if style not in STYLES:
            raise InputError(f"unknown style {style!r}; choose one of {', '.join(STYLES)}")
        if size is not None and not 16 <= size <= 8192:
            raise InputError(f"--size must be between 16 and 8192 pixels, got {size}")
        extra = {}
        if observed is not None:
            if style != "overlay":
                raise InputError("--observed only applies to --style overlay")
            extra["observed"] = load_scene(observed)
        if source != STDIO and Path(source).is_dir():
            files = iter_scene_files(source)
            if not files:
                raise InputError(f"{source}: no *.json scene files in this folder")
            out_dir = Path(output)
            if output == STDIO or out_dir.suffix.lower() == ".png":
                raise InputError("rendering a folder needs -o to name an output folder")
            failed = 0
            with progress() as bar:
                task = bar.add_task("rendering", total=len(files))
                for f in files:
                    try:
                        data = render_png(load_scene(f), style=style, size=size, **extra)
                        atomic_write_bytes(out_dir / f"{f.stem}.png", data)
                    except InputError as exc:
                        failed += 1
                        print_problems(exc)
                    bar.advance(task)
            err_console.print(
                f"rendered {len(files) - failed} of {len(files)} files into {out_dir}"
            )
            if failed:
                raise typer.Exit(2)
            return
        scene = load_scene(source)
        atomic_write_bytes(output, render_png(scene, style=style, size=size, **extra))
