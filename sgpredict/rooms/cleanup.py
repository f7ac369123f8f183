"""Clean-up of decoded room layouts: named steps, each with its settings, run in a given order.

Sampling and slot decoding give a room polygon per non-empty slot and the sampled connections
with the network's belief in each. The raw decoding of the paper stops there; every step below
is ours (``benchmarks/cleanup_ablation.py`` measures each). A step is a small frozen settings
dataclass; calling it on a :class:`Layout` runs the named function of the same step:

0. :class:`ClosedInput` (:func:`closed_input`): a completion whose input rooms are all fully
   observed has no frontier to grow from, so a new room stays only where the observed
   building leaves space for it;
1. :class:`BeliefFilter` (:func:`filter_beliefs`): sampled connections the network does not
   believe in are dropped;
2. :class:`Align` (:func:`align`): walls of new rooms that nearly coincide with another room's
   are moved onto one line (:func:`sgpredict.geometry.align.align_walls`);
3. :class:`Separate` (:func:`separate`): overlapping new rooms are pushed apart by translation
   (:func:`sgpredict.geometry.separate.separate_rooms`), the observed space an obstacle;
4. :class:`Connect` (:func:`connect`): the connections that join the room graph into one piece
   are added before compaction, so that compaction pulls those rooms together too;
5. :class:`Compact` (:func:`compact`): new rooms are translated so that connected rooms share
   a wall (:func:`sgpredict.geometry.compact.compact_rooms`);
6. :class:`Confine` (:func:`confine`): in a completion with a reference footprint (the
   nearest training layout aligned to the input, :attr:`Layout.reference`), what of a new
   room lies outside it is cut away (a room that would keep under a quarter of its area is
   first moved to where it fits best); :class:`Clip` (:func:`clip`): what still overlaps
   the observed space (completion) or the rooms placed before (smallest room first) is cut
   away;
7. :class:`Dock` (:func:`dock`): a new room that stands away from a room it connects to is
   moved against it, to a free position sharing a door's width of wall, where it touches
   more of its connected rooms than before (completion only);
8. :class:`SnapWalls` (:func:`snap`): gaps are closed and outer walls lined up by moving walls
   (:func:`sgpredict.geometry.compact.snap_walls`);
9. :class:`FillNotches` (:func:`fill`): small free regions of the footprint (inside the
   reference footprint where the layout has one) go to the rooms around them
   (:func:`sgpredict.geometry.footprint.fill_notches`);
10. :class:`Reroute` (:func:`reroute`): a new room's connection to a room the steps left
    metres away is dropped, so that the joining runs it through the room between (in no
    preset; :func:`through_walls`, ``complete --through-walls``);
11. :class:`JoinGraph` (:func:`join_graph`): the final room graph is made connected (in
    generation from the maximum-belief spanning forest of the sampled connections).

Where a layout has a reference footprint, :class:`Dock`, :class:`SnapWalls` and
:class:`FillNotches` keep the new rooms inside it too, no further out than
:data:`CONFINE_MARGIN`: the retrieved layout says where the building lies, the network what
is in it.

:data:`PRESETS` names the step lists the product uses: ``raw`` (the paper's decoding; only the
observed space of a completion is kept free), ``completion`` and ``generation``. In
``completion`` the new rooms' walls are also aligned with their neighbours' before clipping
(the walls of the observed rooms and completed partial rooms are the anchors: on 500 masked
validation inputs FID 8.8 -> 8.0, KID 4.2 -> 3.3; docs/results.md); in generation alignment
does not help sampled layouts under the clean-up, and ``completion`` fills free regions of
up to :data:`COMPLETION_NOTCH_MAX_AREA` (new rooms placed around a fixed input leave larger
gaps than generation's 8 m^2 closes). Otherwise the two presets differ in the room graph
only: ``generation`` first reduces the sampled connections to their maximum-belief spanning
forest and joins pieces through shared walls first (in completion that made the degree
distribution further from the truth on masked validation scenes, while filling notches made
the footprints more accurate; ``benchmarks/completion_cleanup.py``). Input rooms and their
connections never move or change; the steps only move, cut or drop new rooms and add or drop
their connections.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
import shapely
import shapely.affinity

from ..errors import InputError
from ..geometry.align import ALIGN_TOLERANCE, align_walls
from ..geometry.compact import (
    DOOR_WIDTH,
    SNAP_ALIGN,
    SNAP_COVER,
    SNAP_GAP,
    SNAP_MAX_HOLE,
    SNAP_PASSES,
    CompactionWeights,
    compact_rooms,
    snap_walls,
)
from ..geometry.footprint import NOTCH_MAX_AREA, fill_notches
from ..geometry.placement import best_translation
from ..geometry.polygons import clean_polygon, hole_free_piece, to_shapely
from ..geometry.separate import separate_rooms
from .connectivity import (
    DEFAULT_JOIN_RULE,
    JOIN_RULES,
    connect_components,
    spanning_forest,
    touching_pairs,
)

__all__ = [
    "Layout",
    "Step",
    "ClosedInput",
    "BeliefFilter",
    "Align",
    "Separate",
    "Connect",
    "Compact",
    "Confine",
    "Clip",
    "Dock",
    "SnapWalls",
    "FillNotches",
    "Reroute",
    "JoinGraph",
    "PRESETS",
    "resolve",
    "uses_reference",
    "run",
    "find",
    "without",
    "replace",
    "through_walls",
    "clip_polygon",
    "grow_within",
]

#: :attr:`BeliefFilter.min_belief` of the presets: keep connections more likely than not.
DEFAULT_MIN_EDGE_BELIEF = 0.5
#: :attr:`JoinGraph.rule` of generation: pieces of a generated room graph are joined through
#: rooms that share a wall first, then through hubs.
GENERATION_JOIN_RULE = "wall-hubs"
#: :attr:`JoinGraph.rule` after :class:`Reroute` (:func:`through_walls`): the pieces are joined
#: through rooms that share a wall first, so that a dropped connection runs through the room
#: between.
THROUGH_WALLS_JOIN_RULE = "wall-hubs"
#: :attr:`Clip.min_fraction`: a new room keeping less of its area than this is dropped.
MIN_CLIPPED_FRACTION = 0.25
#: m: how far past the reference footprint :class:`Confine` lets a new room reach.
CONFINE_MARGIN = 0.5
#: m^2 of a room that a :class:`Dock` move may take out of the reference footprint.
DOCK_AREA_SLACK = 0.25
#: Rooms left smaller than this (m^2) by the clipping are dropped.
MIN_CLIPPED_AREA = 0.5
#: :attr:`FillNotches.max_area` of completion (m^2): twice generation's. A completion's new
#: rooms are placed around a fixed input, so they leave larger free regions in its bounding box
#: (27 m^2 per input on 200 masked validation inputs, the full scenes 3 m^2). On those inputs
#: FID / KID x0.001 12.2 / 4.8 with generation's 8 m^2, 11.8 / 3.8 with 12, 11.6 / 3.4 with 16,
#: 11.8 / 3.9 with 20, 12.8 / 5.2 with 32 (larger regions go to rooms that grow past the data's
#: sizes; ``benchmarks/completion_cleanup.py``); on all 500, 8.33 / 3.43 with 8 m^2 and
#: 8.34 / 2.81 with 16, footprint IoU 0.399 / 0.404 (``benchmarks/exp_completion.py``).
COMPLETION_NOTCH_MAX_AREA = 16.0


@dataclass
class Layout:
    """One decoded sample while it is cleaned up (every step changes it in place).

    ``polygons`` (R, V_r, 2) lists the rooms in output order: the input rooms of a completion
    first (``fixed``, never moved), then the new rooms; ``slots`` and ``labels`` give each
    room's slot of the sample and category. ``sampled`` (N, N) are the sampled connections,
    ``scores`` (N, N) the network's belief in each, ``edges`` (N, N) the connections kept so
    far (between slots). ``known`` (N, N) bool marks slot pairs whose connection the input
    fixes (never added; None in generation). ``observed``: the space the input has seen (a
    shapely geometry; None in generation). ``input_pairs``: the slot pairs of the input's
    connections, in input order. ``joined``: slot pairs :class:`Connect` added;
    ``added``: slot pairs :class:`JoinGraph` added; ``dropped``: rooms removed, with why.
    ``closed``: a completion whose input rooms are all fully observed (no partial room).
    ``reference``: the reference footprint of a completion (the nearest training layout
    aligned to the input's rooms, with them; a shapely geometry, the scene's frame), or None.
    """

    polygons: list[np.ndarray]
    fixed: list[bool]
    slots: list[int]
    labels: list[str | None]
    sampled: np.ndarray
    scores: np.ndarray
    edges: np.ndarray
    known: np.ndarray | None = None
    observed: Any = None
    input_pairs: list[tuple[int, int]] = field(default_factory=list)
    joined: list[tuple[int, int]] = field(default_factory=list)
    added: list[tuple[int, int]] = field(default_factory=list)
    dropped: list[dict] = field(default_factory=list)
    closed: bool = False
    reference: Any = None

    def new_rooms(self) -> list[int]:
        """Positions of the new rooms in :attr:`polygons`."""
        return [i for i, keep in enumerate(self.fixed) if not keep]

    def drop(self, i: int, reason: str) -> None:
        """Record the room at position ``i`` as dropped for ``reason`` (the caller leaves it
        out of the :meth:`keep` order)."""
        self.dropped.append({"slot": self.slots[i], "label": self.labels[i], "reason": reason})

    def keep(self, order: list[int]) -> None:
        """Keep the rooms at positions ``order`` (in that order)."""
        self.polygons = [self.polygons[i] for i in order]
        self.fixed = [self.fixed[i] for i in order]
        self.slots = [self.slots[i] for i in order]
        self.labels = [self.labels[i] for i in order]

    def output_pairs(self) -> list[tuple[int, int]]:
        """Slot pairs of :attr:`edges` between the rooms, except those of the input (in slot
        order): the connections the result gets besides the input's and :attr:`added`."""
        existing = {frozenset(p) for p in self.input_pairs}
        slots = sorted(self.slots)
        pairs = []
        for a in range(len(slots)):
            for b in range(a + 1, len(slots)):
                i, j = slots[a], slots[b]
                if self.edges[i, j] and frozenset((i, j)) not in existing:
                    existing.add(frozenset((i, j)))
                    pairs.append((i, j))
        return pairs


