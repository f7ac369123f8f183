"""How close the network's samples and the retrieved layouts come to the true building.

For each of the first ``--n`` inputs of ``MASKED/partial`` that has all ``--k`` candidate
completions in ``CANDIDATES`` (``experiments/completion_candidates.py`` writes them as
``NAME__cJ.json``), the footprint (union of the rooms) of

* each candidate, and
* each of the ``--top`` best-aligned training layouts of the retrieval index around the
  input's rooms (:meth:`sgpredict.baselines.retrieval.RetrievalCompleter.rank`, the
  baseline's ``--max-candidates`` best-covering training scenes; each with the input's rooms),

is compared with the true building's (IoU). Printed, as means over the inputs:

* ``candidates: best of k``: the candidate nearest the truth among the first k (an upper bound
  of any rule that keeps one of them: it looks at the truth);
* ``retrieved: top 1``: the best-aligned layout (what the retrieval baseline completes with);
* ``retrieved: best of m``: the layout nearest the truth among the m best-aligned (an upper
  bound, likewise);
* ``retrieved: agreement with the candidates, of m``: the one of the m best-aligned layouts
  whose footprint has the largest mean IoU with the k candidates' (the network's samples
  choosing among retrieved layouts; looks only at the input).

Usage:
    .venv/bin/python -m experiments.retrieval_headroom --masked runs/val_masked \\
        --candidates runs/sel200/candidates --n 200 --k 8 --top 10
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon

from sgpredict.baselines.retrieval import RetrievalCompleter, RetrievalIndex, _rotate
from sgpredict.io.json import load_scene
from sgpredict.schema import SceneGraph

ROOT = Path(__file__).resolve().parents[1]


def footprint(polygons: list[np.ndarray]):
    return shapely.make_valid(shapely.union_all([Polygon(p).buffer(0) for p in polygons]))


def scene_footprint(scene: SceneGraph):
    return footprint([np.asarray(r.polygon, dtype=np.float64) for r in scene.rooms])


def iou(a, b) -> float:
    union = a.union(b).area
    return a.intersection(b).area / union if union > 0 else 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masked", type=Path, required=True)
    parser.add_argument("--candidates", type=Path, required=True)
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--k", type=int, default=8)
    parser.add_argument("--top", type=int, default=10)
    parser.add_argument("--max-candidates", type=int, default=120)
    parser.add_argument(
        "--index", type=Path, default=ROOT / "checkpoints" / "retrieval_index.jsonl.gz"
    )
    args = parser.parse_args()
    index = RetrievalIndex.load(args.index)
    retrieval = RetrievalCompleter(index, args.max_candidates)
    cand_truth, ret_truth, agreement = [], [], []
    for path in sorted((args.masked / "partial").glob("*.json"))[: args.n]:
        files = [args.candidates / f"{path.stem}__c{j}.json" for j in range(args.k)]
        if not all(f.is_file() for f in files):
            continue
        partial = load_scene(path)
        truth = scene_footprint(load_scene(args.masked / "full" / path.name))
        cands = [scene_footprint(load_scene(f)) for f in files]
        own = [np.asarray(r.polygon, dtype=np.float64) for r in partial.rooms]
        retrieved = []
        for hyp in retrieval.rank(partial, top=args.top):
            rooms = index.entries[hyp.entry].rooms
            retrieved.append(
                footprint([_rotate(p, hyp.rotation) + hyp.offset for _, _, p in rooms] + own)
            )
        if len(retrieved) < args.top:
            continue
        cand_truth.append([iou(c, truth) for c in cands])
        ret_truth.append([iou(r, truth) for r in retrieved])
        agreement.append([[iou(c, r) for r in retrieved] for c in cands])
    ct, rt = np.array(cand_truth), np.array(ret_truth)  # (I, k), (I, m)
    ag = np.array(agreement)  # (I, k, m)
    print(f"inputs: {len(ct)}")
    for k in sorted({1, 3, 4, args.k}):
        print(f"candidates: best of {k}: {ct[:, :k].max(axis=1).mean():.3f}")
    print(f"retrieved: top 1: {rt[:, 0].mean():.3f}")
    for m in sorted({3, 5, args.top}):
        best = rt[:, :m].max(axis=1).mean()
        pick = ag[:, :, :m].mean(axis=1).argmax(axis=1)  # (I,)
        chosen = rt[np.arange(len(rt)), pick].mean()
        print(f"retrieved: best of {m}: {best:.3f}; agreement with the candidates, of {m}: "
              f"{chosen:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
