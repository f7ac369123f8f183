"""Label and edge metrics of the room layer: room-label KL, room-count KL, edge-matrix L1/L2.

Definitions (docs/evaluation.md repeats them):

* KL divergences are ``KL(P_ref || P_gen) = sum_i p_i log(p_i / q_i)`` (natural log, nats) of
  two frequency vectors made strictly positive by additive smoothing with ``eps = 1e-6``:
  ``p = (f + eps) / sum(f + eps)`` where ``f`` is the vector of relative frequencies. A set
  against itself gives exactly 0.
* Room-label KL: ``f[c]`` = share of labelled rooms of the set (all scenes pooled) that have
  category ``c`` (17 categories). Rooms with unknown label are not counted.
* Room-count KL: ``f[n]`` = share of scenes with ``n`` rooms, ``n = 0 .. max`` over both sets.
* Edge matrix ``E[a, b]`` (the paper's "pairwise connectivity probabilities over room pairs"),
  headline normalisation ``joint``: the probability that a connection of the set joins a room of
  category ``a`` and a room of category ``b``: (connections between categories {a, b}) /
  (all connections between labelled rooms), all scenes pooled, so the 153 unordered entries
  sum to 1. Alternative normalisation ``conditional`` (reported alongside): the probability that
  two distinct rooms of one scene with categories {a, b} are connected, (connected pairs) /
  (room pairs), 0 where no such pair exists; it weighs rare category pairs as much as common
  ones, so it is dominated by sampling noise at 1,024 scenes.
  ``E`` is symmetric; the differences are taken over the unordered category pairs (upper
  triangle with diagonal, 17 * 18 / 2 = 153 entries): ``L1 = sum |E_ref - E_gen|``,
  ``L2 = sqrt(sum (E_ref - E_gen)^2)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..schema import SceneGraph
from ..vocab import NUM_ROOM_LABELS, ROOM_INDEX

KL_EPS = 1e-6


def smoothed(freq: np.ndarray, eps: float = KL_EPS) -> np.ndarray:
    """A frequency (or count) vector turned into a strictly positive probability vector."""
    f = np.asarray(freq, dtype=np.float64)
    total = f.sum()
    f = f / total if total > 0 else np.full_like(f, 1.0 / max(len(f), 1))
    p = f + eps
    return p / p.sum()


def kl_divergence(ref: np.ndarray, gen: np.ndarray, eps: float = KL_EPS) -> float:
    """KL(P_ref || P_gen) in nats of two count or frequency vectors of equal length."""
    if len(ref) != len(gen):
        raise ValueError(f"KL of vectors of different lengths {len(ref)} and {len(gen)}")
    p, q = smoothed(ref, eps), smoothed(gen, eps)
    return float(np.sum(p * np.log(p / q)))


def label_counts(scenes: Sequence[SceneGraph]) -> np.ndarray:
    """Counts (C,) of labelled rooms per room category over all scenes."""
    counts = np.zeros(NUM_ROOM_LABELS, dtype=np.int64)
    for scene in scenes:
        for room in scene.rooms:
            if room.label is not None:
                counts[ROOM_INDEX[room.label]] += 1
    return counts


def room_count_histograms(
    ref: Sequence[SceneGraph], gen: Sequence[SceneGraph]
) -> tuple[np.ndarray, np.ndarray]:
    """Counts of scenes per number of rooms, (Nmax+1,) each, on a common support."""
    nr = np.array([len(s.rooms) for s in ref], dtype=np.int64)
    ng = np.array([len(s.rooms) for s in gen], dtype=np.int64)
    length = int(max(nr.max(initial=0), ng.max(initial=0))) + 1
    return np.bincount(nr, minlength=length), np.bincount(ng, minlength=length)


def edge_pair_counts(scenes: Sequence[SceneGraph]) -> tuple[np.ndarray, np.ndarray]:
    """(connected, pairs): symmetric (C, C) counts of connected room pairs and of all room pairs
    of distinct rooms in the same scene, by category pair. Unlabelled rooms are skipped."""
    connected = np.zeros((NUM_ROOM_LABELS, NUM_ROOM_LABELS), dtype=np.int64)  # (C, C)
    pairs = np.zeros((NUM_ROOM_LABELS, NUM_ROOM_LABELS), dtype=np.int64)  # (C, C)
    for scene in scenes:
        labels = {r.id: ROOM_INDEX[r.label] for r in scene.rooms if r.label is not None}
        per_label = np.bincount(list(labels.values()), minlength=NUM_ROOM_LABELS)  # (C,)
        # pairs of distinct rooms: n_a * n_b off the diagonal, n_a (n_a - 1) / 2 on it
        p = np.outer(per_label, per_label)
        p[np.diag_indices(NUM_ROOM_LABELS)] = per_label * (per_label - 1) // 2
        pairs += p
        seen: set[frozenset[str]] = set()
        for edge in scene.connections:
            key = frozenset((edge.source, edge.target))
            if len(key) != 2 or key in seen:
                continue
            seen.add(key)
            a, b = labels.get(edge.source), labels.get(edge.target)
            if a is None or b is None:
                continue
            connected[a, b] += 1
            if a != b:
                connected[b, a] += 1
    return connected, pairs


EDGE_NORMALISATIONS = ("joint", "conditional")


def edge_matrix(scenes: Sequence[SceneGraph], normalisation: str = "joint") -> np.ndarray:
    """E (C, C), symmetric: ``joint`` = share of connections joining categories {a, b};
    ``conditional`` = probability that two rooms of categories {a, b} in one scene connect."""
    connected, pairs = edge_pair_counts(scenes)
    c = connected.astype(np.float64)  # (C, C)
    if normalisation == "joint":
        total = np.triu(c).sum()  # every connection once
        return c / total if total > 0 else np.zeros_like(c)
    if normalisation == "conditional":
        return np.divide(c, pairs.astype(np.float64), out=np.zeros_like(c), where=pairs > 0)
    raise ValueError(f"unknown edge-matrix normalisation {normalisation!r}")


def edge_differences(e_ref: np.ndarray, e_gen: np.ndarray) -> tuple[float, float]:
    """(L1, L2) of E_ref - E_gen over the unordered category pairs (upper triangle + diagonal)."""
    iu = np.triu_indices(e_ref.shape[0])
    d = (e_ref - e_gen)[iu]  # (C (C + 1) / 2,)
    return float(np.abs(d).sum()), float(np.sqrt((d**2).sum()))
