"""Reconstruction quality of the shape autoencoder after post-processing (IoU with the truth).

Encodes test-split rooms (evenly spaced boundary points), decodes them, turns the decoded
points into polygons with the Manhattan post-processing and prints the IoU with the true
polygon (median, mean, 10th percentile, fraction >= 0.9, per vertex count) and the Chamfer
distance (metres, symmetric mean of nearest-neighbour distances / 2).

Usage:
    python benchmarks/shape_ae.py [--checkpoint checkpoints/shape_ae.pt]
        [--data data/synth/test.jsonl] [--rooms 1000] [--seed 0] [--json]

``--rooms`` draws that many rooms at random (seeded) from the file; 0 = all.
``--checkpoint`` also accepts a training folder's ``train_state.pt`` together with
``--config`` (to monitor a run in progress).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.rooms.shape_codec import ShapeCodec, evaluate_reconstruction
from sgpredict.train.shape_ae import load_room_polygons

ROOT = Path(__file__).resolve().parents[1]


def codec_from_state(state: Path, config: Path) -> ShapeCodec:
    from sgpredict.models.shape_ae import ShapeAutoencoder
    from sgpredict.train.config import load_config
    from sgpredict.train.shape_ae import ShapeAETrainConfig, model_config

    cfg = load_config(config, ShapeAETrainConfig)
    model = ShapeAutoencoder(model_config(cfg))
    model.load_state_dict(torch.load(state, map_location="cpu", weights_only=True)["model"])
    return ShapeCodec(model, num_input_points=cfg.data.num_input_points)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "checkpoints" / "shape_ae.pt"))
    ap.add_argument("--config", default=None, help="TOML config when --checkpoint is a state")
    ap.add_argument("--data", default=str(ROOT / "data" / "synth" / "test.jsonl"))
    ap.add_argument("--rooms", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    ck = Path(args.checkpoint)
    if args.config:
        codec = codec_from_state(ck, Path(args.config))
    else:
        codec = ShapeCodec.from_checkpoint(ck)
    polys = load_room_polygons(args.data)
    if args.rooms and args.rooms < len(polys):
        pick = np.random.default_rng(args.seed).choice(len(polys), args.rooms, replace=False)
        polys = [polys[i] for i in sorted(pick)]
    t0 = time.perf_counter()
    report = evaluate_reconstruction(codec, polys)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    report["latent_dim"] = codec.latent_dim
    report["checkpoint"] = str(ck)
    report["data"] = args.data
    ious = report.pop("ious")
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"shape AE {ck} (latent {codec.latent_dim}) on {report['rooms']} rooms of {args.data}")
    print(
        f"  IoU after post-processing: median {report['iou_median']:.4f}  mean "
        f"{report['iou_mean']:.4f}  p10 {report['iou_p10']:.4f}  >=0.9: "
        f"{report['frac_iou_ge_0.9']:.1%}  post-processing ok: {report['ok']:.1%}"
    )
    print(f"  Chamfer (decoded points vs true boundary): {report['chamfer_m'] * 100:.1f} cm")
    cs = report["code_std"]
    print(
        f"  codes: per-dimension std {cs['min']:.3f} / {cs['median']:.3f} / {cs['max']:.3f} "
        f"(min / median / max), max |s| {report['code_abs_max']:.3f}"
    )
    for v, s in report["by_vertices"].items():
        print(
            f"  {v:>2} vertices: {s['rooms']:5d} rooms  median IoU {s['iou_median']:.4f}  "
            f"mean {s['iou_mean']:.4f}  >=0.9: {s['frac_iou_ge_0.9']:.1%}"
        )
    print(f"  worst IoU {min(ious):.3f}; {report['seconds']} s")


if __name__ == "__main__":
    main()
