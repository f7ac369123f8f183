"""Groups: dependent objects attached to their anchor after the placement clean-up.

A group step after wall snapping, studied on furnished rooms: each predicted object of a
dependent category (a nightstand, a dining chair, a desk chair) moves to the nearest free spot
of the nearest object of its anchor category in the same room (a double bed, a dining table, a
desk). The relations and the spots are learned from the training split (:func:`group_settings`);
a move that would leave the room or share more than 5 % of a footprint with another object is
refused, observed objects never move, and the raw pose of every moved object is recorded in the
scene metadata as the clean-up records it (``objects_raw``).

Subcommands:

* ``apply TRAIN IN -o OUT [--reach M]``: the group step applied to the furnished scenes of
  ``IN`` (a JSONL set written by ``benchmarks/objects_eval.py``), written to ``OUT``;
* ``gaps TRAIN SETS...``: per learned relation and JSONL set (the reference first), the
  dependent objects with an anchor in their room, the median footprint gap (m) to the nearest
  one and the share within 5 cm of it.

Run: .venv/bin/python -m experiments.objects_groups apply data/synth/train.jsonl \
         runs/val_snap/synth_model.jsonl -o runs/val_groups/synth_model.jsonl --reach 0.5
     .venv/bin/python -m experiments.objects_groups gaps data/synth/train.jsonl \
         runs/val_snap/synth_ref.jsonl runs/val_snap/synth_model.jsonl \
         runs/val_groups/synth_model.jsonl
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections import defaultdict

import numpy as np
import shapely

from sgpredict.io.json import dumps_scene, load_scenes
from sgpredict.objects.placement import (
    INSIDE_TOLERANCE,
    RAW_METADATA_KEY,
    SNAP_OVERLAP,
    corner_offsets,
    merge_raw_records,
    raw_record,
)

#: Share of a category's training objects whose nearest neighbour in the room is of one category
#: from which that category counts as depending on it (a nightstand on its bed).
GROUP_SHARE = 0.5
#: Largest median footprint gap (m) between a dependent object and its anchor in the training
#: split for the relation to be kept.
GROUP_GAP = 0.15
#: Share of a relation's training pairs a spot needs to be kept.
SPOT_SHARE = 0.05
#: Default largest footprint distance (m) from a dependent object to the anchor it attaches to.
GROUP_REACH = 1.5


def _frame(anchor_pos, anchor_yaw: float, position) -> tuple[float, float]:
    """``position`` in the anchor's frame (x along its width, y its front)."""
    dx, dy = position[0] - anchor_pos[0], position[1] - anchor_pos[1]
    c, s = math.cos(anchor_yaw), math.sin(anchor_yaw)
    return c * dx + s * dy, -s * dx + c * dy


def _quarter(yaw: float) -> int:
    """``yaw`` as a whole number of quarter turns, modulo 4."""
    return int(round(yaw / (math.pi / 2))) % 4


def _spot_of(anchor_size, anchor_yaw: float, anchor_pos, size, yaw: float, position):
    """(side, along, gap, quarter) of an object next to an anchor: the anchor edge it faces
    (0: +x, 1: -x, 2: +y front, 3: -y back), its centre along that edge as a share of the free
    run (-1 and 1: flush with the edge's ends), the gap (m) between the two footprints across
    that edge and its yaw relative to the anchor in quarter turns."""
    lx, ly = _frame(anchor_pos, anchor_yaw, position)
    q = _quarter(yaw - anchor_yaw)
    hx, hy = (size[0] / 2, size[1] / 2) if q % 2 == 0 else (size[1] / 2, size[0] / 2)
    ax, ay = anchor_size[0] / 2, anchor_size[1] / 2
    gx, gy = abs(lx) - ax - hx, abs(ly) - ay - hy  # gaps across the x and y edges
    if gx >= gy:
        side, along, run, gap = (0 if lx > 0 else 1), ly, ay - hy, gx
    else:
        side, along, run, gap = (2 if ly > 0 else 3), lx, ax - hx, gy
    t = float(np.clip(along / run, -1.0, 1.0)) if run > 1e-6 else 0.0
    return side, t, float(gap), q


