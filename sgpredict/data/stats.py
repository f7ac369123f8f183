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
    furnished: list[int] = []  # objects per room, in scenes that have any object at all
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
        if scene.objects:
            furnished += [per_room[r.id] for r in scene.rooms]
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
        "objects_per_room_furnished": float(np.mean(furnished)) if furnished else 0.0,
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
    return stats_table([(name_a, a), (name_b, b)])


def stats_table(columns: list[tuple[str, dict]]) -> str:
    """Markdown table of any number of :func:`dataset_stats` summaries, one column each."""
    stats = [c[1] for c in columns]
    rows: list[tuple[str, list[str]]] = []

    def row(name: str, fn) -> None:
        rows.append((name, [fn(st) for st in stats]))

    row("scenes", lambda st: str(st["scenes"]))
    row("rooms", lambda st: str(st["rooms"]))
    for key in ("mean", "std", "min", "max"):
        row(f"rooms per scene: {key}", lambda st, key=key: _fmt(st["rooms_per_scene"][key]))
    labels = [lab for lab in ROOM_LABELS if any(lab in st["label_frequency"] for st in stats)]
    for lab in labels:
        row(
            f"share of rooms: {lab}",
            lambda st, lab=lab: _fmt(st["label_frequency"].get(lab, 0.0), pct=True),
        )
    for lab in labels:
        row(f"mean area m²: {lab}", lambda st, lab=lab: _fmt(st["area_mean"].get(lab), 1))
    for bin_ in DEGREE_BINS:
        row(
            f"rooms with degree {bin_}",
            lambda st, bin_=bin_: _fmt(st["degree_hist"][bin_], pct=True),
        )
    row("mean degree", lambda st: _fmt(st["degree_mean"]))
    for lab in ("hallway", "living_dining_room", "living_room", "dining_room"):
        if any(lab in st["degree_mean_by_label"] for st in stats):
            row(
                f"mean degree: {lab}",
                lambda st, lab=lab: _fmt(st["degree_mean_by_label"].get(lab)),
            )
    row("objects per room: mean", lambda st: _fmt(st["objects_per_room"]))
    row(
        "objects per room: mean over furnished scenes",
        lambda st: _fmt(st.get("objects_per_room_furnished")),
    )
    row("objects per room: max", lambda st: str(st["objects_max"]))
    for lab in labels:
        row(
            f"objects per room: {lab}",
            lambda st, lab=lab: _fmt(st["objects_by_label"].get(lab), 1),
        )
    for key, name in (
        ("4", "rectangles (4 vertices)"),
        ("6", "L shapes (6)"),
        ("8+", "8+ vertices"),
    ):
        row(f"room shapes: {name}", lambda st, key=key: _fmt(st["shape_vertices"][key], pct=True))
    row("footprint fits 12 m x 12 m", lambda st: _fmt(st["footprint_fits_12m"], pct=True))
    head = "| statistic | " + " | ".join(c[0] for c in columns) + " |"
    sep = "|---|" + "---:|" * len(columns)
    out = [head, sep] + [f"| {name} | " + " | ".join(vals) + " |" for name, vals in rows]
    return "\n".join(out) + "\n"
