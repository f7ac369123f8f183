"""``sgpredict data``: synthetic apartments, dataset splits, partial-observation masking."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from ..errors import InputError
from .common import err_console, print_json, progress

data_app = typer.Typer(
    help="Training data: synthetic apartments, splits, masking.\n\n"
    "Example: sgpredict data synth -n 5000 -o data/synth/scenes --seed 0",
    no_args_is_help=True,
)


def _count_scenes(src: Path) -> int | None:
    if src.is_dir():
        return sum(1 for q in src.glob("*.json") if q.is_file())
    if src.suffix == ".jsonl" and src.is_file():
        with src.open("rb") as handle:
            return sum(1 for line in handle if line.strip())
    return None


@data_app.command(
    "synth",
    help="Generate N synthetic apartments as complete scene graphs (DIR/scene_00000.json ...).\n\n"
    "Scene i depends only on (seed, i): the same seed gives the same files.\n\n"
    "Example: sgpredict data synth -n 5000 -o data/synth/scenes --seed 0",
)
def synth(
    n: int = typer.Option(..., "-n", "--num", min=1, help="number of scenes"),
    out: Path = typer.Option(None, "-o", "--out", help="output folder (one JSON per scene)"),
    seed: int = typer.Option(0, "--seed", help="random seed"),
    start: int = typer.Option(0, "--start", min=0, help="index of the first scene (to resume)"),
    jsonl: Path = typer.Option(
        None, "--jsonl", help="also (or only) write all scenes to this JSONL file"
    ),
    workers: int = typer.Option(
        1, "--workers", min=1, help="processes (same scenes for any count)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print a summary as JSON on stdout"),
) -> None:
    from ..data.splits import AtomicLineWriter
    from ..data.synth import generate_scenes, scene_name
    from ..io.json import dump_scene, dumps_scene

    if out is None and jsonl is None:
        raise InputError("give an output folder (-o DIR) and/or --jsonl FILE")
    if out is not None and out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    writer = AtomicLineWriter(jsonl) if jsonl is not None else None
    rooms = objects = 0
    try:
        with progress() as bar:
            task = bar.add_task("generating", total=n)
            for scene in generate_scenes(n, seed, start=start, workers=workers):
                if out is not None:
                    dump_scene(scene, out / f"{scene_name(scene.metadata['index'])}.json")
                if writer is not None:
                    writer.write(dumps_scene(scene, indent=None))
                rooms += len(scene.rooms)
                objects += len(scene.objects)
                bar.advance(task)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    if writer is not None:
        writer.commit()
    summary = {
        "scenes": n,
        "seed": seed,
        "start": start,
        "rooms": rooms,
        "objects": objects,
        "out": str(out) if out else None,
        "jsonl": str(jsonl) if jsonl else None,
    }
    if as_json:
        print_json(summary)
    else:
        err_console.print(
            f"wrote {n} scenes ({rooms} rooms, {objects} objects)"
            + (f" to {out}" if out else "")
            + (f" and {jsonl}" if jsonl else ""),
            markup=False,
            highlight=False,
        )


@data_app.command(
    "split",
    help="Split a folder of scenes 70/10/20 into OUT/train.jsonl, val.jsonl, test.jsonl "
    "(one scene per line) and OUT/splits.json (file names per split).\n\n"
    "Example: sgpredict data split data/synth/scenes --seed 0 -o data/synth",
)
def split(
    folder: Path = typer.Argument(..., help="folder of scene-graph JSON files"),
    seed: int = typer.Option(0, "--seed", help="random seed of the shuffle"),
    out: Path = typer.Option(None, "-o", "--out", help="output folder (default: FOLDER)"),
    as_json: bool = typer.Option(False, "--json", help="print the split sizes as JSON"),
) -> None:
    from ..data.splits import scene_files, write_splits

    total = len(scene_files(folder))
    with progress() as bar:
        task = bar.add_task("splitting", total=total)
        result = write_splits(folder, seed, out, progress=lambda: bar.advance(task))
    sizes = {k: len(v) for k, v in result.items()}
    target = out if out is not None else folder
    if as_json:
        print_json({"out": str(target), "seed": seed, **sizes})
    else:
        err_console.print(
            f"{target}: train {sizes['train']}, val {sizes['val']}, test {sizes['test']}",
            markup=False,
            highlight=False,
        )


@data_app.command(
    "mask",
    help="Apply the partial-observation protocol (a random rectangular patch per scene): "
    "writes OUT/partial/NAME.json and the ground truth OUT/full/NAME.json.\n\n"
    "Example: sgpredict data mask data/synth/test.jsonl -o data/synth/test_masked --seed 0",
)
def mask(
    src: Path = typer.Argument(..., help="folder of scene JSON files, or a .jsonl file"),
    out: Path = typer.Option(..., "-o", "--out", help="output folder"),
    seed: int = typer.Option(0, "--seed", help="random seed of the patches"),
    as_json: bool = typer.Option(False, "--json", help="print totals as JSON"),
) -> None:
    from ..data.masking import mask_dataset

    if not src.exists():
        raise InputError(f"{src}: no such file or folder")
    total = _count_scenes(src)
    with progress() as bar:
        task = bar.add_task("masking", total=total)
        totals = mask_dataset(src, out, seed, progress=lambda: bar.advance(task))
    if as_json:
        print_json({"out": str(out), "seed": seed, **totals})
    else:
        n = max(1, totals["observed"] + totals["partial"] + totals["removed"])
        err_console.print(
            f"{out}: {totals['scenes']} scenes; rooms observed {totals['observed']} "
            f"({100 * totals['observed'] / n:.0f}%), partial {totals['partial']} "
            f"({100 * totals['partial'] / n:.0f}%), removed {totals['removed']}",
            markup=False,
            highlight=False,
        )


@data_app.command(
    "stats",
    help="Statistics of a scene set (rooms per scene, room categories, areas, degrees, objects "
    "per room, shapes), optionally next to 3D-FRONT houses or another scene set.\n\n"
    "Example: sgpredict data stats data/synth/val.jsonl --front3d ../shared/data/3dfront",
)
def stats(
    src: Path = typer.Argument(..., help="folder of scene JSON files, or a .jsonl file"),
    front3d: list[Path] = typer.Option(
        None, "--front3d", help="3D-FRONT house JSON files, or a folder of them, to compare with"
    ),
    against: Path = typer.Option(None, "--against", help="another scene set to compare with"),
    as_json: bool = typer.Option(False, "--json", help="print the summaries as JSON"),
) -> None:
    from ..data.stats import dataset_stats, stats_table
    from ..io.json import load_scenes

    if not src.exists():
        raise InputError(f"{src}: no such file or folder")
    columns = [(src.name, dataset_stats(scene for _, scene in load_scenes(src)))]
    if columns[0][1]["scenes"] == 0:
        raise InputError(f"{src}: no scenes")
    if against is not None:
        if not against.exists():
            raise InputError(f"{against}: no such file or folder")
        columns.append((against.name, dataset_stats(s for _, s in load_scenes(against))))
    if front3d:
        from ..io.front3d import load_front3d

        houses: list[Path] = []
        for p in front3d:
            if p.is_dir():
                houses += sorted(p.glob("*.json"))
            elif p.exists():
                houses.append(p)
            else:
                raise InputError(f"{p}: no such file or folder")
        if not houses:
            raise InputError("--front3d: no house JSON files found")
        columns.append(
            (f"3D-FRONT ({len(houses)} houses)", dataset_stats(load_front3d(h) for h in houses))
        )
    if as_json:
        print_json({name: st for name, st in columns})
    else:
        sys.stdout.write(stats_table(columns))


def register(app: typer.Typer) -> None:
    app.add_typer(data_app, name="data")
