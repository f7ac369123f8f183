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

Generated scenes are matched to the inputs by ``building.name`` when every input has a distinct
one and every generated scene names one of them, else by file name (folders: file stem, where
``NAME_NNN`` is a sample of input ``NAME``; JSONL: the line number); see :func:`match_samples`.
Several samples of one input are each compared with it.
"""

from __future__ import annotations

import re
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


SAMPLE_SUFFIX = re.compile(r"^(?P<input>.+)_(?P<sample>\d{3,})$")


def distinct_names(items: Sequence[tuple[str, SceneGraph]]) -> list[str] | None:
    """Every scene's ``building.name`` when all are given and distinct, else None."""
    names = [s.building.name for _, s in items]
    if all(names) and len(set(names)) == len(names):
        return names  # type: ignore[return-value]
    return None


def match_samples(
    inputs: Sequence[tuple[str, SceneGraph]], gen: Sequence[tuple[str, SceneGraph]]
) -> tuple[dict[int, list[int]], str, int]:
    """Group the generated scenes by the input each one completes.

    Returns ({input index: [generated indices, file order]}, method, unmatched generated).
    By ``building.name`` when every input has a distinct one and every generated scene names
    one of them (several samples of one input share its name); else by file key
    (:func:`scene_key`), where a generated stem ``NAME_NNN`` (the files
    ``sgpredict complete -k K -o NAME.json`` writes) that is not itself an input key counts as
    a sample of input ``NAME``.
    """
    names = distinct_names(inputs)
    groups: dict[int, list[int]] = {}
    unmatched = 0
    by_name = {} if names is None else {n: i for i, n in enumerate(names)}
    if by_name and all(s.building.name in by_name for _, s in gen):
        for j, (_, s) in enumerate(gen):
            groups.setdefault(by_name[s.building.name], []).append(j)  # type: ignore[index]
        return groups, "building.name", 0
    index = {scene_key(n): i for i, (n, _) in enumerate(inputs)}
    for j, (n, _) in enumerate(gen):
        key = scene_key(n)
        if key not in index:
            m = SAMPLE_SUFFIX.match(key)
            key = m["input"] if m else key
        if key in index:
            groups.setdefault(index[key], []).append(j)
        else:
            unmatched += 1
    return groups, "file name", unmatched


def match_scenes(
    partial: Sequence[tuple[str, SceneGraph]], gen: Sequence[tuple[str, SceneGraph]]
) -> tuple[list[tuple[SceneGraph, SceneGraph]], str, int, int]:
    """(pairs (partial, generated), method, unmatched partial, unmatched generated): every
    generated scene (each sample) paired with its input, as :func:`match_samples` groups them."""
    groups, method, unmatched_g = match_samples(partial, gen)
    pairs = [(partial[i][1], gen[j][1]) for i in sorted(groups) for j in groups[i]]
    return pairs, method, len(partial) - len(groups), unmatched_g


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
