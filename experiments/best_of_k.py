"""Best-of-K selection of decoded layouts by footprint compactness (a measurement).

Reads K JSONL files of decoded scenes (the same ``--n`` first scenes each, e.g. the
``connect.jsonl`` of ``cleanup_ablation.py`` runs with different ``--seed``), scores every scene
by the compactness of its footprint (area of the union of its rooms over the area of the
union's bounding box; the synthetic apartments are about 0.97) and keeps, for every index i,
the best of the K candidates i. ``--same-count`` chooses only among candidates with as many
rooms as the first file's scene i (so the room-count distribution is the first file's). The
selection is written to ``OUT/selected.jsonl`` and evaluated against ``--ref`` with the
metrics of ``sgpredict evaluate`` (``--fid`` adds FID/KID); ``--k`` takes the first k files
only (several values: one row each).

Usage:
    .venv/bin/python -m experiments.best_of_k runs/a/connect.jsonl runs/b/connect.jsonl \\
        --out runs/bok --ref runs/train_ref1024.jsonl --n 1024 --k 1,2 --fid
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

from sgpredict.geometry.footprint import footprint_compactness
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.metrics.report import EvaluateOptions, evaluate, table_values
from sgpredict.schema import SceneGraph


def compactness(scene: SceneGraph) -> float:
    """Union of the rooms over the area of its bounding box (1: a rectangular footprint)."""
    return footprint_compactness([np.asarray(r.polygon, dtype=np.float64) for r in scene.rooms])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--k", default=None, help="comma-separated numbers of candidates (default all)")
    ap.add_argument("--same-count", action="store_true")
    ap.add_argument("--count-rank", action="store_true",
                    help="score = rank of the compactness among all candidates (K x n) with as "
                         "many rooms (count-neutral: every count keeps its share)")  # fmt: skip
    ap.add_argument("--fid", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sets = [[s for _, s in itertools.islice(load_scenes(f), args.n)] for f in args.files]
    n = min(len(s) for s in sets)
    scores = np.array([[compactness(s) for s in cands[:n]] for cands in sets])  # (K, n)
    counts = np.array([[len(s.rooms) for s in cands[:n]] for cands in sets])  # (K, n)
    if args.count_rank:  # percentile of each score among the pool's scores of its room count
        ranked = np.zeros_like(scores)
        for c in np.unique(counts):
            sel = counts == c
            v = scores[sel]
            ranked[sel] = (np.argsort(np.argsort(v, kind="stable"), kind="stable") + 0.5) / len(v)
        scores_for_pick = ranked
    else:
        scores_for_pick = scores
    ks = [int(k) for k in args.k.split(",")] if args.k else [len(sets)]
    results = []
    for k in ks:
        sc = scores_for_pick[:k].copy()
        if args.same_count:
            sc[counts[:k] != counts[0]] = -np.inf
        pick = sc.argmax(axis=0)  # (n,)
        chosen = [sets[pick[i]][i] for i in range(n)]
        tag = ("_same" if args.same_count else "") + ("_rank" if args.count_rank else "")
        path = out / f"selected_k{k}{tag}.jsonl"
        path.write_text("".join(dumps_scene(s, indent=None) for s in chosen))
        report = evaluate(args.ref, path, EvaluateOptions(fid=args.fid, threads=args.threads))
        row = {
            "k": k,
            "same_count": args.same_count,
            "count_rank": args.count_rank,
            "compactness": round(float(scores[pick, np.arange(n)].mean()), 3),
            "rooms_per_scene": round(float(counts[pick, np.arange(n)].mean()), 2),
            "metrics": table_values(report),
        }
        results.append(row)
        print(json.dumps(row), flush=True)
    (out / "best_of_k.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
