"""Matterport3D importer: a ``.house`` segmentation file -> one scene graph per level.

The ``.house`` text format (ASCII 1.1) is one record per line, the first token naming the
record; the records read here (0-based fields after the letter):

* ``H`` header (counts; ``P`` records come either as portals or as panoramas);
* ``L level_index #regions label  px py pz  xlo ylo zlo  xhi yhi zhi ...``;
* ``R region_index level_index 0 0 label  px py pz  xlo ylo zlo  xhi yhi zhi  height ...``;
* ``S surface_index region_index 0 label  px py pz  nx ny nz  xlo ...`` (label ``F`` = floor);
* ``V vertex_index surface_index label  px py pz  nx ny nz ...`` (a floor's outline, in order);
* ``C category_index mapping_index mapping_name... mpcat40_index mpcat40_name 0 0 0 0 0``
  (the raw mapping name may contain spaces, so the line is read from both ends);
* ``O object_index region_index category_index  cx cy cz  a0x a0y a0z  a1x a1y a1z  r0 r1 r2``
  (an oriented box: centre, two axes, half extents along a0, a1 and a0 x a1);
* ``P portal_index region0 region1 label  xlo ...`` portals, when the file has them (a ``P``
  line whose first field is a 32-character hex name is a panorama and is ignored);
* ``E segment_index object_index id area  px py pz  xlo ylo zlo  xhi yhi zhi ...`` mesh
  segments (only those of ``wall`` objects are used: they tell walls from openings).

Mapping (see docs/importers.md): Matterport3D is already z up, so (x, y) is our floor plane.
A region is a room; its polygon is the union of its floor surfaces, each the polygon of its
``V`` vertices in file order (made valid when the ring crosses itself, or else their convex
hull, with a warning), cleaned like 3D-FRONT floors. Its label is
:data:`sgpredict.vocab.MP3D_REGION_ALIASES` of the region code; codes mapped to ``None``
(``-`` no label, ``Z`` junk) are skipped with a warning. Connections: portals when present, and
every object whose mpcat40 category is ``door``: its oriented box footprint (80% of its width,
at least 0.5 m across the wall) joins the two rooms of its level it overlaps most; and open
passages: two rooms that no door or portal joins, whose outlines run alongside each other
(within 25 cm) over at least 1 m with no wall mesh segment between them. Objects go
through :data:`sgpredict.vocab.MPCAT40_OBJECT_ALIASES`; everything else is counted in the
warnings (``scene.metadata["import_warnings"]``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..schema import Building, Connection, Room, SceneGraph, SceneObject, check_scene
from ..vocab import MP3D_REGION_ALIASES, MPCAT40_NAMES, MPCAT40_OBJECT_ALIASES
from .files import read_bytes
from .front3d import clean_outline, outline_coords

DOOR_WIDTH_FRACTION = 0.8  # a door box narrowed so that it does not reach round a corner
DOOR_MIN_DEPTH = 0.5  # a door box is at least this deep across the wall (m)
MIN_DOOR_OVERLAP = 0.005  # m^2 of overlap for a door to count as touching a room
MAX_LISTED_BAD_LINES = 5
REPAIR_MIN_HULL_FRACTION = 0.8  # a crossed floor ring's largest valid piece must cover this much
# Open passages (doorless openings) between regions; see docs/importers.md for the measurements.
OPEN_MAX_GAP = 0.25  # m: outlines this close run alongside each other (gaps measured 1-20 cm)
MIN_OPENING_LENGTH = 1.0  # m: a wall-free shared stretch this long is an opening, not a doorway
BOUNDARY_STEP = 0.05  # m: outline sampling step
WALL_BAND = (0.5, 1.5)  # m: height range where a wall segment blocks passage
WALL_GROW = 0.05  # m: wall segment boxes grown by this much

_HEX_NAME = re.compile(r"^[0-9a-fA-F]{32}$")


class _Lines:
    """Collects malformed lines as warnings (the first few named, then a count)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.bad: list[str] = []

    def note(self, lineno: int, kind: str, why: str) -> None:
        self.bad.append(f"line {lineno}: {kind} record {why}")

    def warnings(self) -> list[str]:
        if not self.bad:
            return []
        shown = "; ".join(self.bad[:MAX_LISTED_BAD_LINES])
        more = len(self.bad) - MAX_LISTED_BAD_LINES
        tail = f"; and {more} more" if more > 0 else ""
        return [f"skipped {len(self.bad)} malformed line(s): {shown}{tail}"]


