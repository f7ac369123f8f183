"""Completion clean-ups compared on the same samples of the same partial inputs.

Completes the first ``--n`` inputs of a folder of partial scene graphs (sorted by name) in one
batch, as ``sgpredict complete FOLDER --no-objects`` does (seed ``--seed``, layout guidance as
the completer's default), once per clean-up in ``--cleanups``. The seed fixes the samples, so
the clean-ups see the same network output:

* ``completion``: the ``completion`` preset;
* ``completion+forest``: the sampled connections reduced to their maximum-belief spanning
  forest before the pieces are joined (:class:`~sgpredict.rooms.cleanup.JoinGraph` with
  ``break_cycles``; the input's connections are kept), the graph decoding of ``generation``;
* ``completion+wall-join``: as ``completion+forest``, the pieces joined through rooms that
  share a wall first (``generation``'s join rule);
* ``generation``: the ``generation`` preset as it is;
* ``completion+fillA`` (A = 8, 12, 16, 20, 24, 32, 1000): the ``completion`` preset with free
  regions of up to A m^2 filled (:class:`~sgpredict.rooms.cleanup.FillNotches`) instead of
  its own notch area.

Each clean-up's completions are written to ``OUT/NAME/`` (one file per input, the input's
name) for ``sgpredict evaluate``, and, when the inputs folder has a ``full`` folder beside it
(as ``sgpredict data mask`` writes), the inputs and their full scenes to ``OUT/partial/`` and
``OUT/ref/``; one JSON line per clean-up is printed with the mean footprint
compactness (union area over bounding-box area; the synthetic apartments average 0.97), the
share of scenes whose room graph is connected, the mean gap between connected rooms (m) and
the mean room area (m^2).

Usage (from the repository root):
    .venv/bin/python -m benchmarks.completion_cleanup runs/val_masked/partial --n 48 \\
        --out runs/cleanup_cmp --checkpoints checkpoints
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.geometry.footprint import footprint_compactness
from sgpredict.io.json import dump_scene, iter_scene_files, load_scene
from sgpredict.pipeline import Completer
from sgpredict.rooms.cleanup import (
    GENERATION_JOIN_RULE,
    PRESETS,
    FillNotches,
    JoinGraph,
    replace,
    without,
)

from ._common import mean_connected_gap, mean_room_area, share_connected

_BASE = without("completion", JoinGraph)
CLEANUPS = {
    "completion": PRESETS["completion"],
    "completion+forest": (*_BASE, JoinGraph(break_cycles=True)),
    "completion+wall-join": (*_BASE, JoinGraph(GENERATION_JOIN_RULE, break_cycles=True)),
    "generation": PRESETS["generation"],
    **{
        f"completion+fill{area}": replace("completion", FillNotches(max_area=float(area)))
        for area in (8, 12, 16, 20, 24, 32, 1000)
    },
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs", help="folder of partial scene graphs")
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoints", default=None, help="checkpoint folder (default: bundled)")
    ap.add_argument("--conditioning", default=None, help="observation or zero-shot")
    ap.add_argument("--cfg-scale", type=float, default=1.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cleanups", default=",".join(CLEANUPS))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    files = sorted(iter_scene_files(args.inputs), key=lambda p: p.name)[: args.n]
    scenes = [load_scene(f) for f in files]
    full = Path(args.inputs).parent / "full"  # the full scenes beside `sgpredict data mask` inputs
    if full.is_dir():
        for sub, source in (("ref", full), ("partial", Path(args.inputs))):
            (Path(args.out) / sub).mkdir(parents=True, exist_ok=True)
            for f in files:
                dump_scene(load_scene(source / f.name), Path(args.out) / sub / f.name)
    completer = Completer(
        checkpoints=Path(args.checkpoints) if args.checkpoints else None,
        with_objects=False,
        conditioning=args.conditioning,
        cfg_scale=args.cfg_scale,
    )
    results = {}
    for name in args.cleanups.split(","):
        completer.rooms.set_cleanup(CLEANUPS[name])  # type: ignore[attr-defined]
        t0 = time.perf_counter()
        done = completer.complete_many(scenes, seed=args.seed)
        seconds = time.perf_counter() - t0
        folder = Path(args.out) / name
        folder.mkdir(parents=True, exist_ok=True)
        for f, scene in zip(files, done, strict=True):
            dump_scene(scene, folder / f.name)
        row = {
            "cleanup": name,
            "scenes": len(done),
            "compactness": float(
                np.mean(
                    [footprint_compactness([np.asarray(r.polygon) for r in s.rooms]) for s in done]
                )
            ),  # fmt: skip
            "share_connected": share_connected(done),
            "connected_gap_m": mean_connected_gap(done),
            "room_area_m2": mean_room_area(done),
            "rooms_mean": float(np.mean([len(s.rooms) for s in done])),
            "seconds": round(seconds, 1),
        }
        results[name] = row
        print(json.dumps(row), flush=True)
    (Path(args.out) / "cleanups.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