class Step(Protocol):
    """A clean-up step: frozen settings, applied to a :class:`Layout` in place."""

    name: ClassVar[str]

    def __call__(self, layout: Layout) -> None: ...


# ---------------------------------------------------------------------- the steps
@dataclass(frozen=True)
class ClosedInput:
    """On a closed completion (:attr:`Layout.closed`: every input room fully observed), drop
    each new room of which less than ``min_inside`` of the area, as decoded, lies in the free
    part of the observed space's bounding box (its notches and enclosed holes). A building
    seen whole gets no rooms around it; one with a room left out still gets a room in the gap.
    Other layouts are left alone, and so is an input of fewer than ``min_rooms`` rooms: no
    training apartment has fewer than 3, so a view of one or two whole rooms is a part of a
    building, not all of it. On 256 fully observed validation scenes the default takes the new
    rooms per input from 0.40 to 0.01; with one room left out, from 0.98 to 0.47
    (``benchmarks/closed_inputs.py``)."""

    min_inside: float = 0.2
    min_rooms: int = 3
    name: ClassVar[str] = "closed-input"

    def __call__(self, layout: Layout) -> None:
        closed_input(layout, self)


def closed_input(layout: Layout, settings: ClosedInput) -> None:
    if not layout.closed or layout.observed is None or layout.observed.is_empty:
        return
    if sum(layout.fixed) < settings.min_rooms:
        return
    free = shapely.box(*layout.observed.bounds).difference(layout.observed)
    keep = []
    for i, fixed in enumerate(layout.fixed):
        if not fixed:
            room = to_shapely(layout.polygons[i]).buffer(0)
            area = float(room.area)
            if area <= 0 or float(room.intersection(free).area) < settings.min_inside * area:
                layout.drop(i, "closed input")
                continue
        keep.append(i)
    layout.keep(keep)


