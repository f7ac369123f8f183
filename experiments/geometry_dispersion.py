"""How spread out a room model's sampled geometry is, against the data's.

Samples ``--n`` unconditioned scenes with each number of reverse steps in ``--steps`` (seed
``--seed``) and prints the standard deviation of the room slots' centres and shape codes in the
model's own normalised frame (centres / 6 m, standardised codes), next to the same figures of
the first ``--n`` scenes of ``--data`` encoded by the model's codec. A ratio under 1 means the
samples are under-dispersed (rooms packed too close, shapes too alike).

``--known-labels`` runs the same chains with every slot's label given from the ``--data``
scenes (random slots, padding included; geometry and edges free; the zero-shot conditioning of
the completion), which separates label uncertainty from the geometry's own error.

Usage:
    .venv/bin/python -m experiments.geometry_dispersion checkpoints/rooms.pt \\
        --data data/synth/test.jsonl --n 256 --steps 50,1000
"""

from __future__ import annotations

import argparse
import itertools
import json

import numpy as np
import torch

from sgpredict.io.json import load_scenes
from sgpredict.rooms.conditioning import Condition
from sgpredict.rooms.encoding import EMPTY_LABEL, encode_scene, label_index
from sgpredict.rooms.predictor import RoomPredictor


def label_condition(scenes, n_slots: int, geometry_dim: int, seed: int) -> Condition:
    """Every slot's label known (the scenes' rooms in random slots, the rest empty)."""
    b = len(scenes)
    rng = np.random.default_rng(seed)
    labels = torch.full((b, n_slots), EMPTY_LABEL, dtype=torch.long)
    for i, scene in enumerate(scenes):
        slots = rng.permutation(n_slots)[: len(scene.rooms)]
        for slot, room in zip(slots, scene.rooms, strict=False):
            labels[i, slot] = label_index(room.label)
    pairs = n_slots * (n_slots - 1) // 2
    none = torch.zeros(b, n_slots, dtype=torch.bool)
    return Condition(
        known_rooms=none,
        partial_rooms=none.clone(),
        known_labels=torch.ones(b, n_slots, dtype=torch.bool),
        labels0=labels,
        geometry0=torch.zeros(b, n_slots, geometry_dim),
        known_edges=torch.zeros(b, pairs, dtype=torch.bool),
        edges0=torch.zeros(b, pairs, dtype=torch.long),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--data", required=True, help="JSONL of scenes (the reference)")
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--steps", default="50")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--known-labels", action="store_true")
    ap.add_argument("--eps-scales", default="1.0", help="epsilon scalings to try (lambda)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    scenes = [s for _, s in itertools.islice(load_scenes(args.data), args.n)]
    enc = [encode_scene(s, pred.codec) for s in scenes]
    centres = np.concatenate([e.centres[0] for e in enc])  # (rooms, 2)
    codes = np.concatenate([e.codes[0] for e in enc])  # (rooms, D)
    data = {"centre_std": float(centres.std()), "code_std": float(codes.std())}
    print(json.dumps({"data": args.data, "scenes": len(scenes), **data}), flush=True)
    model = pred.model
    runs = [(int(s), float(e)) for s in args.steps.split(",") for e in args.eps_scales.split(",")]
    for steps, eps_scale in runs:
        gen = torch.Generator().manual_seed(args.seed)
        geometry, occupied = [], []
        for start in range(0, args.n, 64):
            chunk = scenes[start : start + 64]
            cond = None
            if args.known_labels:
                cond = label_condition(chunk, model.max_rooms, model.geometry_dim, start)
            out = model.sample(len(chunk), steps=steps, generator=gen, condition=cond,
                               geometry_eps_scale=eps_scale)  # fmt: skip
            geometry.append(out.geometry)
            occupied.append(out.labels < EMPTY_LABEL)
        g = torch.cat(geometry)[torch.cat(occupied)]  # (rooms, 2 + D)
        row = {"steps": steps, "eps_scale": eps_scale, "known_labels": args.known_labels,
               "rooms_per_scene": round(float(len(g)) / args.n, 2),
               "centre_std": round(float(g[:, :2].std()), 3),
               "code_std": round(float(g[:, 2:].std()), 3)}  # fmt: skip
        row["centre_ratio"] = round(row["centre_std"] / data["centre_std"], 3)
        row["code_ratio"] = round(row["code_std"] / data["code_std"], 3)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
