"""The room clean-up steps compared on the same unconditioned samples.

Samples ``--n`` scenes once with a room checkpoint (``--steps`` respaced reverse steps, seed
``--seed``; the raw network output is cached in ``OUT/samples.pt`` and reused by a later run
with the same arguments), then decodes them with every clean-up in ``--cleanups``:

* ``raw``: decoded rooms as they are (may overlap);
* ``clip``: each room clipped by the smaller ones (the session-2 clean-up);
* ``separate``: pushed apart by translation, then clipped;
* ``compact``: pushed apart, compacted so connected rooms share a wall
  (:func:`sgpredict.geometry.compact.compact_rooms`), pushed apart again, then clipped;
* ``snap``: as ``compact``, then gaps closed and outer walls lined up by moving walls
  (:func:`sgpredict.geometry.compact.snap_walls`);
* ``belief``: as ``snap``, keeping only the sampled connections the network believes in
  (``RoomPredictor.min_edge_belief = 0.5``);
* ``connect``: as ``belief``, the room graph made connected
  (:func:`sgpredict.rooms.connectivity.connect_components`): the predictor's default;
* ``connect+fillA`` (A 6, 8, 10, 20, 40): as ``connect``, then free regions of the layout's
  bounding box up to A m^2 given to the rooms around them
  (:func:`sgpredict.geometry.footprint.fill_notches`, ``RoomPredictor.fill_notch_area``);
* ``generate``: as ``connect+fill8``, the sampled connections reduced to their
  maximum-belief spanning forest and pieces joined through shared walls first
  (``RoomPredictor.break_cycles``, ``generation_join_rule``): what ``sgpredict generate``
  decodes (with one candidate);
* ``NAME+align`` (any of the above): nearly coincident walls aligned first
  (:func:`sgpredict.geometry.align.align_walls`, ``RoomPredictor.align_rooms``);
* ``connect+align-clipF`` (F 0.1, 0.3, 0.5): as ``connect+align``, overlaps of at most F of
  the smaller room clipped instead of pushed apart (``RoomPredictor.min_push_fraction``).

``--guide-overlap`` / ``--guide-attract`` / ``--guide-gravity`` / ``--guide-last`` /
``--guide-iters`` sample with layout guidance (:class:`sgpredict.rooms.guidance.LayoutGuidance`).

Each is evaluated against ``--ref`` with the metrics of ``sgpredict evaluate`` (``--fid`` adds
FID/KID) plus the mean gap between connected rooms; one JSON line per clean-up is printed and
all are written to ``OUT/cleanups.json``. Also printed: the share of scenes whose room graph
is connected and the mean room area (m^2; the training split: 10.97).

Usage:
    .venv/bin/python benchmarks/cleanup_ablation.py checkpoints/rooms.pt --out runs/cleanup \\
        --ref runs/h5b/train_ref1024_v2.jsonl --n 1024 --fid
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from scipy.sparse.csgraph import connected_components

from sgpredict.geometry.compact import connected_gaps
from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import dumps_scene
from sgpredict.metrics.graph import adjacency
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.rooms.guidance import LayoutGuidance
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor

_OFF = {
    "separate_overlaps": False,
    "compact_layout": False,
    "connect_rooms": False,
    "snap_gaps": False,
    "min_edge_belief": 0.0,
    "align_rooms": False,
    "min_push_fraction": 0.0,
    "fill_notch_area": 0.0,
    "break_cycles": False,
}
_ON = {"resolve_overlaps": True, "separate_overlaps": True, "compact_layout": True}
CLEANUPS = {
    "raw": {**_OFF, "resolve_overlaps": False},
    "clip": {**_OFF, "resolve_overlaps": True},
    "separate": {**_OFF, "resolve_overlaps": True, "separate_overlaps": True},
    "compact": {**_OFF, **_ON},
    "snap": {**_OFF, **_ON, "snap_gaps": True},
    "belief": {**_OFF, **_ON, "snap_gaps": True, "min_edge_belief": 0.5},
    "connect": {**_OFF, **_ON, "snap_gaps": True, "min_edge_belief": 0.5, "connect_rooms": True},
}  # fmt: skip
CLEANUPS.update({f"{k}+align": {**v, "align_rooms": True} for k, v in list(CLEANUPS.items())})
CLEANUPS.update({f"connect+align-clip{f}": {**CLEANUPS["connect+align"], "min_push_fraction": f}
                 for f in (0.1, 0.3, 0.5)})  # fmt: skip
CLEANUPS.update({f"connect+fill{a}": {**CLEANUPS["connect"], "fill_notch_area": float(a)}
                 for a in (6, 8, 10, 20, 40)})  # fmt: skip
# the generation default since session 9: notches filled, cycles broken, joined through walls
CLEANUPS["generate"] = {**CLEANUPS["connect+fill8"], "break_cycles": True,
                        "generation_join_rule": "wall-hubs"}  # fmt: skip


def mean_connected_gap(scenes) -> float:
    gaps = []
    for s in scenes:
        index = {r.id: i for i, r in enumerate(s.rooms)}
        pairs = [(index[c.source], index[c.target]) for c in s.connections]
        gaps += connected_gaps([np.asarray(r.polygon) for r in s.rooms], pairs)
    return float(np.mean(gaps)) if gaps else float("nan")


def share_connected(scenes) -> float:
    """Share of scenes with rooms whose room graph is one component."""
    graphs = [adjacency(s) for s in scenes if s.rooms]
    return float(np.mean([connected_components(a)[0] == 1 for a in graphs]))


def mean_room_area(scenes) -> float:
    areas = [to_shapely(np.asarray(r.polygon)).area for s in scenes for r in s.rooms]
    return float(np.mean(areas)) if areas else float("nan")


def add_guidance_arguments(ap: argparse.ArgumentParser) -> None:
    """The ``--guide-*`` flags of layout guidance (all off by default)."""
    ap.add_argument(
        "--guide-overlap",
        type=float,
        default=0.0,
        help="layout guidance: share of box overlaps removed per step (0: off)",
    )
    ap.add_argument(
        "--guide-attract",
        type=float,
        default=0.0,
        help="layout guidance: share of gaps of believed connections closed per step",
    )
    ap.add_argument(
        "--guide-gravity",
        type=float,
        default=0.0,
        help="layout guidance: pull towards the layout's mean centre per step",
    )
    ap.add_argument(
        "--guide-last",
        type=float,
        default=1.0,
        help="layout guidance acts in this last fraction of the reverse steps",
    )
    ap.add_argument(
        "--guide-free",
        type=float,
        default=0.0,
        help="layout guidance stops for this last fraction of the reverse steps",
    )
    ap.add_argument("--guide-iters", type=int, default=1)
    ap.add_argument(
        "--guide-contact",
        type=float,
        default=0.0,
        help="layout guidance: attraction also between rooms facing across a gap below this (m)",
    )


def guidance_settings(args: argparse.Namespace) -> dict | None:
    """The :class:`LayoutGuidance` fields of the ``--guide-*`` flags (None: unguided)."""
    if not (args.guide_overlap > 0 or args.guide_attract > 0 or args.guide_gravity > 0):
        return None
    return {"overlap": args.guide_overlap, "attract": args.guide_attract,
            "gravity": args.guide_gravity, "last_fraction": args.guide_last,
            "free_fraction": args.guide_free, "iterations": args.guide_iters,
            "contact_range": args.guide_contact}  # fmt: skip


def concat_samples(parts: list[SampleOutput]) -> SampleOutput:
    """One :class:`SampleOutput` from batches of them, in order."""
    return SampleOutput(
        **{
            f.name: torch.cat([getattr(p, f.name) for p in parts])
            for f in dataclasses.fields(SampleOutput)
        }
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
    steps = pred._steps(args.steps)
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
        for attr, value in CLEANUPS[name].items():
            setattr(pred, attr, value)
        t0 = time.perf_counter()
        scenes = [pred.decode_generated(samples, k, steps, args.seed, k) for k in range(args.n)]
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
