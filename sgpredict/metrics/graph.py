"""Graph-structure metrics of the room layer: MMD^2 of degree and clustering histograms.

Each scene's room graph (rooms = nodes, traversability connections = undirected edges,
duplicates and self-loops ignored) is summarised by two per-graph histograms, normalised to
probability vectors:

* degree: ``h[d]`` = share of rooms with ``d`` connections, ``d = 0 .. D`` (padded with zeros
  to the largest degree over both sets);
* clustering: 100 equal bins on [0, 1] of the local clustering coefficient
  ``c_i = 2 T_i / (k_i (k_i - 1))`` (``T_i`` triangles through room ``i``, ``k_i`` its degree;
  ``c_i = 0`` when ``k_i < 2``), the last bin closed on the right.

The two sets are compared by the biased (V-statistic) squared maximum mean discrepancy with a
Gaussian total-variation kernel (REFERENCE.md section 4; GDSS/DiGress's ``gaussian_tv``):

    k(p, q) = exp(-TV(p, q)^2 / (2 sigma^2)),   TV(p, q) = 0.5 * sum_i |p_i - q_i|
    MMD^2 = mean_{i,j} k(x_i, x_j) + mean_{i,j} k(y_i, y_j) - 2 mean_{i,j} k(x_i, y_j)

with every diagonal term included; sigma = 1 for degrees and 0.1 for clustering. Graphs
without rooms have no histogram and are left out (their number is reported).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import cdist

from ..schema import SceneGraph

DEGREE_SIGMA = 1.0
CLUSTERING_SIGMA = 0.1
CLUSTERING_BINS = 100
KERNEL_NAME = "gaussian_tv"
KERNEL_TEXT = "Gaussian total-variation kernel exp(-TV^2 / (2 sigma^2)), TV = 0.5 * L1"


def adjacency(scene: SceneGraph) -> np.ndarray:
    """Symmetric 0/1 adjacency matrix (N, N) of the room graph, rooms in file order.

    Connections naming unknown rooms, self-loops and duplicates are ignored.
    """
    index = {room.id: i for i, room in enumerate(scene.rooms)}
    n = len(scene.rooms)
    adj = np.zeros((n, n), dtype=np.int64)  # (N, N)
    for edge in scene.connections:
        i, j = index.get(edge.source), index.get(edge.target)
        if i is None or j is None or i == j:
            continue
        adj[i, j] = adj[j, i] = 1
    return adj


def degrees(adj: np.ndarray) -> np.ndarray:
    """Node degrees (N,) of a 0/1 adjacency matrix (N, N)."""
    return adj.sum(axis=1)


def clustering_coefficients(adj: np.ndarray) -> np.ndarray:
    """Local clustering coefficient (N,) of every node; 0 for nodes of degree < 2."""
    k = adj.sum(axis=1).astype(np.float64)  # (N,)
    a = adj.astype(np.float64)
    triangles = np.einsum("ij,jk,ki->i", a, a, a) / 2.0  # (N,) closed triangles through i
    denom = k * (k - 1.0) / 2.0
    return np.divide(triangles, denom, out=np.zeros_like(k), where=denom > 0)


def degree_histograms(adjs: Sequence[np.ndarray], length: int | None = None) -> np.ndarray:
    """Row-normalised degree histograms (G, length) of non-empty graphs.

    ``length`` defaults to the largest degree + 1; pass the common length of both sets.
    """
    degs = [degrees(a) for a in adjs if len(a)]
    if length is None:
        length = max((int(d.max()) + 1 for d in degs), default=1)
    out = np.zeros((len(degs), length), dtype=np.float64)  # (G, D+1)
    for g, d in enumerate(degs):
        counts = np.bincount(d, minlength=length)[:length]
        out[g] = counts / counts.sum()
    return out


def clustering_histograms(adjs: Sequence[np.ndarray], bins: int = CLUSTERING_BINS) -> np.ndarray:
    """Row-normalised histograms (G, bins) of local clustering coefficients, bins on [0, 1]."""
    rows = []
    for a in adjs:
        if not len(a):
            continue
        counts, _ = np.histogram(clustering_coefficients(a), bins=bins, range=(0.0, 1.0))
        rows.append(counts / counts.sum())
    return np.asarray(rows, dtype=np.float64).reshape(len(rows), bins)  # (G, bins)


def gaussian_tv_kernel(x: np.ndarray, y: np.ndarray, sigma: float) -> np.ndarray:
    """Kernel matrix (Gx, Gy) of exp(-TV^2 / (2 sigma^2)) between rows of x and y."""
    tv = 0.5 * cdist(x, y, metric="cityblock")  # (Gx, Gy)
    return np.exp(-(tv**2) / (2.0 * sigma**2))


def mmd2(x: np.ndarray, y: np.ndarray, sigma: float) -> float:
    """Biased (V-statistic) MMD^2 between histogram sets x (Gx, B) and y (Gy, B).

    Returns NaN when either set is empty. Exactly 0 when the two sets hold the same histograms
    with the same multiplicities. Not clamped: the Gaussian-TV kernel is not guaranteed positive
    definite, so a tiny negative value can occur and is reported as computed.
    """
    if len(x) == 0 or len(y) == 0:
        return float("nan")
    kxx = gaussian_tv_kernel(x, x, sigma).mean()
    kyy = gaussian_tv_kernel(y, y, sigma).mean()
    kxy = gaussian_tv_kernel(x, y, sigma).mean()
    return float(kxx + kyy - 2.0 * kxy)


def degree_mmd(ref: Sequence[np.ndarray], gen: Sequence[np.ndarray], sigma=DEGREE_SIGMA) -> float:
    """Degree MMD^2 between two sets of adjacency matrices (histograms padded to one length)."""
    length = max((int(degrees(a).max()) + 1 for a in [*ref, *gen] if len(a)), default=1)
    return mmd2(degree_histograms(ref, length), degree_histograms(gen, length), sigma)


def clustering_mmd(
    ref: Sequence[np.ndarray], gen: Sequence[np.ndarray], sigma=CLUSTERING_SIGMA
) -> float:
    """Clustering-coefficient MMD^2 between two sets of adjacency matrices (100 bins)."""
    return mmd2(clustering_histograms(ref), clustering_histograms(gen), sigma)