def _floats(fields: list[str], start: int, n: int) -> list[float]:
    out = [float(v) for v in fields[start : start + n]]
    if len(out) != n:
        raise ValueError(f"needs {start + n} fields, has {len(fields)}")
    if not all(math.isfinite(v) for v in out):
        raise ValueError("has a non-finite number")
    return out


def _parse_records(text: str, name: str) -> tuple[dict[str, Any], _Lines]:
    lines = text.splitlines()
    if not lines or not lines[0].strip().startswith("ASCII"):
        first = lines[0].strip()[:40] if lines else ""
        raise InputError(
            f"{name}: not a Matterport3D .house file (first line {first!r}, expected 'ASCII 1.1')"
        )
    rec: dict[str, Any] = {
        "levels": {},
        "regions": {},
        "surfaces": {},
        "vertices": {},
        "categories": {},
        "objects": [],
        "portals": [],
        "segments": [],  # (object index, box fields "xlo ylo zlo xhi yhi zhi" as text)
    }
    bad = _Lines(name)
    for lineno, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        kind, f = fields[0], fields[1:]
        try:
            if kind == "L":
                rec["levels"][int(f[0])] = _floats(f, 3, 6)
            elif kind == "R":
                rec["regions"][int(f[0])] = {
                    "level": int(f[1]),
                    "label": f[4],
                    "bbox": _floats(f, 8, 6),
                    "height": _floats(f, 14, 1)[0],
                }
            elif kind == "S":
                rec["surfaces"][int(f[0])] = {"region": int(f[1]), "label": f[3]}
            elif kind == "V":
                rec["vertices"][int(f[0])] = (int(f[1]), _floats(f, 3, 3))
            elif kind == "C":
                if len(f) < 10:
                    raise ValueError(f"needs at least 10 fields, has {len(f)}")
                # idx, mapping_idx, mapping name (may hold spaces), mpcat40 idx, mpcat40 name,
                # then five zeros: read the tail from the end.
                rec["categories"][int(f[0])] = {
                    "raw": " ".join(f[2:-7]),
                    "mpcat40_index": int(f[-7]),
                    "mpcat40": f[-6],
                }
            elif kind == "O":
                rec["objects"].append(
                    {
                        "line": lineno,
                        "index": int(f[0]),
                        "region": int(f[1]),
                        "category": int(f[2]),
                        "centre": _floats(f, 3, 3),
                        "a0": _floats(f, 6, 3),
                        "a1": _floats(f, 9, 3),
                        "radii": _floats(f, 12, 3),
                    }
                )
            elif kind == "E":
                if len(f) < 13:
                    raise ValueError(f"needs 13 fields, has {len(f)}")
                # the box is read only for wall segments (see wall_boxes)
                rec["segments"].append((int(f[1]), f[7:13]))
            elif kind == "P" and f and not _HEX_NAME.match(f[0]):
                rec["portals"].append((int(f[1]), int(f[2])))
        except (ValueError, IndexError) as exc:
            why = str(exc) if isinstance(exc, ValueError) else "has too few fields"
            if why.startswith("could not convert") or why.startswith("invalid literal"):
                why = "has a field that is not a number"
            bad.note(lineno, kind, why)
    return rec, bad


