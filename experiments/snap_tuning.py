"""FID of the default clean-up under other wall-snapping settings, on cached samples.

Decodes the first ``--n`` samples cached by ``benchmarks/cleanup_ablation.py`` (``SAMPLES``,
an ``OUT/samples.pt``) with the predictor's default clean-up, but with the
:func:`sgpredict.geometry.compact.snap_walls` arguments of each JSON setting (keys ``gap``,
``cover``, ``align``, ``passes``, ``hole``, and ``gravity`` for the compaction's), and prints
one line per setting with FID/KID against ``--ref`` and the distance of connected rooms. The
snapping defaults were picked with this script (docs/results.md, "Clean-up steps"). Samples
cached before ``SampleOutput.edge_scores`` existed are decoded with the sampled edges as the
belief (every sampled edge kept).

Usage:
    .venv/bin/python -m experiments.snap_tuning runs/cleanup/samples.pt --n 512 \\
        --ref runs/train_ref1024.jsonl '{"gap": 2.5, "passes": 2, "cover": 0.3}'
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from benchmarks._common import CLEANUPS
from sgpredict.geometry import compact
from sgpredict.metrics.report import EvaluateOptions, evaluate_scenes, table_values
from sgpredict.rooms.cleanup import Compact, SnapWalls, replace
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples")
    ap.add_argument("settings", nargs="+", help='JSON, e.g. \'{"gap": 2.5, "align": 1.0}\'')
    ap.add_argument("--checkpoint", default="checkpoints/rooms.pt")
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    saved = torch.load(args.samples, weights_only=True)["out"]
    if "edge_scores" not in saved:
        saved["edge_scores"] = saved["edges"].float()
    out = SampleOutput(**saved)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    steps = pred.sampling_steps()
    for text in args.settings:
        cfg = json.loads(text)
        snap = SnapWalls(
            max_gap=cfg.get("gap", compact.SNAP_GAP),
            min_cover=cfg.get("cover", compact.SNAP_COVER),
            align=cfg.get("align", compact.SNAP_ALIGN),
            passes=cfg.get("passes", compact.SNAP_PASSES),
            max_hole=cfg.get("hole", compact.SNAP_MAX_HOLE),
        )
        # the clean-up of the documented runs (no notch filling, no cycle breaking)
        cleanup = replace(CLEANUPS["connect"], snap, Compact(gravity=cfg.get("gravity", 0.02)))
        t0 = time.perf_counter()
        scenes = [pred.decode_generated(out, k, steps, cleanup=cleanup) for k in range(args.n)]
        report = evaluate_scenes(args.ref, scenes, EvaluateOptions(fid=True, threads=args.threads))
        m = table_values(report)
        print(json.dumps({"setting": cfg, "fid": round(m["fid"], 2), "kid": round(m["kid"], 2),
                          "dist_connected": round(m["dist_connected"], 3),
                          "seconds": round(time.perf_counter() - t0)}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