@dataclass(frozen=True)
class BeliefFilter:
    """Drop sampled connections whose belief is under ``min_belief`` (0 keeps every one).
    Input connections always stay."""

    min_belief: float = DEFAULT_MIN_EDGE_BELIEF
    name: ClassVar[str] = "belief-filter"

    def __call__(self, layout: Layout) -> None:
        filter_beliefs(layout, self)


def filter_beliefs(layout: Layout, settings: BeliefFilter) -> None:
    if settings.min_belief > 0:
        layout.edges[layout.scores < settings.min_belief] = 0


@dataclass(frozen=True)
class Align:
    """Move walls of new rooms within ``tolerance`` m of another room's wall onto one line
    (rooms decoded one by one leave slivers of void and thin overlaps between the walls they
    should share)."""

    tolerance: float = ALIGN_TOLERANCE
    name: ClassVar[str] = "align"

    def __call__(self, layout: Layout) -> None:
        align(layout, self)


def align(layout: Layout, settings: Align) -> None:
    new = layout.new_rooms()
    if not new:
        return
    aligned = align_walls(layout.polygons, fixed=layout.fixed, tolerance=settings.tolerance)
    for i in new:
        layout.polygons[i] = aligned[i]


@dataclass(frozen=True)
class Separate:
    """Push overlapping new rooms apart by translation; the observed space of a completion
    stays where it is. Two rooms are pushed only when they share more than
    ``min_push_fraction`` of the smaller one's area (slighter overlaps are left to
    :class:`Clip`; 0 pushes every overlap)."""

    min_push_fraction: float = 0.0
    name: ClassVar[str] = "separate"

    def __call__(self, layout: Layout) -> None:
        separate(layout, self)


def separate(layout: Layout, settings: Separate) -> None:
    new = layout.new_rooms()
    if not new:
        return
    space = layout.observed
    obstacles = None if space is None or space.is_empty else space
    moved, _ = separate_rooms(
        [layout.polygons[i] for i in new],
        obstacles=obstacles,
        min_push_fraction=settings.min_push_fraction,
    )
    for i, poly in zip(new, moved, strict=True):
        layout.polygons[i] = poly


def _compaction_order(layout: Layout) -> list[int]:
    """Positions of the new rooms, then of the input rooms (the order compaction sees)."""
    return layout.new_rooms() + [i for i, keep in enumerate(layout.fixed) if keep]


def _pairs(layout: Layout, order: list[int]) -> list[tuple[int, int]]:
    slots = [layout.slots[i] for i in order]
    return [
        (a, b)
        for a in range(len(order))
        for b in range(a + 1, len(order))
        if layout.edges[slots[a], slots[b]]
    ]


