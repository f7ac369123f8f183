"""Notch filling (and footprint scaling) applied to scene files already cleaned up (a sweep).

For each scene of ``SRC`` (JSONL), the free regions of up to ``--max-area`` m^2 of the bounding
box of its rooms are handed to the rooms around them
(:func:`sgpredict.geometry.footprint.fill_notches`, every room movable: generated scenes), and
with ``--keep-area RAW`` (the same scenes decoded raw, e.g. a ``raw.jsonl`` of
``cleanup_ablation.py`` from the same samples) the layout is then scaled about the centre of
its bounding box so that the union of its rooms covers the sum of the raw rooms' areas. The
geometry is what the :class:`sgpredict.rooms.cleanup.FillNotches` step makes; the connections are
the input's (the predictor re-runs its connectivity repair after the fill). Writes ``OUT``
(JSONL) and prints the mean compactness (union over bounding box) before and after.

Usage:
    .venv/bin/python -m experiments.footprint_fill runs/cleanup/connect.jsonl \\
        runs/v2_fill8.jsonl --max-area 8
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import shapely

from sgpredict.geometry.footprint import fill_notches, footprint_compactness
from sgpredict.geometry.polygons import to_shapely
from sgpredict.io.files import atomic_write_text
from sgpredict.io.json import dumps_scene, load_scenes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--max-area", type=float, required=True)
    ap.add_argument("--keep-area", default=None, help="raw decoding of the same samples")
    args = ap.parse_args()
    raws = [s for _, s in load_scenes(args.keep_area)] if args.keep_area else None
    before, after, lines = [], [], []
    for k, (_, scene) in enumerate(load_scenes(args.src)):
        polys = [np.asarray(r.polygon, dtype=np.float64) for r in scene.rooms]
        before.append(footprint_compactness(polys))
        polys = fill_notches(polys, max_area=args.max_area)
        if raws is not None and polys:
            target = sum(to_shapely(r.polygon).buffer(0).area for r in raws[k].rooms)
            covered = shapely.union_all([to_shapely(p).buffer(0) for p in polys]).area
            every = np.concatenate(polys)
            centre = (every.min(axis=0) + every.max(axis=0)) / 2
            factor = float(np.sqrt(target / covered)) if covered > 0 else 1.0
            polys = [centre + (p - centre) * factor for p in polys]
        after.append(footprint_compactness(polys))
        rooms = [
            r.model_copy(update={"polygon": [tuple(map(float, q)) for q in p]})
            for r, p in zip(scene.rooms, polys, strict=True)
        ]
        lines.append(dumps_scene(scene.model_copy(update={"rooms": rooms}), indent=None))
    atomic_write_text(Path(args.out), "".join(lines))
    print(json.dumps({"out": args.out, "scenes": len(lines),
                      "compactness_before": round(float(np.mean(before)), 3),
                      "compactness_after": round(float(np.mean(after)), 3)}))  # fmt: skip


if __name__ == "__main__":
    main()
