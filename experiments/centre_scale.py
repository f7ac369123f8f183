"""What stretching the sampled room centres would do: FID of cached samples, centres scaled.

Decodes the first ``--n`` samples cached by ``benchmarks/cleanup_ablation.py`` (``SAMPLES``,
an ``OUT/samples.pt``) after multiplying every slot's centre by each factor in ``--scales``
(about the scene centre, shapes unchanged), with the raw decoding (``--raw``) or the
predictor's default clean-up, and prints FID/KID, room IoU, degree MMD and the gap between
connected rooms against ``--ref``. A diagnostic of the model's under-dispersed centres
(``experiments/geometry_dispersion.py``), not a step of the predictor.

Usage:
    .venv/bin/python -m experiments.centre_scale runs/cleanup/samples.pt --n 512 \\
        --ref runs/train_ref1024.jsonl --scales 1.0,1.1,1.2 --raw
"""

from __future__ import annotations

import argparse
import json

import torch

from benchmarks._common import CLEANUPS
from sgpredict.metrics.report import EvaluateOptions, evaluate_scenes, table_values
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples")
    ap.add_argument("--checkpoint", default="checkpoints/rooms.pt")
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--scales", default="1.0,1.2")
    ap.add_argument("--raw", action="store_true", help="no clean-up (default: the predictor's)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    saved = torch.load(args.samples, weights_only=True)["out"]
    # the clean-up of the documented runs: no notch filling, no cycle breaking
    cleanup = "raw" if args.raw else CLEANUPS["connect"]
    pred = RoomPredictor.from_checkpoint(args.checkpoint, cleanup=cleanup)
    steps = pred.sampling_steps()
    for scale in (float(s) for s in args.scales.split(",")):
        geometry = saved["geometry"].clone()
        geometry[..., :2] *= scale  # (B, N, 2) normalised centres
        out = SampleOutput(**{**saved, "geometry": geometry})
        scenes = [pred.decode_generated(out, k, steps) for k in range(args.n)]
        report = evaluate_scenes(args.ref, scenes, EvaluateOptions(fid=True, threads=args.threads))
        m = table_values(report)
        keys = ("fid", "kid", "iou", "degree_mmd", "dist_connected")
        print(json.dumps({"scale": scale, "raw": args.raw,
                          **{k: round(m[k], 3) for k in keys}}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