@dataclass(frozen=True)
class Connect:
    """Add the connections that join the room graph into one piece (by join ``rule``, see
    :data:`sgpredict.rooms.connectivity.JOIN_RULES`) before compaction, so that compaction
    pulls those rooms together too; never between slot pairs the input fixes."""

    rule: str = DEFAULT_JOIN_RULE
    name: ClassVar[str] = "connect"

    def __call__(self, layout: Layout) -> None:
        connect(layout, self)


def connect(layout: Layout, settings: Connect) -> None:
    if not layout.new_rooms():
        return
    order = _compaction_order(layout)
    slots = [layout.slots[i] for i in order]
    pairs = _pairs(layout, order)
    geoms = [to_shapely(layout.polygons[i]).buffer(0) for i in order]
    scores = layout.scores[np.ix_(slots, slots)]
    touching = touching_pairs(geoms, DOOR_WIDTH)
    allowed = None if layout.known is None else ~layout.known[np.ix_(slots, slots)]
    for a, b in connect_components(len(order), pairs, scores, touching, allowed, settings.rule):
        layout.joined.append((slots[a], slots[b]))
        layout.edges[slots[a], slots[b]] = layout.edges[slots[b], slots[a]] = 1


@dataclass(frozen=True)
class Compact:
    """Translate new rooms so that connected rooms share a wall and the layout packs (input
    rooms stay fixed); ``gravity``: the pull towards the layout's centre
    (:class:`sgpredict.geometry.compact.CompactionWeights`)."""

    gravity: float = CompactionWeights.gravity
    name: ClassVar[str] = "compact"

    def __call__(self, layout: Layout) -> None:
        compact(layout, self)


def compact(layout: Layout, settings: Compact) -> None:
    new = layout.new_rooms()
    if not new:
        return
    order = _compaction_order(layout)
    slots = [layout.slots[i] for i in order]
    position = {s: a for a, s in enumerate(slots)}
    joined = [(position[s], position[t]) for s, t in layout.joined]
    # the sampled connections in order, then those Connect added (in the order it added them)
    skip = {frozenset(p) for p in joined}
    pairs = [p for p in _pairs(layout, order) if frozenset(p) not in skip] + joined
    moved = compact_rooms(
        [layout.polygons[i] for i in order],
        pairs,
        fixed=[layout.fixed[i] for i in order],
        weights=CompactionWeights(gravity=settings.gravity),
    )
    for a, i in enumerate(new):
        layout.polygons[i] = moved[a]


@dataclass(frozen=True)
class Confine:
    """Keep new rooms inside the layout's :attr:`~Layout.reference` footprint grown by
    ``margin`` m (completion with a reference; otherwise nothing): the building a retrieved
    layout puts around the input. What lies outside is cut away, and of what is left the
    largest piece stays. A room that would keep under ``min_fraction`` of its area is moved
    first, shape unchanged, to where it covers the most of the reference that the other rooms
    leave free and overlaps them least (:func:`sgpredict.geometry.placement.best_translation`;
    rooms are taken most-inside first), if it covers more there; a room left with under
    ``min_fraction`` of its area, or under 0.5 m^2, is dropped."""

    margin: float = CONFINE_MARGIN
    min_fraction: float = MIN_CLIPPED_FRACTION
    name: ClassVar[str] = "confine"

    def __call__(self, layout: Layout) -> None:
        confine(layout, self)


def confine(layout: Layout, settings: Confine) -> None:
    reference = layout.reference
    new = layout.new_rooms()
    if reference is None or reference.is_empty or not new:
        return
    allowed = reference.buffer(settings.margin, join_style="mitre")
    geoms = {i: to_shapely(layout.polygons[i]).buffer(0) for i in range(len(layout.polygons))}
    inside = {i: geoms[i].intersection(allowed).area / max(geoms[i].area, 1e-12) for i in new}
    new.sort(key=lambda i: -inside[i])
    for i in new:
        if inside[i] >= settings.min_fraction:
            continue
        others = shapely.union_all([g for j, g in geoms.items() if j != i])
        shift, covered = best_translation(layout.polygons[i], allowed.difference(others), others)
        if covered > inside[i]:
            layout.polygons[i] = layout.polygons[i] + shift[None, :]
            geoms[i] = to_shapely(layout.polygons[i]).buffer(0)
    outside = _outside_reference(layout, layout.polygons, settings.margin)
    keep = [i for i, fixed in enumerate(layout.fixed) if fixed]
    for i in sorted(new):
        poly = clip_polygon(layout.polygons[i], outside, settings.min_fraction)
        if poly is None:
            layout.drop(i, "outside reference")
            continue
        layout.polygons[i] = poly
        keep.append(i)
    layout.keep(sorted(keep))


@dataclass(frozen=True)
class Clip:
    """Cut what overlaps away from new rooms: with ``observed`` the space the input has seen
    (completion; a completed partial room is also kept out of the other input rooms), with
    ``each_other`` the rooms placed before (new rooms smallest first; a completed partial room
    is also kept out of the input rooms completed before it). Of what is left the largest
    piece stays; a room left with under ``min_fraction`` of its area, or under 0.5 m^2, is
    dropped."""

    observed: bool = True
    each_other: bool = True
    min_fraction: float = MIN_CLIPPED_FRACTION
    name: ClassVar[str] = "clip"

    def __call__(self, layout: Layout) -> None:
        clip(layout, self)


