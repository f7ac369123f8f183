"""The paper's partial-observation protocol: a scene restricted to a random rectangular patch.

For each scene an axis-aligned rectangle (the *patch*, the part a robot has explored) is
sampled (:func:`sample_patch`). Then, per room:

* inside the patch (intersection = whole room): kept as ``observed``;
* cut by the patch: kept as ``partial``; its polygon becomes the intersection with the patch
  (the largest piece if the intersection has several), its label stays known. A sliver (less
  than :data:`MIN_PARTIAL_AREA` m^2, or nowhere wider than 20 cm) counts as not seen;
* outside the patch: removed.

Connections are kept between every two rooms that remain (observed or partial): the paper fixes
labels and edges of all conditioned rooms by masking, so the edges among them are part of the
known input. Objects are kept (``observed``) when their centre lies inside the patch and their
room remains. Room and object ids are unchanged, so a partial scene matches its ground truth
(the full scene) by id. The patch and the counts are recorded in ``metadata["mask"]``.

Patch sampling (documented in docs/data.md): let W x H be the bounding box of all rooms. Draw a
room uniformly and a point uniformly inside it; the patch is centred on that point with width
``U(0.3, 0.8) * W`` and height ``U(0.3, 0.8) * H``. A draw is *in range* when 20-60 % of the
rooms are observed or partial. Draw until 6 draws are in range (at most 40 draws) and keep the
in-range draw with the most fully observed rooms (without that preference almost every room
touched by a patch is only partial); if no draw is in range keep the one closest to the range.
The centre lies in a room, so at least one room is always observed or partial.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.geometry.polygon import orient
from shapely.ops import unary_union

from ..errors import InputError
from ..io.json import dump_scene, load_scenes
from ..schema import SceneGraph, polygon_problem

MIN_PARTIAL_AREA = 0.25  # m^2
TARGET_FRACTION = (0.2, 0.6)
PATCH_FRACTION = (0.3, 0.8)
MAX_DRAWS = 40
CANDIDATES = 6


def _room_polys(scene: SceneGraph) -> list[Polygon]:
    return [Polygon(r.polygon) for r in scene.rooms]


def _classify(poly: Polygon, patch: Polygon) -> tuple[str, Polygon | None]:
    """'observed', 'partial' (with the seen polygon) or 'removed'."""
    if not poly.intersects(patch):
        return "removed", None
    inter = poly.intersection(patch)
    if inter.area >= poly.area * (1 - 1e-6):
        return "observed", None
    pieces = [g for g in getattr(inter, "geoms", [inter]) if isinstance(g, Polygon)]
    if isinstance(inter, MultiPolygon):
        pieces = list(inter.geoms)
    pieces = [g for g in pieces if g.area > 0]
    if not pieces:
        return "removed", None
    piece = max(pieces, key=lambda g: g.area)
    if piece.area < MIN_PARTIAL_AREA or piece.buffer(-0.1).is_empty:
        return "removed", None
    coords = [(round(x, 4), round(y, 4)) for x, y in piece.exterior.coords[:-1]]
    cleaned = Polygon(coords).simplify(0.0)
    if not isinstance(cleaned, Polygon) or not cleaned.is_valid or cleaned.area <= 0:
        return "removed", None
    cleaned = orient(cleaned, 1.0)
    if polygon_problem([tuple(p) for p in cleaned.exterior.coords[:-1]]):
        return "removed", None
    return "partial", cleaned


def sample_patch(scene: SceneGraph, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A patch (x0, y0, x1, y1) that leaves 20-60 % of the rooms observed or partial, if it can."""
    polys = _room_polys(scene)
    if not polys:
        raise InputError("scene has no rooms to mask")
    xs0, ys0, xs1, ys1 = zip(*(p.bounds for p in polys), strict=True)
    minx, miny, maxx, maxy = min(xs0), min(ys0), max(xs1), max(ys1)
    width, height = maxx - minx, maxy - miny
    best = None  # (out-of-range miss, -observed rooms, patch)
    in_range = 0
    for _ in range(MAX_DRAWS):
        room = polys[int(rng.integers(len(polys)))]
        rx0, ry0, rx1, ry1 = room.bounds
        for _ in range(50):
            cx, cy = float(rng.uniform(rx0, rx1)), float(rng.uniform(ry0, ry1))
            if room.contains(_point(cx, cy)):
                break
        else:
            pt = room.representative_point()
            cx, cy = pt.x, pt.y
        w = float(rng.uniform(*PATCH_FRACTION)) * width
        h = float(rng.uniform(*PATCH_FRACTION)) * height
        patch = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
        pbox = box(*patch)
        status = [_classify(p, pbox)[0] for p in polys]
        seen = sum(s != "removed" for s in status)
        frac = seen / len(polys)
        lo, hi = TARGET_FRACTION
        miss = 0.0 if lo <= frac <= hi else min(abs(frac - lo), abs(frac - hi))
        if seen == 0:
            miss = 10.0
        key = (miss, -status.count("observed"))
        if best is None or key < best[0]:
            best = (key, patch)
        if miss == 0.0:
            in_range += 1
            if in_range >= CANDIDATES:
                break
    assert best is not None
    return tuple(round(v, 4) for v in best[1])  # type: ignore[return-value]