def group_settings(scenes, reach: float = GROUP_REACH) -> dict:
    """The ``groups`` sampling setting of an object-layer checkpoint, learned from ``scenes``
    (the training split): for each dependent category, its anchor category and the spots
    around the anchor where the training data puts it.

    A category depends on another when, for at least :data:`GROUP_SHARE` of its objects, the
    nearest object of the room (footprint distance) is of that category, the median gap to it is
    at most :data:`GROUP_GAP` and that category's median footprint is larger. A spot is a
    (side, along, gap, quarter) of :func:`_spot_of` kept with the pairs' median along share and
    gap, when it holds at least :data:`SPOT_SHARE` of the pairs (along rounded to halves)."""
    nearest: dict[str, list[tuple[str, float]]] = {}
    areas: dict[str, list[float]] = {}
    pairs: dict[tuple[str, str], list] = {}
    for scene in scenes:
        by_room: dict[str, list] = {}
        for obj in scene.objects:
            if obj.label != "ceiling_lamp":
                by_room.setdefault(obj.room, []).append(obj)
        for objs in by_room.values():
            feet = [
                shapely.Polygon(corner_offsets(o.size, o.yaw) + np.asarray(o.position[:2]))
                for o in objs
            ]
            for i, o in enumerate(objs):
                areas.setdefault(o.label, []).append(feet[i].area)
                best, bj = math.inf, -1
                for j, f in enumerate(feet):
                    if j != i and objs[j].label != o.label:
                        d = feet[i].distance(f)
                        if d < best:
                            best, bj = d, j
                if bj < 0:
                    continue
                a = objs[bj]
                nearest.setdefault(o.label, []).append((a.label, best))
                spot = _spot_of(a.size, a.yaw, a.position, o.size, o.yaw, o.position)
                pairs.setdefault((o.label, a.label), []).append(spot)
    median_area = {k: float(np.median(v)) for k, v in areas.items()}
    relations: dict[str, dict] = {}
    for label, near in sorted(nearest.items()):
        counts: dict[str, int] = {}
        for a, _ in near:
            counts[a] = counts.get(a, 0) + 1
        anchor = max(sorted(counts), key=lambda k: counts[k])
        if counts[anchor] < GROUP_SHARE * len(near):
            continue
        gaps = [d for a, d in near if a == anchor]
        if float(np.median(gaps)) > GROUP_GAP or median_area[anchor] <= median_area[label]:
            continue
        spots: dict[tuple[int, float, int], list] = {}
        for side, t, gap, q in pairs[(label, anchor)]:
            spots.setdefault((side, round(t * 2) / 2, q), []).append((t, gap))
        n = len(pairs[(label, anchor)])
        kept = [
            {
                "side": side,
                "along": float(np.median([t for t, _ in v])),
                "gap": max(float(np.median([g for _, g in v])), 0.0),
                "quarter": q,
                "share": len(v) / n,
            }
            for (side, _, q), v in sorted(spots.items(), key=lambda kv: -len(kv[1]))
            if len(v) >= SPOT_SHARE * n
        ]
        relations[label] = {"anchor": anchor, "spots": kept}
    # an anchor is never itself attached to another object
    relations = {k: v for k, v in relations.items() if v["anchor"] not in relations}
    return {"relations": relations, "reach": float(reach)}


def spot_pose(anchor_pos, anchor_size, anchor_yaw: float, size, spot: dict):
    """The (x, y, yaw) of an object of ``size`` at ``spot`` (a :func:`group_settings` spot)
    of an anchor."""
    q = int(spot["quarter"])
    hx, hy = (size[0] / 2, size[1] / 2) if q % 2 == 0 else (size[1] / 2, size[0] / 2)
    ax, ay = anchor_size[0] / 2, anchor_size[1] / 2
    side, t, gap = int(spot["side"]), float(spot["along"]), float(spot["gap"])
    if side in (0, 1):
        lx = (1 if side == 0 else -1) * (ax + gap + hx)
        ly = t * max(ay - hy, 0.0)
    else:
        ly = (1 if side == 2 else -1) * (ay + gap + hy)
        lx = t * max(ax - hx, 0.0)
    c, s = math.cos(anchor_yaw), math.sin(anchor_yaw)
    x = anchor_pos[0] + c * lx - s * ly
    y = anchor_pos[1] + s * lx + c * ly
    yaw = anchor_yaw + q * math.pi / 2
    return float(x), float(y), math.atan2(math.sin(yaw), math.cos(yaw))


