"""Decoding the sampled traversability edges into a building every room of which is reachable.

The reverse diffusion samples each pair's edge on its own, so a sampled room graph may fall
apart into components (17 % of the bundled model's unconditioned samples, docs/results.md),
while in every training plan (and every real building) each room can be reached from every
other. :func:`connect_components` adds the missing edges one at a time until the graph is
connected, each time the pair across two components whose rooms already have the most
connections (rooms are reached through circulation spaces, the hubs of the graph: a hallway,
a living room), then rooms that share a wall (a door needs one), then by the network's belief
in the edge (:attr:`sgpredict.rooms.model.SampleOutput.edge_scores`) (the ``hubs`` rule of
:data:`JOIN_RULES`; completion's). Sampled edges are never removed by it. Ours, not the
paper's; the rule was chosen on the degree statistics (docs/results.md, "Unconditioned
generation").

With ``complete --through-walls`` the final joining of a completion (after
:class:`sgpredict.rooms.cleanup.Reroute` dropped the connections of new rooms to rooms
metres away) joins through rooms that share a wall first (``wall-hubs``), so that such a
connection runs through the room between.

Generation (the ``generation`` clean-up preset, :class:`sgpredict.rooms.cleanup.JoinGraph`
with ``break_cycles``) first reduces the sampled edges to their maximum-belief spanning
forest (:func:`spanning_forest`: the training plans are trees 96 % of the time, the sampled
graphs close cycles 3x as often) and joins the pieces through rooms that share a wall first
(``wall-hubs``), which brings the degree statistics closest to the data's (docs/results.md,
"Unconditioned generation").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

#: A joining rule: the sort key of a candidate pair from (degree sum, shares a wall, belief);
#: the pair with the largest key is added first.
JoinKey = Callable[[int, bool, float], tuple]

#: The rules :func:`connect_components` knows, by name. ``hubs`` is the default.
JOIN_RULES: dict[str, JoinKey] = {
    "hubs": lambda degree, wall, belief: (degree, wall, belief),
    "wall-hubs": lambda degree, wall, belief: (wall, degree, belief),
    "wall-belief": lambda degree, wall, belief: (wall, belief),
    "belief": lambda degree, wall, belief: (belief,),
    "leaves": lambda degree, wall, belief: (-degree, wall, belief),
}
DEFAULT_JOIN_RULE = "hubs"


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
    allowed: np.ndarray | None = None,
    rule: str = DEFAULT_JOIN_RULE,
) -> list[tuple[int, int]]:
    """Edges (i < j) to add to the graph on ``n`` nodes with ``edges`` so it is connected.

    Each added edge joins two components and is, among such pairs, the one with the largest
    sum of the two nodes' current degrees, then sharing a wall (``touching`` (n, n) bool), then
    with the highest ``scores`` (n, n) (``rule="hubs"``; the other :data:`JOIN_RULES` order
    the same three facts differently). Only pairs with ``allowed`` (n, n) bool (default: all)
    are candidates, e.g. not two observed rooms known to be unconnected; when no candidate is
    left the graph stays in pieces. Returns the added edges, at most (number of components - 1)
    of them, in the order chosen.
    """
    if rule not in JOIN_RULES:
        raise ValueError(f"unknown join rule {rule!r}; known: {', '.join(JOIN_RULES)}")
    join_key = JOIN_RULES[rule]
    uf = _UnionFind(n)
    degree = np.zeros(n, dtype=np.int64)
    for a, b in edges:
        a, b = int(a), int(b)
        if a != b:
            uf.union(a, b)
            degree[a] += 1
            degree[b] += 1
    wall = np.zeros((n, n), dtype=bool) if touching is None else np.asarray(touching, bool)
    ok = np.ones((n, n), dtype=bool) if allowed is None else np.asarray(allowed, bool)
    added: list[tuple[int, int]] = []
    while len({uf.find(i) for i in range(n)}) > 1:
        best, best_key = None, None
        for i in range(n):
            for j in range(i + 1, n):
                if not ok[i, j] or uf.find(i) == uf.find(j):
                    continue
                key = join_key(int(degree[i] + degree[j]), bool(wall[i, j]), float(scores[i, j]))
                if best_key is None or key > best_key:
                    best, best_key = (i, j), key
        if best is None:
            break  # only forbidden pairs join what is left
        i, j = best
        uf.union(i, j)
        degree[i] += 1
        degree[j] += 1
        added.append(best)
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


def minimum_spanning_forest(weight: np.ndarray) -> np.ndarray:
    """The entries (n, n) bool of ``weight`` (n, n) that form its minimum spanning forest.

    The same forest as ``scipy.sparse.csgraph.minimum_spanning_tree(weight)``, ties included:
    an entry that is zero, infinite or NaN is no edge; every other entry ``(i, j)`` is an edge
    between rooms ``i`` and ``j`` (both triangles are read); Kruskal takes the edges by
    weight, equal weights in row-major order (a stable sort), and keeps each that joins two
    pieces. The kept entries keep their position (an edge given as ``(j, i)`` is marked there).
    """
    w = np.asarray(weight, dtype=np.float64)  # (n, n)
    if w.ndim != 2 or w.shape[0] != w.shape[1]:
        raise ValueError(f"weight must be a square matrix, not {w.shape}")
    rows, cols = np.nonzero(np.isfinite(w) & (w != 0))  # (E,), (E,) row-major
    order = np.argsort(w[rows, cols], kind="stable")  # (E,)
    uf = _UnionFind(len(w))
    kept = np.zeros(w.shape, dtype=bool)
    for e in order:
        i, j = int(rows[e]), int(cols[e])
        if uf.union(i, j):
            kept[i, j] = True
    return kept


def spanning_forest(edges: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The maximum-belief spanning forest (n, n) bool, symmetric, of the graph ``edges``.

    ``edges`` (n, n) is a 0/1 (or bool) adjacency, ``scores`` (n, n) the network's belief in
    each pair, in [0, 1]. Of every cycle the least believed edge is dropped (Kruskal on
    ``2 - belief``, equal beliefs in row-major order: :func:`minimum_spanning_forest`), so each
    piece of the graph keeps the same rooms and becomes a tree. Used by generation, where each
    pair's edge is sampled on its own and the sampled graphs close a cycle 3x as often as the
    training plans (docs/results.md, "Unconditioned generation").
    """
    e = np.triu(np.asarray(edges).astype(bool), 1)  # (n, n) upper triangle
    if not e.any():
        return np.zeros(e.shape, dtype=bool)
    weight = np.where(e, 2.0 - np.clip(np.asarray(scores, dtype=np.float64), 0.0, 1.0), 0.0)
    forest = minimum_spanning_forest(weight)  # (n, n), one direction per edge
    return forest | forest.T
