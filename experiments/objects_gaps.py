"""Where furnished rooms differ from real ones: a per-attribute comparison of object sets.

Reads the JSONL sets written by ``benchmarks/objects_eval.py`` (``synth_ref.jsonl`` and one or
more generated sets of the same rooms) and prints, for the reference and each generated set:

* objects per room, and the total variation distance between the object-category frequencies
  of reference and set, per room category (weighted by the reference's rooms);
* sizes: per object category, the mean |median size difference| over (sx, sy, sz), metres;
* walls: per object, the gap (m) between its floor footprint and the nearest wall (0 when it
  pokes through), the share "against a wall" (gap <= 0.05 m), and for those the share whose
  front (local +y) faces into the room (within 15 degrees of the nearest wall's inward normal)
  and the share with the *back* on the wall; per object category the share against a wall;
* yaw: share of objects whose yaw is within 5 degrees of the room's wall directions;
* co-occurrence: mean |difference| over object-category pairs of the share of rooms (per room
  category) holding both, weighted by the reference's rooms.

Run: .venv/bin/python -m experiments.objects_gaps runs/val_base/synth_ref.jsonl \
     runs/val_base/synth_model.jsonl runs/val_base/synth_baseline.jsonl [--raw] [--per-category]
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

import numpy as np
import shapely

from sgpredict.io.json import load_scenes
from sgpredict.metrics.objects import object_rooms, raw_scene
from sgpredict.objects.placement import corner_offsets, wall_direction
from sgpredict.vocab import OBJECT_INDEX, OBJECT_LABELS

#: Footprint-to-wall gap (m) up to which an object counts as standing against a wall.
AGAINST = 0.05
#: Angle (degrees) within which an object's front counts as facing the wall's inward normal.
FACING = 15.0


def wall_pose(room, obj) -> tuple[float, bool, bool]:
    """(gap to the nearest wall in m, front faces into the room, back is on that wall)."""
    poly = shapely.Polygon(room.polygon)
    ring = poly.exterior
    corners = corner_offsets(obj.size, obj.yaw) + np.asarray(obj.position[:2])  # (4, 2)
    foot = shapely.Polygon(corners)
    gap = 0.0 if not poly.contains(foot) else float(ring.distance(foot))
    # nearest wall edge to the footprint and its inward normal
    pts = np.asarray(ring.coords)  # (V + 1, 2)
    best, normal = math.inf, (0.0, 0.0)
    orient = 1.0 if poly.exterior.is_ccw else -1.0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        seg = shapely.LineString([a, b])
        d = seg.distance(foot)
        if d < best:
            ux, uy = (b - a) / max(np.hypot(*(b - a)), 1e-9)
            best, normal = d, (-uy * orient, ux * orient)
    front = (-math.sin(obj.yaw), math.cos(obj.yaw))
    cos = front[0] * normal[0] + front[1] * normal[1]
    faces = cos >= math.cos(math.radians(FACING))
    # back edge midpoint (local -y side) close to the wall
    back = np.asarray(obj.position[:2]) - 0.5 * obj.size[1] * np.asarray(front)
    back_on = ring.distance(shapely.Point(back)) <= AGAINST + 1e-6
    return gap, bool(faces), bool(back_on)


def yaw_aligned(room, obj, tol_deg: float = 5.0) -> bool:
    wall = wall_direction(np.asarray(room.polygon, dtype=np.float64))
    k = (obj.yaw - wall) / (math.pi / 2)
    return abs(k - round(k)) * 90.0 <= tol_deg


def stats(rooms) -> dict:
    per_cat: dict[str, np.ndarray] = defaultdict(lambda: np.zeros(len(OBJECT_LABELS)))
    n_rooms: dict[str, int] = defaultdict(int)
    pairs: dict[str, np.ndarray] = defaultdict(
        lambda: np.zeros((len(OBJECT_LABELS), len(OBJECT_LABELS)))
    )
    sizes: dict[str, list] = defaultdict(list)
    gaps, faces, backs, aligned, labels = [], [], [], [], []
    counts = []
    for room, objs in rooms:
        n_rooms[room.label] += 1
        counts.append(len(objs))
        have = np.zeros(len(OBJECT_LABELS), dtype=bool)
        for o in objs:
            i = OBJECT_INDEX[o.label]
            per_cat[room.label][i] += 1
            have[i] = True
            sizes[o.label].append(o.size)
            if o.label == "ceiling_lamp":
                continue  # hangs from the ceiling: no wall relation
            g, f, b = wall_pose(room, o)
            gaps.append(g)
            faces.append(f)
            backs.append(b)
            aligned.append(yaw_aligned(room, o))
            labels.append(o.label)
        pairs[room.label] += np.outer(have, have)
    return {
        "per_cat": dict(per_cat),
        "n_rooms": dict(n_rooms),
        "pairs": dict(pairs),
        "sizes": {k: np.asarray(v) for k, v in sizes.items()},
        "gaps": np.asarray(gaps),
        "faces": np.asarray(faces),
        "backs": np.asarray(backs),
        "aligned": np.asarray(aligned),
        "labels": np.asarray(labels),
        "objects_per_room": float(np.mean(counts)) if counts else 0.0,
    }


def compare(ref: dict, gen: dict) -> dict:
    tv, w = 0.0, 0
    for cat, n in ref["n_rooms"].items():
        p = ref["per_cat"].get(cat)
        q = gen["per_cat"].get(cat)
        if p is None or p.sum() == 0:
            continue
        pn = p / p.sum()
        qn = q / q.sum() if q is not None and q.sum() > 0 else np.zeros_like(pn)
        tv += n * 0.5 * np.abs(pn - qn).sum()
        w += n
    size_err = []
    for lab, s in ref["sizes"].items():
        g = gen["sizes"].get(lab)
        if g is None or len(s) < 5 or len(g) < 5:
            continue
        size_err.append(np.abs(np.median(s, 0) - np.median(g, 0)).mean())
    co, cw = 0.0, 0
    for cat, n in ref["n_rooms"].items():
        p = ref["pairs"].get(cat, 0) / n
        m = gen["n_rooms"].get(cat, 0)
        q = gen["pairs"].get(cat, 0) / m if m else np.zeros_like(p)
        iu = np.triu_indices(len(OBJECT_LABELS), 1)
        co += n * np.abs(p - q)[iu].mean()
        cw += n
    return {
        "category_tv": tv / max(w, 1),
        "size_err": float(np.mean(size_err)) if size_err else float("nan"),
        "cooc": co / max(cw, 1),
    }


def wall_summary(s: dict) -> dict:
    against = s["gaps"] <= AGAINST
    return {
        "gap_median": float(np.median(s["gaps"])),
        "against": float(against.mean()),
        "faces": float(s["faces"][against].mean()) if against.any() else float("nan"),
        "back_on": float(s["backs"].mean()),
        "aligned": float(s["aligned"].mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ref")
    parser.add_argument("gen", nargs="+")
    parser.add_argument("--raw", action="store_true", help="also the pre-clean-up poses")
    parser.add_argument("--per-category", action="store_true", help="wall share per category")
    args = parser.parse_args()
    ref = stats(object_rooms([s for _, s in load_scenes(args.ref)]))
    sets = {"reference": ref}
    for path in args.gen:
        scenes = [s for _, s in load_scenes(path)]
        sets[path] = stats(object_rooms(scenes))
        if args.raw:
            sets[path + " (raw)"] = stats(object_rooms([raw_scene(s) for s in scenes]))
    head = (
        f"{'set':48s} {'obj/room':>8s} {'cat TV':>7s} {'size m':>7s} {'co-occ':>7s} "
        f"{'gap med':>7s} {'at wall':>7s} {'faces in':>8s} {'back on':>7s} {'yaw sq':>7s}"
    )
    print(head)
    for name, s in sets.items():
        c = compare(ref, s)
        w = wall_summary(s)
        print(
            f"{name[-48:]:48s} {s['objects_per_room']:8.2f} {c['category_tv']:7.3f} "
            f"{c['size_err']:7.3f} {c['cooc']:7.4f} {w['gap_median']:7.3f} "
            f"{100 * w['against']:6.1f}% {100 * w['faces']:7.1f}% {100 * w['back_on']:6.1f}% "
            f"{100 * w['aligned']:6.1f}%"
        )
    if args.per_category:
        names = list(sets)
        print("\nshare against a wall (gap <= 0.05 m), per object category (ref count)")
        print(f"{'category':18s} {'n':>5s} " + " ".join(f"{n[-16:]:>16s}" for n in names))
        for lab in sorted(set(ref["labels"]), key=lambda x: -(ref["labels"] == x).sum()):
            row = []
            for n in names:
                s = sets[n]
                m = s["labels"] == lab
                row.append(f"{100 * (s['gaps'][m] <= AGAINST).mean():15.1f}%" if m.any() else
                           f"{'-':>16s}")  # fmt: skip
            print(f"{lab:18s} {(ref['labels'] == lab).sum():5d} " + " ".join(row))


if __name__ == "__main__":
    main()
