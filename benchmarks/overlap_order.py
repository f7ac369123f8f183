"""Which room gives way when generated rooms overlap: largest first or smallest first.

Re-plays the overlap resolution of ``RoomPredictor`` (``resolve_overlaps``: each room, in the
chosen order, is clipped by the union of the rooms placed before it; the largest hole-free
piece is kept, and a room dropped when under 0.5 m^2 or a quarter of its area is left) on a
JSONL of *raw* generated scenes (``benchmarks/rooms_quality.py --raw``), and writes the
resolved scenes for ``sgpredict evaluate``. Connections of dropped rooms are dropped.

Usage:
    .venv/bin/python benchmarks/overlap_order.py runs/final/rq256_raw/gen.jsonl largest OUT.jsonl
    .venv/bin/sgpredict evaluate runs/h5b/train_ref1024_v2.jsonl OUT.jsonl --no-fid --json
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import shapely

from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.rooms.predictor import RoomPredictor

MIN_FRACTION = 0.25  # RoomPredictor.min_clipped_fraction


def clip(poly: np.ndarray, space) -> np.ndarray | None:
    """RoomPredictor's own clipping rule (the same code), with the default fraction."""
    return RoomPredictor._clip(SimpleNamespace(min_clipped_fraction=MIN_FRACTION), poly, space)


def main() -> None:
    source, order, target = sys.argv[1], sys.argv[2], sys.argv[3]
    if order not in ("largest", "smallest"):
        raise SystemExit("order must be largest or smallest")
    out = []
    for _, scene in load_scenes(source):
        items = [(r, np.asarray(r.polygon, dtype=np.float64)) for r in scene.rooms]
        items.sort(key=lambda it: float(to_shapely(it[1]).buffer(0).area),
                   reverse=order == "largest")  # fmt: skip
        space, kept = shapely.Polygon(), []
        for room, poly in items:
            q = clip(poly, space)
            if q is None:
                continue
            space = space.union(to_shapely(q).buffer(0))
            kept.append(room.model_copy(update={"polygon": [tuple(map(float, v)) for v in q]}))
        ids = {r.id for r in kept}
        conns = [c for c in scene.connections if c.source in ids and c.target in ids]
        out.append(scene.model_copy(update={"rooms": kept, "connections": conns}))
    with open(target, "w") as fh:
        fh.write("".join(dumps_scene(s, indent=None) for s in out))
    rooms = sum(len(s.rooms) for s in out) / len(out)
    conns = sum(len(s.connections) for s in out) / len(out)
    print(f"{order} first: {rooms:.2f} rooms and {conns:.2f} connections per scene")


if __name__ == "__main__":
    main()