def _region_polygon(
    surfaces: list[list[tuple[float, float]]], where: str, warnings: list[str]
) -> Any:
    """Cleaned shapely polygon of a region's floor surfaces (None when degenerate)."""
    import shapely
    from shapely.geometry import MultiPoint, Polygon
    from shapely.ops import unary_union

    parts = []
    for ring in surfaces:
        if len(ring) < 3:
            warnings.append(f"{where}: a floor surface has {len(ring)} vertices, ignored")
            continue
        poly = Polygon(ring)
        if not poly.is_valid:
            hull = MultiPoint(ring).convex_hull
            pieces = shapely.make_valid(poly)
            pieces = [g for g in getattr(pieces, "geoms", [pieces]) if g.area > 0]
            best = max(pieces, key=lambda g: g.area) if pieces else None
            if best is not None and best.area >= REPAIR_MIN_HULL_FRACTION * hull.area:
                warnings.append(f"{where}: floor outline crosses itself, kept its largest piece")
                poly = best
            else:
                warnings.append(f"{where}: floor outline crosses itself, used its convex hull")
                poly = hull
        if poly.area > 1e-6:
            parts.append(poly)
    if not parts:
        return None
    outline, notes = clean_outline(unary_union(parts))
    warnings.extend(f"{where}: {n}" for n in notes)
    return outline


def _box_axes(obj: dict) -> tuple[float, float, float, float] | None:
    """(width, depth, height, yaw) of an oriented box whose third axis is a0 x a1.

    The most vertical axis is the height; the first of the other two gives the yaw and width.
    """
    a0 = np.asarray(obj["a0"])
    a1 = np.asarray(obj["a1"])
    axes = np.stack([a0, a1, np.cross(a0, a1)])  # (3 axes, 3 coords)
    norms = np.linalg.norm(axes, axis=1)  # (3,)
    if not np.all(norms > 1e-6):
        return None
    axes = axes / norms[:, None]
    radii = np.asarray(obj["radii"])  # (3,) half extents
    up = int(np.argmax(np.abs(axes[:, 2])))
    flat = [i for i in range(3) if i != up]
    h = flat[0]
    yaw = math.atan2(float(axes[h, 1]), float(axes[h, 0]))
    return (2 * float(radii[h]), 2 * float(radii[flat[1]]), 2 * float(radii[up]), yaw)


def room_groups(rooms: list[Room], conns: list[Connection]) -> list[list[str]]:
    """Connected groups of room ids (each in room order; groups ordered by first room)."""
    order = {r.id: i for i, r in enumerate(rooms)}
    adj: dict[str, set[str]] = {r.id: set() for r in rooms}
    for c in conns:
        adj[c.source].add(c.target)
        adj[c.target].add(c.source)
    seen: set[str] = set()
    groups = []
    for r in rooms:
        if r.id in seen:
            continue
        comp, stack = set(), [r.id]
        while stack:
            node = stack.pop()
            if node not in comp:
                comp.add(node)
                stack.extend(adj[node] - comp)
        seen |= comp
        groups.append(sorted(comp, key=order.__getitem__))
    return groups


@dataclass
class _Level:
    """What one level imports to, stage by stage."""

    rooms: list[Room] = field(default_factory=list)
    shapes: dict[str, Any] = field(default_factory=dict)  # room id -> shapely polygon
    ids: dict[int, str] = field(default_factory=dict)  # region index -> room id
    warnings: list[str] = field(default_factory=list)
    edges: set[frozenset[str]] = field(default_factory=set)
    doors_used: int = 0
    openings: int = 0
    objects: list[SceneObject] = field(default_factory=list)
    skipped: dict[str, int] = field(default_factory=dict)
    unmapped: dict[str, int] = field(default_factory=dict)

    def skip(self, why: str) -> None:
        self.skipped[why] = self.skipped.get(why, 0) + 1


def _mpcat40_of(rec: dict[str, Any], cat_index: int) -> str:
    """The mpcat40 name of a ``C`` category (through its index when the name is unknown)."""
    cat = rec["categories"].get(cat_index)
    if cat is None:
        return "unlabeled"
    name40 = cat["mpcat40"]
    idx = cat["mpcat40_index"]
    if name40 not in MPCAT40_NAMES and 0 <= idx < len(MPCAT40_NAMES):
        name40 = MPCAT40_NAMES[idx]
    return name40


