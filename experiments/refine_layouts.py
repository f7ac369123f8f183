"""Layouts redrawn by the room network from a noise level (SDEdit), then decoded.

Encodes each scene of ``SCENES`` (e.g. the cleaned-up output of ``cleanup_ablation.py``,
``OUT/connect.jsonl``) to the room model's clean graph G_0, noises it to respaced step
``--level`` of a ``--steps`` chain (q(G_s | G_0); labels and edges by replacement only) and
runs the reverse chain from there (``RoomDiffusion.sample(init=..., init_step=...)``), with the
layout guidance of ``--guide-*`` if given. The redrawn graphs are decoded with every clean-up
of ``--cleanups`` and evaluated against ``--ref`` like ``cleanup_ablation.py``; one JSON line
per clean-up, all in ``OUT/cleanups.json``.

Usage:
    .venv/bin/python -m experiments.refine_layouts runs/cleanup/connect.jsonl --out runs/refine \\
        --ref runs/train_ref1024.jsonl --n 512 --level 10 --guide-overlap 1 --fid
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import torch

from benchmarks._common import (
    CLEANUPS,
    add_guidance_arguments,
    concat_samples,
    guidance_settings,
    mean_connected_gap,
    mean_room_area,
    share_connected,
)
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.rooms.encoding import collate, encode_scene
from sgpredict.rooms.guidance import LayoutGuidance
from sgpredict.rooms.predictor import RoomPredictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", help="JSON-lines file or folder of scene graphs to redraw")
    ap.add_argument("--checkpoint", default="checkpoints/rooms.pt")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--level", type=int, required=True,
                    help="respaced step the chain restarts from (0 .. steps-1)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cleanups", default="raw,connect")
    add_guidance_arguments(ap)
    ap.add_argument("--fid", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    steps = pred.sampling_steps(args.steps)
    scenes = [s for _, s in itertools.islice(load_scenes(args.scenes), args.n)]
    guide = guidance_settings(args)
    guidance = None if guide is None else LayoutGuidance(pred.codec.decode, **guide)
    gen = torch.Generator().manual_seed(args.seed)
    parts = []
    t0 = time.perf_counter()
    for start in range(0, len(scenes), 64):
        chunk = scenes[start : start + 64]
        batch = collate([encode_scene(s, pred.codec) for s in chunk], max_rooms=pred.max_rooms)
        init = pred.model.clean_state(batch)
        parts.append(pred.model.sample(len(chunk), steps=steps, generator=gen, init=init,
                                       init_step=args.level, guidance=guidance))  # fmt: skip
    print(f"redrew {len(scenes)} scenes in {time.perf_counter() - t0:.1f} s", flush=True)
    samples = concat_samples(parts)
    n = len(scenes)
    results = {}
    for name in args.cleanups.split(","):
        cleanup = CLEANUPS[name]
        decoded = [
            pred.decode_generated(samples, k, steps, args.seed, k, cleanup=cleanup)
            for k in range(n)
        ]
        path = out / f"{name}.jsonl"
        path.write_text("".join(dumps_scene(s, indent=None) for s in decoded))
        report = evaluate(args.ref, path, EvaluateOptions(fid=args.fid, threads=args.threads))
        results[name] = {
            "cleanup": name,
            "level": args.level,
            "rooms_per_scene": round(sum(len(s.rooms) for s in decoded) / n, 2),
            "connected_gap_m": round(mean_connected_gap(decoded), 3),
            "connected_graphs": round(share_connected(decoded), 3),
            "room_area_m2": round(mean_room_area(decoded), 2),
            "metrics": table_values(report),
        }
        print(json.dumps(results[name]), flush=True)
    (out / "cleanups.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