def attach_to_anchor(
    room: shapely.Geometry,
    position: tuple[float, float, float],
    size: tuple[float, float, float],
    yaw: float,
    anchor: tuple[tuple[float, float, float], tuple[float, float, float], float],
    spots: list[dict],
    obstacles: list[shapely.Geometry] = (),
) -> tuple[tuple[float, float, float], float] | None:
    """The pose (position, yaw) of a dependent object moved to the nearest of ``spots`` around
    ``anchor`` (position, size, yaw) whose footprint lies inside ``room`` (at most
    :data:`INSIDE_TOLERANCE` outside) and shares at most :data:`SNAP_OVERLAP` of the smaller
    footprint with each of ``obstacles`` (the anchor is always one), or None when none does."""
    a_pos, a_size, a_yaw = anchor
    a_foot = shapely.Polygon(corner_offsets(a_size, a_yaw) + np.asarray(a_pos[:2], dtype=float))
    poses = [spot_pose(a_pos, a_size, a_yaw, size, s) for s in spots]
    poses.sort(key=lambda p: math.hypot(p[0] - position[0], p[1] - position[1]))
    for x, y, new_yaw in poses:
        moved = shapely.Polygon(corner_offsets(size, new_yaw) + np.array([x, y]))
        if moved.difference(room).area > INSIDE_TOLERANCE * moved.area:
            continue
        if any(
            moved.intersection(g).area > SNAP_OVERLAP * min(moved.area, g.area)
            for g in [a_foot, *obstacles]
            if g.area > 0
        ):
            continue
        return (x, y, float(position[2])), new_yaw
    return None


#: Distance (m) from a spot within which a dependent object counts as already there.
AT_SPOT = 0.02


def group_pairs(poly, pairs: list, groups: dict, observed=()) -> list:
    """The group pass of :func:`fit_decoded_pairs`: ``pairs`` (raw, cleaned) with each cleaned
    object of a dependent category of ``groups["relations"]`` moved to the nearest free spot
    (:func:`attach_to_anchor`) of the nearest object of its anchor
    category in the room (observed or predicted, footprint within ``groups["reach"]`` m).

    Dependents are attached nearest their anchor first; a move that would leave the room or
    share more than 5 % of a footprint with another object is refused (the object stays where
    it is). Observed objects never move."""
    relations = groups["relations"]
    reach = float(groups.get("reach", 1.5))

    def foot(position, size, yaw) -> shapely.Polygon:
        return shapely.Polygon(corner_offsets(size, yaw) + np.asarray(position[:2]))

    objs = [(o.label, tuple(o.position), tuple(o.size), o.yaw) for o in observed]
    objs += [p for _, p in pairs]  # index len(observed) + j: predicted object j
    feet = [None if p is None or p[0] == "ceiling_lamp" else foot(*p[1:]) for p in objs]
    base = len(observed)
    todo = []
    for j, (_, placed) in enumerate(pairs):
        if placed is None or placed[0] not in relations or feet[base + j] is None:
            continue
        anchor = relations[placed[0]]["anchor"]
        near = [
            (feet[base + j].distance(feet[i]), i)
            for i, o in enumerate(objs)
            if o is not None and o[0] == anchor and feet[i] is not None
        ]
        if near:
            d, i = min(near)
            if d <= reach:
                todo.append((d, j, i))
    out = list(pairs)
    for _, j, i in sorted(todo):
        raw, (label, position, size, yaw) = out[j]
        _, a_pos, a_size, a_yaw = objs[i]
        spots = relations[label]["spots"]
        k = base + j
        others = [f for n, f in enumerate(feet) if n not in (k, i) and f is not None]
        new = attach_to_anchor(poly, position, size, yaw, (a_pos, a_size, a_yaw), spots, others)
        if new is None:
            continue
        if math.hypot(new[0][0] - position[0], new[0][1] - position[1]) <= AT_SPOT:
            continue  # already there
        out[j] = (raw, (label, new[0], size, new[1]))
        objs[k] = out[j][1]
        feet[k] = foot(new[0], size, new[1])
    return out