def clip(layout: Layout, settings: Clip) -> None:
    if settings.observed and layout.observed is not None:
        space = layout.observed
    elif settings.each_other:
        space = shapely.Polygon()
    else:
        return
    new = layout.new_rooms()
    if settings.each_other:  # smallest first: a larger room gives way to the smaller ones inside it
        new.sort(key=lambda i: float(to_shapely(layout.polygons[i]).buffer(0).area))
    keep = [i for i, fixed in enumerate(layout.fixed) if fixed]
    for i in new:
        poly = clip_polygon(layout.polygons[i], space, settings.min_fraction)
        if poly is None:
            layout.drop(i, "inside observed space")
            continue
        layout.polygons[i] = poly
        keep.append(i)
        if settings.each_other:
            space = space.union(to_shapely(poly).buffer(0))
    layout.keep(keep)


@dataclass(frozen=True)
class Dock:
    """Move each new room that stands away from a room it is connected to against it.

    The positions tried, per such partner: those where the room's box abuts a side of the
    partner's box with at least ``door_width`` m of wall in common (``step`` m apart along
    the side), and the shortest translation onto the partner (where the partner is no box,
    e.g. a scanned room, its wall within ``reach`` m over a door's width). Of those that
    overlap no other room and keep every connected room within ``reach`` m still that close,
    the room takes the one touching (within ``tolerance`` m) the most of its connected rooms,
    then the partner the network believes in most, then the nearest; it moves only when it
    then touches more of them than before. With a reference footprint (:class:`Confine`) a
    move may not take more of the room out of it (grown by ``margin`` m, Confine's by
    default) than :data:`DOCK_AREA_SLACK`. A connection is a door in a shared wall; the rooms
    the clean-up could not pull together otherwise stand metres from a neighbour."""

    door_width: float = DOOR_WIDTH
    step: float = 0.1
    tolerance: float = 0.05
    reach: float = 0.3
    within_reference: bool = True
    margin: float = CONFINE_MARGIN
    name: ClassVar[str] = "dock"

    def __call__(self, layout: Layout) -> None:
        dock(layout, self)


def _abutting_shifts(room: Any, partner: Any, need: float, step: float) -> np.ndarray:
    """(S, 2) translations of ``room`` that put its box against a side of ``partner``'s box,
    sharing at least ``need`` m of it, ``step`` m apart along the side."""
    rx0, ry0, rx1, ry1 = room.bounds
    px0, py0, px1, py1 = partner.bounds
    out = []
    for axis in (0, 1):
        r_lo, r_hi = (rx0, rx1) if axis == 0 else (ry0, ry1)
        p_lo, p_hi = (px0, px1) if axis == 0 else (py0, py1)
        q_lo, q_hi = (ry0, ry1) if axis == 0 else (rx0, rx1)  # the other axis
        o_lo, o_hi = (py0, py1) if axis == 0 else (px0, px1)
        lo, hi = o_lo + need - q_hi, o_hi - need - q_lo  # slide along the side
        if hi > lo:  # from the least slide, ``step`` apart both ways, and the two ends
            t0 = min(max(0.0, lo), hi)
            k = np.arange(-np.floor((t0 - lo) / step), np.floor((hi - t0) / step) + 1)
            slide = np.unique(np.concatenate([t0 + step * k, [lo, hi]]))
        else:
            slide = np.array([0.5 * (lo + hi)])
        for across in (p_lo - r_hi, p_hi - r_lo):  # against the low side, the high side
            for t in slide:
                out.append((across, t) if axis == 0 else (t, across))
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def dock(layout: Layout, settings: Dock) -> None:
    n = len(layout.polygons)
    if n < 2:
        return
    index = {s: i for i, s in enumerate(layout.slots)}
    pairs = [*layout.input_pairs, *layout.output_pairs(), *layout.added, *layout.joined]
    partners: list[set[int]] = [set() for _ in range(n)]
    for s, t in pairs:
        if s in index and t in index and s != t:
            partners[index[s]].add(index[t])
            partners[index[t]].add(index[s])
    geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in layout.polygons]
    tol = settings.tolerance
    allowed = None  # with a reference footprint: no move takes a room out of it
    if settings.within_reference and layout.reference is not None and not layout.reference.is_empty:
        allowed = layout.reference.buffer(settings.margin, join_style="mitre")
    for i in layout.new_rooms():
        near = [j for j in partners[i] if geoms[i].distance(geoms[j]) <= tol]
        if len(near) == len(partners[i]):
            continue
        others = shapely.union_all([g for k, g in enumerate(geoms) if k != i])
        if layout.observed is not None:
            others = others.union(layout.observed)
        far = sorted(
            partners[i] - set(near),
            key=lambda j: -float(layout.scores[layout.slots[i], layout.slots[j]]),
        )
        ring = [geoms[j] for j in partners[i]]
        close = [k for k, g in enumerate(ring) if geoms[i].distance(g) <= settings.reach]
        best: tuple[tuple[int, int, float], np.ndarray] | None = None
        for rank, j in enumerate(far):  # the partners it is away from, most believed first
            need = _door_need(geoms[i], geoms[j], settings.door_width)
            shifts = _abutting_shifts(geoms[i], geoms[j], need, settings.step)  # (S, 2)
            # and the shortest translation onto the partner (a partner that is no box, e.g. a
            # scanned room, is met there, its wall within ``reach`` m over a door's width)
            line = np.asarray(shapely.shortest_line(geoms[i], geoms[j]).coords)  # (2, 2)
            shifts = np.vstack([shifts, line[1] - line[0]])  # (S + 1, 2)
            moved = np.asarray(
                [shapely.affinity.translate(geoms[i], *d) for d in shifts], dtype=object
            )
            free = shapely.area(shapely.intersection(moved, others)) < 1e-3  # (S + 1,)
            if allowed is not None:
                kept_in = shapely.area(shapely.intersection(moved, allowed))  # (S + 1,)
                free &= kept_in >= geoms[i].intersection(allowed).area - DOCK_AREA_SLACK
            for k in np.flatnonzero(free):
                reach = settings.reach if k == len(shifts) - 1 else tol
                if not _shares_wall(moved[k], geoms[j], need, reach):
                    continue
                gaps = [moved[k].distance(g) for g in ring]
                if any(gaps[c] > settings.reach for c in close):
                    continue  # it would leave a connected room it is next to
                touched = sum(d <= tol for d in gaps)
                key = (-touched, rank, float(np.hypot(*shifts[k])))
                if best is None or key < best[0]:
                    best = (key, shifts[k])
        if best is None or -best[0][0] <= len(near):  # only a move that touches more partners
            continue
        dx, dy = best[1]
        layout.polygons[i] = np.asarray(layout.polygons[i], dtype=np.float64) + [dx, dy]
        geoms[i] = shapely.affinity.translate(geoms[i], dx, dy)


