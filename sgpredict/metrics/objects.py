"""Object-layer metrics (``sgpredict evaluate --layer objects``).

Every room of a scene is an object layout (the room's objects, ``SceneObject.room``). Set
statistics (reference vs generated) and single-set statistics (shown for both sets):

* Category KL per room category: for each room category ``c`` with at least one object in the
  reference set, ``KL(P_ref(. | c) || P_gen(. | c))`` of the object-category frequencies over all
  objects in rooms of category ``c`` (31 categories, smoothing eps = 1e-6 as in
  :mod:`.labels`; a category where the generated set has no object is compared with the uniform
  distribution). The headline value is the unweighted mean over those room categories.
* Objects per room: mean number of objects per labelled room (single-set), and the KL of the
  distribution of the number of objects per room (``KL(ref || gen)``, common support).
* Share outside: share of objects whose floor footprint (oriented box) lies more than 10 % (by
  area) outside its room polygon (single-set).
* Object overlap: per room with at least two objects, the mean over object pairs of the 3D IoU
  of their boxes (yaw-rotated footprint intersection area x vertical overlap, over the union
  volume); then the mean over such rooms; fraction raw, % in the table (single-set).
* FID/KID of per-room renders (:mod:`sgpredict.render.room_objects`: 256 px over 8 m, floor
  grey, boxes by category colour), over at most ``max_rooms`` labelled rooms per set sampled
  uniformly without replacement with the evaluation seed.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely

from ..objects.placement import RAW_METADATA_KEY
from ..render.room_objects import (
    ROOM_OBJECTS_EXTENT,
    ROOM_OBJECTS_SIZE,
    footprint,
    render_room,
)
from ..schema import Room, SceneGraph, SceneObject
from ..vocab import NUM_OBJECT_LABELS, OBJECT_INDEX, ROOM_LABELS
from . import fid as fidlib
from . import labels
from .common import EvaluateOptions, ProgressFn, features_protocol, fid_kid, metric_entry

OUTSIDE_SHARE = 0.10

#: (key, name, table scale, unit) of the object-layer metrics, in report order.
OBJECT_METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("fid", "FID (rooms)", 1.0, ""),
    ("kid", "KID (rooms)", 1e-3, "x 0.001"),
    ("category_kl", "Object category KL", 1e-2, "x 0.01"),
    ("objects_per_room", "Objects per room", 1.0, ""),
    ("objects_per_room_kl", "Objects/room KL", 1e-2, "x 0.01"),
    ("outside_share", "Outside their room", 1e-2, "%"),
    ("object_iou", "Object 3D IoU", 1e-2, "%"),
    ("object_overlap", "Object overlap", 1e-2, "%"),
    ("outside_share_raw", "Outside, raw", 1e-2, "%"),
    ("objects_per_category_error", "Objects/room error, top-5", 1e-2, "%"),
)

#: Room categories (most rooms in the reference set first) behind
#: ``objects_per_category_error``.
TOP_ROOM_CATEGORIES = 5


def raw_scene(scene: SceneGraph) -> SceneGraph:
    """``scene`` with its predicted objects as they were before the placement clean-up.

    Uses the record the object predictor leaves in ``scene.metadata`` under
    :data:`~sgpredict.objects.placement.RAW_METADATA_KEY` (raw pose of each moved or turned
    object; the objects the clean-up dropped). A scene without that record is returned as is
    (its objects are raw already, or it was never cleaned).
    """
    record = scene.metadata.get(RAW_METADATA_KEY)
    if not record:
        return scene
    moved = record.get("moved", {})
    objects = []
    for o in scene.objects:
        r = moved.get(o.id)
        if r is not None:
            o = o.model_copy(update={"position": tuple(r["position"]), "yaw": float(r["yaw"])})
        objects.append(o)
    taken = {o.id for o in objects}
    for k, d in enumerate(record.get("dropped", [])):
        oid = f"{d['room']}_dropped{k}"
        while oid in taken:
            oid += "_"
        taken.add(oid)
        objects.append(
            SceneObject(
                id=oid,
                room=d["room"],
                label=d["label"],
                position=tuple(d["position"]),
                size=tuple(d["size"]),
                yaw=float(d["yaw"]),
                status="predicted",
            )
        )
    return scene.model_copy(update={"objects": objects})


def footprint_overlap(fa: shapely.Geometry, fb: shapely.Geometry) -> float:
    """Intersection area of two floor footprints over the smaller footprint's area (0..1)."""
    small = min(fa.area, fb.area)
    if small <= 0:
        return 0.0
    return float(fa.intersection(fb).area / small)