def _floor_rings(rec: dict[str, Any]) -> dict[int, list[list[tuple[float, float]]]]:
    """Region index -> the (x, y) rings of its floor surfaces, vertices in file order."""
    rings: dict[int, list[list[tuple[float, float]]]] = {}
    ring_of_surface: dict[int, list[tuple[int, tuple[float, float]]]] = {}
    for vid, (sid, xyz) in rec["vertices"].items():
        ring_of_surface.setdefault(sid, []).append((vid, (xyz[0], xyz[1])))
    for sid, surf in sorted(rec["surfaces"].items()):
        if surf["label"] != "F":
            continue
        pts = [p for _, p in sorted(ring_of_surface.get(sid, []))]
        rings.setdefault(surf["region"], []).append(pts)
    return rings


def _region_label(code: str, where: str, warns: list[str]) -> tuple[bool, str]:
    """(keep, label) of a region code; codes meaning no label or junk are not kept."""
    if code not in MP3D_REGION_ALIASES:
        warns.append(f"{where}: unknown region code, labelled other_room")
        return True, "other_room"
    label = MP3D_REGION_ALIASES[code]
    if label is None:
        kind = "no label" if code == "-" else "junk"
        warns.append(f"{where}: region code means {kind}, region skipped")
        return False, ""
    return True, label


def _region_room(
    region: dict, rings: list | None, rid: str, label: str, where: str, warns: list[str]
) -> Room | None:
    """The room of one region: its floor outline and heights (None: skipped)."""
    if rings is None:
        warns.append(f"{where}: no floor surface, region skipped")
        return None
    outline = _region_polygon(rings, where, warns)
    coords = outline_coords(outline) if outline is not None else None
    if coords is None:
        warns.append(f"{where}: floor polygon is degenerate, region skipped")
        return None
    zlo = region["bbox"][2]
    return Room(
        id=rid,
        label=label,
        polygon=coords,
        floor_height=round(zlo, 4),
        ceiling_height=round(zlo + region["height"], 4) if region["height"] > 0 else None,
    )


def _import_rooms(rec: dict[str, Any]) -> dict[int, _Level]:
    """Stage 1: every labelled region with a floor becomes a room of its level."""
    from shapely.geometry import Polygon

    rings = _floor_rings(rec)
    levels: dict[int, _Level] = {}
    for ridx, region in sorted(rec["regions"].items()):
        code = region["label"]
        where = f"region {ridx} (code {code!r})"
        lvl = levels.setdefault(region["level"], _Level())
        keep, label = _region_label(code, where, lvl.warnings)
        if not keep:
            continue
        room = _region_room(
            region, rings.get(ridx), f"R{len(lvl.rooms)}", label, where, lvl.warnings
        )
        if room is None:
            continue
        lvl.rooms.append(room)
        lvl.shapes[room.id] = Polygon(room.polygon)
        lvl.ids[ridx] = room.id
    return levels


def _portal_edges(rec: dict[str, Any], levels: dict[int, _Level]) -> None:
    """Stage 2a: ``P`` portal records join their two regions (same level only)."""
    level_of_region = {ridx: r["level"] for ridx, r in rec["regions"].items()}
    for r0, r1 in rec["portals"]:
        lv = level_of_region.get(r0)
        if lv is None or lv != level_of_region.get(r1):
            continue
        a, b = levels[lv].ids.get(r0), levels[lv].ids.get(r1)
        if a and b and a != b:
            levels[lv].edges.add(frozenset((a, b)))


def _door_footprint(obj: dict) -> Any:
    """A door object's floor footprint: narrowed to a fraction of its width, at least
    :data:`DOOR_MIN_DEPTH` deep across the wall (None for a degenerate box)."""
    from shapely.geometry import Polygon

    box = _box_axes(obj)
    if box is None:
        return None
    width, depth, _, yaw = box
    cx, cy = obj["centre"][0], obj["centre"][1]
    c, s = math.cos(yaw), math.sin(yaw)
    hw, hd = DOOR_WIDTH_FRACTION * width / 2, max(depth, DOOR_MIN_DEPTH) / 2
    return Polygon(
        [
            (cx + c * x - s * y, cy + s * x + c * y)
            for x, y in ((-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd))
        ]
    )