def _door_need(room: Any, partner: Any, door: float) -> float:
    """The wall two rooms must share: a door's width, or the shorter side of either box."""
    sides = [b[2] - b[0] for b in (room.bounds, partner.bounds)]
    sides += [b[3] - b[1] for b in (room.bounds, partner.bounds)]
    return min(door, *sides)


def _shares_wall(room: Any, partner: Any, length: float, tolerance: float) -> bool:
    if room.distance(partner) > tolerance:
        return False
    wall = room.buffer(tolerance, join_style="mitre").intersection(partner.boundary)
    return wall.length >= length - 1e-6


@dataclass(frozen=True)
class SnapWalls:
    """Move walls of new rooms facing another room across a gap of up to ``max_gap`` m out to
    meet it, and line outer walls up with a nearby facade (the settings are those of
    :func:`sgpredict.geometry.compact.snap_walls`); with a reference footprint no further out
    of it than ``margin`` m (:class:`Confine`'s by default)."""

    max_gap: float = SNAP_GAP
    min_cover: float = SNAP_COVER
    align: float = SNAP_ALIGN
    passes: int = SNAP_PASSES
    max_hole: float = SNAP_MAX_HOLE
    within_reference: bool = True
    margin: float = CONFINE_MARGIN
    name: ClassVar[str] = "snap-walls"

    def __call__(self, layout: Layout) -> None:
        snap(layout, self)


def snap(layout: Layout, settings: SnapWalls) -> None:
    if len(layout.polygons) < 2:
        return
    moved = snap_walls(
        layout.polygons,
        fixed=layout.fixed,
        max_gap=settings.max_gap,
        min_cover=settings.min_cover,
        align=settings.align,
        passes=settings.passes,
        max_hole=settings.max_hole,
    )
    outside = _outside_reference(layout, [*layout.polygons, *moved], settings.margin)
    if settings.within_reference and outside is not None:  # no wall out past the margin
        for i in layout.new_rooms():
            before = to_shapely(np.asarray(layout.polygons[i], dtype=np.float64)).buffer(0)
            kept = clip_polygon(moved[i], outside.difference(before), min_fraction=0.0)
            moved[i] = layout.polygons[i] if kept is None else kept
    _set_new(layout, moved)


def _outside_reference(
    layout: Layout, polygons: Sequence[np.ndarray], margin: float = CONFINE_MARGIN
) -> Any:
    """What lies outside the layout's reference footprint grown by ``margin`` m, within the
    bounding box of it and ``polygons`` (None without a reference)."""
    if layout.reference is None or layout.reference.is_empty:
        return None
    allowed = layout.reference.buffer(margin, join_style="mitre")
    geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in polygons]
    return shapely.box(*shapely.union_all([allowed, *geoms]).bounds).difference(allowed)


@dataclass(frozen=True)
class FillNotches:
    """Hand free regions of the layout's bounding box of up to ``max_area`` m^2 (notches of the
    footprint, enclosed voids) to the rooms around them, strip by strip."""

    max_area: float = NOTCH_MAX_AREA
    within_reference: bool = True
    name: ClassVar[str] = "fill-notches"

    def __call__(self, layout: Layout) -> None:
        fill(layout, self)


