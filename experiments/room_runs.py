"""Experiment driver for the room layer (the ablation and completion runs of docs/results.md).

Usage::

    python -m experiments.room_runs generate --model runs/rooms/model.pt \\
        --num 1024 --steps 100 --out runs/rooms/gen_100.jsonl
    python -m experiments.room_runs complete --model runs/rooms/model.pt \\
        --inputs data/synth/test_masked/partial --out runs/rooms/completed/
    sgpredict evaluate data/synth/train.jsonl runs/rooms/gen_100.jsonl --json
    sgpredict evaluate data/synth/test_masked/full runs/rooms/completed \\
        --partial data/synth/test_masked/partial --json

``--shape-ae`` picks the shape autoencoder (default: the one the model was trained with).
Timings go to stderr and to ``--timing FILE``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from sgpredict.io.files import atomic_write_text
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.rooms.predictor import RoomPredictor


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.room_runs")
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("generate", "complete"):
        p = sub.add_parser(name)
        p.add_argument("--model", required=True)
        p.add_argument("--shape-ae", default=None)
        p.add_argument("--steps", type=int, default=None)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--out", required=True)
        p.add_argument("--timing", default=None)
        p.add_argument("--batch-size", type=int, default=64)
        if name == "generate":
            p.add_argument("--num", type=int, default=1024)
        else:
            p.add_argument("--inputs", required=True)
            p.add_argument("--limit", type=int, default=0)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    pred = RoomPredictor.from_checkpoint(args.model, shape_ae=args.shape_ae)
    t0 = time.perf_counter()
    if args.cmd == "generate":
        scenes = pred.generate(args.num, seed=args.seed, steps=args.steps,
                               batch_size=args.batch_size)  # fmt: skip
        text = "".join(dumps_scene(s, indent=None) + "\n" for s in scenes)
        atomic_write_text(args.out, text)
        count = len(scenes)
        rooms = sum(len(s.rooms) for s in scenes)
    else:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        named = sorted(load_scenes(args.inputs), key=lambda item: item[0])
        if args.limit:
            named = named[: args.limit]
        results = pred.complete_many([sc for _, sc in named], seed=args.seed, steps=args.steps,
                                     batch_size=args.batch_size)  # fmt: skip
        for (name, _), result in zip(named, results, strict=True):
            stem = Path(name.split(":")[0]).stem
            atomic_write_text(out / f"{stem}.json", dumps_scene(result))
        count = len(results)
        rooms = sum(len(r.rooms) for r in results)
    wall = time.perf_counter() - t0
    timing = {
        "cmd": args.cmd,
        "scenes": count,
        "rooms": rooms,
        "steps": args.steps or pred.default_steps,
        "wall_seconds": round(wall, 1),
        "seconds_per_scene": round(wall / max(count, 1), 3),
    }
    print(json.dumps(timing), file=sys.stderr)
    if args.timing:
        atomic_write_text(args.timing, json.dumps(timing, indent=1) + "\n")


if __name__ == "__main__":
    main()
