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
  line whose first field is a 32-character hex name is a panorama and is ignored).

Mapping (see docs/importers.md): Matterport3D is already z up, so (x, y) is our floor plane.
A region is a room; its polygon is the union of its floor surfaces, each the polygon of its
``V`` vertices in file order (made valid when the ring crosses itself, or else their convex
hull, with a warning), cleaned like 3D-FRONT floors. Its label is
:data:`sgpredict.vocab.MP3D_REGION_ALIASES` of the region code; codes mapped to ``None``
(``-`` no label, ``Z`` junk) are skipped with a warning. Connections: portals when present, and
every object whose mpcat40 category is ``door``: its oriented box footprint (80% of its width,
at least 0.5 m across the wall) joins the two rooms of its level it overlaps most. Objects go
through :data:`sgpredict.vocab.MPCAT40_OBJECT_ALIASES`; everything else is counted in the
warnings (``scene.metadata["import_warnings"]``).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..schema import Building, Connection, Room, SceneGraph, SceneObject, check_scene
from ..vocab import MP3D_REGION_ALIASES, MPCAT40_OBJECT_ALIASES
from .files import read_bytes
from .front3d import clean_outline, outline_coords

# The 42 mpcat40 categories by index (Matterport3D's mpcat40.tsv, column "mpcat40").
MPCAT40_NAMES: tuple[str, ...] = (
    "void", "wall", "floor", "chair", "door", "table", "picture", "cabinet", "cushion", "window",
    "sofa", "bed", "curtain", "chest_of_drawers", "plant", "sink", "stairs", "ceiling", "toilet",
    "stool", "towel", "mirror", "tv_monitor", "shower", "column", "bathtub", "counter",
    "fireplace", "lighting", "beam", "railing", "shelving", "blinds", "gym_equipment", "seating",
    "board_panel", "furniture", "appliances", "clothes", "objects", "misc", "unlabeled",
)  # fmt: skip

DOOR_WIDTH_FRACTION = 0.8  # a door box narrowed so that it does not reach round a corner
DOOR_MIN_DEPTH = 0.5  # a door box is at least this deep across the wall (m)
MIN_DOOR_OVERLAP = 0.005  # m^2 of overlap for a door to count as touching a room
MAX_LISTED_BAD_LINES = 5
REPAIR_MIN_HULL_FRACTION = 0.8  # a crossed floor ring's largest valid piece must cover this much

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
                        "region": int(f[1]),
                        "category": int(f[2]),
                        "centre": _floats(f, 3, 3),
                        "a0": _floats(f, 6, 3),
                        "a1": _floats(f, 9, 3),
                        "radii": _floats(f, 12, 3),
                    }
                )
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