def fill(layout: Layout, settings: FillNotches) -> None:
    if len(layout.polygons) < 2 or settings.max_area <= 0:
        return
    within = layout.reference if settings.within_reference else None
    filled = fill_notches(
        layout.polygons, fixed=layout.fixed, max_area=settings.max_area, within=within
    )
    _set_new(layout, filled)


def _set_new(layout: Layout, polygons: list[np.ndarray]) -> None:
    for i, poly in enumerate(polygons):
        if not layout.fixed[i]:
            layout.polygons[i] = np.asarray(poly, dtype=np.float64)


@dataclass(frozen=True)
class Reroute:
    """Drop each sampled connection of a new room to a room more than ``reach`` m away, where
    the new room shares at least ``door_width`` m of wall (within ``tolerance`` m) with some
    other room: a connection is a door in a shared wall. The input's connections stay. The
    room graph may fall apart here; :class:`JoinGraph` with a wall-first rule
    (:data:`THROUGH_WALLS_JOIN_RULE`) joins it again through a shared wall, so the connection
    runs through the room between. Not in a preset: :func:`through_walls` adds it."""

    door_width: float = DOOR_WIDTH
    tolerance: float = 0.05
    reach: float = 0.3
    name: ClassVar[str] = "reroute"

    def __call__(self, layout: Layout) -> None:
        reroute(layout, self)


def reroute(layout: Layout, settings: Reroute) -> None:
    n = len(layout.polygons)
    if n < 3 or not layout.new_rooms():
        return
    geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in layout.polygons]
    touching = touching_pairs(geoms, settings.door_width, settings.tolerance)  # (n, n)
    index = {s: i for i, s in enumerate(layout.slots)}
    for s, t in layout.output_pairs():
        a, b = index[s], index[t]
        if geoms[a].distance(geoms[b]) <= settings.reach:
            continue
        if any(not layout.fixed[e] and touching[e].any() for e in (a, b)):  # a wall to go through
            layout.edges[s, t] = layout.edges[t, s] = 0


@dataclass(frozen=True)
class JoinGraph:
    """Make the final room graph connected: the fewest connections that join its pieces are
    added by join ``rule`` (:data:`sgpredict.rooms.connectivity.JOIN_RULES`), never between
    slot pairs the input fixes. With ``break_cycles`` the kept connections are first replaced
    by the maximum-belief spanning forest of the sampled ones (of every cycle the least
    believed connection goes; :func:`sgpredict.rooms.connectivity.spanning_forest`)."""

    rule: str = DEFAULT_JOIN_RULE
    break_cycles: bool = False
    name: ClassVar[str] = "join-graph"

    def __post_init__(self) -> None:
        if self.rule not in JOIN_RULES:
            raise InputError(f"unknown join rule {self.rule!r}; choose one of {list(JOIN_RULES)}")

    def __call__(self, layout: Layout) -> None:
        join_graph(layout, self)


def join_graph(layout: Layout, settings: JoinGraph) -> None:
    if settings.break_cycles:
        slots = np.asarray(sorted(layout.slots), dtype=np.int64)
        sub = np.ix_(slots, slots)
        layout.edges = np.zeros_like(layout.edges)
        layout.edges[sub] = spanning_forest(layout.sampled[sub], layout.scores[sub])
    n = len(layout.polygons)
    if n < 2:
        return
    index = {s: i for i, s in enumerate(layout.slots)}
    pairs = [(index[s], index[t]) for s, t in layout.input_pairs if s in index and t in index]
    pairs += [(index[s], index[t]) for s, t in layout.output_pairs()]
    slots = layout.slots
    scores = layout.scores[np.ix_(slots, slots)].astype(np.float64)
    if layout.known is None:
        allowed = np.ones((n, n), dtype=bool)
    else:
        allowed = ~layout.known[np.ix_(slots, slots)]
    geoms = [to_shapely(np.asarray(p, dtype=np.float64)).buffer(0) for p in layout.polygons]
    touching = touching_pairs(geoms, DOOR_WIDTH)
    added = connect_components(n, pairs, scores, touching, allowed, rule=settings.rule)
    layout.added.extend((slots[a], slots[b]) for a, b in added)


# ---------------------------------------------------------------------- presets
PRESETS: dict[str, tuple[Step, ...]] = {
    "raw": (Clip(observed=True, each_other=False),),
    "completion": (
        ClosedInput(),
        BeliefFilter(),
        Separate(),
        Connect(),
        Compact(),
        Separate(),
        Align(),
        Confine(),
        Clip(),
        Dock(),
        SnapWalls(),
        FillNotches(max_area=COMPLETION_NOTCH_MAX_AREA),
        JoinGraph(),
    ),
    "generation": (
        BeliefFilter(),
        Separate(),
        Connect(),
        Compact(),
        Separate(),
        Clip(),
        SnapWalls(),
        FillNotches(),
        JoinGraph(rule=GENERATION_JOIN_RULE, break_cycles=True),
    ),
}

Cleanup = str | Sequence[Step]


