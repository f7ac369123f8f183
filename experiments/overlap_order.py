"""Which room gives way when generated rooms overlap: largest first or smallest first.

Re-plays the overlap resolution of the :class:`~sgpredict.rooms.cleanup.Clip` step (each
room, in the chosen order, is clipped by the union of the rooms placed before it; the largest
hole-free piece is kept, and a room dropped when under 0.5 m^2 or a quarter of its area is
left) on a JSONL of *raw* generated scenes (``benchmarks/rooms_quality.py --raw``), and writes the
resolved scenes for ``sgpredict evaluate``. Connections of dropped rooms are dropped.

Usage:
    .venv/bin/python -m experiments.overlap_order runs/final/rq256_raw/gen.jsonl largest OUT.jsonl
    .venv/bin/sgpredict evaluate runs/train_ref1024.jsonl OUT.jsonl --no-fid --json
"""

from __future__ import annotations

import argparse

import numpy as np
import shapely

from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.rooms.cleanup import MIN_CLIPPED_FRACTION, clip_polygon


def clip(poly: np.ndarray, space) -> np.ndarray | None:
    """The clipping rule of the Clip step (the same code), with its default fraction."""
    return clip_polygon(poly, space, MIN_CLIPPED_FRACTION)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", help="JSONL of raw generated scenes")
    ap.add_argument("order", choices=("largest", "smallest"), help="which room is placed first")
    ap.add_argument("target", help="JSONL to write")
    args = ap.parse_args()
    source, order, target = args.source, args.order, args.target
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