def _point(x: float, y: float):
    from shapely.geometry import Point

    return Point(x, y)


def mask_scene(
    scene: SceneGraph,
    rng: np.random.Generator,
    patch: tuple[float, float, float, float] | None = None,
) -> SceneGraph:
    """The partial scene a robot would have after exploring a random patch (see module doc)."""
    if patch is None:
        patch = sample_patch(scene, rng)
    pbox = box(*patch)
    rooms = []
    counts = {"observed": 0, "partial": 0, "removed": 0}
    for room in scene.rooms:
        status, seen = _classify(Polygon(room.polygon), pbox)
        counts[status] += 1
        if status == "removed":
            continue
        new = room.model_copy(deep=True)
        new.status = status  # type: ignore[assignment]
        if seen is not None:
            new.polygon = [(float(x), float(y)) for x, y in seen.exterior.coords[:-1]]
        rooms.append(new)
    kept = {r.id for r in rooms}
    connections = [
        c.model_copy() for c in scene.connections if c.source in kept and c.target in kept
    ]
    x0, y0, x1, y1 = patch
    objects = [
        o.model_copy(update={"status": "observed"})
        for o in scene.objects
        if o.room in kept and x0 <= o.position[0] <= x1 and y0 <= o.position[1] <= y1
    ]
    metadata = dict(scene.metadata)
    metadata["mask"] = {
        "patch": [x0, y0, x1, y1],
        "rooms_observed": counts["observed"],
        "rooms_partial": counts["partial"],
        "rooms_removed": counts["removed"],
        "objects_kept": len(objects),
        "objects_total": len(scene.objects),
    }
    return SceneGraph(
        building=scene.building.model_copy(),
        rooms=rooms,
        connections=connections,
        objects=objects,
        metadata=metadata,
    )


def mask_rng(seed: int, name: str) -> np.random.Generator:
    """The generator for scene ``name`` under ``seed`` (independent of processing order)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(name.encode())]))


def scene_stem(source_name: str, scene: SceneGraph) -> str:
    """Output name of a scene: ``scene_NNNNN`` for synthetic scenes, else the file stem
    (``STEM_LINE`` for a line of a JSONL file)."""
    meta = scene.metadata or {}
    if meta.get("source") == "synth" and isinstance(meta.get("index"), int):
        return f"scene_{meta['index']:05d}"
    path, _, line = source_name.rpartition(":")
    if path and line.isdigit():
        return f"{Path(path).stem}_{int(line):05d}"
    return Path(source_name).stem


def iter_masked(src: str | Path, seed: int) -> Iterator[tuple[str, SceneGraph, SceneGraph]]:
    """(name, partial, full) for every scene of a folder or JSONL file."""
    seen: set[str] = set()
    for source_name, scene in load_scenes(src):
        name = scene_stem(source_name, scene)
        if name in seen:
            raise InputError(f"{source_name}: two scenes map to the same name {name!r}")
        seen.add(name)
        yield name, mask_scene(scene, mask_rng(seed, name)), scene


def mask_dataset(
    src: str | Path, out: str | Path, seed: int, progress: Callable[[], None] | None = None
) -> dict[str, int]:
    """Write OUT/partial/NAME.json and OUT/full/NAME.json for every scene of ``src``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    totals = {"scenes": 0, "observed": 0, "partial": 0, "removed": 0}
    for name, partial, full in iter_masked(src, seed):
        dump_scene(full, out / "full" / f"{name}.json")
        dump_scene(partial, out / "partial" / f"{name}.json")
        m = partial.metadata["mask"]
        totals["scenes"] += 1
        totals["observed"] += m["rooms_observed"]
        totals["partial"] += m["rooms_partial"]
        totals["removed"] += m["rooms_removed"]
        if progress is not None:
            progress()
    if totals["scenes"] == 0:
        raise InputError(f"{src}: no scenes to mask")
    return totals


