"""Completion by the room network started from the retrieval baseline's completion (SDEdit).

For each partial input of ``MASKED/partial``, the retrieval baseline's completion (the
best-aligned training scene, :mod:`sgpredict.baselines.retrieval`) is encoded to the room
model's clean graph G_0 in the input's frame, noised to respaced step ``--level`` of the
``--steps`` chain (q(G_s | G_0)) and redrawn by the conditional network from there, with the
observation and the replacement as in plain completion; the result is decoded with the
completion clean-up. Level ``decode`` decodes G_0 itself, without any network call (what the
decoder and the clean-up alone make of a retrieved layout); level 0 is one network step at the
lowest noise level; ``--steps`` - 1 starts from almost pure noise; level ``prior`` evaluates
the retrieval completions as they are.

Completions go to ``OUT/level_S/`` (one file per input) and are evaluated against the full
scenes with ``evaluate --partial --truth``, as ``benchmarks/exp_completion.py`` does.

Usage:
    .venv/bin/python -m experiments.retrieval_prior --masked runs/val_masked --n 192 \\
        --levels decode,0,2,4 --priors runs/prior/retrieval --out runs/prior
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from sgpredict.io.json import dump_scene, load_scene
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.pipeline import Completer
from sgpredict.rooms.conditioning import Condition
from sgpredict.rooms.encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    NUM_LABEL_CLASSES,
    label_index,
    symmetric_from_upper,
    upper_triangle,
)
from sgpredict.rooms.guidance import COMPLETION_GUIDANCE
from sgpredict.rooms.model import GraphState, SampleOutput, labels_to_continuous
from sgpredict.schema import SceneGraph


def prior_graph(predictor, prepared, scene: SceneGraph, retrieved: SceneGraph) -> GraphState:
    """G_0 (one row) of ``retrieved`` in the slot layout and frame of ``prepared``: the input's
    rooms first, in input order, then the retrieved rooms it adds."""
    model = predictor.model
    n = model.max_rooms
    ids = [r.id for r in scene.rooms]
    by_id = {r.id: r for r in retrieved.rooms}
    added = [r for r in retrieved.rooms if r.id not in set(ids)]
    rooms = [by_id.get(i, scene.rooms[k]) for k, i in enumerate(ids)] + added
    rooms = rooms[:n]
    labels = torch.full((1, n), EMPTY_LABEL, dtype=torch.long)
    geometry = torch.zeros(1, n, model.geometry_dim)
    local = [np.asarray(r.polygon, dtype=np.float64) - prepared.origin[None, :] for r in rooms]
    codes, centres = predictor.codec.encode_polygons(local)
    geometry[0, : len(rooms), :2] = torch.as_tensor(centres, dtype=torch.float32) / CENTRE_SCALE
    geometry[0, : len(rooms), 2:] = torch.as_tensor(codes, dtype=torch.float32)
    for k, r in enumerate(rooms):
        idx = label_index(r.label)
        labels[0, k] = idx if idx >= 0 else 0
    slot = {r.id: k for k, r in enumerate(rooms)}
    pairs = {
        frozenset((slot[c.source], slot[c.target]))
        for c in retrieved.connections
        if c.source in slot and c.target in slot and c.source != c.target
    }
    rows, cols = upper_triangle(n)
    pair_list = zip(rows.tolist(), cols.tolist(), strict=True)
    edges = torch.tensor([[int(frozenset((i, j)) in pairs) for i, j in pair_list]])  # (1, P)
    v = model.variant
    return GraphState(
        labels=labels if v.discrete_labels else labels_to_continuous(labels),
        geometry=geometry,
        edges=edges if v.discrete_edges else 2.0 * edges.float() - 1.0,
    )


def concat_states(states: list[GraphState]) -> GraphState:
    return GraphState(
        labels=torch.cat([s.labels for s in states]),
        geometry=torch.cat([s.geometry for s in states]),
        edges=torch.cat([s.edges for s in states]),
    )


def decoded_as_sampled(model, init: GraphState) -> SampleOutput:
    """``init`` as if the network had sampled it: every label and edge believed."""
    n = model.max_rooms
    labels = init.labels if model.variant.discrete_labels else init.labels.argmax(dim=-1)
    edges = init.edges if model.variant.discrete_edges else (init.edges > 0).long()
    edges = symmetric_from_upper(edges, n)  # (B, N, N)
    return SampleOutput(
        labels=labels,
        label_scores=torch.nn.functional.one_hot(labels, NUM_LABEL_CLASSES).float(),
        geometry=init.geometry,
        edges=edges,
        edge_scores=edges.float(),
    )


def complete_from_prior(
    predictor, scenes: list[SceneGraph], priors: list[SceneGraph], level: int | None,
    steps: int, seed: int,
) -> list[SceneGraph]:  # fmt: skip
    """Completions of ``scenes`` redrawn from respaced step ``level`` of their ``priors``
    (None: the priors decoded without any network call)."""
    gen = torch.Generator().manual_seed(seed)
    preps = [predictor._prepare(sc) for sc in scenes]
    init = concat_states(
        [prior_graph(predictor, p, sc, r) for p, sc, r in zip(preps, scenes, priors, strict=True)]
    )
    if level is None:
        out = decoded_as_sampled(predictor.model, init)
    else:
        cond = Condition.concat([predictor.condition_of(p, 1) for p in preps])
        obs = predictor._observe(scenes, preps)
        out = predictor.model.sample(
            len(scenes), steps=steps, generator=gen, condition=cond, guidance=predictor.guidance,
            observation=obs, cfg_scale=predictor.cfg_scale, init=init, init_step=level,
        )  # fmt: skip
    return [
        predictor._completed(sc, p, out, k, steps, seed, 0, 0.0)
        for k, (sc, p) in enumerate(zip(scenes, preps, strict=True))
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masked", type=Path, required=True)
    parser.add_argument("--n", type=int, default=192)
    parser.add_argument("--levels", default="decode,0,2,4",
                        help="respaced steps to start from; decode: no network call; prior: "
                        "retrieval's completions as they are")  # fmt: skip
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--checkpoints", type=Path, default=None, help="default: the bundled ones")
    parser.add_argument("--no-fid", action="store_true")
    parser.add_argument("--no-guide", action="store_true", help="without layout guidance")
    parser.add_argument("--guide-iterations", type=int, default=None,
                        help="gradient steps of layout guidance per reverse step "
                        "(default: COMPLETION_GUIDANCE's)")  # fmt: skip
    parser.add_argument(
        "--pin-partial-centres",
        action="store_true",
        default=None,
        help="pin partial rooms' centres to their seen part (the paper's)",
    )
    parser.add_argument(
        "--rho-steps",
        type=int,
        default=None,
        help="union steps of the 1,000-step chain (default: the conditioning's)",
    )
    parser.add_argument(
        "--priors",
        type=Path,
        default=None,
        help="a folder of retrieval completions to reuse (written when absent)",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    files = sorted((args.masked / "partial").glob("*.json"))[: args.n]
    full_dir, partial_dir = args.out / "full", args.out / "partial"
    for d, src in ((full_dir, args.masked / "full"), (partial_dir, args.masked / "partial")):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        for f in files:
            shutil.copyfile(src / f.name, d / f.name)
    scenes = [load_scene(f) for f in files]
    retrieval = Completer(method="retrieval", with_objects=False, checkpoints=args.checkpoints)
    if args.guide_iterations is not None:
        COMPLETION_GUIDANCE["iterations"] = args.guide_iterations
    diffusion = Completer(method="diffusion", with_objects=False, checkpoints=args.checkpoints)
    diffusion._guide(completion=True)
    predictor = diffusion.rooms
    if args.no_guide:
        predictor.use_guidance(False)
    predictor.pin_partial_centres = args.pin_partial_centres
    predictor.rho_steps_override = args.rho_steps
    t0 = time.perf_counter()
    if args.priors is not None and args.priors.is_dir():
        priors = [load_scene(args.priors / f.name) for f in files]
    else:
        priors = [retrieval.rooms.complete(sc, 1)[0] for sc in scenes]
        if args.priors is not None:
            args.priors.mkdir(parents=True)
            for f, sc in zip(files, priors, strict=True):
                dump_scene(sc, args.priors / f.name)
    print(f"retrieval: {time.perf_counter() - t0:.1f} s")
    options = EvaluateOptions(fid=not args.no_fid, seed=0)
    results = {}
    for name in args.levels.split(","):
        level = None if name in ("decode", "prior") else int(name)
        gen_dir = args.out / f"level_{name}"
        shutil.rmtree(gen_dir, ignore_errors=True)
        gen_dir.mkdir(parents=True)
        t0 = time.perf_counter()
        if name == "prior":  # the retrieval completions themselves
            done = list(priors)
        else:
            done = []
            for b, start in enumerate(range(0, len(scenes), 64)):
                chunk = slice(start, start + 64)
                done += complete_from_prior(
                    predictor, scenes[chunk], priors[chunk], level, args.steps,
                    1000 * b + args.seed,
                )  # fmt: skip
        for f, sc in zip(files, done, strict=True):
            dump_scene(sc, gen_dir / f.name)
        secs = time.perf_counter() - t0
        report = evaluate(
            str(full_dir), str(gen_dir), options, partial_path=str(partial_dir),
            truth_path=str(full_dir),
        )  # fmt: skip
        results[name] = report
        print(json.dumps({"level": name, "seconds": round(secs, 1), **_headline(report)}))
    (args.out / "reports.json").write_text(json.dumps(results, indent=1, default=str) + "\n")


def _headline(report: dict) -> dict:
    keep = ("fid", "kid", "degree_mmd", "clustering_mmd", "iou", "dist_connected", "label_kl",
            "edge_l1", "edge_l2", "room_count_kl")  # fmt: skip
    values = table_values(report)
    out = {k: values.get(k) for k in keep}
    acc = report.get("accuracy") or {}
    out["accuracy"] = {
        k: (None if v["mean"] is None else round(v["mean"], 3))
        for k, v in (acc.get("figures") or {}).items()
    }
    return out


if __name__ == "__main__":
    main()
