"""The room clean-up steps compared on the same unconditioned samples.

Samples ``--n`` scenes once with a room checkpoint (``--steps`` respaced reverse steps, seed
``--seed``; the raw network output is cached in ``OUT/samples.pt`` and reused by a later run
with the same arguments), then decodes them with every clean-up in ``--cleanups``:

* ``raw``: decoded rooms as they are (may overlap);
* ``clip``: each room clipped by the smaller ones (:class:`~sgpredict.rooms.cleanup.Clip`);
* ``separate``: pushed apart by translation, then clipped;
* ``compact``: pushed apart, compacted so connected rooms share a wall
  (:func:`sgpredict.geometry.compact.compact_rooms`), pushed apart again, then clipped;
* ``snap``: as ``compact``, then gaps closed and outer walls lined up by moving walls
  (:func:`sgpredict.geometry.compact.snap_walls`);
* ``belief``: as ``snap``, keeping only the sampled connections the network believes in
  (:class:`~sgpredict.rooms.cleanup.BeliefFilter`);
* ``connect``: as ``belief``, the room graph made connected
  (:func:`sgpredict.rooms.connectivity.connect_components`): the ``completion`` preset;
* ``connect+fillA`` (A 6, 8, 10, 20, 40): as ``connect``, then free regions of the layout's
  bounding box up to A m^2 given to the rooms around them
  (:class:`~sgpredict.rooms.cleanup.FillNotches`);
* ``generate``: as ``connect+fill8``, the sampled connections reduced to their
  maximum-belief spanning forest and pieces joined through shared walls first
  (:class:`~sgpredict.rooms.cleanup.JoinGraph` with ``break_cycles``): the ``generation``
  preset, what ``sgpredict generate`` decodes (with one candidate);
* ``NAME+align`` (any of the above): nearly coincident walls aligned first
  (:class:`~sgpredict.rooms.cleanup.Align`);
* ``connect+align-clipF`` (F 0.1, 0.3, 0.5): as ``connect+align``, overlaps of at most F of
  the smaller room clipped instead of pushed apart (``Separate.min_push_fraction``).

``--guide-overlap`` / ``--guide-attract`` / ``--guide-gravity`` / ``--guide-last`` /
``--guide-iters`` sample with layout guidance (:class:`sgpredict.rooms.guidance.LayoutGuidance`).

Each is evaluated against ``--ref`` with the metrics of ``sgpredict evaluate`` (``--fid`` adds
FID/KID) plus the mean gap between connected rooms; one JSON line per clean-up is printed and
all are written to ``OUT/cleanups.json``. Also printed: the share of scenes whose room graph
is connected and the mean room area (m^2; the training split: 10.97).

Usage (from the repository root):
    .venv/bin/python -m benchmarks.cleanup_ablation checkpoints/rooms.pt --out runs/cleanup \\
        --ref runs/train_ref1024.jsonl --n 1024 --fid
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import torch

from sgpredict.io.json import dumps_scene
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.rooms.guidance import LayoutGuidance
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor

from ._common import (
    CLEANUPS,
    add_guidance_arguments,
    concat_samples,
    guidance_settings,
    mean_connected_gap,
    mean_room_area,
    share_connected,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=128)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cleanups", default=",".join(CLEANUPS))
    ap.add_argument(
        "--eta",
        type=float,
        default=1.0,
        help="DDIM noise scale of the geometry steps (1: DDPM, 0: deterministic)",
    )
    ap.add_argument("--eps-scale", type=float, default=1.0,
                    help="epsilon scaling of the geometry steps (1: none)")  # fmt: skip
    add_guidance_arguments(ap)
    ap.add_argument("--fid", action="store_true")
    ap.add_argument("--samples", default=None,
                    help="decode these cached samples (an OUT/samples.pt of an earlier run, its "
                         "first --n) instead of sampling")  # fmt: skip
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    steps = pred.sampling_steps(args.steps)
    cache = out / "samples.pt"
    key = {"checkpoint": pred.info.get("sha256"), "n": args.n, "steps": steps, "seed": args.seed,
           "eta": args.eta, "eps_scale": args.eps_scale,
           "fields": [f.name for f in dataclasses.fields(SampleOutput)]}  # fmt: skip
    guide = guidance_settings(args)
    if guide is not None:  # (unguided runs keep the cache key of earlier runs)
        key["guidance"] = guide
    samples = None
    if args.samples:
        saved = torch.load(args.samples, weights_only=True)["out"]
        samples = SampleOutput(**{k: v[: args.n] for k, v in saved.items()})
    elif cache.exists():
        saved = torch.load(cache, weights_only=True)
        if saved.get("key") == key:
            samples = SampleOutput(**saved["out"])
    if samples is None:
        gen = torch.Generator().manual_seed(args.seed)
        guidance = None if guide is None else LayoutGuidance(pred.codec.decode, **guide)
        parts = []
        t0 = time.perf_counter()
        for start in range(0, args.n, 64):
            b = min(64, args.n - start)
            parts.append(pred.model.sample(b, steps=steps, generator=gen, geometry_eta=args.eta,
                                           geometry_eps_scale=args.eps_scale,
                                           guidance=guidance))  # fmt: skip
        print(f"sampled {args.n} scenes in {time.perf_counter() - t0:.1f} s", flush=True)
        samples = concat_samples(parts)
        torch.save({"key": key, "out": dataclasses.asdict(samples)}, cache)
    results = {}
    for name in args.cleanups.split(","):
        cleanup = CLEANUPS[name]
        t0 = time.perf_counter()
        scenes = [
            pred.decode_generated(samples, k, steps, args.seed, k, cleanup=cleanup)
            for k in range(args.n)
        ]
        decode_s = time.perf_counter() - t0
        path = out / f"{name}.jsonl"
        path.write_text("".join(dumps_scene(s, indent=None) for s in scenes))
        report = evaluate(args.ref, path, EvaluateOptions(fid=args.fid, threads=args.threads))
        metrics = table_values(report)
        results[name] = {
            "cleanup": name,
            "decode_s_per_scene": round(decode_s / args.n, 4),
            "rooms_per_scene": round(sum(len(s.rooms) for s in scenes) / args.n, 2),
            "connections_per_scene": round(sum(len(s.connections) for s in scenes) / args.n, 2),
            "connected_gap_m": round(mean_connected_gap(scenes), 3),
            "connected_graphs": round(share_connected(scenes), 3),
            "room_area_m2": round(mean_room_area(scenes), 2),
            "metrics": metrics,
        }
        print(json.dumps(results[name]), flush=True)
    (out / "cleanups.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
