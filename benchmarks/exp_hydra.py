"""Experiment: complete the real Hydra apartment graph, render it, export it to spark_dsg.

1. ``load_hydra`` reads ../shared/data/hydra/apartment_dsg.json (uHumans2 apartment) as a
   partial scene graph (rooms from the places' free space, objects re-attached via places);
2. ``Completer`` completes it (diffusion room layer without Manhattan projection, since this
   is a real scan; then the object layer), ``--samples`` hypotheses;
3. sample 0 is rendered in the ``overlay``, ``graph`` and ``layered`` styles into ``--out``
   (docs/img by default) and exported with ``save_hydra``; the export is loaded back with
   spark_dsg and its layers are counted.

Run: .venv/bin/python benchmarks/exp_hydra.py [--samples 4] [--out docs/img]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from sgpredict.io.files import atomic_write_bytes
from sgpredict.io.hydra import load_hydra, save_hydra
from sgpredict.io.json import dump_scene
from sgpredict.pipeline import Completer
from sgpredict.render import render_png

REPO = Path(__file__).resolve().parents[1]
DSG = REPO.parent / "shared" / "data" / "hydra" / "apartment_dsg.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dsg", type=Path, default=DSG)
    parser.add_argument("--labelspace", default="uhumans2_apartment")
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "img")
    parser.add_argument("--runs", type=Path, default=REPO / "runs" / "exp_hydra")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if not args.dsg.exists():
        raise SystemExit(f"{args.dsg} not found")
    partial = load_hydra(args.dsg, labelspace=args.labelspace)
    rooms = ", ".join(f"{r.id} {r.label or 'unknown'} {r.status}" for r in partial.rooms)
    print(
        f"partial: {len(partial.rooms)} room(s) ({rooms}), "
        f"{len(partial.connections)} connection(s), {len(partial.objects)} object(s)"
    )
    completer = Completer(manhattan=False)
    t0 = time.perf_counter()
    samples = completer.complete(partial, num_samples=args.samples, seed=args.seed)
    print(f"completed {len(samples)} sample(s) in {time.perf_counter() - t0:.2f} s")
    args.runs.mkdir(parents=True, exist_ok=True)
    dump_scene(partial, args.runs / "partial.json")
    for i, s in enumerate(samples):
        dump_scene(s, args.runs / f"completed_{i:03d}.json")
        new = [r for r in s.rooms if r.status == "predicted" and r.observed_polygon is None]
        print(
            f"  sample {i}: {len(s.rooms)} rooms ({len(new)} new: "
            f"{', '.join(sorted(r.label or '?' for r in new))}), {len(s.connections)} "
            f"connections, {len(s.objects)} objects "
            f"({sum(o.status == 'predicted' for o in s.objects)} predicted)"
        )
    scene = samples[0]
    for style, size in (("overlay", 512), ("graph", 900), ("layered", 900)):
        path = args.out / f"hydra_apartment_{style}.png"
        atomic_write_bytes(path, render_png(scene, style, size=size))
        print(f"wrote {path.relative_to(REPO) if path.is_relative_to(REPO) else path}")
    exported = args.runs / "completed_000.sparkdsg"
    save_hydra(scene, exported)
    import spark_dsg

    graph = spark_dsg.DynamicSceneGraph.load(str(exported))
    counts = {
        name: graph.get_layer(lid).num_nodes()
        for name, lid in (("objects", 2), ("rooms", 4), ("buildings", 5))
    }
    predicted = sum(
        1 for node in graph.get_layer(4).nodes if getattr(node.attributes, "is_predicted", False)
    )
    print(f"spark_dsg reloaded {exported.name}: {counts}, {predicted} room(s) is_predicted")


if __name__ == "__main__":
    main()
