"""Unconditioned quality of a room checkpoint, quickly: generate, then `sgpredict evaluate`.

Generates ``--n`` scenes with a room checkpoint (room layer only, ``--steps`` respaced reverse
steps, seed ``--seed``), writes them to ``OUT/gen.jsonl`` and evaluates them against ``--ref``
(a JSONL of training scenes) with the metrics of ``sgpredict evaluate`` (``--fid`` adds FID/KID;
slow). Prints one JSON line with rooms and connections per scene and every metric, so two
checkpoints of an A/B run compare in one glance. The clean-up is the ``connect`` one of
``benchmarks/cleanup_ablation.py`` (the ``completion`` preset: no notch filling, no cycle
breaking) and one sample per scene; with ``--raw`` the ``raw`` preset (rooms may overlap,
sampled edges as they are); with ``--no-separate`` rooms are made overlap-free by clipping
alone (the ``clip`` clean-up). ``benchmarks/cleanup_ablation.py`` compares every clean-up
step on the same samples.

Usage:
    .venv/bin/python -m benchmarks.rooms_quality runs/rooms/model.pt --out runs/q \\
        --ref runs/train_ref1024.jsonl --n 128
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from sgpredict.io.json import dumps_scene
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.rooms.predictor import RoomPredictor

from ._common import CLEANUPS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=128)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--shape-ae", default=None)
    ap.add_argument("--raw", action="store_true", help="keep overlapping rooms")
    ap.add_argument("--no-separate", action="store_true", help="clip overlaps, never move rooms")
    ap.add_argument("--fid", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cleanup = "raw" if args.raw else CLEANUPS["clip" if args.no_separate else "connect"]
    pred = RoomPredictor.from_checkpoint(args.checkpoint, shape_ae=args.shape_ae, cleanup=cleanup)
    t0 = time.perf_counter()
    scenes = pred.generate(args.n, seed=args.seed, steps=args.steps, candidates=1)
    gen_s = time.perf_counter() - t0
    gen = out / "gen.jsonl"
    gen.write_text("".join(dumps_scene(s, indent=None) for s in scenes))
    report = evaluate(args.ref, gen, EvaluateOptions(fid=args.fid, threads=args.threads))
    metrics = table_values(report)
    rooms = sum(len(s.rooms) for s in scenes) / len(scenes)
    conns = sum(len(s.connections) for s in scenes) / len(scenes)
    summary = {
        "checkpoint": args.checkpoint,
        "n": args.n,
        "rooms_per_scene": round(rooms, 2),
        "connections_per_scene": round(conns, 2),
        "generate_s_per_scene": round(gen_s / args.n, 3),
        "metrics": metrics,
    }
    (out / "quality.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