def parse_mp3d(text: str, name: str = "<input>") -> list[SceneGraph]:
    """Scene graphs (one per level, by level index) of the text of a ``.house`` file."""
    from shapely.geometry import Point, Polygon

    rec, bad = _parse_records(text, name)
    if not rec["regions"]:
        raise InputError(f"{name}: no region (R) records")
    house_name = Path(name).stem if name != "<stdin>" else "stdin"
    common: list[str] = bad.warnings()

    # Floor rings per region -------------------------------------------------------------
    rings: dict[int, list[list[tuple[float, float]]]] = {}
    ring_of_surface: dict[int, list[tuple[int, tuple[float, float]]]] = {}
    for vid, (sid, xyz) in rec["vertices"].items():
        ring_of_surface.setdefault(sid, []).append((vid, (xyz[0], xyz[1])))
    for sid, surf in sorted(rec["surfaces"].items()):
        if surf["label"] != "F":
            continue
        pts = [p for _, p in sorted(ring_of_surface.get(sid, []))]
        rings.setdefault(surf["region"], []).append(pts)

    levels: dict[int, dict[str, Any]] = {}
    for ridx, region in sorted(rec["regions"].items()):
        code = region["label"]
        where = f"region {ridx} (code {code!r})"
        lvl = levels.setdefault(
            region["level"], {"rooms": [], "shapes": {}, "ids": {}, "warnings": []}
        )
        warns = lvl["warnings"]
        if code in MP3D_REGION_ALIASES:
            label = MP3D_REGION_ALIASES[code]
            if label is None:
                kind = "no label" if code == "-" else "junk"
                warns.append(f"{where}: region code means {kind}, region skipped")
                continue
        else:
            label = "other_room"
            warns.append(f"{where}: unknown region code, labelled other_room")
        if ridx not in rings:
            warns.append(f"{where}: no floor surface, region skipped")
            continue
        outline = _region_polygon(rings[ridx], where, warns)
        if outline is None:
            warns.append(f"{where}: floor polygon is degenerate, region skipped")
            continue
        coords = outline_coords(outline)
        if coords is None:
            warns.append(f"{where}: floor polygon is degenerate, region skipped")
            continue
        rid = f"R{len(lvl['rooms'])}"
        zlo = region["bbox"][2]
        lvl["rooms"].append(
            Room(
                id=rid,
                label=label,
                polygon=coords,
                floor_height=round(zlo, 4),
                ceiling_height=round(zlo + region["height"], 4) if region["height"] > 0 else None,
            )
        )
        lvl["shapes"][rid] = Polygon(coords)
        lvl["ids"][ridx] = rid

    level_of_region = {ridx: r["level"] for ridx, r in rec["regions"].items()}

    def mpcat40_of(cat_index: int) -> str:
        cat = rec["categories"].get(cat_index)
        if cat is None:
            return "unlabeled"
        name40 = cat["mpcat40"]
        idx = cat["mpcat40_index"]
        if name40 not in MPCAT40_NAMES and 0 <= idx < len(MPCAT40_NAMES):
            name40 = MPCAT40_NAMES[idx]
        return name40

    # Connections -------------------------------------------------------------------------
    edges: dict[int, set[frozenset[str]]] = {lv: set() for lv in levels}
    for r0, r1 in rec["portals"]:
        lv = level_of_region.get(r0)
        if lv is None or lv != level_of_region.get(r1):
            continue
        a, b = levels[lv]["ids"].get(r0), levels[lv]["ids"].get(r1)
        if a and b and a != b:
            edges[lv].add(frozenset((a, b)))
    doors_used: dict[int, int] = {lv: 0 for lv in levels}
    for obj in rec["objects"]:
        if mpcat40_of(obj["category"]) != "door":
            continue
        lv = level_of_region.get(obj["region"])
        if lv is None or lv not in levels:
            continue
        box = _box_axes(obj)
        if box is None:
            continue
        width, depth, _, yaw = box
        cx, cy = obj["centre"][0], obj["centre"][1]
        c, s = math.cos(yaw), math.sin(yaw)
        hw, hd = DOOR_WIDTH_FRACTION * width / 2, max(depth, DOOR_MIN_DEPTH) / 2
        foot = Polygon(
            [
                (cx + c * x - s * y, cy + s * x + c * y)
                for x, y in ((-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd))
            ]
        )
        overlaps = sorted(
            (
                (foot.intersection(shape).area, rid)
                for rid, shape in levels[lv]["shapes"].items()
                if foot.intersects(shape)
            ),
            reverse=True,
        )
        overlaps = [o for o in overlaps if o[0] >= MIN_DOOR_OVERLAP]
        if len(overlaps) >= 2:
            edges[lv].add(frozenset((overlaps[0][1], overlaps[1][1])))
            doors_used[lv] += 1

    # Objects -----------------------------------------------------------------------------
    objects: dict[int, list[SceneObject]] = {lv: [] for lv in levels}
    skipped: dict[int, dict[str, int]] = {lv: {} for lv in levels}
    unmapped: dict[int, dict[str, int]] = {lv: {} for lv in levels}
    orphans = 0
    for obj in rec["objects"]:
        lv = level_of_region.get(obj["region"])
        if lv is None or lv not in levels:
            orphans += 1
            continue
        skip = skipped[lv]
        name40 = mpcat40_of(obj["category"])
        if name40 == "door":
            skip["doors (used for connectivity)"] = skip.get("doors (used for connectivity)", 0) + 1
            continue
        label = MPCAT40_OBJECT_ALIASES.get(name40)
        if label is None:
            skip["mpcat40 category we do not map"] = (
                skip.get("mpcat40 category we do not map", 0) + 1
            )
            unmapped[lv][name40] = unmapped[lv].get(name40, 0) + 1
            continue
        box = _box_axes(obj)
        if box is None or not all(v > 1e-3 for v in box[:3]):
            skip["degenerate box"] = skip.get("degenerate box", 0) + 1
            continue
        width, depth, height, yaw = box
        x, y, z = obj["centre"]
        rid = levels[lv]["ids"].get(obj["region"])
        if rid is None:
            hits = [r for r, shp in levels[lv]["shapes"].items() if shp.contains(Point(x, y))]
            if not hits:
                skip["in a skipped region and inside no room"] = (
                    skip.get("in a skipped region and inside no room", 0) + 1
                )
                continue
            rid = hits[0]
        objects[lv].append(
            SceneObject(
                id=f"O{len(objects[lv])}",
                room=rid,
                label=label,
                position=(round(x, 4), round(y, 4), round(z, 4)),
                size=(round(width, 4), round(depth, 4), round(height, 4)),
                yaw=round(yaw, 6) + 0.0,
            )
        )
    if orphans:
        common.append(f"skipped {orphans} object(s) whose region index is not in the file")

    scenes: list[SceneGraph] = []
    for lv in sorted(levels):
        lvl = levels[lv]
        if not lvl["rooms"]:
            common.append(f"level {lv}: no usable region, no scene graph for it")
            continue
        warns = list(common) + lvl["warnings"]
        if skipped[lv]:
            parts = ", ".join(f"{n} {why}" for why, n in sorted(skipped[lv].items()))
            warns.append(f"skipped {sum(skipped[lv].values())} object(s): {parts}")
        if unmapped[lv]:
            top = sorted(unmapped[lv].items(), key=lambda kv: (-kv[1], kv[0]))
            warns.append("unmapped mpcat40 categories: " + ", ".join(f"{k} x{n}" for k, n in top))
        order = {r.id: i for i, r in enumerate(lvl["rooms"])}
        conns = [
            Connection(source=a, target=b)
            for a, b in sorted(
                (tuple(sorted(e, key=lambda r: order[r])) for e in edges[lv]),
                key=lambda ab: (order[ab[0]], order[ab[1]]),
            )
        ]
        groups = room_groups(lvl["rooms"], conns)
        if len(groups) > 1:
            warns.append(
                f"door objects connect the rooms into {len(groups)} separate groups (open "
                "passages without a door are not in the file): "
                + " ".join("{" + ", ".join(g) + "}" for g in groups)
            )
        scene = SceneGraph(
            building=Building(id="B0", name=f"{house_name}_level{lv}"),
            rooms=lvl["rooms"],
            connections=conns,
            objects=objects[lv],
            metadata={
                "source": "matterport3d",
                "source_file": name,
                "level": lv,
                "region_of_room": {rid: ridx for ridx, rid in lvl["ids"].items()},
                "connections_from_doors": doors_used[lv],
                "import_warnings": warns,
            },
        )
        problems = check_scene(scene)
        if problems:
            raise InputError(f"{name}: level {lv}: imported scene is invalid: {problems[0]}")
        scenes.append(scene)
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
