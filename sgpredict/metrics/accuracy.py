"""Accuracy of a completion against the truth (``evaluate --partial DIR --truth DIR``).

The paper's metrics compare distributions; a robot also needs to know how right one prediction
is. Each generated scene is compared with the partial input it was completed from and with
the full scene that input was cut from (its *truth*). Rooms are matched by id: masking keeps
the ids of the rooms it keeps (``sgpredict.data.masking``) and completion keeps the ids of the
input's rooms, so input room ``r``, truth room ``r`` and output room ``r`` are one room. The
rooms of the output whose id is not an input room id are its *new* rooms.

Polygons are made valid (``shapely.make_valid``) and unions are ``shapely.union_all``;
``IoU(A, B) = area(A & B) / area(A | B)``. Per generated scene (one sample of one input):

* ``footprint_iou``: IoU of the union of all output rooms with the union of all true rooms
  (the building outline);
* ``footprint_precision`` and ``footprint_recall``: the two sides of it, the share of the
  output's footprint that lies in the true building and the share of the true building the
  output covers (``area(F & T) / area(F)`` and ``area(F & T) / area(T)``): a completion whose
  rooms reach past the building loses precision, one that stops short loses recall;
* ``unseen_iou``: the footprint IoU restricted to what was not seen: IoU of the output's
  area beyond the observed space, ``(union of output rooms) - O``, with the truly unseen area
  ``U = (union of true rooms) - O``, where ``O`` is the union of the input's room polygons
  (the observed space). The output's area beyond ``O`` is that of its new rooms and of the
  completed parts of its partial rooms. Undefined for an input whose ``U`` is below
  :data:`MIN_AREA` m^2 (nothing left to find);
* ``removed_rooms_iou``: the new rooms alone: IoU of the union of the new rooms with the union
  of the true rooms absent from the input; undefined when no room is absent;
* ``partial_room_iou``: mean over the input's ``partial`` rooms of the IoU of the output room
  with the true room of the same id (0 when the output lacks the room); undefined without a
  partial room;
* ``unknown_label_accuracy``: share of the input's rooms without a label (category hidden)
  whose output room of the same id has the true room's label (a missing room or a missing
  label is wrong); rooms whose true label is unknown too are not counted; undefined without
  such a room;
* ``room_count_error``: number of output rooms minus number of true rooms (signed);
* ``new_rooms``: number of new rooms.

Per input with K samples: the mean over its samples of each figure, and the best of K (the
largest IoU or accuracy, and the count error of the sample with the smallest absolute error,
the first such sample on ties), each figure chosen on its own. The best of K looks at the
truth: it is an upper bound for a K-sample selection, not a selection a robot could make. The
summary of a figure is the mean over the inputs where it is defined (each input weighs the
same), with the number of those inputs. ``input_only`` gives the same figure for the input
itself as the prediction (no completion: footprint = the input's rooms; a partial room = its
seen part), which is what a completion must improve on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import shapely
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..schema import SceneGraph
from .partial import distinct_names, match_samples, scene_key

#: Unseen areas below this (m^2) count as none (rounding slivers along the patch edge).
MIN_AREA = 0.01

IOU_FIGURES = (
    "footprint_iou",
    "footprint_precision",
    "footprint_recall",
    "unseen_iou",
    "removed_rooms_iou",
    "partial_room_iou",
    "unknown_label_accuracy",
)

DEFINITIONS: dict[str, str] = {
    "footprint_iou": "IoU of the union of all output rooms with the union of all true rooms "
    "(building outline)",
    "footprint_precision": "area(F & T) / area(F), F the union of all output rooms, T that "
    "of all true rooms: the share of the output's footprint inside the true building",
    "footprint_recall": "area(F & T) / area(T): the share of the true building the output covers",
    "unseen_iou": "IoU of (union of output rooms) - O with the truly unseen area U = (union "
    "of true rooms) - O, O = union of the input's room polygons (observed space): the output's "
    "new rooms and completed parts of partial rooms against what was not seen; inputs with "
    f"area(U) < {MIN_AREA} m^2 are left out",
    "removed_rooms_iou": "IoU of the union of the new rooms (output ids not in the input) with "
    "the union of the true rooms absent from the input; inputs with no absent room are left "
    "out",
    "partial_room_iou": "per input, mean over its partial rooms of IoU(output room, true room) "
    "matched by id (0 when the output lacks it); inputs without a partial room are left out",
    "unknown_label_accuracy": "per input, share of its rooms with no label whose output room "
    "(same id) has the true room's label (missing room or label = wrong); inputs without such "
    "a room are left out",
    "room_count_error_abs": "|number of output rooms - number of true rooms|",
    "room_count_error_signed": "number of output rooms - number of true rooms",
    "new_rooms": "number of output rooms whose id is not an input room id",
    "aggregation": "per input: mean over its samples; best_of_k: per input the best sample "
    "for that figure alone (largest IoU/accuracy; smallest |count error|, first on ties; an "
    "oracle that looks at the truth); summary: mean over the inputs where the figure is "
    "defined, each input weighing the same",
    "input_only": "the same figure with the input itself as the prediction (no completion)",
    "matching": "rooms by id (masking and completion keep room ids); input to truth by "
    "building.name when both sets give every scene a distinct one, else by file stem / JSONL "
    "line; generated to input as in the completion-consistency block (NAME_NNN = a sample of "
    "NAME)",
}


def _geom(polygon: Sequence[Sequence[float]]) -> BaseGeometry:
    return shapely.make_valid(shapely.Polygon(polygon))


def _union(polygons: Sequence[Sequence[Sequence[float]]]) -> BaseGeometry:
    if not polygons:
        return shapely.Polygon()
    return shapely.make_valid(shapely.union_all([_geom(p) for p in polygons]))


def _iou(a: BaseGeometry, b: BaseGeometry) -> float:
    union = a.union(b).area
    return 0.0 if union <= 1e-12 else float(a.intersection(b).area / union)


def _share(part: BaseGeometry, whole: BaseGeometry) -> float:
    """area(part & whole) / area(part); 0 for an empty ``part``."""
    area = part.area
    return 0.0 if area <= 1e-12 else float(part.intersection(whole).area / area)


def check_truth(partial: SceneGraph, truth: SceneGraph, name: str = "input") -> None:
    """InputError unless every room of ``partial`` is a room of ``truth`` (same id)."""
    true_ids = {r.id for r in truth.rooms}
    missing = [r.id for r in partial.rooms if r.id not in true_ids]
    if missing:
        raise InputError(
            f"{name}: the truth scene has no room {missing[0]!r} of the input "
            "(is it the full scene this input was cut from?)"
        )


def scene_accuracy(
    partial: SceneGraph, output: SceneGraph, truth: SceneGraph
) -> dict[str, float | None]:
    """The accuracy figures of one completion ``output`` of ``partial``, against ``truth``.

    Keys as in the module docstring; a figure that is undefined for this input is None.
    InputError when an input room is not in ``truth``.
    """
    check_truth(partial, truth)
    in_ids = {r.id for r in partial.rooms}
    out_rooms = output.room_by_id()
    true_rooms = truth.room_by_id()
    true_fp = _union([r.polygon for r in truth.rooms])
    seen = _union([r.polygon for r in partial.rooms])
    out_fp = _union([r.polygon for r in output.rooms])
    new = _union([r.polygon for r in output.rooms if r.id not in in_ids])
    unseen = true_fp.difference(seen)
    removed = _union([r.polygon for r in truth.rooms if r.id not in in_ids])

    partial_ious = []
    for room in partial.rooms:
        if room.status != "partial":
            continue
        got = out_rooms.get(room.id)
        true_geom = _geom(true_rooms[room.id].polygon)
        partial_ious.append(0.0 if got is None else _iou(_geom(got.polygon), true_geom))
    labels = []
    for room in partial.rooms:
        true_label = true_rooms[room.id].label
        if room.label is not None or true_label is None:
            continue
        got = out_rooms.get(room.id)
        labels.append(float(got is not None and got.label == true_label))
    n_new = sum(r.id not in in_ids for r in output.rooms)
    return {
        "footprint_iou": _iou(out_fp, true_fp),
        "footprint_precision": _share(out_fp, true_fp),
        "footprint_recall": _share(true_fp, out_fp),
        "unseen_iou": _iou(out_fp.difference(seen), unseen) if unseen.area >= MIN_AREA else None,
        "removed_rooms_iou": _iou(new, removed) if removed.area > 0 else None,
        "partial_room_iou": sum(partial_ious) / len(partial_ious) if partial_ious else None,
        "unknown_label_accuracy": sum(labels) / len(labels) if labels else None,
        "room_count_error": float(len(output.rooms) - len(truth.rooms)),
        "new_rooms": float(n_new),
    }


def input_accuracy(partial: SceneGraph, truth: SceneGraph) -> dict[str, float | None]:
    """:func:`scene_accuracy` of the input itself taken as the prediction (no completion)."""
    return scene_accuracy(partial, partial, truth)


def aggregate_samples(samples: Sequence[dict[str, float | None]]) -> dict[str, Any]:
    """Per-input figures over K samples: ``{figure: mean}`` and ``best_of_k: {figure: best}``."""
    if not samples:
        raise ValueError("no samples")

    def mean(xs: list[float]) -> float:
        return float(sum(xs) / len(xs))

    out: dict[str, Any] = {"samples": len(samples)}
    best: dict[str, float | None] = {}
    for key in (*IOU_FIGURES, "new_rooms"):
        values = [s[key] for s in samples]
        if any(v is None for v in values):
            out[key] = best[key] = None
            continue
        out[key] = mean(values)  # type: ignore[arg-type]
        if key != "new_rooms":
            best[key] = max(values)  # type: ignore[type-var]
    errors = [float(s["room_count_error"]) for s in samples]  # type: ignore[arg-type]
    out["room_count_error_signed"] = mean(errors)
    out["room_count_error_abs"] = mean([abs(e) for e in errors])
    best_error = min(errors, key=abs)  # the first of the smallest |error|
    best["room_count_error_signed"] = best_error
    best["room_count_error_abs"] = abs(best_error)
    out["best_of_k"] = best
    return out


SUMMARY_FIGURES = (*IOU_FIGURES, "room_count_error_abs", "room_count_error_signed", "new_rooms")


def _match_truth(
    inputs: Sequence[tuple[str, SceneGraph]], truth: Sequence[tuple[str, SceneGraph]]
) -> tuple[dict[int, int], str]:
    """{input index: truth index} by building.name (both sets distinct) or file key."""
    pn, tn = distinct_names(inputs), distinct_names(truth)
    if pn is not None and tn is not None:
        keys_i, keys_t, method = pn, tn, "building.name"
    else:
        keys_i = [scene_key(n) for n, _ in inputs]
        keys_t = [scene_key(n) for n, _ in truth]
        method = "file name"
    index = {k: j for j, k in enumerate(keys_t)}
    return {i: index[k] for i, k in enumerate(keys_i) if k in index}, method


def evaluate_accuracy(
    partial: Sequence[tuple[str, SceneGraph]],
    gen: Sequence[tuple[str, SceneGraph]],
    truth: Sequence[tuple[str, SceneGraph]],
    per_input: bool = True,
) -> dict[str, Any]:
    """The accuracy block of the report: every (name, scene) of the three sets; each
    generated scene is a sample of the input it matches (see :data:`DEFINITIONS`)."""
    to_truth, truth_method = _match_truth(partial, truth)
    groups, gen_method, unmatched_gen = match_samples(partial, gen)
    rows: list[dict[str, Any]] = []
    for i in sorted(groups):
        if i not in to_truth:
            continue
        name, inp = partial[i]
        true_scene = truth[to_truth[i]][1]
        check_truth(inp, true_scene, name)  # names the input in the error
        samples = [scene_accuracy(inp, gen[j][1], true_scene) for j in groups[i]]
        row = {"input": scene_key(name), **aggregate_samples(samples)}
        alone = aggregate_samples([input_accuracy(inp, true_scene)])
        row["input_only"] = {k: v for k, v in alone.items() if k not in ("samples", "best_of_k")}
        row["true_rooms"] = len(true_scene.rooms)
        row["input_rooms"] = len(inp.rooms)
        rows.append(row)

    def summary(key: str) -> dict[str, Any]:
        vals = [r[key] for r in rows if r[key] is not None]
        best = [r["best_of_k"][key] for r in rows if r["best_of_k"].get(key) is not None]
        entry: dict[str, Any] = {
            "mean": float(sum(vals) / len(vals)) if vals else None,
            "inputs": len(vals),
        }
        if key != "new_rooms":
            entry["best_of_k"] = float(sum(best) / len(best)) if best else None
        base = [r["input_only"][key] for r in rows if r[key] is not None]
        base = [b for b in base if b is not None]
        entry["input_only"] = float(sum(base) / len(base)) if base else None
        entry["definition"] = DEFINITIONS[key]
        return entry

    k = [r["samples"] for r in rows]
    block: dict[str, Any] = {
        "truth_matching": truth_method,
        "generated_matching": gen_method,
        "inputs": len(partial),
        "evaluated_inputs": len(rows),
        "inputs_without_truth": len(partial) - len(to_truth),
        "inputs_without_output": len(partial) - len(groups),
        "unmatched_generated_scenes": unmatched_gen,
        "samples": sum(k),
        "samples_per_input": {"min": min(k), "max": max(k)} if k else None,
        "true_rooms_mean": float(sum(r["true_rooms"] for r in rows) / len(rows)) if rows else None,
        "input_rooms_mean": float(sum(r["input_rooms"] for r in rows) / len(rows))
        if rows
        else None,
        "figures": {key: summary(key) for key in SUMMARY_FIGURES},
        "min_unseen_area_m2": MIN_AREA,
        "aggregation": DEFINITIONS["aggregation"],
        "input_only": DEFINITIONS["input_only"],
        "matching_rule": DEFINITIONS["matching"],
    }
    if per_input:
        block["per_input"] = rows
    return block
