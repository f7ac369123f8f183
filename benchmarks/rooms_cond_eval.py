"""Accuracy of room completion against the truth, conditional denoiser against zero-shot.

Given room checkpoints (the bundled unconditional one, a conditional fine-tune or one of its
``model_stepNNNNNN.pt`` snapshots) and masked VALIDATION scenes (``sgpredict data mask
data/synth/val.jsonl -o runs/val_masked --seed 0``), completes the first ``--n`` scenes of
three kinds of input and reports per kind:

* ``patch``: the masked inputs (rectangular patches), with the label of each input room hidden
  with probability ``--hide-labels`` (seeded), so label accuracy can be measured;
* ``full``: the full scenes given as fully observed (every room observed, no partial room):
  the truth adds no room;
* ``one_hidden``: the full scenes with one room (seeded draw) left out: the truth adds one.

Figures (means over the scenes): new rooms predicted and in the truth, the absolute
room-count error, the footprint IoU of all output rooms with the true building outline, the
IoU of the new rooms with the truly unseen area, the IoU of each completed partial room with
its true room, and the label accuracy of rooms given as unknown; for ``one_hidden`` also the
best IoU of a new room with the hidden one.

The decoding is deliberately simple and the same for every model: the sampled slots (one
sample per scene, the paper's replacement conditioning with its rho union, no layout guidance,
``--steps`` respaced steps) are decoded by the shape autoencoder and the project's Manhattan
post-processing; a slot whose label is "empty" is no room; a partial room is the union of its
decoded outline with its seen part; new rooms are clipped out of the seen rooms. None of the
predictor's clean-up runs, so the figures measure the network, not the decoder.

A conditional checkpoint runs twice: ``cond`` (observation inputs + replacement, guidance
scale ``--cfg``) and ``zero-shot`` (replacement only, an all-zero observation).

Usage:
    .venv/bin/python benchmarks/rooms_cond_eval.py --masked runs/val_masked \\
        --ckpt checkpoints/rooms.pt runs/rooms_cond/model_step002000.pt --n 64 [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import shapely
import torch

from sgpredict.checkpoints import load_checkpoint
from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import load_scene
from sgpredict.rooms.checkpoint import load_shape_codec
from sgpredict.rooms.conditioning import Condition, UnionOperator, covering_union, known_edge_mask
from sgpredict.rooms.decoding import postprocess_to_polygon
from sgpredict.rooms.encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    NUM_LABEL_CLASSES,
    NormalisedCodec,
    label_index,
    label_name,
)
from sgpredict.rooms.model import RoomDiffusion, room_model_from_config
from sgpredict.rooms.observation import Observation, observe_scene, scene_origin_of
from sgpredict.schema import SceneGraph


def load_model(path: str) -> tuple[RoomDiffusion, object]:
    ckpt = load_checkpoint(path)
    model = room_model_from_config(ckpt.config)
    model.load_state_dict(ckpt.state_dict)
    model.eval()
    codec = load_shape_codec(None)
    if ckpt.config.get("code_mean") is not None:
        codec = NormalisedCodec(codec, ckpt.config["code_mean"], float(ckpt.config["code_scale"]))
    return model, codec


# ---------------------------------------------------------------------- inputs
def inputs(masked: Path, n: int, kind: str, hide: float, seed: int):
    """(partial, full) pairs of the first n scenes for one kind of input."""
    names = sorted(p.name for p in (masked / "full").glob("*.json"))[:n]
    out = []
    for k, name in enumerate(names):
        full = load_scene(masked / "full" / name)
        rng = np.random.default_rng([seed, k, 7])
        if kind == "patch":
            part = load_scene(masked / "partial" / name)
            for r in part.rooms:
                if rng.random() < hide:
                    r.label = None
        elif kind == "full":
            part = full.model_copy(deep=True)
            for r in part.rooms:
                r.status = "observed"
        else:  # one_hidden
            part = full.model_copy(deep=True)
            h = int(rng.integers(len(part.rooms)))
            hidden = part.rooms[h].id
            part.rooms = [r for r in part.rooms if r.id != hidden]
            part.connections = [c for c in part.connections if hidden not in (c.source, c.target)]
            part.objects = [o for o in part.objects if o.room != hidden]
            part.metadata = {**part.metadata, "hidden_room": hidden}
        out.append((part, full))
    return out


def prepare(scene: SceneGraph, model: RoomDiffusion, codec, to_polygon):
    """The zero-shot Condition (B = 1), the observation (B = 1) and the frame origin."""
    N, G = model.max_rooms, model.geometry_dim
    rooms = scene.rooms
    origin = scene_origin_of(scene)
    local = [np.asarray(r.polygon, dtype=np.float64) - origin[None] for r in rooms]
    geometry0 = torch.zeros(N, G)
    if rooms:
        codes, centres = codec.encode_polygons(local)
        geometry0[: len(rooms), :2] = torch.as_tensor(centres, dtype=torch.float32) / CENTRE_SCALE
        geometry0[: len(rooms), 2:] = torch.as_tensor(codes, dtype=torch.float32)
    status = ["free"] * N
    labels0 = torch.full((N,), EMPTY_LABEL, dtype=torch.long)
    known_labels = torch.zeros(N, dtype=torch.bool)
    for i, r in enumerate(rooms):
        status[i] = "partial" if r.status == "partial" else "observed"
        idx = label_index(r.label)
        if idx >= 0:
            labels0[i], known_labels[i] = idx, True
    index = {r.id: i for i, r in enumerate(rooms)}
    pairs = {frozenset((index[c.source], index[c.target])) for c in scene.connections
             if c.source in index and c.target in index}  # fmt: skip
    known_edges, edges0 = known_edge_mask(status, pairs, N)
    observed = {i: local[i] for i in range(len(rooms)) if status[i] == "partial"}
    cond = Condition(
        known_rooms=torch.tensor([s == "observed" for s in status])[None],
        partial_rooms=torch.tensor([s == "partial" for s in status])[None],
        known_labels=known_labels[None], labels0=labels0[None], geometry0=geometry0[None],
        known_edges=known_edges[None], edges0=edges0[None],
        rho=UnionOperator(codec, [observed], to_polygon) if observed else None,
    )  # fmt: skip
    obs = (
        observe_scene(scene, geometry0[: len(rooms)], N, origin, with_reference=model.reference)
        if model.observation
        else None
    )
    return cond, obs, origin


def decode(scene, out, k, origin, codec, to_polygon):
    """Output rooms of sample k: [(input index or None, label, polygon shapely)]."""
    n_in = len(scene.rooms)
    geom = out.geometry[k].float()
    pts = codec.decode(geom[:, 2:]).detach().cpu().numpy()  # (N, P, 2)
    centres = geom[:, :2].numpy() * CENTRE_SCALE + origin[None]
    seen = [to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0) for r in scene.rooms]
    seen_space = shapely.union_all(seen) if seen else None
    rooms = []
    for i, r in enumerate(scene.rooms):
        label = r.label
        if label is None:
            label = label_name(int(out.label_scores[k, i, : NUM_LABEL_CLASSES - 1].argmax()))
        poly = seen[i]
        if r.status == "partial":
            cand = to_polygon(pts[i] + centres[i][None])
            poly = to_shapely(covering_union(cand, np.asarray(r.polygon))).buffer(0)
            others = [g for j, g in enumerate(seen) if j != i]
            if others:
                poly = poly.difference(shapely.union_all(others)).union(seen[i])
        rooms.append((i, label, poly))
    for s in range(n_in, out.labels.shape[1]):
        if int(out.labels[k, s]) == EMPTY_LABEL:
            continue
        cand = to_polygon(pts[s] + centres[s][None])
        if cand is None:
            continue
        poly = to_shapely(cand).buffer(0)
        if seen_space is not None:
            poly = poly.difference(seen_space)
        if poly.area < 0.5:
            continue
        rooms.append((None, label_name(int(out.labels[k, s])), poly))
    return rooms


def iou(a, b) -> float:
    union = a.union(b).area
    return float(a.intersection(b).area / union) if union > 0 else 1.0


def score(part: SceneGraph, full: SceneGraph, rooms) -> dict:
    truth = {r.id: to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0)
             for r in full.rooms}  # fmt: skip
    true_labels = {r.id: r.label for r in full.rooms}
    building = shapely.union_all(list(truth.values()))
    seen = shapely.union_all([to_shapely(np.asarray(r.polygon)).buffer(0) for r in part.rooms])
    new = [p for i, _, p in rooms if i is None]
    out_all = shapely.union_all([p for _, _, p in rooms])
    unseen = building.difference(seen)
    new_space = shapely.union_all(new) if new else shapely.Polygon()
    row = {
        "new_rooms": len(new),
        "true_new": len(full.rooms) - len(part.rooms),
        "footprint_iou": iou(out_all, building),
        "unseen_iou": iou(new_space, unseen) if unseen.area > 0.5 else None,
    }
    row["count_error"] = abs(row["new_rooms"] - row["true_new"])
    partial = [iou(p, truth[part.rooms[i].id]) for i, _, p in rooms
               if i is not None and part.rooms[i].status == "partial"]  # fmt: skip
    row["partial_iou"] = partial
    row["label_hits"] = [lab == true_labels[part.rooms[i].id] for i, lab, _ in rooms
                         if i is not None and part.rooms[i].label is None]  # fmt: skip
    hidden = part.metadata.get("hidden_room")
    if hidden is not None:
        row["hidden_iou"] = max([iou(p, truth[hidden]) for p in new], default=0.0)
    return row


def summarise(rows: list[dict]) -> dict:
    def mean(key):
        vals = [r[key] for r in rows if r.get(key) is not None]
        return round(float(np.mean(vals)), 4) if vals else None

    partial = [v for r in rows for v in r["partial_iou"]]
    hits = [v for r in rows for v in r["label_hits"]]
    out = {k: mean(k) for k in ("new_rooms", "true_new", "count_error", "footprint_iou",
                                "unseen_iou", "hidden_iou")}  # fmt: skip
    out["partial_iou"] = round(float(np.mean(partial)), 4) if partial else None
    out["label_accuracy"] = round(float(np.mean(hits)), 4) if hits else None
    out["unknown_labels"] = len(hits)
    out["scenes"] = len(rows)
    return {k: v for k, v in out.items() if v is not None}


def run(model, codec, pairs, steps, seed, cfg_scale, use_obs, batch):
    to_polygon = postprocess_to_polygon(True)
    gen = torch.Generator().manual_seed(seed)
    rows = []
    for a in range(0, len(pairs), batch):
        chunk = pairs[a : a + batch]
        preps = [prepare(p, model, codec, to_polygon) for p, _ in chunk]
        cond = Condition.concat([c for c, _, _ in preps])
        obs = Observation.concat([o for _, o, _ in preps]) if use_obs else None
        with torch.no_grad():
            out = model.sample(len(chunk), steps=steps, generator=gen, condition=cond,
                               observation=obs, cfg_scale=cfg_scale)  # fmt: skip
        for k, ((part, full), (_, _, origin)) in enumerate(zip(chunk, preps, strict=True)):
            rows.append(score(part, full, decode(part, out, k, origin, codec, to_polygon)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--masked", type=Path, required=True, help="sgpredict data mask output")
    ap.add_argument("--ckpt", nargs="+", required=True)
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--kinds", nargs="+", default=["patch", "full", "one_hidden"])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cfg", type=float, default=1.0, help="guidance scale (conditional)")
    ap.add_argument("--hide-labels", type=float, default=0.5)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--no-zero-shot", action="store_true", help="conditional models: skip it")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if not (args.masked / "full").is_dir():
        sys.exit(f"{args.masked}: no full/ folder (run sgpredict data mask first)")
    results = []
    models = {path: load_model(path) for path in args.ckpt}
    for kind in args.kinds:  # kind by kind, so partial output already compares the models
        pairs = inputs(args.masked, args.n, kind, args.hide_labels, args.seed)
        for path, (model, codec) in models.items():
            modes = ["cond"] if model.observation else ["zero-shot"]
            if model.observation and not args.no_zero_shot:
                modes.append("zero-shot")
            for mode in modes:
                t0 = time.perf_counter()
                rows = run(model, codec, pairs, args.steps, args.seed, args.cfg,
                           mode == "cond", args.batch)  # fmt: skip
                res = {"ckpt": path, "mode": mode, "kind": kind, **summarise(rows),
                       "seconds": round(time.perf_counter() - t0, 1)}  # fmt: skip
                results.append(res)
                print(json.dumps(res), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
