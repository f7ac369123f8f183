"""Per-scene structure of room graphs: where generated graphs differ from the reference.

Degree MMD compares per-scene degree histograms, so two sets whose pooled histograms agree can
still be far apart when their per-scene histograms spread differently. For the reference and
every scene file this prints the mean and standard deviation over scenes of the room count, the
shares of rooms with 1 / 2 / >= 3 connections and the largest degree, the share of graphs with
a cycle, the shares of scenes with <= 3, 4 and >= 12 rooms, the degree MMD^2 against the
reference (x 0.01), and the degree-count types (rooms, then how many rooms have degree 1, 2, 3,
4, 5) most over- and under-represented against the reference. With ``--subsets N``, also the spread
of the degree MMD^2 over N random subsets of ``--subset-size`` scenes of each larger file (how
much one figure of that size moves by chance).

Usage:
    .venv/bin/python benchmarks/graph_structure.py runs/train_ref1024.jsonl GEN.jsonl ...
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
from scipy.sparse.csgraph import connected_components

from sgpredict.metrics import graph
from sgpredict.metrics.report import load_scene_set


def adjacencies(path: str) -> list[np.ndarray]:
    return [graph.adjacency(s) for _, s in load_scene_set(path, "scenes") if s.rooms]


def features(adj: np.ndarray) -> list[float]:
    """rooms, share with degree 1, 2, >= 3, largest degree, has a cycle."""
    d = adj.sum(axis=1)
    n = len(adj)
    cycle = adj.sum() // 2 - n + connected_components(adj)[0] > 0
    return [n, (d == 1).mean(), (d == 2).mean(), (d >= 3).mean(), d.max(), float(cycle)]


def degree_type(adj: np.ndarray) -> tuple[int, ...]:
    d = adj.sum(axis=1)
    return (len(adj), *(int((d == k).sum()) for k in range(1, 6)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference")
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--types", type=int, default=6, help="types listed each way")
    ap.add_argument(
        "--subsets",
        type=int,
        default=0,
        help="also the degree MMD of this many random --subset-size subsets",
    )
    ap.add_argument("--subset-size", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    names = ["rooms", "deg1", "deg2", "deg3+", "max_deg", "cycle"]
    ref = adjacencies(args.reference)
    ref_types = collections.Counter(degree_type(a) for a in ref)
    for path in [args.reference, *args.scenes]:
        adjs = ref if path == args.reference else adjacencies(path)
        f = np.asarray([features(a) for a in adjs])  # (G, 6)
        print(f"{path}: {len(adjs)} graphs")
        print("  mean " + "  ".join(f"{k} {v:.3f}" for k, v in zip(names, f.mean(0), strict=True)))
        print("  std  " + "  ".join(f"{k} {v:.3f}" for k, v in zip(names, f.std(0), strict=True)))
        rooms = f[:, 0]
        print(f"  scenes with <= 3 / 4 / >= 12 rooms: {100 * (rooms <= 3).mean():.1f} / "
              f"{100 * (rooms == 4).mean():.1f} / {100 * (rooms >= 12).mean():.1f} %")  # fmt: skip
        if path == args.reference:
            continue
        print(f"  degree MMD^2 x0.01 {100 * graph.degree_mmd(ref, adjs):.4f}")
        if args.subsets and len(adjs) > args.subset_size:
            draws = sorted(
                100 * graph.degree_mmd(ref, [adjs[i] for i in idx])
                for idx in (
                    rng.choice(len(adjs), args.subset_size, replace=False)
                    for _ in range(args.subsets)
                )
            )
            print(f"  degree MMD^2 x0.01 of {args.subsets} random {args.subset_size}-scene "
                  f"subsets: min {draws[0]:.4f}, median {draws[len(draws) // 2]:.4f}, "
                  f"max {draws[-1]:.4f}")  # fmt: skip
        types = collections.Counter(degree_type(a) for a in adjs)
        share = {t: (types[t] / len(adjs), ref_types[t] / len(ref)) for t in types | ref_types}
        order = sorted(share, key=lambda t: share[t][1] - share[t][0])
        for label, chosen in (("over", order[: args.types]), ("under", order[-args.types :])):
            text = ", ".join(
                f"{t}: {100 * share[t][0]:.1f} % vs {100 * share[t][1]:.1f} %" for t in chosen
            )
            print(f"  {label}-represented (rooms, #deg1..#deg5): {text}")


if __name__ == "__main__":
    main()
