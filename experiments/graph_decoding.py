"""How the sampled traversability edges are decoded into a room graph, on several seeds.

The room graph of a generated scene is the network's sampled edges with a belief of at least
``min_edge_belief`` (:class:`sgpredict.rooms.cleanup.BeliefFilter`), plus the edges
:func:`sgpredict.rooms.connectivity.connect_components` adds so every room is reachable
(``--rules``: which pair joins two pieces first). This script decodes cached raw samples
(``samples.pt`` files of ``cleanup_ablation.py``, one per seed) once with the predictor's
generation defaults, keeps for every scene the slot of each decoded room and which rooms share
a wall, and then rebuilds the room graph under every (threshold, rule) pair without decoding
again. ``--trees`` also tries dropping the sampled edges that close a cycle unless the
network believes in them at least that much (the kept edges are a maximum-belief spanning
forest, plus those confident cycle edges, before joining; 2 keeps none).

Degree MMD^2 against ``--ref`` is noisy at 1,024 scenes (the same generator gives 0.011-0.038
on random 1,024-scene subsets of 4,096), so every variant is reported per samples file, as
the mean and spread over files, and pooled. Also printed: clustering MMD^2 and the share of
graphs with a cycle. Geometry is the same in every variant (only connections change).

``--selection SEL --candidate-files F1 .. FK`` also scores a best-of-K selection: ``Fi`` are
the scene files decoded (with the same geometry) from the ``i``-th ``--samples`` file and
``SEL`` the scenes ``best_of_k.py`` kept from them; the kept candidate of every scene is found
by its rooms and its graph rebuilt under each variant (``selected`` in the output).

Usage:
    .venv/bin/python -m experiments.graph_decoding checkpoints/rooms.pt --ref $R \\
        --samples runs/cleanup/samples.pt runs/seed1/samples.pt --out runs/graphs
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from scipy.sparse.csgraph import connected_components

from sgpredict.geometry.compact import DOOR_WIDTH
from sgpredict.geometry.polygons import to_shapely
from sgpredict.metrics import graph
from sgpredict.metrics.report import load_scene_set
from sgpredict.rooms.cleanup import JoinGraph, Layout
from sgpredict.rooms.connectivity import (
    JOIN_RULES,
    connect_components,
    spanning_forest,
    touching_pairs,
)
from sgpredict.rooms.model import SampleOutput
from sgpredict.rooms.predictor import RoomPredictor


@dataclass
class Record:
    """A clean-up step that changes nothing: it records the slots of the rooms and which rooms
    share a wall (the inputs of the graph joining that follows it)."""

    records: list[dict] = field(default_factory=list)
    name: ClassVar[str] = "record"

    def __call__(self, layout: Layout) -> None:
        geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in layout.polygons]
        many = len(geoms) > 1
        self.records.append(
            {
                "slots": list(layout.slots),
                "touching": touching_pairs(geoms, DOOR_WIDTH) if many else np.zeros((1, 1)),
            }
        )


def capture(pred: RoomPredictor, samples: SampleOutput, n: int) -> list[dict]:
    """Decode ``n`` samples with ``pred``'s generation clean-up; per scene the slots of its
    rooms and the touching matrix of the final rooms (the inputs of the graph joining)."""
    record = Record()
    steps = pred.generation_steps
    last = max(i for i, s in enumerate(steps) if isinstance(s, JoinGraph))
    cleanup = (*steps[:last], record, *steps[last:])
    for k in range(n):
        scene = pred.decode_generated(samples, k, 0, 0, k, cleanup=cleanup)
        assert len(record.records[k]["slots"]) == len(scene.rooms)
    return record.records


def room_graph(rec: dict, edges: np.ndarray, scores: np.ndarray, threshold: float, rule: str,
               tree: float | None) -> np.ndarray:  # fmt: skip
    """Adjacency (n, n) of one scene under a decoding variant; ``tree``: None keeps every
    kept sampled edge, a number keeps the maximum-belief spanning forest plus the edges
    closing a cycle whose belief is at least that number."""
    slots = rec["slots"]
    n = len(slots)
    adj = np.zeros((n, n), dtype=np.int64)
    if n < 2:
        return adj
    s = np.asarray(slots)
    e = edges[np.ix_(s, s)].astype(bool) & (scores[np.ix_(s, s)] >= threshold)
    e = np.triu(e, 1)
    b = scores[np.ix_(s, s)]
    if tree is not None:
        # the predictor's forest (JoinGraph.break_cycles), plus the confident cycle edges
        e = np.triu(spanning_forest(e, b), 1) | (e & (b >= tree))
    adj[e] = 1
    adj = np.maximum(adj, adj.T)
    pairs = list(zip(*np.nonzero(np.triu(adj, 1)), strict=True))
    for i, j in connect_components(n, pairs, b, rec["touching"], rule=rule):
        adj[i, j] = adj[j, i] = 1
    return adj


def has_cycle(adj: np.ndarray) -> bool:
    n = len(adj)
    return n > 0 and adj.sum() // 2 - n + connected_components(adj)[0] > 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--ref", required=True)
    ap.add_argument("--samples", nargs="+", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--thresholds", default="0.5", help="comma-separated min_edge_belief values")
    ap.add_argument("--rules", default=",".join(JOIN_RULES))
    ap.add_argument("--trees", default="",
                    help="comma-separated cycle beliefs: also try spanning forests keeping the "
                         "cycle edges at least this likely (2: pure trees)")  # fmt: skip
    ap.add_argument("--selection", default=None, help="best_of_k.py output over --candidate-files")
    ap.add_argument("--candidate-files", nargs="*", default=[])
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ref = [graph.adjacency(s) for _, s in load_scene_set(args.ref, "reference")]
    pred = RoomPredictor.from_checkpoint(args.checkpoint)
    data = []
    for i, path in enumerate(args.samples):
        saved = torch.load(path, weights_only=True)["out"]
        samples = SampleOutput(**{k: v[: args.n] for k, v in saved.items()})
        cache = out / f"capture_{i}.pt"
        key = {"samples": str(path), "n": args.n, "checkpoint": pred.info.get("sha256")}
        recs = None
        if cache.exists():
            saved_c = torch.load(cache, weights_only=False)
            if saved_c["key"] == key:
                recs = saved_c["records"]
        if recs is None:
            recs = capture(pred, samples, args.n)
            torch.save({"key": key, "records": recs}, cache)
        data.append((recs, samples.edges.numpy(), samples.edge_scores.numpy()))
        print(f"captured {path}: {len(recs)} scenes", flush=True)
    pick = None
    if args.selection:
        if len(args.candidate_files) > len(args.samples):
            raise SystemExit("--candidate-files: at most one per --samples file")
        files = args.candidate_files
        rooms_of = [[s.rooms for _, s in load_scene_set(f, "candidates")] for f in files]
        pick = []
        for i, (_, scene) in enumerate(load_scene_set(args.selection, "selection")):
            match = [j for j, rooms in enumerate(rooms_of) if rooms[i] == scene.rooms]
            if not match:
                raise SystemExit(f"selection scene {i} is none of the candidates")
            pick.append(match[0])
        print(f"selection: candidates kept {np.bincount(pick, minlength=len(rooms_of))}")
    results = []
    thresholds = [float(t) for t in args.thresholds.split(",")]
    for threshold in thresholds:
        for rule in args.rules.split(","):
            trees = [None] + [float(t) for t in args.trees.split(",") if t]
            for tree in trees:
                per_file, clus, cyc, pooled, graphs = [], [], [], [], []
                for recs, edges, scores in data:
                    adjs = [room_graph(r, edges[k], scores[k], threshold, rule, tree)
                            for k, r in enumerate(recs)]  # fmt: skip
                    graphs.append(adjs)
                    per_file.append(100 * graph.degree_mmd(ref, adjs))
                    clus.append(100 * graph.clustering_mmd(ref, adjs))
                    cyc.append(float(np.mean([has_cycle(a) for a in adjs if len(a)])))
                    pooled += adjs
                row = {
                    "threshold": threshold,
                    "rule": rule,
                    "tree": tree,
                    "degree_mmd_x0.01": [round(v, 4) for v in per_file],
                    "degree_mean": round(float(np.mean(per_file)), 4),
                    "degree_std": round(float(np.std(per_file)), 4),
                    "degree_pooled": round(100 * graph.degree_mmd(ref, pooled), 4),
                    "clustering_mean": round(float(np.mean(clus)), 4),
                    "cycle_share": round(float(np.mean(cyc)), 4),
                }
                if pick is not None:
                    kept = [graphs[j][i] for i, j in enumerate(pick)]
                    row["selected_degree_mmd_x0.01"] = round(100 * graph.degree_mmd(ref, kept), 4)
                results.append(row)
                print(json.dumps(row), flush=True)
    ref_cyc = float(np.mean([has_cycle(a) for a in ref if len(a)]))
    (out / "graph_decoding.json").write_text(
        json.dumps({"reference_cycle_share": ref_cyc, "rows": results}, indent=1)
    )


if __name__ == "__main__":
    main()