def uses_reference(steps: Sequence[Step]) -> bool:
    """Whether any of ``steps`` reads a layout's :attr:`~Layout.reference` footprint."""
    return any(
        isinstance(s, Confine) or (isinstance(s, FillNotches) and s.within_reference) for s in steps
    )


def resolve(cleanup: Cleanup) -> tuple[Step, ...]:
    """The steps of a preset name (:data:`PRESETS`) or a list of steps (returned as a tuple)."""
    if isinstance(cleanup, str):
        if cleanup not in PRESETS:
            raise InputError(f"unknown clean-up preset {cleanup!r}; choose one of {list(PRESETS)}")
        return PRESETS[cleanup]
    steps = tuple(cleanup)
    for step in steps:
        if not callable(step) or not hasattr(step, "name"):
            raise InputError(f"not a clean-up step: {step!r}")
    return steps


def through_walls(cleanup: Cleanup) -> tuple[Step, ...]:
    """The steps of ``cleanup`` with the connections of new rooms run through shared walls:
    :class:`Reroute` before its last :class:`JoinGraph`, which then joins through rooms that
    share a wall first (:data:`THROUGH_WALLS_JOIN_RULE`; a gap is still bridged where no
    shared wall joins two pieces). Steps without a JoinGraph are
    returned unchanged. On masked inputs connected rooms come 0.002 m apart instead of 0.13 m,
    at the cost of the category pairs of the connections (docs/results.md, "Connections
    through shared walls")."""
    steps = [s for s in resolve(cleanup) if not isinstance(s, Reroute)]
    last = max((i for i, s in enumerate(steps) if isinstance(s, JoinGraph)), default=None)
    if last is None:
        return tuple(steps)
    join = steps[last]
    assert isinstance(join, JoinGraph)
    steps[last : last + 1] = [Reroute(), JoinGraph(THROUGH_WALLS_JOIN_RULE, join.break_cycles)]
    return tuple(steps)


def without(cleanup: Cleanup, *kinds: type) -> tuple[Step, ...]:
    """The steps of ``cleanup`` except those of the types ``kinds``."""
    return tuple(s for s in resolve(cleanup) if not isinstance(s, kinds))


def replace(cleanup: Cleanup, *steps: Step) -> tuple[Step, ...]:
    """The steps of ``cleanup`` with each step of the type of one of ``steps`` replaced by it
    (the settings of a step changed; the order kept)."""
    by_type = {type(s): s for s in steps}
    return tuple(by_type.get(type(s), s) for s in resolve(cleanup))


def find(steps: Sequence[Step], kind: type) -> Any:
    """The first step of type ``kind`` in ``steps``, or None."""
    return next((s for s in steps if isinstance(s, kind)), None)


def run(steps: Sequence[Step], layout: Layout) -> Layout:
    """Apply ``steps`` to ``layout`` in order (in place; returns it)."""
    for step in steps:
        step(layout)
    return layout


# ---------------------------------------------------------------------- polygon helpers
def clip_polygon(
    polygon: np.ndarray, space: Any, min_fraction: float = MIN_CLIPPED_FRACTION
) -> np.ndarray | None:
    """``polygon`` minus ``space`` (a shapely geometry; largest piece, holes cut free), or None
    when less than ``min_fraction`` of it (or under 0.5 m^2) is left."""
    geom = to_shapely(polygon).buffer(0)
    if geom.is_empty or geom.area <= 0:
        return None
    if not geom.intersects(space):
        return polygon
    rest = clean_polygon(hole_free_piece(geom.difference(space)))
    if rest is None:
        return None
    area = float(to_shapely(rest).area)
    if area < max(MIN_CLIPPED_AREA, min_fraction * geom.area):
        return None
    return rest


def grow_within(merged: np.ndarray, seen: np.ndarray, others: Any) -> np.ndarray:
    """The completed outline of a partial room, kept out of ``others`` (the other rooms).

    ``merged`` (covering ``seen``) minus ``others``; of its pieces the one that holds most of
    the seen part, cut free of holes (a room cannot enclose another), united with ``seen``.
    Falls back to the seen polygon when that union is not one simple polygon.
    """
    seen_geom = to_shapely(np.asarray(seen, dtype=np.float64)).buffer(0)
    rest = to_shapely(np.asarray(merged, dtype=np.float64)).buffer(0).difference(others)
    pieces = list(getattr(rest, "geoms", [rest]))
    pieces = [g for g in pieces if g.geom_type == "Polygon" and g.area > 0]
    fallback = clean_polygon(np.asarray(seen, dtype=np.float64))
    fallback = np.asarray(seen, dtype=np.float64) if fallback is None else fallback
    if not pieces:
        return fallback
    best = max(pieces, key=lambda g: g.intersection(seen_geom).area)
    grown = hole_free_piece(best).union(seen_geom)
    if grown.geom_type != "Polygon" or grown.interiors:
        return fallback
    ring = clean_polygon(grown)
    if ring is None:
        return fallback
    if to_shapely(ring).buffer(1e-9).intersection(seen_geom).area < (1 - 1e-6) * seen_geom.area:
        return fallback
    return ring
