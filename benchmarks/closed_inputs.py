"""Completion of closed inputs: buildings seen whole, and the same with one room left out.

A closed input has every room fully observed and no partly seen room, so it has no frontier to
grow from. For the first ``--n`` scenes of a masked folder (``sgpredict data mask``), this
completes, with the bundled room model and the completion defaults (room layer only, 64 scenes
per call):

* ``full``: each full scene with every room observed (the truth adds no room);
* ``one_hidden``: each full scene with one room (a seeded draw) and its connections and
  objects left out (the truth adds one room);

once with the completion clean-up and once without its :class:`ClosedInput` step (and with the
step's other ``--min-inside`` settings), and prints
per kind the new rooms per input, the inputs that get none and, for ``one_hidden``, the mean
over inputs of the best IoU of a new room with the hidden room.

Run: .venv/bin/python benchmarks/closed_inputs.py --masked runs/val_masked --n 256
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import load_scene
from sgpredict.pipeline import Completer
from sgpredict.rooms import cleanup
from sgpredict.schema import SceneGraph


def closed_inputs(fulls: list[SceneGraph], kind: str, seed: int) -> list[tuple[SceneGraph, str]]:
    """(input, hidden room id or "") of each of the full scenes ``fulls``."""
    out = []
    for k, full in enumerate(fulls):
        scene = full.model_copy(deep=True)
        for r in scene.rooms:
            r.status = "observed"
        hidden = ""
        if kind == "one_hidden":
            rng = np.random.default_rng([seed, k, 7])
            hidden = scene.rooms[int(rng.integers(len(scene.rooms)))].id
            scene.rooms = [r for r in scene.rooms if r.id != hidden]
            scene.connections = [c for c in scene.connections if hidden not in (c.source, c.target)]
            scene.objects = [o for o in scene.objects if o.room != hidden]
        out.append((scene, hidden))
    return out


def hidden_iou(full: SceneGraph, hidden: str, completed: SceneGraph) -> float:
    """The best IoU of a new room of ``completed`` with the hidden room of ``full``."""
    truth = to_shapely(np.asarray(full.room_by_id()[hidden].polygon)).buffer(0)
    best = 0.0
    for r in completed.rooms:
        if r.id.startswith("pred_"):
            g = to_shapely(np.asarray(r.polygon)).buffer(0)
            best = max(best, float(g.intersection(truth).area / g.union(truth).area))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masked", type=Path, required=True)
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoints", type=Path, default=None)
    parser.add_argument("--min-inside", type=float, action="append", default=[],
                        help="also run ClosedInput(min_inside=X) (repeatable)")  # fmt: skip
    parser.add_argument("--candidates", type=int, default=None,
                        help="best-of-K (default: the predictor's)")  # fmt: skip
    parser.add_argument("--steps", type=int, default=None,
                        help="reverse steps (default: completion's)")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(1)
    completer = Completer(method="diffusion", with_objects=False, checkpoints=args.checkpoints)
    predictor = completer.rooms
    completer._guide(completion=True)
    fulls = [load_scene(f) for f in sorted((args.masked / "full").glob("*.json"))[: args.n]]
    variants = {
        "completion": cleanup.resolve("completion"),
        "without closed-input": cleanup.without("completion", cleanup.ClosedInput),
    }
    for x in args.min_inside:
        variants[f"min_inside {x}"] = cleanup.replace("completion", cleanup.ClosedInput(x))
    for kind in ("full", "one_hidden"):
        pairs = closed_inputs(fulls, kind, args.seed)
        scenes = [scene for scene, _ in pairs]
        for name, steps in variants.items():
            predictor.completion_steps = steps
            done: list[SceneGraph] = []
            for b, start in enumerate(range(0, len(scenes), 64)):
                done += predictor.complete_many(
                    scenes[start : start + 64], seed=1000 * b, steps=args.steps,
                    candidates=args.candidates,
                )  # fmt: skip
            new = [sum(r.id.startswith("pred_") for r in d.rooms) for d in done]
            row = {
                "inputs": kind,
                "clean-up": name,
                "new_rooms": round(float(np.mean(new)), 3),
                "inputs_with_none": int(sum(x == 0 for x in new)),
            }
            if kind == "one_hidden":
                triples = zip(fulls, pairs, done, strict=True)
                ious = [hidden_iou(f, h, d) for f, (_, h), d in triples]
                row["hidden_room_iou"] = round(float(np.mean(ious)), 3)
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
