"""Retrieval completion: the nearest training scene, aligned to what was observed.

The baseline reviewers ask for: instead of generating the unseen part, find the training scene
that best agrees with the observed rooms after a rigid alignment (one of the 4 axis rotations
and a translation), keep the observed rooms, and take the rest of the building from it.

Algorithm, for a partial scene with conditioned rooms ``C`` (status observed or partial):

1. Candidates: the ``max_candidates`` training scenes whose room-label multiset best covers the
   labels of ``C`` (ties broken by closeness of the room count to ``|C|``).
2. Alignment hypotheses: for each rotation ``k * 90 deg`` about the origin and each pairing of an
   anchor room of ``C`` (the largest observed room, else the largest partial one) with a
   candidate room of the same label (any label when the anchor's is unknown), the translation
   that puts the candidate room's centroid on the anchor's centroid (observed anchor) or one
   of the four bounding-box corners on the matching corner (partial anchor: the seen part
   usually contains a corner of the room).
3. Score of a hypothesis: one-to-one greedy matching of ``C`` to the transformed candidate
   rooms with compatible labels; an observed room scores its IoU with its match, a partial
   room the share of its seen area that its match covers. The score is the mean over ``C``.
4. Completion from the best hypotheses (the ``k`` best distinct scenes for ``k`` samples):
   observed rooms are copied unchanged; each partial room becomes the union of its seen part
   and its match (label from the match when unknown); every unmatched candidate room is added
   as ``predicted`` after subtracting the conditioned rooms (pieces under 0.5 m^2 dropped);
   observed connections are kept and the candidate's connections between kept rooms are added
   as ``predicted``.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from ..errors import InputError
from ..geometry.polygons import clean_polygon, hole_free_piece, union_polygons
from ..schema import Connection, Room, SceneGraph
from ..vocab import ROOM_LABELS

MIN_PIECE_AREA = 0.5  # m^2: smaller leftovers of a retrieved room are dropped


@dataclass(frozen=True)
class _IndexedScene:
    rooms: tuple[tuple[str, str, np.ndarray], ...]  # (id, label, polygon (V, 2))
    edges: tuple[tuple[str, str], ...]
    label_counts: np.ndarray  # (17,)


class RetrievalIndex:
    """The room layers of the training scenes, ready for retrieval."""

    def __init__(self, scenes: Iterable[SceneGraph]) -> None:
        self.entries: list[_IndexedScene] = []
        for scene in scenes:
            entry = _entry(
                [(r.id, r.label, r.polygon) for r in scene.rooms if r.label is not None],
                [(e.source, e.target) for e in scene.connections],
            )
            if entry is not None:
                self.entries.append(entry)
        self._finish()

    @classmethod
    def _from_entries(cls, entries: list[_IndexedScene]) -> RetrievalIndex:
        index = cls.__new__(cls)
        index.entries = entries
        index._finish()
        return index

    def _finish(self) -> None:
        if not self.entries:
            raise InputError("retrieval index: no training scene with labelled rooms")
        self.label_counts = np.stack([e.label_counts for e in self.entries])  # (S, 17)
        self.room_counts = self.label_counts.sum(axis=1)  # (S,)

    def __len__(self) -> int:
        return len(self.entries)

    # Persistence: a gzipped JSONL of rooms and connections (small enough to bundle).
    def save(self, path: str | Path) -> None:
        from ..io.files import atomic_write_bytes

        lines = []
        for e in self.entries:
            lines.append(
                json.dumps(
                    {
                        "rooms": [
                            [rid, label, np.round(poly, 3).tolist()] for rid, label, poly in e.rooms
                        ],
                        "edges": [list(p) for p in e.edges],
                    },
                    separators=(",", ":"),
                )
            )
        atomic_write_bytes(path, gzip.compress(("\n".join(lines) + "\n").encode(), mtime=0))

    @classmethod
    def load(cls, path: str | Path) -> RetrievalIndex:
        from ..checkpoints import verify_file

        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: retrieval index not found")
        verify_file(path)
        try:
            text = gzip.decompress(path.read_bytes()).decode()
        except (OSError, EOFError) as exc:
            raise InputError(f"{path}: not a gzipped retrieval index ({exc})") from exc
        # Entries are checked here rather than built as SceneGraphs: the index is read on
        # every completion that selects by footprint, and the schema would take seconds.
        entries = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                raw = json.loads(line)
                rooms = []
                for rid, label, poly in raw["rooms"]:
                    if label not in ROOM_LABELS:
                        raise ValueError(f"unknown room label {label!r}")
                    rooms.append((str(rid), label, poly))
                entry = _entry(rooms, [(str(a), str(b)) for a, b in raw["edges"]])
            except (ValueError, KeyError, TypeError) as exc:
                raise InputError(f"{path}:{lineno}: bad retrieval index entry ({exc})") from exc
            if entry is not None:
                entries.append(entry)
        return cls._from_entries(entries)


class RetrievalReference:
    """The reference footprint of completion's ``footprint`` selection
    (:class:`sgpredict.rooms.candidates.FootprintReference`) from the retrieval index at
    ``path``, read on first use: a generation, or a completion with one candidate, never
    reads it."""

    def __init__(self, path: str | Path, max_candidates: int) -> None:
        self.path = Path(path)
        self.max_candidates = max_candidates
        self._completer: RetrievalCompleter | None = None

    @property
    def loaded(self) -> bool:
        return self._completer is not None

    def _retrieval(self) -> RetrievalCompleter:
        if self._completer is None:
            index = RetrievalIndex.load(self.path)
            self._completer = RetrievalCompleter(index, self.max_candidates)
        return self._completer

    def reference_footprint(self, scene: SceneGraph) -> BaseGeometry | None:
        """:meth:`RetrievalCompleter.reference_footprint` with the index at :attr:`path`."""
        return self._retrieval().reference_footprint(scene)

    def reference_layout(self, scene: SceneGraph) -> ReferenceLayout | None:
        """:meth:`RetrievalCompleter.reference_layout` with the index at :attr:`path`."""
        return self._retrieval().reference_layout(scene)


def _entry(
    rooms: Sequence[tuple[str, str, Sequence[Sequence[float]]]], edges: Sequence[tuple[str, str]]
) -> _IndexedScene | None:
    """An index entry from (id, label, polygon) rooms and (source, target) connections
    (those between listed rooms kept); None without rooms. ValueError for a polygon that is
    not at least 3 finite (x, y) points."""
    kept = []
    for rid, label, poly in rooms:
        points = np.asarray(poly, dtype=np.float64)
        if points.ndim != 2 or points.shape[0] < 3 or points.shape[1] != 2:
            raise ValueError(f"room {rid!r}: a polygon needs at least 3 (x, y) points")
        if not np.isfinite(points).all():
            raise ValueError(f"room {rid!r}: polygon coordinates must be finite")
        kept.append((rid, label, points))
    if not kept:
        return None
    counts = np.zeros(len(ROOM_LABELS))
    for _, label, _ in kept:
        counts[ROOM_LABELS.index(label)] += 1
    ids = {rid for rid, _, _ in kept}
    pairs = tuple((a, b) for a, b in edges if a in ids and b in ids)
    return _IndexedScene(tuple(kept), pairs, counts)


def _rotate(points: np.ndarray, k: int) -> np.ndarray:
    """Rotate (..., 2) points by k * 90 degrees about the origin (exact, no rounding error)."""
    x, y = points[..., 0], points[..., 1]
    for _ in range(k % 4):
        x, y = -y, x
    return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class ReferenceLayout:
    """The best-aligned training layout of a partial scene (metres, the scene's frame): its
    ``rooms`` as (label, polygon (V, 2)), ``matches`` (id of an input room -> index of the
    retrieved room it was matched to) and the ``footprint`` of those rooms together with the
    input's (what :meth:`RetrievalCompleter.reference_footprint` returns)."""

    rooms: tuple[tuple[str, np.ndarray], ...]
    matches: dict[str, int]
    footprint: BaseGeometry


@dataclass
class _Hypothesis:
    score: float
    entry: int
    rotation: int
    offset: np.ndarray  # (2,)
    matches: dict[int, int]  # conditioned room index -> candidate room index


class RetrievalCompleter:
    """Completes partial scenes by aligned retrieval from a :class:`RetrievalIndex` (a
    :class:`sgpredict.rooms.completer.RoomCompleter`)."""

    #: Retrieval takes scenes of any size.
    max_rooms: int | None = None

    def __init__(self, index: RetrievalIndex, max_candidates: int = 120) -> None:
        self.index = index
        self.max_candidates = max_candidates

    # -- retrieval -------------------------------------------------------------------------
    def _candidates(self, labels: list[str | None], exclude: int | None = None) -> np.ndarray:
        want = np.zeros(len(ROOM_LABELS))
        for label in labels:
            if label is not None:
                want[ROOM_LABELS.index(label)] += 1
        covered = np.minimum(self.index.label_counts, want).sum(axis=1)  # (S,)
        closeness = -np.abs(self.index.room_counts - max(len(labels), 1)) * 1e-3
        order = np.lexsort((np.arange(len(covered)), -(covered + closeness)))
        if exclude is not None:
            order = order[order != int(exclude)]
        return order[: self.max_candidates]

    @staticmethod
    def _score(
        cond: list[tuple[str | None, str, Polygon]], cand: list[tuple[str, Polygon]]
    ) -> tuple[float, dict[int, int]]:
        """Mean match quality of conditioned rooms against candidate rooms (greedy 1-1)."""
        cond_geoms = np.array([g for _, _, g in cond], dtype=object)
        cand_geoms = np.array([g for _, g in cand], dtype=object)
        inter = shapely.area(shapely.intersection(cond_geoms[:, None], cand_geoms[None, :]))
        cond_area = shapely.area(cond_geoms)[:, None]  # (M, 1)
        cand_area = shapely.area(cand_geoms)[None, :]  # (1, R)
        quality = np.zeros_like(inter)
        for i, (label, status, _) in enumerate(cond):
            if status == "observed":
                quality[i] = inter[i] / np.maximum(cond_area[i] + cand_area[0] - inter[i], 1e-9)
            else:
                quality[i] = inter[i] / np.maximum(cond_area[i], 1e-9)
            if label is not None:
                quality[i, [c[0] != label for c in cand]] = 0.0
        matches: dict[int, int] = {}
        flat = np.argsort(-quality, axis=None)
        used_c: set[int] = set()
        for f in flat:
            i, j = divmod(int(f), quality.shape[1])
            if quality[i, j] <= 0:
                break
            if i in matches or j in used_c:
                continue
            matches[i] = j
            used_c.add(j)
        score = sum(quality[i, j] for i, j in matches.items()) / len(cond)
        return float(score), matches

    def rank(
        self, scene: SceneGraph, top: int = 1, exclude: int | None = None
    ) -> list[_Hypothesis]:
        """The ``top`` best alignment hypotheses, one per distinct training scene (never entry
        ``exclude``: leave-one-out retrieval for a scene of the index itself)."""
        cond_rooms = [r for r in scene.rooms if r.status in ("observed", "partial")]
        if not cond_rooms:
            raise InputError("retrieval needs at least one observed or partial room")
        cond = [(r.label, r.status, Polygon(r.polygon)) for r in cond_rooms]
        observed = [i for i, r in enumerate(cond_rooms) if r.status == "observed"]
        pool = observed or list(range(len(cond_rooms)))
        anchor = max(pool, key=lambda i: cond[i][2].area)
        a_label, a_status, a_geom = cond[anchor]
        a_centroid = np.array(a_geom.centroid.coords[0])
        a_lo, a_hi = np.array(a_geom.bounds[:2]), np.array(a_geom.bounds[2:])
        best_per_entry: dict[int, _Hypothesis] = {}
        for entry_id in self._candidates([r.label for r in cond_rooms], exclude):
            entry = self.index.entries[int(entry_id)]
            for k in range(4):
                polys = [_rotate(poly, k) for _, _, poly in entry.rooms]
                geoms = [Polygon(p) for p in polys]
                offsets = []
                same_label = [
                    j
                    for j, (_, label, _) in enumerate(entry.rooms)
                    if a_label is None or label == a_label
                ]
                # No room of the anchor's category: anchor on any room (a poorer match).
                for j in same_label or range(len(entry.rooms)):
                    if a_status == "observed":
                        offsets.append(a_centroid - np.array(geoms[j].centroid.coords[0]))
                    else:
                        lo, hi = polys[j].min(axis=0), polys[j].max(axis=0)
                        for cx in (0, 1):
                            for cy in (0, 1):
                                src = np.array([(lo, hi)[cx][0], (lo, hi)[cy][1]])
                                dst = np.array([(a_lo, a_hi)[cx][0], (a_lo, a_hi)[cy][1]])
                                offsets.append(dst - src)
                for off in offsets:
                    moved = [
                        (label, shapely.transform(g, lambda c, o=off: c + o))
                        for (_, label, _), g in zip(entry.rooms, geoms, strict=True)
                    ]
                    score, matches = self._score(cond, moved)
                    current = best_per_entry.get(int(entry_id))
                    if current is None or score > current.score + 1e-12:
                        best_per_entry[int(entry_id)] = _Hypothesis(
                            score, int(entry_id), k, off, matches
                        )
        ranked = sorted(best_per_entry.values(), key=lambda h: (-h.score, h.entry))
        return ranked[:top]

    def reference_layout(
        self, scene: SceneGraph, exclude: int | None = None
    ) -> ReferenceLayout | None:
        """The best-aligned training layout of ``scene`` (:class:`ReferenceLayout`); None when
        the scene has no observed or partial room or no training scene aligns. ``exclude``:
        see :meth:`rank`."""
        cond_rooms = [r for r in scene.rooms if r.status in ("observed", "partial")]
        if not cond_rooms:
            return None
        hyps = self.rank(scene, top=1, exclude=exclude)
        if not hyps:
            return None
        hyp = hyps[0]
        entry = self.index.entries[hyp.entry]
        polys = [_rotate(poly, hyp.rotation) + hyp.offset for _, _, poly in entry.rooms]
        inputs = [np.asarray(r.polygon, dtype=np.float64) for r in scene.rooms]
        footprint = shapely.make_valid(shapely.union_all([Polygon(p) for p in polys + inputs]))
        return ReferenceLayout(
            rooms=tuple((label, p) for (_, label, _), p in zip(entry.rooms, polys, strict=True)),
            matches={cond_rooms[i].id: j for i, j in hyp.matches.items()},
            footprint=footprint,
        )

    def reference_footprint(self, scene: SceneGraph) -> BaseGeometry | None:
        """The footprint of the best-aligned training scene together with the rooms of
        ``scene`` (metres, the scene's frame): the building a completion of ``scene`` should
        cover, for choosing among sampled completions
        (:class:`sgpredict.rooms.candidates.FootprintReference`). None when the scene has
        no observed or partial room or no training scene aligns."""
        layout = self.reference_layout(scene)
        return None if layout is None else layout.footprint

    # -- composition -----------------------------------------------------------------------
    def _compose(self, scene: SceneGraph, hyp: _Hypothesis) -> SceneGraph:
        entry = self.index.entries[hyp.entry]
        cand_polys = [_rotate(poly, hyp.rotation) + hyp.offset for _, _, poly in entry.rooms]
        cond_rooms = [r for r in scene.rooms if r.status in ("observed", "partial")]
        others = [r for r in scene.rooms if r.status not in ("observed", "partial")]
        matched_cand = {j: cond_rooms[i].id for i, j in hyp.matches.items()}
        out_rooms: list[Room] = []
        for i, room in enumerate(cond_rooms):
            if room.status == "observed" or i not in hyp.matches:
                out_rooms.append(room.model_copy(deep=True))
                continue
            j = hyp.matches[i]
            # The completed room is its seen part plus the matched room, minus what the other
            # conditioned rooms hold (a completion never overlaps what was observed).
            others_geom = shapely.union_all(
                [Polygon(r.polygon) for k, r in enumerate(cond_rooms) if k != i]
            )
            grown = hole_free_piece(Polygon(cand_polys[j]).difference(others_geom))
            merged = union_polygons(room.polygon, grown) if not grown.is_empty else None
            label = room.label or entry.rooms[j][1]
            seen = Polygon(room.polygon)
            if merged is not None and Polygon(merged).intersection(seen).area < 0.99 * seen.area:
                merged = None  # the union fell apart away from the seen part: keep it as seen
            if merged is None:
                out_rooms.append(room.model_copy(update={"label": label}, deep=True))
                continue
            out_rooms.append(
                room.model_copy(
                    update={
                        "polygon": [tuple(map(float, p)) for p in merged],
                        "label": label,
                        "status": "predicted",
                        "observed_polygon": list(room.polygon),
                    },
                    deep=True,
                )
            )
        taken = shapely.union_all([Polygon(r.polygon) for r in out_rooms])
        used_ids = {r.id for r in scene.rooms} | {o.id for o in scene.objects}
        cand_to_id: dict[int, str] = dict(matched_cand)
        next_id = 0
        for j, (_, label, _) in enumerate(entry.rooms):
            if j in matched_cand:
                continue
            leftover = hole_free_piece(Polygon(cand_polys[j]).difference(taken))
            cleaned = clean_polygon(leftover) if not leftover.is_empty else None
            if cleaned is None or Polygon(cleaned).area < MIN_PIECE_AREA:
                continue
            while f"P{next_id}" in used_ids:
                next_id += 1
            rid = f"P{next_id}"
            used_ids.add(rid)
            out_rooms.append(
                Room(
                    id=rid,
                    label=label,
                    polygon=[tuple(map(float, p)) for p in cleaned],
                    status="predicted",
                )
            )
            taken = taken.union(Polygon(cleaned))
            cand_to_id[j] = rid
        out_rooms.extend(r.model_copy(deep=True) for r in others)
        connections = [c.model_copy() for c in scene.connections]
        seen = {frozenset((c.source, c.target)) for c in connections}
        cand_index = {rid: j for j, (rid, _, _) in enumerate(entry.rooms)}
        for a, b in entry.edges:
            ja, jb = cand_index[a], cand_index[b]
            if ja in cand_to_id and jb in cand_to_id:
                pair = frozenset((cand_to_id[ja], cand_to_id[jb]))
                if len(pair) == 2 and pair not in seen:
                    seen.add(pair)
                    connections.append(
                        Connection(source=cand_to_id[ja], target=cand_to_id[jb], status="predicted")
                    )
        metadata = dict(scene.metadata)
        metadata["completion"] = {
            "method": "retrieval",
            "retrieved_entry": hyp.entry,
            "rotation_deg": 90 * hyp.rotation,
            "offset": [float(v) for v in hyp.offset],
            "score": round(hyp.score, 6),
        }
        return scene.model_copy(
            update={"rooms": out_rooms, "connections": connections, "metadata": metadata},
            deep=True,
        )

    def complete(
        self, scene: SceneGraph, num_samples: int = 1, seed: int = 0, steps: int | None = None
    ) -> list[SceneGraph]:
        """``num_samples`` completions: the best-aligned distinct training scenes, in order.

        Retrieval is deterministic and does not sample: ``seed`` and ``steps`` are accepted
        for the :class:`~sgpredict.rooms.completer.RoomCompleter` interface and do not change
        the result.
        """
        del seed, steps
        hyps = self.rank(scene, top=num_samples)
        if not hyps:
            raise InputError("retrieval found no training scene to align")
        return [self._compose(scene, h) for h in hyps]

    def complete_many(
        self,
        scenes: Sequence[SceneGraph],
        seed: int = 0,
        steps: int | None = None,
        batch_size: int = 64,
    ) -> list[SceneGraph]:
        """The best-aligned completion of each of ``scenes`` (one at a time)."""
        del batch_size
        return [self.complete(sc, 1, seed + i, steps)[0] for i, sc in enumerate(scenes)]
