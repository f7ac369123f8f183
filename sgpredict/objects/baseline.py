"""The frequency baseline of the object layer: statistics, no learning of placement.

For each room category it keeps the empirical number of objects per room and the object-class
frequencies; for each object class the empirical (size, height above floor) of its training
instances. Furnishing a room of category c: draw a training room count n of category c, add
max(0, min(n, M) - observed) objects whose classes are drawn from c's class frequencies, each
with the size and height of a random training instance of that class, its centre uniform in
the room polygon (rejection sampling) and its yaw uniform in {0, 90, 180, 270} degrees.
Observed objects are kept unchanged, as with the diffusion model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon

from ..errors import InputError
from ..schema import SceneGraph, SceneObject
from .encoding import MAX_OBJECTS

_YAWS = (0.0, math.pi / 2, math.pi, -math.pi / 2)


@dataclass
class FrequencyBaseline:
    """Per-room-category object statistics (see the module docstring)."""

    counts: dict[str, list[int]] = field(default_factory=dict)  # room label -> objects/room
    class_counts: dict[str, dict[str, int]] = field(default_factory=dict)  # room -> obj -> n
    instances: dict[str, list[tuple[float, float, float, float]]] = field(
        default_factory=dict
    )  # object label -> [(sx, sy, sz, z above floor)]

    @classmethod
    def fit(cls, scenes: list[SceneGraph]) -> FrequencyBaseline:
        """Collect the statistics of every labelled room in ``scenes``."""
        base = cls()
        for scene in scenes:
            for room in scene.rooms:
                if room.label is None:
                    continue
                objs = scene.objects_in(room.id)
                base.counts.setdefault(room.label, []).append(len(objs))
                freq = base.class_counts.setdefault(room.label, {})
                floor = room.floor_height or 0.0
                for o in objs:
                    freq[o.label] = freq.get(o.label, 0) + 1
                    base.instances.setdefault(o.label, []).append((*o.size, o.position[2] - floor))
        if not base.instances:
            raise ValueError("no objects in the scenes: cannot fit the frequency baseline")
        return base

    def to_dict(self) -> dict[str, Any]:
        return {
            "counts": self.counts,
            "class_counts": self.class_counts,
            "instances": {k: [list(v) for v in vs] for k, vs in self.instances.items()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrequencyBaseline:
        return cls(
            counts={k: [int(n) for n in v] for k, v in data["counts"].items()},
            class_counts={k: dict(v) for k, v in data["class_counts"].items()},
            instances={k: [tuple(x) for x in v] for k, v in data["instances"].items()},
        )

    # ----------------------------------------------------------------- furnishing
    def _pooled_counts(self) -> list[int]:
        return [n for v in self.counts.values() for n in v]

    def _pooled_classes(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for freq in self.class_counts.values():
            for k, v in freq.items():
                out[k] = out.get(k, 0) + v
        return out

    def furnish(
        self, scene: SceneGraph, seed: int = 0, rooms: list[str] | None = None
    ) -> SceneGraph:
        """A copy of ``scene`` with baseline objects added to each room of known category."""
        rng = np.random.default_rng(seed)
        out = scene.model_copy(deep=True)
        by_id = out.room_by_id()
        if rooms is not None:
            missing = [r for r in rooms if r not in by_id]
            if missing:
                raise InputError(f"no room with id {missing[0]!r} in the scene")
        wanted = set(rooms) if rooms is not None else set(by_id)
        taken = {o.id for o in out.objects} | set(by_id)
        for room in out.rooms:
            if room.id not in wanted or room.label is None:
                continue
            observed = len(out.objects_in(room.id))
            counts = self.counts.get(room.label) or self._pooled_counts()
            freq = self.class_counts.get(room.label) or self._pooled_classes()
            n_new = max(0, min(int(rng.choice(counts)), MAX_OBJECTS) - observed)
            if n_new == 0 or not freq:
                continue
            names = sorted(freq)
            p = np.array([freq[k] for k in names], dtype=np.float64)
            p /= p.sum()
            poly = Polygon(room.polygon)
            minx, miny, maxx, maxy = poly.bounds
            floor = room.floor_height or 0.0
            j = 0
            for _ in range(n_new):
                label = names[int(rng.choice(len(names), p=p))]
                inst = self.instances[label]
                sx, sy, sz, z = inst[int(rng.integers(len(inst)))]
                for _try in range(200):
                    x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
                    if poly.contains(Point(x, y)):
                        break
                else:  # pragma: no cover - a degenerate sliver of a room
                    rp = poly.representative_point()
                    x, y = rp.x, rp.y
                while f"{room.id}_p{j}" in taken:
                    j += 1
                oid = f"{room.id}_p{j}"
                taken.add(oid)
                out.objects.append(
                    SceneObject(
                        id=oid,
                        room=room.id,
                        label=label,
                        position=(float(x), float(y), float(floor + z)),
                        size=(float(sx), float(sy), float(sz)),
                        yaw=float(_YAWS[int(rng.integers(4))]),
                        status="predicted",
                    )
                )
        return out
