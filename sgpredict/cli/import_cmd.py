"""``sgpredict import front3d|mp3d|hydra``: real data into the project's scene-graph format.

The commands only parse options, call the importers in :mod:`sgpredict.io` and print what they
return: warnings and dropped scenes on stderr, a summary line, ``--json`` reports on stdout.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import typer

from ..errors import InputError
from ..io.json import dump_scene
from .common import err_console, print_json, progress

import_app = typer.Typer(
    help="Import real data (3D-FRONT, Matterport3D, Hydra) as sgpredict scene graphs.\n\n"
    "Example: sgpredict import front3d ../shared/data/3dfront/*.json -o data/front3d",
    no_args_is_help=True,
)


def _say(line: str) -> None:
    err_console.print(line, markup=False, highlight=False, soft_wrap=True)


def _scene_summary(name: str, out: Path, scene) -> dict:
    return {
        "name": name,
        "file": str(out),
        "rooms": len(scene.rooms),
        "connections": len(scene.connections),
        "objects": len(scene.objects),
        "warnings": list(scene.metadata.get("import_warnings", [])),
    }


def _unique_name(name: str, used: set[str]) -> str:
    candidate, k = name, 1
    while candidate in used:
        k += 1
        candidate = f"{name}_{k}"
    used.add(candidate)
    return candidate


@import_app.command(
    "front3d",
    help="Import 3D-FRONT house JSON files, one scene graph per house, into a folder.\n\n"
    "The paper's filters are on by default: a house with a room longer than 12 m or a room "
    "not reachable from the others is dropped and reported. A file that cannot be read is "
    "reported and the others are imported; the exit code is 2 when any file failed.\n\n"
    "Example: sgpredict import front3d ../shared/data/3dfront/*.json -o data/front3d",
)
def front3d_cmd(
    files: list[str] = typer.Argument(..., help="3D-FRONT house JSON files"),
    output: Path = typer.Option(..., "-o", "--output", help="folder for the scene graphs"),
    no_filter: bool = typer.Option(
        False, "--no-filter", help="keep every house (no reachability / room-length filter)"
    ),
    model_info: Path = typer.Option(
        None,
        "--model-info",
        help="3D-FUTURE model_info.json: names furniture that has no category or title",
    ),
    as_json: bool = typer.Option(False, "--json", help="machine-readable report on stdout"),
) -> None:
    from ..io.front3d import FAILED_PREFIX, FILTERED_PREFIX, import_front3d, load_model_info

    info = load_model_info(model_info) if model_info is not None else None

    if output.exists() and not output.is_dir():
        raise InputError(f"{output}: exists and is not a folder")
    with progress() as bar:
        task = bar.add_task("importing 3D-FRONT", total=len(files))

        def tracked() -> Iterator[str]:
            for f in files:
                yield f
                bar.advance(task)

        imported, dropped = import_front3d(tracked(), filters=not no_filter, model_info=info)
    report: dict = {"imported": [], "filtered": [], "failed": []}
    used: set[str] = set()
    for name, scene in imported:
        name = _unique_name(name, used)
        out = output / f"{name}.json"
        dump_scene(scene, out)
        report["imported"].append(_scene_summary(name, out, scene))
    for name, reason in dropped:
        if reason.startswith(FAILED_PREFIX):
            report["failed"].append({"name": name, "error": reason[len(FAILED_PREFIX) :]})
        else:
            report["filtered"].append(
                {"name": name, "reason": reason.removeprefix(FILTERED_PREFIX)}
            )
    _print_report(report, as_json)


@import_app.command(
    "mp3d",
    help="Import Matterport3D .house files: one scene graph per level, written as "
    "DIR/<house>_level<L>.json.\n\n"
    "Rooms are regions (floor-surface polygons); connections come from door objects and from "
    "doorless openings (outlines that run alongside each other over 1 m or more with no wall "
    "mesh between); objects from mpcat40 categories. A file that cannot be read is reported "
    "and the others are imported; the exit code is 2 when any file failed.\n\n"
    "Example: sgpredict import mp3d ../shared/data/mp3d/17DRP5sb8fy.house -o data/mp3d",
)
def mp3d_cmd(
    files: list[str] = typer.Argument(..., help="Matterport3D .house files"),
    output: Path = typer.Option(..., "-o", "--output", help="folder for the scene graphs"),
    as_json: bool = typer.Option(False, "--json", help="machine-readable report on stdout"),
) -> None:
    from ..io.mp3d import load_mp3d

    if output.exists() and not output.is_dir():
        raise InputError(f"{output}: exists and is not a folder")
    report: dict = {"imported": [], "filtered": [], "failed": []}
    used: set[str] = set()
    with progress() as bar:
        task = bar.add_task("importing Matterport3D", total=len(files))
        for f in files:
            stem = "stdin" if f == "-" else Path(f).stem
            try:
                scenes = load_mp3d(f)
            except InputError as exc:
                report["failed"].append({"name": stem, "error": str(exc)})
                bar.advance(task)
                continue
            for scene in scenes:
                name = _unique_name(f"{stem}_level{scene.metadata['level']}", used)
                out = output / f"{name}.json"
                dump_scene(scene, out)
                report["imported"].append(_scene_summary(name, out, scene))
            bar.advance(task)
    _print_report(report, as_json)


@import_app.command(
    "hydra",
    help="Import a Hydra scene graph (spark_dsg .json or .sparkdsg) as a partial scene graph.\n\n"
    "Each room's polygon is the outline of its places' free space (union of discs of radius "
    "'distance'), rooms whose places are linked are connected, objects are re-attached to "
    "rooms through their places, every room is 'partial' (see docs/hydra.md). Needs the "
    "optional extra: pip install sgpredict[hydra].\n\n"
    "Example: sgpredict import hydra ../shared/data/hydra/apartment_dsg.json -o - "
    "--labelspace uhumans2_apartment | sgpredict complete - -o -",
)
def hydra_cmd(
    source: str = typer.Argument(..., help="DSG file (.json or .sparkdsg), or - for stdin"),
    output: str = typer.Option(..., "-o", "--output", help="scene-graph JSON file, or -"),
    labelspace: str = typer.Option(
        None,
        "--labelspace",
        help="object labels (used instead of the graph's own): mpcat40 (Hydra-GNN's "
        "Matterport3D graphs), uhumans2_apartment, or a Hydra label-space YAML/JSON file",
    ),
    as_json: bool = typer.Option(
        False, "--json", help="print a report (counts, warnings) on stdout (needs -o FILE)"
    ),
) -> None:
    from ..io.hydra import load_hydra

    if as_json and output == "-":
        raise InputError("--json prints a report on stdout: give -o a file, not -")
    scene = load_hydra(source, labelspace=labelspace)
    name = "<stdin>" if source == "-" else Path(source).stem
    dump_scene(scene, output)
    summary = _scene_summary(name, Path(output), scene)
    if as_json:
        print_json(summary)
        return
    for w in summary["warnings"]:
        _say(f"{name}: warning: {w}")
    _say(
        f"{name}: {summary['rooms']} rooms, {summary['connections']} connections, "
        f"{summary['objects']} objects -> {'<stdout>' if output == '-' else output}"
    )


def _print_report(report: dict, as_json: bool) -> None:
    if as_json:
        print_json(report)
    else:
        for item in report["imported"]:
            for w in item["warnings"]:
                _say(f"{item['name']}: warning: {w}")
            _say(
                f"{item['name']}: {item['rooms']} rooms, {item['connections']} connections, "
                f"{item['objects']} objects -> {item['file']}"
            )
        for item in report["filtered"]:
            _say(f"{item['name']}: dropped by the filters: {item['reason']}")
        for item in report["failed"]:
            _say(f"error: {item['error']}")
    n_in, n_filt, n_fail = (len(report[k]) for k in ("imported", "filtered", "failed"))
    _say(f"imported {n_in}, dropped by filters {n_filt}, failed {n_fail}")
    if n_fail:
        raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    app.add_typer(import_app, name="import")
