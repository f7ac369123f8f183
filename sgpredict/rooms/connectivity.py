"""Decoding the sampled traversability edges into a building every room of which is reachable.

The reverse diffusion samples each pair's edge on its own, so a sampled room graph may fall
apart into components (17 % of the bundled model's unconditioned samples, docs/results.md),
while in every training plan (and every real building) each room can be reached from every
other. :func:`connect_components` adds, Kruskal-style, the most plausible missing edges until
the graph is connected: candidates are ranked first by whether the two rooms share a wall
(a door needs one), then by the network's belief in the edge
(:attr:`sgpredict.rooms.model.SampleOutput.edge_scores`). Sampled edges are never removed.
Ours, not the paper's.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


class _UnionFind:
    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, a: int) -> int:
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def union(self, a: int, b: int) -> bool:
        ra, rb = self.find(a), self.find(b)
        if ra == rb:
            return False
        self.parent[ra] = rb
        return True


def connect_components(
    n: int,
    edges: Iterable[tuple[int, int]],
    scores: np.ndarray,
    touching: np.ndarray | None = None,
) -> list[tuple[int, int]]:
    """Edges (i < j) to add to the graph on ``n`` nodes with ``edges`` so it is connected.

    ``scores`` (n, n): the belief in each edge (higher first); ``touching`` (n, n) bool: pairs
    whose rooms share a wall, preferred over every other pair. Returns the added edges, at most
    (number of components - 1), in the order chosen.
    """
    uf = _UnionFind(n)
    for a, b in edges:
        uf.union(int(a), int(b))
    roots = {uf.find(i) for i in range(n)}
    if len(roots) <= 1:
        return []
    wall = np.zeros((n, n), dtype=bool) if touching is None else np.asarray(touching, bool)
    candidates = sorted(
        ((i, j) for i in range(n) for j in range(i + 1, n) if uf.find(i) != uf.find(j)),
        key=lambda p: (not wall[p], -float(scores[p])),
    )
    added = []
    for i, j in candidates:
        if uf.union(i, j):
            added.append((i, j))
            if len(added) == len(roots) - 1:
                break
    return added


def touching_pairs(geoms: list, door_width: float, tolerance: float = 0.05) -> np.ndarray:
    """(n, n) bool: pairs of shapely rooms at most ``tolerance`` m apart that share at least
    ``door_width`` m of wall (measured on the other room grown by ``tolerance``)."""
    n = len(geoms)
    out = np.zeros((n, n), dtype=bool)
    for i in range(n):
        grown = geoms[i].buffer(tolerance, join_style="mitre")
        for j in range(i + 1, n):
            if geoms[i].distance(geoms[j]) > tolerance:
                continue
            shared = grown.intersection(geoms[j].boundary).length
            out[i, j] = out[j, i] = shared >= door_width
    return out