def per_category_counts(
    rooms: Sequence[tuple[Room, list[SceneObject]]],
) -> dict[str, tuple[int, float]]:
    """Room category -> (labelled rooms, mean objects per room)."""
    acc: dict[str, list[int]] = {}
    for room, objs in rooms:
        acc.setdefault(room.label, []).append(len(objs))
    return {k: (len(v), float(np.mean(v))) for k, v in acc.items()}


def object_rooms(scenes: Sequence[SceneGraph]) -> list[tuple[Room, list[SceneObject]]]:
    """(room, its objects) for every labelled room of every scene, in file order."""
    out = []
    for scene in scenes:
        by_room: dict[str, list[SceneObject]] = {}
        for obj in scene.objects:
            by_room.setdefault(obj.room, []).append(obj)
        for room in scene.rooms:
            if room.label is not None:
                out.append((room, by_room.get(room.id, [])))
    return out


def category_counts(rooms: Sequence[tuple[Room, list[SceneObject]]]) -> dict[str, np.ndarray]:
    """Object-category counts (31,) per room category."""
    counts: dict[str, np.ndarray] = {}
    for room, objs in rooms:
        c = counts.setdefault(room.label, np.zeros(NUM_OBJECT_LABELS, dtype=np.int64))
        for o in objs:
            c[OBJECT_INDEX[o.label]] += 1
    return counts


def box_iou_3d(a: SceneObject, b: SceneObject, fa=None, fb=None) -> float:
    """3D IoU of two yaw-rotated boxes (footprint intersection x vertical overlap)."""
    fa = fa if fa is not None else shapely.Polygon(footprint(a))
    fb = fb if fb is not None else shapely.Polygon(footprint(b))
    za = (a.position[2] - a.size[2] / 2, a.position[2] + a.size[2] / 2)
    zb = (b.position[2] - b.size[2] / 2, b.position[2] + b.size[2] / 2)
    dz = min(za[1], zb[1]) - max(za[0], zb[0])
    if dz <= 0:
        return 0.0
    inter = fa.intersection(fb).area * dz
    va = a.size[0] * a.size[1] * a.size[2]
    vb = b.size[0] * b.size[1] * b.size[2]
    union = va + vb - inter
    return float(inter / union) if union > 0 else 0.0


def single_set_stats(rooms: Sequence[tuple[Room, list[SceneObject]]]) -> dict[str, float]:
    """Objects per room, share outside, mean pairwise 3D IoU of one set."""
    n_objects = n_outside = 0
    room_ious: list[float] = []
    room_overlaps: list[float] = []
    for room, objs in rooms:
        if not objs:
            continue
        poly = shapely.Polygon(room.polygon)
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
        feet = [shapely.Polygon(footprint(o)) for o in objs]
        for f in feet:
            n_objects += 1
            if f.area > 0 and f.difference(poly).area / f.area > OUTSIDE_SHARE:
                n_outside += 1
        if len(objs) >= 2:
            bounds = [f.bounds for f in feet]
            vals, over = [], []
            for i in range(len(objs)):
                for j in range(i + 1, len(objs)):
                    bi, bj = bounds[i], bounds[j]
                    if bi[0] >= bj[2] or bj[0] >= bi[2] or bi[1] >= bj[3] or bj[1] >= bi[3]:
                        vals.append(0.0)
                        over.append(0.0)
                    else:
                        vals.append(box_iou_3d(objs[i], objs[j], feet[i], feet[j]))
                        over.append(footprint_overlap(feet[i], feet[j]))
            room_ious.append(float(np.mean(vals)))
            room_overlaps.append(float(np.mean(over)))
    return {
        "objects_per_room": n_objects / len(rooms) if rooms else float("nan"),
        "outside_share": n_outside / n_objects if n_objects else float("nan"),
        "object_iou": float(np.mean(room_ious)) if room_ious else float("nan"),
        "object_overlap": float(np.mean(room_overlaps)) if room_overlaps else float("nan"),
        "rooms": len(rooms),
        "objects": n_objects,
        "rooms_with_pairs": len(room_ious),
    }


