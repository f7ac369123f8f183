"""What the decoding alone costs: real scenes encoded to room slots and decoded back.

Encodes each scene of ``SCENES`` (e.g. the test split) to the room model's clean graph G_0
(labels, centres, shape codes from the checkpoint's autoencoder, true connections), exactly
as training sees it, and decodes that with the predictor's decoder under each clean-up of
``--cleanups`` (those of ``benchmarks/cleanup_ablation.py``), as if the diffusion had sampled
the truth. FID against ``--ref`` then bounds what any room network can reach with this shape
autoencoder and post-processing: the gap between this row and the oracle is the decoder's, the
gap between it and the generated layouts is the network's. One JSON line per clean-up.

Usage:
    .venv/bin/python -m experiments.codec_ceiling data/synth/test.jsonl --out runs/ceiling \\
        --ref runs/train_ref1024.jsonl --n 1000 --cleanups raw,connect
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from benchmarks._common import CLEANUPS
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.rooms.encoding import NUM_LABEL_CLASSES, collate, encode_scene
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor


def encode_truth(pred: RoomPredictor, scenes) -> SampleOutput:
    """The clean graphs G_0 of ``scenes`` as a :class:`SampleOutput` (true edges, believed)."""
    encoded = [encode_scene(s, pred.codec) for s in scenes]
    batch = collate(encoded, max_rooms=pred.max_rooms)
    edges = batch.edges
    return SampleOutput(
        labels=batch.labels,
        label_scores=F.one_hot(batch.labels, NUM_LABEL_CLASSES).float(),
        geometry=batch.geometry,
        edges=edges,
        edge_scores=edges.float(),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", help="JSON-lines file or folder of scene graphs")
    ap.add_argument("--checkpoint", default="checkpoints/rooms.pt")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cleanups", default="raw,connect")
    ap.add_argument("--no-fid", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    scenes = [s for _, s in load_scenes(args.scenes)][: args.n]
    truth = encode_truth(pred, scenes)
    steps = pred.sampling_steps()
    for name in args.cleanups.split(","):
        cleanup = CLEANUPS[name]
        t0 = time.perf_counter()
        decoded = [
            pred.decode_generated(truth, k, steps, 0, k, cleanup=cleanup)
            for k in range(len(scenes))
        ]
        decode_s = time.perf_counter() - t0
        path = out / f"{name}.jsonl"
        path.write_text("".join(dumps_scene(s, indent=None) for s in decoded))
        report = evaluate(
            args.ref, path, EvaluateOptions(fid=not args.no_fid, threads=args.threads)
        )
        rooms = sum(len(s.rooms) for s in decoded) / len(decoded)
        print(json.dumps({"cleanup": name, "scenes": len(scenes),
                          "decode_s_per_scene": round(decode_s / len(scenes), 4),
                          "rooms_per_scene": round(rooms, 2),
                          "metrics": table_values(report)}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
