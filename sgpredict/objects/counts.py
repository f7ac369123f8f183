"""How many objects a room gets: the training set's count distribution per room category and
floor area, sampled before the reverse diffusion.

The object network decides the number of objects through the empty class of each slot, and on
its own it over-furnishes (about 1.5x the data's objects per room). :class:`CountPrior` fixes the
count instead: for a room of category c and floor area a it draws the number of objects n from
the training rooms of category c whose area falls in a's quantile bin (``bins`` bins per
category; categories with fewer than ``min_rooms`` training rooms use the pooled distribution
of all rooms in the matching pooled area bin). The predictor then marks M - n slots empty and
lets the network fill the other n (:meth:`~sgpredict.objects.model.ObjectLayoutDiffusion.sample`
with ``forbid_empty``). With k observed objects the draw is conditioned on n >= k.

The tables are stored in the object checkpoint's config (``count_prior``), so sampling needs
no data file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from ..schema import Room, SceneGraph
from .encoding import MAX_OBJECTS

POOLED = "*"  # key of the distribution over all room categories


def room_area(room: Room) -> float:
    """Floor area (m^2) of the room polygon (0 for a degenerate polygon)."""
    poly = Polygon(room.polygon)
    return float(abs(poly.area)) if poly.is_valid else float(abs(poly.buffer(0).area))


@dataclass
class CountPrior:
    """Per room category: area bin edges and the histogram of object counts in each bin."""

    #: category -> inner area edges (bins - 1,) ascending, in m^2
    edges: dict[str, list[float]] = field(default_factory=dict)
    #: category -> (bins, M + 1) counts of training rooms with n objects
    histograms: dict[str, list[list[int]]] = field(default_factory=dict)

    @classmethod
    def fit(cls, scenes: list[SceneGraph], bins: int = 4, min_rooms: int = 40) -> CountPrior:
        """Count histograms of the labelled rooms of ``scenes`` (the training split)."""
        samples: dict[str, list[tuple[float, int]]] = {}
        for scene in scenes:
            n_by_room: dict[str, int] = {}
            for o in scene.objects:
                n_by_room[o.room] = n_by_room.get(o.room, 0) + 1
            for room in scene.rooms:
                if room.label is None:
                    continue
                item = (room_area(room), min(n_by_room.get(room.id, 0), MAX_OBJECTS))
                samples.setdefault(room.label, []).append(item)
                samples.setdefault(POOLED, []).append(item)
        if not samples:
            raise ValueError("no labelled rooms: cannot fit the count prior")
        prior = cls()
        for label, items in samples.items():
            if label != POOLED and len(items) < min_rooms:
                continue
            area = np.array([a for a, _ in items])
            count = np.array([n for _, n in items])
            k = max(1, min(bins, len(items) // max(1, min_rooms // 2)))
            edges = np.quantile(area, np.linspace(0, 1, k + 1)[1:-1]) if k > 1 else np.array([])
            which = np.searchsorted(edges, area, side="right")
            hist = np.zeros((k, MAX_OBJECTS + 1), dtype=np.int64)
            np.add.at(hist, (which, count), 1)
            prior.edges[label] = [float(e) for e in edges]
            prior.histograms[label] = hist.tolist()
        return prior

    def to_dict(self) -> dict[str, Any]:
        return {"edges": self.edges, "histograms": self.histograms}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CountPrior:
        return cls(
            edges={k: [float(e) for e in v] for k, v in data["edges"].items()},
            histograms={
                k: [[int(c) for c in row] for row in v] for k, v in data["histograms"].items()
            },  # fmt: skip
        )

    def distribution(self, label: str | None, area: float) -> np.ndarray:
        """p(n) (M + 1,) for a room of category ``label`` and floor area ``area``."""
        key = label if label in self.histograms else POOLED
        edges = np.asarray(self.edges[key])
        row = int(np.searchsorted(edges, area, side="right"))
        hist = np.asarray(self.histograms[key][row], dtype=np.float64)
        if hist.sum() <= 0:
            hist = np.asarray(self.histograms[POOLED], dtype=np.float64).sum(axis=0)
        return hist / hist.sum()

    def sample(
        self, label: str | None, area: float, observed: int, rng: np.random.Generator
    ) -> int:
        """A total object count n >= ``observed`` (at most M) for one room."""
        p = self.distribution(label, area).copy()
        p[: min(observed, MAX_OBJECTS + 1)] = 0.0
        if p.sum() <= 0:
            return min(observed, MAX_OBJECTS)
        return int(rng.choice(len(p), p=p / p.sum()))