def room_hash(room: Room, objs: Sequence[SceneObject]) -> str:
    """SHA-256 of a room and its objects (canonical JSON): the cache key of its render."""
    payload = {
        "room": room.model_dump(mode="json"),
        "objects": [o.model_dump(mode="json") for o in objs],
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def sample_rooms(rooms: Sequence, max_rooms: int, rng: np.random.Generator) -> list:
    """At most ``max_rooms`` rooms, uniformly without replacement, in their original order."""
    if len(rooms) <= max_rooms:
        return list(rooms)
    keep = np.sort(rng.choice(len(rooms), max_rooms, replace=False))
    return [rooms[i] for i in keep]


def evaluate_objects(
    ref: Sequence[SceneGraph],
    gen: Sequence[SceneGraph],
    options: EvaluateOptions,
    progress: ProgressFn | None = None,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, float]]:
    """(protocol additions, metrics, timings) of the object layer."""
    spec = {k: (name, scale, unit) for k, name, scale, unit in OBJECT_METRICS}

    def entry(key: str, value, **kw) -> dict[str, Any]:
        e = metric_entry(key, value, **kw)
        name, scale, unit = spec[key]
        e["name"], e["table_unit"] = name, unit
        e["table_value"] = None if e["value"] is None else e["value"] / scale
        if "reference_value" in e:
            r = e["reference_value"]
            e["reference_table_value"] = None if r is None else r / scale
        if e.get("std") is not None:
            e["table_std"] = e["std"] / scale
        return e

    timings: dict[str, float] = {}
    metrics: dict[str, Any] = {}
    rooms_ref, rooms_gen = object_rooms(ref), object_rooms(gen)

    t = time.perf_counter()
    weights = fidlib.locate_weights(options.inception) if options.fid else None
    rng = np.random.default_rng(options.seed)
    s_ref = sample_rooms(rooms_ref, options.max_rooms, rng)
    s_gen = sample_rooms(rooms_gen, options.max_rooms, rng)
    cache_info: dict[str, Any] = {}
    if weights is not None:

        def items(rooms):
            def render(i: int):
                return render_room(rooms[i][0], rooms[i][1])

            return [room_hash(r, o) for r, o in rooms], render

        protocol_text = (
            f"room_objects|size={ROOM_OBJECTS_SIZE}|extent={ROOM_OBJECTS_EXTENT}|"
            f"{fidlib.RESIZE_TEXT}"
        )
        fid_e, kid_e, info = fid_kid(
            items(s_ref),
            items(s_gen),
            protocol_text,
            weights,
            options,
            progress,
            "Inception features (rooms)",
        )
        metrics["fid"] = entry("fid", fid_e["value"], reason=fid_e["reason"])
        metrics["kid"] = entry(
            "kid",
            kid_e["value"],
            reason=kid_e["reason"],
            std=kid_e.get("std"),
            subset_size=kid_e.get("subset_size"),
        )
        timings.update({f"fid_kid.{k}": v for k, v in info.items() if k.endswith("_s")})
        cache_info = {k: v for k, v in info.items() if k.endswith("_cached")}
    else:
        metrics["fid"] = entry("fid", None, reason="disabled (--no-fid)")
        metrics["kid"] = entry("kid", None, reason="disabled (--no-fid)", std=None)
    timings["fid_kid"] = time.perf_counter() - t

    t = time.perf_counter()
    c_ref, c_gen = category_counts(rooms_ref), category_counts(rooms_gen)
    per_category: dict[str, float | None] = {}
    for label in ROOM_LABELS:
        r = c_ref.get(label)
        if r is None or r.sum() == 0:
            continue
        g = c_gen.get(label, np.zeros(NUM_OBJECT_LABELS, dtype=np.int64))
        per_category[label] = labels.kl_divergence(r, g)
    mean_kl = float(np.mean(list(per_category.values()))) if per_category else float("nan")
    metrics["category_kl"] = entry(
        "category_kl",
        mean_kl,
        reason="no reference room with objects",
        per_room_category=per_category,
    )
    n_ref = np.array([len(o) for _, o in rooms_ref], dtype=np.int64)
    n_gen = np.array([len(o) for _, o in rooms_gen], dtype=np.int64)
    length = int(max(n_ref.max(initial=0), n_gen.max(initial=0))) + 1
    st_ref, st_gen = single_set_stats(rooms_ref), single_set_stats(rooms_gen)
    metrics["objects_per_room"] = entry(
        "objects_per_room", st_gen["objects_per_room"], reference_value=st_ref["objects_per_room"]
    )
    metrics["objects_per_room_kl"] = entry(
        "objects_per_room_kl",
        labels.kl_divergence(
            np.bincount(n_ref, minlength=length), np.bincount(n_gen, minlength=length)
        )
        if len(n_ref) and len(n_gen)
        else float("nan"),
        reason="a set has no labelled room",
    )
    metrics["outside_share"] = entry(
        "outside_share",
        st_gen["outside_share"],
        reference_value=st_ref["outside_share"],
        reason="no generated object",
    )
    metrics["object_iou"] = entry(
        "object_iou",
        st_gen["object_iou"],
        reference_value=st_ref["object_iou"],
        reason="no generated room with two or more objects",
    )
    metrics["object_overlap"] = entry(
        "object_overlap",
        st_gen["object_overlap"],
        reference_value=st_ref["object_overlap"],
        reason="no generated room with two or more objects",
    )
    raw_gen = [raw_scene(s) for s in gen]
    has_record = sum(1 for s in gen if s.metadata.get(RAW_METADATA_KEY))
    st_raw = single_set_stats(object_rooms(raw_gen))
    metrics["outside_share_raw"] = entry(
        "outside_share_raw",
        st_raw["outside_share"],
        reference_value=st_ref["outside_share"],
        reason="no generated object",
        objects=st_raw["objects"],
        scenes_with_raw_record=has_record,
    )
    pc_ref, pc_gen = per_category_counts(rooms_ref), per_category_counts(rooms_gen)
    order = sorted(pc_ref, key=lambda k: (-pc_ref[k][0], k))
    per_cat: dict[str, dict[str, float | int | None]] = {}
    for label in order + sorted(set(pc_gen) - set(pc_ref)):
        n_r, m_r = pc_ref.get(label, (0, float("nan")))
        n_g, m_g = pc_gen.get(label, (0, float("nan")))
        rel = (m_g - m_r) / m_r if n_r and n_g and m_r > 0 else None
        per_cat[label] = {
            "reference_rooms": n_r,
            "generated_rooms": n_g,
            "reference": None if not n_r else m_r,
            "generated": None if not n_g else m_g,
            "relative_error": rel,
        }
    top = order[:TOP_ROOM_CATEGORIES]
    errs = [per_cat[k]["relative_error"] for k in top]
    metrics["objects_per_category_error"] = entry(
        "objects_per_category_error",
        float(max(abs(e) for e in errs))
        if errs and all(e is not None for e in errs)
        else float("nan"),  # fmt: skip
        reason="a top room category has no room (or no reference object) in a set",
        top_categories=top,
        per_room_category=per_cat,
    )
    timings["object_stats"] = time.perf_counter() - t

    protocol = {
        "render": {
            "style": "room_objects",
            "size_px": ROOM_OBJECTS_SIZE,
            "extent_m": ROOM_OBJECTS_EXTENT,
            "centre": "centre of the bounding box of the room polygon",
            "background": "white",
            "rooms": "floor grey (200,200,200), object footprints by OBJECT_COLOURS, "
            "lowest top first",
            "rooms_rendered": {"reference": len(s_ref), "generated": len(s_gen)},
            "max_rooms": options.max_rooms,
        },
        "features": {**features_protocol(weights, options), **cache_info},
        "objects": {
            "rooms": {"reference": len(rooms_ref), "generated": len(rooms_gen)},
            "objects": {"reference": st_ref["objects"], "generated": st_gen["objects"]},
            "category_kl": "per room category KL(P_ref || P_gen) of object categories, eps "
            f"{labels.KL_EPS}; unweighted mean over room categories with reference objects",
            "outside": f"footprint area outside the room polygon > {OUTSIDE_SHARE:.0%}",
            "object_iou": "per room mean 3D box IoU over object pairs, then mean over rooms "
            "with >= 2 objects",
            "object_overlap": "per room mean over object pairs of footprint intersection area / "
            "smaller footprint area (2D, yaw-rotated boxes), then mean over rooms with >= 2 "
            "objects",
            "outside_raw": f"as outside, on the generated objects before the placement "
            f"clean-up (poses recorded in scene metadata '{RAW_METADATA_KEY}'; dropped objects "
            "counted; scenes without the record as they are)",
            "objects_per_category_error": f"max over the {TOP_ROOM_CATEGORIES} room categories "
            "with most reference rooms of |mean objects/room gen - ref| / ref; "
            "per_room_category gives every category",
        },
    }
    return protocol, metrics, timings
