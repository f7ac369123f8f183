"""From a sample of the room diffusion to rooms and connections (before and after clean-up).

:class:`SlotDecoder` turns each non-empty slot of a :class:`~sgpredict.rooms.model.SampleOutput`
into a room: shape code -> boundary points (the shape decoder) -> polygon (the post-processing
``to_polygon``: outlier removal, TSP ordering, RDP, and for Manhattan data the axis-aligned
projection), and the sampled edges into connections. It builds the :class:`Layout` of a sample,
runs the clean-up steps (:mod:`sgpredict.rooms.cleanup`) on it and assembles the rooms and
connections of the result.

A completion keeps the input: observed rooms are copied (only a null label is filled in with
the predicted category); a partial room becomes the union of its decoded completion with its
seen polygon (kept out of the other input rooms when the steps :class:`Clip` the observed
space); input connections stay. New rooms get ids ``pred_<k>``, status ``predicted``; a slot
whose decoded polygon fails the post-processing is dropped and listed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from ..geometry.polygons import clean_polygon, to_shapely
from ..geometry.postprocess import PostprocessSettings, points_to_polygon
from ..schema import Connection, Room, SceneGraph
from . import cleanup
from .conditioning import Prepared, covering_union
from .encoding import (
    CENTRE_SCALE,
    EMPTY_LABEL,
    NUM_LABEL_CLASSES,
    ShapeCodecLike,
    label_name,
    symmetric_from_upper,
)
from .model import SampleOutput

ToPolygon = Callable[[np.ndarray], np.ndarray | None]


def postprocess_to_polygon(
    manhattan: bool, settings: PostprocessSettings | None = None
) -> ToPolygon:
    """The project's post-processing (``geometry.postprocess.points_to_polygon``, with
    ``settings`` or the defaults) as a function of a decoded point cloud (P, 2) returning a
    polygon (V, 2) or None when it fails."""

    def convert(points: np.ndarray) -> np.ndarray | None:
        try:
            result = points_to_polygon(
                np.asarray(points, dtype=np.float64), manhattan=manhattan, settings=settings
            )
        except (ValueError, RuntimeError):
            return None
        if not getattr(result, "ok", False) or result.polygon is None:
            return None
        return clean_polygon(result.polygon)

    return convert


def _points(p: np.ndarray) -> list[tuple[float, float]]:
    return [tuple(map(float, q)) for q in p]


@dataclass
class Decoded:
    """The rooms, connections and dropped slots of one decoded sample."""

    rooms: list[Room]
    connections: list[Connection]
    dropped: list[dict]


@dataclass
class SlotDecoder:
    """Decodes the slots of samples with shape ``codec`` and post-processing ``to_polygon``."""

    codec: ShapeCodecLike
    to_polygon: ToPolygon
    max_rooms: int

    def points(self, out: SampleOutput, k: int, slots: list[int], origin: np.ndarray):
        """Decoded boundary points (len(slots), P, 2) of sample k's slots, scene frame (m)."""
        if not slots:
            return np.zeros((0, 0, 2))
        geom = out.geometry[k, slots].float().cpu()  # (M, G)
        pts = self.codec.decode(geom[:, 2:]).detach().cpu().numpy()  # (M, P, 2)
        centres = geom[:, :2].numpy() * CENTRE_SCALE + origin[None, :]  # (M, 2)
        return pts + centres[:, None, :]

    def footprint_estimates(
        self, scene: SceneGraph, prep: Prepared, out: SampleOutput, rows: Sequence[int]
    ) -> list[BaseGeometry]:
        """A quick footprint of each of completion samples ``rows`` of ``out``, before any
        decoding or clean-up: the input's rooms with the box (2nd to 98th percentile) of the
        decoded boundary of every non-empty new slot and of every input room that is not
        fully observed. For choosing among candidates
        (:func:`sgpredict.rooms.candidates.footprint_agreement_candidate`)."""
        n_in = len(scene.rooms)
        seen = shapely.union_all(
            [to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0) for r in scene.rooms]
        )
        estimates = []
        for k in rows:
            labels = out.labels[k].tolist()
            slots = [
                i
                for i in range(self.max_rooms)
                if (i < n_in and prep.status[i] != "observed")
                or (i >= n_in and labels[i] != EMPTY_LABEL)
            ]
            points = self.points(out, k, slots, prep.origin)  # (M, P, 2)
            if len(slots):
                lo = np.percentile(points, 2, axis=1)  # (M, 2)
                hi = np.percentile(points, 98, axis=1)
                boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
                estimates.append(shapely.union_all([seen, *boxes]))
            else:
                estimates.append(seen)
        return estimates

    def _new_layout(
        self, out: SampleOutput, k: int, origin: np.ndarray, fixed: list[np.ndarray]
    ) -> cleanup.Layout:
        """The layout of sample ``k``: the ``fixed`` input rooms (slots 0..), then one new room
        per non-empty free slot whose polygon the post-processing accepts."""
        labels = out.labels[k].tolist()
        slots = [
            i for i in range(len(fixed), self.max_rooms) if labels[i] != EMPTY_LABEL
        ]  # the free slots follow the input's
        points = self.points(out, k, slots, origin)
        layout = cleanup.Layout(
            polygons=list(fixed),
            fixed=[True] * len(fixed),
            slots=list(range(len(fixed))),
            labels=[None] * len(fixed),
            sampled=out.edges[k].cpu().numpy().copy(),
            scores=out.edge_scores[k].cpu().numpy(),
            edges=out.edges[k].cpu().numpy().copy(),
        )
        for j, i in enumerate(slots):
            poly = self.to_polygon(points[j])
            label = label_name(labels[i])
            if poly is None:
                layout.dropped.append(
                    {"slot": i, "label": label, "reason": "post-processing failed"}
                )
                continue
            layout.polygons.append(poly)
            layout.fixed.append(False)
            layout.slots.append(i)
            layout.labels.append(label)
        return layout

    def _assemble(
        self,
        layout: cleanup.Layout,
        fixed_rooms: list[Room],
        connections: list[Connection],
        taken: set[str],
    ) -> tuple[list[Room], list[Connection]]:
        rooms = list(fixed_rooms)
        slot_room = {i: r.id for i, r in enumerate(fixed_rooms)}
        counter = 0
        for poly, slot, label, fixed in zip(
            layout.polygons, layout.slots, layout.labels, layout.fixed, strict=True
        ):
            if fixed:
                continue
            while f"pred_{counter}" in taken:
                counter += 1
            rid = f"pred_{counter}"
            taken.add(rid)
            rooms.append(Room(id=rid, label=label, polygon=_points(poly), status="predicted"))
            slot_room[slot] = rid
        conns = list(connections)
        for i, j in [*layout.output_pairs(), *layout.added]:
            conns.append(Connection(source=slot_room[i], target=slot_room[j], status="predicted"))
        return rooms, conns

    def generated(self, out: SampleOutput, k: int, steps: Sequence[cleanup.Step]) -> Decoded:
        """Sample ``k`` of an unconditioned ``out`` cleaned up by ``steps``."""
        layout = self._new_layout(out, k, np.zeros(2), [])
        cleanup.run(steps, layout)
        rooms, conns = self._assemble(layout, [], [], set())
        return Decoded(rooms, conns, layout.dropped)

    def completion(
        self,
        scene: SceneGraph,
        prep: Prepared,
        out: SampleOutput,
        k: int,
        steps: Sequence[cleanup.Step],
        reference: BaseGeometry | None = None,
    ) -> Decoded:
        """Sample ``k`` of ``out``, conditioned on ``scene`` (see :class:`Prepared`), as a
        completion of ``scene`` cleaned up by ``steps`` (``reference``: the input's reference
        footprint, scene frame, for the steps that use one: :attr:`cleanup.Layout.reference`)."""
        clip = cleanup.find(steps, cleanup.Clip)
        keep_out = clip is not None and clip.observed  # the observed space stays free
        each_other = clip is None or clip.each_other
        n_in = len(scene.rooms)
        dropped: list[dict] = []
        partial_slots = [i for i in range(n_in) if prep.status[i] == "partial"]
        partial_points = self.points(out, k, partial_slots, prep.origin)
        partial_pts = {i: partial_points[j] for j, i in enumerate(partial_slots)}
        seen_geoms = [to_shapely(np.asarray(r.polygon, dtype=np.float64)).buffer(0)
                      for r in scene.rooms]  # fmt: skip
        observed = shapely.union_all(seen_geoms) if (keep_out and seen_geoms) else None
        rooms: list[Room] = []
        for i, r in enumerate(scene.rooms):
            label = r.label
            if label is None:
                scores = out.label_scores[k, i, : NUM_LABEL_CLASSES - 1]  # no "empty"
                label = label_name(int(scores.argmax()))
            room = r.model_copy(deep=True)
            room.label = label
            if prep.status[i] != "observed":
                seen = np.asarray(r.polygon, dtype=np.float64)
                poly = self.to_polygon(partial_pts[i])
                if poly is None:
                    dropped.append({"slot": i, "room": r.id, "reason": "kept the seen polygon"})
                others = [g for j, g in enumerate(seen_geoms) if j != i]
                if keep_out and each_other:
                    others += [to_shapely(np.asarray(q.polygon)).buffer(0) for q in rooms]
                avoid = shapely.union_all(others) if others else None
                merged = covering_union(poly, seen, avoid)
                if keep_out and avoid is not None:
                    merged = cleanup.grow_within(merged, seen, avoid)
                room.polygon = _points(merged)
                room.status = "predicted"
                room.observed_polygon = _points(r.polygon)
            rooms.append(room)
        if observed is not None and each_other:
            observed = shapely.union_all(
                [to_shapely(np.asarray(q.polygon)).buffer(0) for q in rooms]
            )
        layout = self._new_layout(
            out, k, prep.origin, [np.asarray(q.polygon, dtype=np.float64) for q in rooms]
        )
        layout.dropped[:0] = dropped
        layout.observed = observed
        layout.reference = reference
        layout.closed = n_in > 0 and all(prep.status[i] == "observed" for i in range(n_in))
        # (N, N) slot pairs whose edge the input fixes (two observed rooms): never added
        layout.known = symmetric_from_upper(prep.known_edges[None], self.max_rooms)[0].numpy()
        index = {r.id: i for i, r in enumerate(scene.rooms)}
        layout.input_pairs = [
            (index[c.source], index[c.target])
            for c in scene.connections
            if c.source in index and c.target in index
        ]
        cleanup.run(steps, layout)
        taken = {r.id for r in scene.rooms} | {o.id for o in scene.objects}
        conns = [c.model_copy(deep=True) for c in scene.connections]
        rooms, conns = self._assemble(layout, rooms, conns, taken)
        return Decoded(rooms, conns, layout.dropped)
