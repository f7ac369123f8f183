"""Completion consistency (``evaluate --partial DIR``): does a completion respect what was seen?

Each generated scene is matched to the partial input it was completed from, and rooms are
matched by id (a completed partial room keeps its id; its status becomes ``predicted``):

* observed rooms preserved: share of the input's ``observed`` rooms that reappear with the same
  label (when the input gives one) and a polygon of IoU >= 0.99 with the input polygon (a
  missing room is not preserved);
* partial-room coverage: for each input ``partial`` room, the share of its observed area (the
  input polygon) covered by the generated room of the same id,
  ``area(P_seen & P_pred) / area(P_seen)`` (0 when the room is missing); reported as the mean and
  as the share of partial rooms covered to >= 99 %;
* overlap with observed space: for each generated room, the share of its area lying inside the
  observed space of the *other* rooms (the union of the input polygons of observed and partial
  rooms with a different id); reported as the mean over generated rooms (%), and as the share
  of generated rooms with more than 1 % of their area there.

Scenes are matched by file name (folders: file stem; JSONL: the line number), unless both
sets give every scene a distinct ``building.name``, which is then used.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import shapely

from ..geometry.polygons import iou
from ..schema import SceneGraph

PRESERVED_IOU = 0.99
COVERED = 0.99
OVERLAP_FLAG = 0.01


def scene_key(name: str) -> str:
    """File-based key of a loaded scene: the file stem, or ``#LINE`` for a JSONL line."""
    head, sep, tail = name.rpartition(":")
    if sep and tail.isdigit() and head.endswith(".jsonl"):
        return f"#{tail}"
    return Path(name).stem


def match_scenes(
    partial: Sequence[tuple[str, SceneGraph]], gen: Sequence[tuple[str, SceneGraph]]
) -> tuple[list[tuple[SceneGraph, SceneGraph]], str, int, int]:
    """(pairs (partial, generated), method, unmatched partial, unmatched generated)."""

    def names(items: Sequence[tuple[str, SceneGraph]]) -> list[str | None]:
        return [s.building.name for _, s in items]

    pn, gn = names(partial), names(gen)
    if all(pn) and all(gn) and len(set(pn)) == len(pn) and len(set(gn)) == len(gn):
        keys_p, keys_g, method = pn, gn, "building.name"
    else:
        keys_p = [scene_key(n) for n, _ in partial]
        keys_g = [scene_key(n) for n, _ in gen]
        method = "file name"
    by_key = {k: s for k, (_, s) in zip(keys_p, partial, strict=True)}
    pairs = []
    matched = set()
    for k, (_, s) in zip(keys_g, gen, strict=True):
        if k in by_key and k not in matched:
            pairs.append((by_key[k], s))
            matched.add(k)
    return pairs, method, len(partial) - len(matched), len(gen) - len(pairs)


def _geom(polygon) -> Any:
    return shapely.make_valid(shapely.Polygon(polygon))


def evaluate_partial(
    partial: Sequence[tuple[str, SceneGraph]], gen: Sequence[tuple[str, SceneGraph]]
) -> dict[str, Any]:
    """The completion-consistency block of the report."""
    pairs, method, unmatched_p, unmatched_g = match_scenes(partial, gen)
    n_obs = n_preserved = 0
    coverages: list[float] = []
    overlaps: list[float] = []
    for inp, out in pairs:
        out_rooms = out.room_by_id()
        seen = {r.id: _geom(r.polygon) for r in inp.rooms if r.status in ("observed", "partial")}
        for room in inp.rooms:
            got = out_rooms.get(room.id)
            if room.status == "observed":
                n_obs += 1
                if (
                    got is not None
                    and (room.label is None or got.label == room.label)
                    and iou(room.polygon, got.polygon) >= PRESERVED_IOU
                ):
                    n_preserved += 1
            elif room.status == "partial":
                if got is None:
                    coverages.append(0.0)
                    continue
                a = seen[room.id]
                covered = a.intersection(_geom(got.polygon)).area
                coverages.append(float(covered / a.area) if a.area > 0 else 0.0)
        for room in out.rooms:
            if room.status != "predicted":  # observed rooms are the input itself
                continue
            g = _geom(room.polygon)
            if g.area <= 0:
                continue
            others = [geom for rid, geom in seen.items() if rid != room.id]
            if not others:
                overlaps.append(0.0)
                continue
            inside = g.intersection(shapely.union_all(others)).area
            overlaps.append(float(inside / g.area))

    def share(num: int, den: int) -> float | None:
        return None if den == 0 else num / den

    def mean(xs: list[float]) -> float | None:
        return None if not xs else float(sum(xs) / len(xs))

    return {
        "matching": method,
        "matched_scenes": len(pairs),
        "unmatched_partial_scenes": unmatched_p,
        "unmatched_generated_scenes": unmatched_g,
        "observed_rooms": n_obs,
        "observed_rooms_preserved": share(n_preserved, n_obs),
        "preserved_rule": f"same id, same label (if known), polygon IoU >= {PRESERVED_IOU}",
        "partial_rooms": len(coverages),
        "partial_coverage_mean": mean(coverages),
        "partial_rooms_covered_99": share(sum(c >= COVERED for c in coverages), len(coverages)),
        "generated_rooms": len(overlaps),
        "overlap_with_observed_mean": mean(overlaps),
        "overlap_with_observed_mean_percent": None
        if not overlaps
        else 100.0 * float(sum(overlaps) / len(overlaps)),
        "generated_rooms_overlapping_1pct": share(
            sum(o > OVERLAP_FLAG for o in overlaps), len(overlaps)
        ),
    }