def _door_edges(rec: dict[str, Any], levels: dict[int, _Level]) -> None:
    """Stage 2b: every ``door`` object joins the two rooms of its level it overlaps most."""
    level_of_region = {ridx: r["level"] for ridx, r in rec["regions"].items()}
    for obj in rec["objects"]:
        if _mpcat40_of(rec, obj["category"]) != "door":
            continue
        lv = level_of_region.get(obj["region"])
        if lv is None or lv not in levels:
            continue
        foot = _door_footprint(obj)
        if foot is None:
            continue
        overlaps = sorted(
            (
                (foot.intersection(shape).area, rid)
                for rid, shape in levels[lv].shapes.items()
                if foot.intersects(shape)
            ),
            reverse=True,
        )
        overlaps = [o for o in overlaps if o[0] >= MIN_DOOR_OVERLAP]
        if len(overlaps) >= 2:
            levels[lv].edges.add(frozenset((overlaps[0][1], overlaps[1][1])))
            levels[lv].doors_used += 1


def wall_boxes(rec: dict[str, Any]) -> np.ndarray | None:
    """(M, 4) floor-plane boxes ``[xlo, ylo, xhi, yhi]`` of the wall mesh segments at body
    height, or None when the file has none.

    Segments (``E`` records) of objects of mpcat40 category ``wall`` whose height range meets
    :data:`WALL_BAND` (a doorway or an opening has no wall there), each grown by
    :data:`WALL_GROW`. Segments with unreadable numbers are ignored.
    """
    walls = {o["index"] for o in rec["objects"] if _mpcat40_of(rec, o["category"]) == "wall"}
    rows = []
    for obj, fields in rec["segments"]:
        if obj not in walls:
            continue
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            continue
    if not rows:
        return None
    b = np.asarray(rows)  # (M, 6) xlo ylo zlo xhi yhi zhi
    b = b[np.isfinite(b).all(axis=1) & (b[:, 2] < WALL_BAND[1]) & (b[:, 5] > WALL_BAND[0])]
    if not len(b):
        return None
    return np.stack(
        [b[:, 0] - WALL_GROW, b[:, 1] - WALL_GROW, b[:, 3] + WALL_GROW, b[:, 4] + WALL_GROW],
        axis=1,
    )


