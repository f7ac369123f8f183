"""Dataset statistics, to calibrate the synthetic generator against real homes.

:func:`dataset_stats` summarises a collection of scene graphs (rooms per scene, room-category
frequencies, floor area per category, room-graph degree distribution, objects per room, room
shapes, footprint extent); :func:`comparison_table` prints two such summaries side by side as a
Markdown table (the one kept in docs/data.md).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable

import numpy as np
from shapely.geometry import Polygon

from ..schema import SceneGraph
from ..vocab import ROOM_LABELS

DEGREE_BINS = ("0", "1", "2", "3", "4", "5+")


def dataset_stats(scenes: Iterable[SceneGraph]) -> dict:
    """Summary statistics of a set of scenes (plain JSON-able dict)."""
    n_scenes = 0
    rooms_per_scene: list[int] = []
    label_count: Counter[str] = Counter()
    scenes_with: Counter[str] = Counter()
    area: dict[str, list[float]] = defaultdict(list)
    objects: dict[str, list[int]] = defaultdict(list)
    degree: dict[str, list[int]] = defaultdict(list)
    all_degrees: list[int] = []
    vertices: list[int] = []
    extents: list[float] = []
    object_labels: Counter[str] = Counter()
    for scene in scenes:
        n_scenes += 1
        rooms_per_scene.append(len(scene.rooms))
        deg: Counter[str] = Counter()
        for c in scene.connections:
            deg[c.source] += 1
            deg[c.target] += 1
        per_room = Counter(o.room for o in scene.objects)
        object_labels.update(o.label for o in scene.objects)
        labels_here = set()
        xs, ys = [], []
        for r in scene.rooms:
            lab = r.label or "unknown"
            labels_here.add(lab)
            label_count[lab] += 1
            poly = Polygon(r.polygon)
            area[lab].append(poly.area)
            objects[lab].append(per_room[r.id])
            degree[lab].append(deg[r.id])
            all_degrees.append(deg[r.id])
            vertices.append(len(r.polygon))
            xs += [p[0] for p in r.polygon]
            ys += [p[1] for p in r.polygon]
        scenes_with.update(labels_here)
        if xs:
            extents.append(max(max(xs) - min(xs), max(ys) - min(ys)))
    n_rooms = sum(rooms_per_scene)
    deg_hist = Counter(min(d, 5) for d in all_degrees)
    rps = np.array(rooms_per_scene, dtype=float) if rooms_per_scene else np.zeros(1)
    all_objects = [k for v in objects.values() for k in v]
    return {
        "scenes": n_scenes,
        "rooms": n_rooms,
        "rooms_per_scene": {
            "mean": float(rps.mean()),
            "std": float(rps.std()),
            "min": int(rps.min()),
            "max": int(rps.max()),
        },
        "label_frequency": {k: label_count[k] / max(1, n_rooms) for k in label_count},
        "scenes_with_label": {k: scenes_with[k] / max(1, n_scenes) for k in scenes_with},
        "area_mean": {k: float(np.mean(v)) for k, v in area.items()},
        "area_median": {k: float(np.median(v)) for k, v in area.items()},
        "degree_hist": {b: deg_hist[i] / max(1, n_rooms) for i, b in enumerate(DEGREE_BINS)},
        "degree_mean": float(np.mean(all_degrees)) if all_degrees else 0.0,
        "degree_mean_by_label": {k: float(np.mean(v)) for k, v in degree.items()},
        "objects_per_room": float(np.mean(all_objects)) if all_objects else 0.0,
        "objects_max": int(max(all_objects)) if all_objects else 0,
        "objects_by_label": {k: float(np.mean(v)) for k, v in objects.items()},
        "shape_vertices": {
            "4": sum(v == 4 for v in vertices) / max(1, n_rooms),
            "6": sum(v == 6 for v in vertices) / max(1, n_rooms),
            "8+": sum(v >= 8 for v in vertices) / max(1, n_rooms),
            "other": sum(v not in (4, 6) and v < 8 for v in vertices) / max(1, n_rooms),
        },
        "footprint_fits_12m": (
            float(np.mean([e <= 12.0 + 1e-6 for e in extents])) if extents else 0.0
        ),
        "object_label_frequency": {
            k: v / max(1, sum(object_labels.values())) for k, v in object_labels.most_common()
        },
    }


def _fmt(v: float | None, digits: int = 2, pct: bool = False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f}%" if pct else f"{v:.{digits}f}"


def comparison_table(a: dict, b: dict, name_a: str = "synthetic", name_b: str = "3D-FRONT") -> str:
    """Markdown table of two :func:`dataset_stats` summaries side by side."""
    rows: list[tuple[str, str, str]] = []
    rows.append(("scenes", str(a["scenes"]), str(b["scenes"])))
    rows.append(("rooms", str(a["rooms"]), str(b["rooms"])))
    for key in ("mean", "std", "min", "max"):
        rows.append(
            (
                f"rooms per scene: {key}",
                _fmt(a["rooms_per_scene"][key]),
                _fmt(b["rooms_per_scene"][key]),
            )
        )
    labels = [
        lab for lab in ROOM_LABELS if lab in a["label_frequency"] or lab in b["label_frequency"]
    ]
    for lab in labels:
        rows.append(
            (
                f"share of rooms: {lab}",
                _fmt(a["label_frequency"].get(lab, 0.0), pct=True),
                _fmt(b["label_frequency"].get(lab, 0.0), pct=True),
            )
        )
    for lab in labels:
        rows.append(
            (
                f"mean area m²: {lab}",
                _fmt(a["area_mean"].get(lab), 1),
                _fmt(b["area_mean"].get(lab), 1),
            )
        )
    for bin_ in DEGREE_BINS:
        rows.append(
            (
                f"rooms with degree {bin_}",
                _fmt(a["degree_hist"][bin_], pct=True),
                _fmt(b["degree_hist"][bin_], pct=True),
            )
        )
    rows.append(("mean degree", _fmt(a["degree_mean"]), _fmt(b["degree_mean"])))
    for lab in ("hallway", "living_dining_room", "living_room", "dining_room"):
        if lab in a["degree_mean_by_label"] or lab in b["degree_mean_by_label"]:
            rows.append(
                (
                    f"mean degree: {lab}",
                    _fmt(a["degree_mean_by_label"].get(lab)),
                    _fmt(b["degree_mean_by_label"].get(lab)),
                )
            )
    rows.append(
        ("objects per room: mean", _fmt(a["objects_per_room"]), _fmt(b["objects_per_room"]))
    )
    rows.append(("objects per room: max", str(a["objects_max"]), str(b["objects_max"])))
    for lab in labels:
        rows.append(
            (
                f"objects per room: {lab}",
                _fmt(a["objects_by_label"].get(lab), 1),
                _fmt(b["objects_by_label"].get(lab), 1),
            )
        )
    for key, name in (
        ("4", "rectangles (4 vertices)"),
        ("6", "L shapes (6)"),
        ("8+", "8+ vertices"),
    ):
        rows.append(
            (
                f"room shapes: {name}",
                _fmt(a["shape_vertices"][key], pct=True),
                _fmt(b["shape_vertices"][key], pct=True),
            )
        )
    rows.append(
        (
            "footprint fits 12 m x 12 m",
            _fmt(a["footprint_fits_12m"], pct=True),
            _fmt(b["footprint_fits_12m"], pct=True),
        )
    )
    out = [f"| statistic | {name_a} | {name_b} |", "|---|---:|---:|"]
    out += [f"| {r} | {x} | {y} |" for r, x, y in rows]
    return "\n".join(out) + "\n"
