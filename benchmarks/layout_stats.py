"""How rooms fill a layout: rooms per scene, room areas, overlap and compactness, per file.

For the first ``--n`` scenes of each JSONL (or folder) of scene graphs prints: rooms per scene,
the mean and median room area (m2), ``union/sum`` = area of the union of a scene's rooms over
the sum of their areas (1.0 = no overlap; below 1 = that share of room area is double-counted)
and ``union/bbox`` = the union over the area of its bounding box (how compact the footprint
is; the synthetic apartments are about 0.96), and of the room graphs the share that is one
component (``connected``) and the share with a cycle (``cyclic``: more connections than a
spanning forest has); and how spread out the rooms are: the bounding-box area of the layout
(``bbox_m2``), the mean distance of the room centroids from their mean (``radius_m``) and from
their nearest other room's centroid (``nearest_m``; scenes of two or more rooms). Means over
scenes.

With ``--partial DIR`` (the partial inputs of completions, one file of the same name per
scene) the rooms are also grouped by what the input knew of them (``observed``, ``partial``:
partly seen, ``new``: not in the input), with per group the mean number of vertices and the
mean rectangularity (room area over its bounding box's: 1 for a rectangle).

Usage:
    .venv/bin/python benchmarks/layout_stats.py runs/train_ref1024.jsonl runs/q/gen.jsonl
    .venv/bin/python benchmarks/layout_stats.py runs/c/synthetic/full runs/c/synthetic/diffusion \
        --partial runs/c/synthetic/partial --n 500
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
from scipy.sparse.csgraph import connected_components
from shapely.geometry import Polygon
from shapely.ops import unary_union

from sgpredict.io.json import load_scene, load_scenes
from sgpredict.metrics.graph import adjacency


def layout_stats(path: str, n: int) -> dict:
    areas: list[float] = []
    union_sum, union_bbox, rooms, connected, cyclic = [], [], [], [], []
    bbox, radius, nearest = [], [], []
    for _, scene in itertools.islice(load_scenes(path), n):
        polys = [Polygon(r.polygon).buffer(0) for r in scene.rooms]
        if not polys:
            continue
        areas += [p.area for p in polys]
        union = unary_union(polys)
        union_sum.append(union.area / max(sum(p.area for p in polys), 1e-9))
        x0, y0, x1, y1 = union.bounds
        union_bbox.append(union.area / max((x1 - x0) * (y1 - y0), 1e-9))
        bbox.append((x1 - x0) * (y1 - y0))
        if len(polys) > 1:
            c = np.array([p.centroid.coords[0] for p in polys])  # (n, 2)
            radius.append(float(np.linalg.norm(c - c.mean(axis=0), axis=1).mean()))
            d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.diag([np.inf] * len(c))
            nearest.append(float(d.min(axis=1).mean()))
        rooms.append(len(polys))
        adj = adjacency(scene)
        parts = int(connected_components(adj)[0])
        connected.append(parts == 1)
        cyclic.append(int(adj.sum()) // 2 > len(polys) - parts)
    return {
        "file": path,
        "scenes": len(rooms),
        "rooms_per_scene": round(float(np.mean(rooms)), 2),
        "room_area_mean": round(float(np.mean(areas)), 2),
        "room_area_median": round(float(np.median(areas)), 2),
        "union_over_sum": round(float(np.mean(union_sum)), 3),
        "union_over_bbox": round(float(np.mean(union_bbox)), 3),
        "connected": round(float(np.mean(connected)), 3),
        "cyclic": round(float(np.mean(cyclic)), 3),
        "bbox_m2": round(float(np.mean(bbox)), 1),
        "radius_m": round(float(np.mean(radius)), 2),
        "nearest_m": round(float(np.mean(nearest)), 2),
    }


def room_shapes(path: str, partial: str, n: int) -> dict:
    """Rooms per group (observed / partial / new, by the status of the room of the same id in
    the partial input of the same file name): count, mean vertices, mean rectangularity."""
    groups: dict[str, list[tuple[int, float]]] = {"observed": [], "partial": [], "new": []}
    for name, scene in itertools.islice(load_scenes(path), n):
        known = {r.id: r.status for r in load_scene(Path(partial) / Path(name).name).rooms}
        for room in scene.rooms:
            poly = Polygon(room.polygon).buffer(0)
            x0, y0, x1, y1 = poly.bounds
            if poly.area <= 0:
                continue
            groups.setdefault(known.get(room.id, "new"), []).append(
                (len(room.polygon), poly.area / ((x1 - x0) * (y1 - y0)))
            )
    return {
        g: {
            "rooms": len(v),
            "vertices": round(float(np.mean([a for a, _ in v])), 2) if v else None,
            "rectangularity": round(float(np.mean([b for _, b in v])), 3) if v else None,
        }
        for g, v in groups.items()
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--partial", default=None, help="partial inputs: room shapes per group")
    args = ap.parse_args()
    for f in args.files:
        r = layout_stats(f, args.n)
        if args.partial:
            r["rooms_by_input"] = room_shapes(f, args.partial, args.n)
        if args.json:
            print(json.dumps(r))
        else:
            print(
                f"{f}: {r['scenes']} scenes, {r['rooms_per_scene']} rooms, area mean "
                f"{r['room_area_mean']} median {r['room_area_median']} m2, union/sum "
                f"{r['union_over_sum']}, union/bbox {r['union_over_bbox']}, connected "
                f"{r['connected']}, cyclic {r['cyclic']}, bbox {r['bbox_m2']} m2, radius "
                f"{r['radius_m']} m, nearest {r['nearest_m']} m"
            )
            for g, v in r.get("rooms_by_input", {}).items():
                print(
                    f"  {g} rooms: {v['rooms']}, vertices {v['vertices']}, rectangularity "
                    f"{v['rectangularity']}"
                )


if __name__ == "__main__":
    main()