# ---------------------------------------------------------------------- masks as arrays
# Training draws many masks per scene; these give what a mask leaves seen without building a
# partial SceneGraph: per room a status ("observed", "partial", "door": not seen but known to
# exist behind a seen connection, or "removed") and the seen polygon of partial rooms, per
# object whether it is seen.


class RoomMask:
    """What one mask of a scene leaves seen (rooms and objects in the scene's order)."""

    def __init__(
        self, status: list[str], seen: list[Polygon | None], objects_seen: list[bool]
    ) -> None:
        self.status = status
        self.seen = seen
        self.objects_seen = objects_seen


def _objects_seen(
    scene: SceneGraph, status: list[str], regions: list[Polygon | None]
) -> list[bool]:
    """Objects of observed rooms are seen; of partial rooms when their centre lies in the
    room's seen part."""
    index = {r.id: i for i, r in enumerate(scene.rooms)}
    out = []
    for o in scene.objects:
        i = index.get(o.room)
        if i is None or status[i] in ("removed", "door"):
            out.append(False)
        elif status[i] == "observed":
            out.append(True)
        else:
            region = regions[i]
            out.append(bool(region is not None and region.covers(_point(*o.position[:2]))))
    return out


def patch_room_mask(scene: SceneGraph, rng: np.random.Generator) -> RoomMask:
    """The rectangular-patch protocol (:func:`sample_patch`, :func:`mask_scene`) as arrays."""
    patch = sample_patch(scene, rng)
    pbox = box(*patch)
    status, seen = [], []
    for p in _room_polys(scene):
        s, piece = _classify(p, pbox)
        status.append(s)
        seen.append(piece)
    x0, y0, x1, y1 = patch
    index = {r.id: i for i, r in enumerate(scene.rooms)}
    objects = [
        o.room in index
        and status[index[o.room]] != "removed"
        and x0 <= o.position[0] <= x1
        and y0 <= o.position[1] <= y1
        for o in scene.objects
    ]
    return RoomMask(status, seen, objects)


#: Robot-like masks: fraction of the rooms the walk visits, reach of the view beyond the
#: walk (m), probability that a frontier room is not seen at all (only its door).
WALK_FRACTION = (0.15, 0.7)
WALK_VIEW = (0.4, 3.0)
DOOR_ONLY = 0.2


def walk_room_mask(scene: SceneGraph, rng: np.random.Generator) -> RoomMask:
    """A robot-like observation: a random walk over the room graph.

    Rooms on the walk are observed; rooms connected to the walk (the frontier) are seen in
    part: their polygon clipped to the walk's rooms grown by a random reach of 0.4-3 m (a
    sliver counts as not seen), or, with probability 0.2, not seen at all except for the
    door (status "door"); every other room is removed. The walk starts in a uniformly drawn
    room and visits a random 15-70 % of the rooms (at least one) where the graph allows.
    """
    polys = _room_polys(scene)
    n = len(polys)
    if n == 0:
        raise InputError("scene has no rooms to mask")
    index = {r.id: i for i, r in enumerate(scene.rooms)}
    nbrs: list[set[int]] = [set() for _ in range(n)]
    for c in scene.connections:
        i, j = index.get(c.source), index.get(c.target)
        if i is not None and j is not None and i != j:
            nbrs[i].add(j)
            nbrs[j].add(i)
    target = max(1, int(round(float(rng.uniform(*WALK_FRACTION)) * n)))
    cur = int(rng.integers(n))
    visited = [cur]
    for _ in range(8 * n):
        if len(visited) >= target or not nbrs[cur]:
            break
        cur = int(rng.choice(sorted(nbrs[cur])))
        if cur not in visited:
            visited.append(cur)
    walk = set(visited)
    frontier = sorted({j for i in walk for j in nbrs[i]} - walk)
    status = ["removed"] * n
    seen: list[Polygon | None] = [None] * n
    for i in walk:
        status[i] = "observed"
    if frontier:
        reach = float(rng.uniform(*WALK_VIEW))
        region = unary_union([polys[i] for i in walk]).buffer(reach, join_style=2)
        for j in frontier:
            if rng.random() < DOOR_ONLY:
                status[j] = "door"
                continue
            s, piece = _classify(polys[j], region)
            status[j] = "door" if s == "removed" else s
            seen[j] = piece
    regions = [seen[i] if status[i] == "partial" else None for i in range(n)]
    return RoomMask(status, seen, _objects_seen(scene, status, regions))