#: Footprint gap (m) up to which a dependent object counts as at its anchor.
AT_ANCHOR = 0.05


def anchor_gaps(path: str, relations: dict) -> dict[str, list[float]]:
    """Per dependent category: the footprint gap (m) of each of its objects in ``path`` to the
    nearest object of its anchor category in the same room."""
    out: dict[str, list[float]] = defaultdict(list)
    for _, scene in load_scenes(path):
        by_room: dict[str, list] = defaultdict(list)
        for o in scene.objects:
            by_room[o.room].append(o)
        for objs in by_room.values():
            feet = [
                shapely.Polygon(corner_offsets(o.size, o.yaw) + np.asarray(o.position[:2]))
                for o in objs
            ]
            for i, o in enumerate(objs):
                rel = relations.get(o.label)
                if rel is None:
                    continue
                gaps = [feet[i].distance(feet[j]) for j, a in enumerate(objs)
                        if a.label == rel["anchor"]]  # fmt: skip
                if gaps:
                    out[o.label].append(min(gaps))
    return out


def apply_groups(scene, groups: dict):
    """``scene`` with the group step applied to the predicted objects of every room (observed
    objects are anchors and obstacles, never moved); raw poses of moved objects recorded."""
    scene = scene.model_copy(deep=True)
    rooms = scene.room_by_id()
    moved: dict = {}
    for room_id, room in rooms.items():
        objs = [o for o in scene.objects if o.room == room_id]
        if not objs:
            continue
        poly = shapely.Polygon(room.polygon)
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
        observed = [o for o in objs if o.status != "predicted"]
        predicted = [o for o in objs if o.status == "predicted"]
        decoded = [(o.label, tuple(o.position), tuple(o.size), o.yaw) for o in predicted]
        out = group_pairs(poly, [(d, d) for d in decoded], groups, observed)
        for o, (raw, placed) in zip(predicted, out, strict=True):
            if placed[1] != raw[1] or placed[3] != raw[3]:
                moved[o.id] = (raw[1], raw[3])
                o.position, o.yaw = placed[1], placed[3]
    if moved:
        meta = scene.metadata
        meta[RAW_METADATA_KEY] = merge_raw_records(
            meta.get(RAW_METADATA_KEY), raw_record(moved, [])
        )
    return scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    ap = sub.add_parser("apply", help="the group step applied to a furnished JSONL set")
    ap.add_argument("train", help="training split JSONL (the relations are learned there)")
    ap.add_argument("input", help="furnished JSONL set")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--reach", type=float, default=GROUP_REACH)
    gp = sub.add_parser("gaps", help="dependent-to-anchor gaps per set")
    gp.add_argument("train", help="training split JSONL (the relations are learned there)")
    gp.add_argument("sets", nargs="+", help="JSONL sets: the reference first")
    args = parser.parse_args()
    groups = group_settings([s for _, s in load_scenes(args.train)])
    relations = groups["relations"]
    print("relations:", ", ".join(f"{k} -> {v['anchor']}" for k, v in relations.items()),
          file=sys.stderr)  # fmt: skip
    if args.cmd == "apply":
        groups["reach"] = args.reach
        tmp = args.out + ".tmp"
        n = 0
        with open(tmp, "w") as fh:
            for _, scene in load_scenes(args.input):
                fh.write(dumps_scene(apply_groups(scene, groups), indent=None))
                n += 1
        os.replace(tmp, args.out)
        print(f"{n} scenes -> {args.out}", file=sys.stderr)
        return
    for path in args.sets:
        gaps = anchor_gaps(path, relations)
        print(path)
        for label in relations:
            v = np.asarray(gaps.get(label, []))
            if v.size:
                print(
                    f"    {label}: n={v.size} median {np.median(v):.3f} m, "
                    f"{100 * np.mean(v <= AT_ANCHOR):.0f} % within 5 cm"
                )


if __name__ == "__main__":
    main()