def _in_boxes(xy: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(n,) whether each point of ``xy`` (n, 2) lies in any of ``boxes`` (M, 4)."""
    x, y = xy[:, :1], xy[:, 1:]  # (n, 1)
    inside = (x >= boxes[:, 0]) & (x <= boxes[:, 2]) & (y >= boxes[:, 1]) & (y <= boxes[:, 3])
    return inside.any(axis=1)  # (n,)


def open_boundary_run(a: Any, b: Any, walls: np.ndarray | None = None) -> float:
    """Longest stretch (m) of ``a``'s outline that runs alongside ``b`` with no wall between.

    ``a``'s outline is sampled every :data:`BOUNDARY_STEP`. A sample runs alongside ``b`` when
    it is within :data:`OPEN_MAX_GAP` of ``b`` across the outline (the line to the nearest
    point of ``b`` makes at least 60 degrees with the outline, so the ends of a perpendicular
    edge near ``b`` do not count), and is walled when the middle of that line lies in one of
    the ``walls`` boxes ((M, 4) ``[xlo, ylo, xhi, yhi]``, see :func:`wall_boxes`). The run is
    contiguous (around the ring).
    """
    import shapely

    ring = a.exterior
    n = max(1, int(ring.length / BOUNDARY_STEP))
    s = np.arange(n) * BOUNDARY_STEP  # (n,) arc length of the samples
    pts = shapely.line_interpolate_point(ring, s)  # (n,)
    lines = shapely.shortest_line(pts, b)  # (n,) sample -> nearest point of b
    ends = shapely.get_coordinates(lines).reshape(n, 2, 2)  # (n, [p, q], xy)
    gap = ends[:, 1] - ends[:, 0]  # (n, 2)
    dist = np.linalg.norm(gap, axis=1)  # (n,)
    ahead = shapely.get_coordinates(shapely.line_interpolate_point(ring, (s + 0.01) % ring.length))
    behind = shapely.get_coordinates(shapely.line_interpolate_point(ring, (s - 0.01) % ring.length))
    tangent = ahead - behind  # (n, 2)
    cos = np.abs((tangent * gap).sum(axis=1)) / np.maximum(
        np.linalg.norm(tangent, axis=1) * dist, 1e-12
    )
    near = (dist <= OPEN_MAX_GAP) & ((dist < 0.01) | (cos <= 0.5))  # (n,)
    if not near.any():
        return 0.0
    if walls is not None:
        mid = (ends[:, 0] + ends[:, 1]) / 2  # (n, 2)
        x0, y0, x1, y1 = a.bounds
        g = OPEN_MAX_GAP
        close = (walls[:, 0] <= x1 + g) & (walls[:, 2] >= x0 - g)
        close &= (walls[:, 1] <= y1 + g) & (walls[:, 3] >= y0 - g)
        near &= ~_in_boxes(mid, walls[close])
    if near.all():
        return n * BOUNDARY_STEP
    start = int(np.argmin(near))  # a sample off the run: unroll the ring from there
    best = run = 0
    for flag in np.roll(near, -start):
        run = run + 1 if flag else 0
        best = max(best, run)
    return best * BOUNDARY_STEP


def _opening_edges(rec: dict[str, Any], levels: dict[int, _Level]) -> None:
    """Stage 2c: rooms whose outlines run alongside each other, with no wall between, over
    at least :data:`MIN_OPENING_LENGTH` are joined by an open passage (where no door or
    portal already joins them)."""
    walls = wall_boxes(rec)
    for lvl in levels.values():
        ids = list(lvl.shapes)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                key = frozenset((a, b))
                if key in lvl.edges or lvl.shapes[a].distance(lvl.shapes[b]) > OPEN_MAX_GAP:
                    continue
                run = min(
                    open_boundary_run(lvl.shapes[a], lvl.shapes[b], walls),
                    open_boundary_run(lvl.shapes[b], lvl.shapes[a], walls),
                )
                if run >= MIN_OPENING_LENGTH:
                    lvl.edges.add(key)
                    lvl.openings += 1
        if walls is None and lvl.openings:
            lvl.warnings.append(
                "the file has no wall mesh segments: every shared outline stretch of "
                f"{MIN_OPENING_LENGTH:g} m or more was taken as an open passage"
            )


def _object_room(obj: dict, lvl: _Level) -> str | None:
    """The room of an object: its region's, else the room containing its centre."""
    from shapely.geometry import Point

    rid = lvl.ids.get(obj["region"])
    if rid is not None:
        return rid
    x, y = obj["centre"][0], obj["centre"][1]
    return next((r for r, shp in lvl.shapes.items() if shp.contains(Point(x, y))), None)


def _import_objects(rec: dict[str, Any], levels: dict[int, _Level]) -> int:
    """Stage 3: ``O`` records through their mpcat40 category; returns the orphan count."""
    level_of_region = {ridx: r["level"] for ridx, r in rec["regions"].items()}
    orphans = 0
    for obj in rec["objects"]:
        lv = level_of_region.get(obj["region"])
        if lv is None or lv not in levels:
            orphans += 1
            continue
        lvl = levels[lv]
        name40 = _mpcat40_of(rec, obj["category"])
        if name40 == "door":
            lvl.skip("doors (used for connectivity)")
            continue
        label = MPCAT40_OBJECT_ALIASES.get(name40)
        if label is None:
            lvl.skip("mpcat40 category we do not map")
            lvl.unmapped[name40] = lvl.unmapped.get(name40, 0) + 1
            continue
        box = _box_axes(obj)
        if box is None or not all(v > 1e-3 for v in box[:3]):
            lvl.skip("degenerate box")
            continue
        rid = _object_room(obj, lvl)
        if rid is None:
            lvl.skip("in a skipped region and inside no room")
            continue
        width, depth, height, yaw = box
        x, y, z = obj["centre"]
        lvl.objects.append(
            SceneObject(
                id=f"O{len(lvl.objects)}",
                room=rid,
                label=label,
                position=(round(x, 4), round(y, 4), round(z, 4)),
                size=(round(width, 4), round(depth, 4), round(height, 4)),
                yaw=round(yaw, 6) + 0.0,
            )
        )
    return orphans


def _level_connections(lvl: _Level) -> list[Connection]:
    order = {r.id: i for i, r in enumerate(lvl.rooms)}
    pairs = sorted(
        (tuple(sorted(e, key=lambda r: order[r])) for e in lvl.edges),
        key=lambda ab: (order[ab[0]], order[ab[1]]),
    )
    return [Connection(source=a, target=b) for a, b in pairs]


def _level_scene(lv: int, lvl: _Level, common: list[str], house: str, name: str) -> SceneGraph:
    """Stage 4: one level's scene graph, with its warnings."""
    warns = list(common) + lvl.warnings
    if lvl.skipped:
        parts = ", ".join(f"{n} {why}" for why, n in sorted(lvl.skipped.items()))
        warns.append(f"skipped {sum(lvl.skipped.values())} object(s): {parts}")
    if lvl.unmapped:
        top = sorted(lvl.unmapped.items(), key=lambda kv: (-kv[1], kv[0]))
        warns.append("unmapped mpcat40 categories: " + ", ".join(f"{k} x{n}" for k, n in top))
    conns = _level_connections(lvl)
    groups = room_groups(lvl.rooms, conns)
    if len(groups) > 1:
        warns.append(
            f"doors and open passages connect the rooms into {len(groups)} separate groups: "
            + " ".join("{" + ", ".join(g) + "}" for g in groups)
        )
    scene = SceneGraph(
        building=Building(id="B0", name=f"{house}_level{lv}"),
        rooms=lvl.rooms,
        connections=conns,
        objects=lvl.objects,
        metadata={
            "source": "matterport3d",
            "source_file": name,
            "level": lv,
            "region_of_room": {rid: ridx for ridx, rid in lvl.ids.items()},
            "connections_from_doors": lvl.doors_used,
            "connections_from_openings": lvl.openings,
            "import_warnings": warns,
        },
    )
    problems = check_scene(scene)
    if problems:
        raise InputError(f"{name}: level {lv}: imported scene is invalid: {problems[0]}")
    return scene


def parse_mp3d(text: str, name: str = "<input>") -> list[SceneGraph]:
    """Scene graphs (one per level, by level index) of the text of a ``.house`` file.

    The stages: rooms (regions), connections (portals, door objects, open passages), objects,
    then one scene graph per level.
    """
    rec, bad = _parse_records(text, name)
    if not rec["regions"]:
        raise InputError(f"{name}: no region (R) records")
    house = Path(name).stem if name != "<stdin>" else "stdin"
    common: list[str] = bad.warnings()
    levels = _import_rooms(rec)
    _portal_edges(rec, levels)
    _door_edges(rec, levels)
    _opening_edges(rec, levels)
    orphans = _import_objects(rec, levels)
    if orphans:
        common.append(f"skipped {orphans} object(s) whose region index is not in the file")
    scenes: list[SceneGraph] = []
    for lv in sorted(levels):
        if not levels[lv].rooms:
            common.append(f"level {lv}: no usable region, no scene graph for it")
            continue
        scenes.append(_level_scene(lv, levels[lv], common, house, name))
    if not scenes:
        raise InputError(f"{name}: no usable region on any level")
    return scenes


def load_mp3d(path: str | Path) -> list[SceneGraph]:
    """Import a Matterport3D ``.house`` file: one scene graph per level (``-`` = stdin).

    Raises :class:`InputError` naming the file when nothing usable is in it; what was skipped
    is listed in each scene's ``metadata["import_warnings"]``.
    """
    name = "<stdin>" if str(path) == "-" else str(path)
    data = read_bytes(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from exc
    return parse_mp3d(text, name=name)
