"""3D-FRONT importer: one house JSON file -> one sgpredict scene graph.

What is read (see docs/importers.md for every choice):

* **Frame.** 3D-FRONT is y-up. A point ``(x, y, z)`` becomes ``(X, Y, Z) = (x, -z, y)``: a proper
  rotation (a quarter turn about the x axis), so handedness and counter-clockwise order are kept
  and a rotation by ``theta`` about 3D-FRONT's up axis is a yaw of ``theta`` about our z axis.
* **Rooms** are ``scene.room[]`` entries with at least one ``Floor`` mesh among their children.
  The floor polygon is the union of the floor triangles projected on the floor plane, cleaned:
  closing by ``+eps`` then ``-eps`` (``eps`` = 1 cm, mitred joins) to seal cracks between
  triangles, the largest piece when the union falls apart, its exterior ring (holes such as
  columns are filled), then simplified at 5 mm. Labels come from
  :data:`sgpredict.vocab.FRONT3D_ROOM_ALIASES`; an unknown type becomes ``other_room`` with a
  warning. Rooms without a floor mesh (3D-FRONT's catch-all ``OtherRoom``) are skipped with a
  warning.
* **Connections** come from *portals*: every ``Door`` and ``Hole`` mesh and every ``Pocket``
  mesh (the reveal of a wall opening) that reaches within 15 cm of the floor (a window's pocket
  starts at its sill), each as the convex hull of its vertices on the floor plane buffered by
  5 cm; and every door placement (furniture listed in
  ``extension.door`` or whose title/category names a door: an oriented box at the placement,
  0.8 m x scale wide along its local x axis, 0.4 m deep across the wall). A portal connects the
  two rooms whose floors it overlaps most (each overlap at least 0.002 m^2). Two floors that touch
  without a wall between them (their 2 cm buffers overlap along at least 0.5 m) are also
  connected: that is an open passage.
* **Objects** are room children that reference ``furniture[]``: label by
  :func:`sgpredict.vocab.front3d_object_label` on ``category`` then ``title``; size = the model
  ``bbox`` (or ``size``, or the placement's ``replace_bbox`` in cm) times ``|scale|``, reordered
  to (width, depth, height); position = placement + half the height (3D-FUTURE models stand on
  their origin); yaw = the angle of the rotated local x axis in our floor plane. Doors and windows
  are not objects. Everything skipped is counted in the scene's warnings.

Warnings are returned in ``scene.metadata["import_warnings"]`` (list of strings), never printed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..schema import Building, Connection, Room, SceneGraph, SceneObject, check_scene
from ..vocab import FRONT3D_ROOM_ALIASES, front3d_object_label
from .files import read_bytes
from .json import loads_json

# Geometry tolerances (metres / square metres).
CLOSE_EPS = 0.01  # closing radius that seals cracks between floor triangles
SIMPLIFY_TOL = 0.005  # Douglas-Peucker tolerance on the cleaned outline
MIN_PIECE_AREA = 0.05  # floor pieces / holes smaller than this are dropped without a warning
PORTAL_BUFFER = 0.05  # a door/hole mesh is grown by this much before testing floor overlap
DOOR_WIDTH = 0.8  # default door leaf width (times the placement's x scale)
DOOR_DEPTH = 0.4  # depth of a door placement's box across the wall
MIN_PORTAL_OVERLAP = 0.002  # m^2 of overlap for a portal to count as touching a floor
OPEN_BUFFER = 0.02  # floors closer than 2 x this with no wall between are an open passage
MIN_OPEN_LENGTH = 0.5  # shared boundary length for an open passage
POCKET_MAX_SILL = 0.15  # a Pocket (opening reveal) reaching this close to the floor is a doorway
PORTAL_MESH_TYPES = ("Door", "Hole", "Pocket")
MAX_ROOM_LENGTH = 12.0  # the paper's filter: no room longer than this (axis-aligned extent)
MAX_COORD = 1e4  # |coordinate| beyond 10 km is treated as corrupt, like NaN

FAILED_PREFIX = "error: "
FILTERED_PREFIX = "filtered: "


def _require(obj: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise InputError(f"missing key {where}.{key}")
    value = obj[key]
    if not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise InputError(f"{where}.{key} should be {names}, got {type(value).__name__}")
    return value


def to_floor_plane(x: float, z: float) -> tuple[float, float]:
    """3D-FRONT (x, z) on its floor plane -> our (X, Y) = (x, -z)."""
    return (float(x), float(-z))


def quaternion_yaw(q: list[float]) -> float:
    """Yaw (about our z axis) of a 3D-FRONT rotation quaternion ``[qx, qy, qz, qw]``.

    The yaw is the angle of the rotated local x axis projected on our floor plane.
    """
    qx, qy, qz, qw = (float(v) for v in q)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError("rotation quaternion is zero or not finite")
    qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    # First column of the rotation matrix = the rotated local x axis, in 3D-FRONT coordinates.
    rx = 1.0 - 2.0 * (qy * qy + qz * qz)
    rz = 2.0 * (qx * qz - qw * qy)
    X, Y = to_floor_plane(rx, rz)
    return math.atan2(Y, X)


# ---------------------------------------------------------------------------------------------
# Geometry helpers


def clean_outline(geom, eps: float = CLOSE_EPS, tol: float = SIMPLIFY_TOL):
    """Closed, single-piece, hole-free, simplified polygon of a union of floor triangles.

    Returns ``(polygon | None, notes)`` where ``notes`` lists what was dropped (pieces, holes).
    """
    from ..geometry.polygons import closed_outline

    outline, dropped, holes = closed_outline(geom, eps, tol)
    notes: list[str] = []
    dropped = [a for a in dropped if a >= MIN_PIECE_AREA]
    if dropped:
        kept = outline.area if outline is not None else 0.0
        notes.append(
            f"kept the largest floor piece ({kept:.2f} m^2), dropped "
            f"{len(dropped)} separate piece(s) of {sum(dropped):.2f} m^2"
        )
    big_holes = [a for a in holes if a >= MIN_PIECE_AREA]
    if big_holes:
        notes.append(f"filled {len(big_holes)} hole(s) of {sum(big_holes):.2f} m^2 in the floor")
    return outline, notes


def polygon_coords(poly) -> list[tuple[float, float]]:
    """Open, counter-clockwise vertex list of a shapely polygon (rounded to 0.1 mm)."""
    from shapely.geometry.polygon import orient

    ring = list(orient(poly, sign=1.0).exterior.coords)[:-1]
    out: list[tuple[float, float]] = []
    for x, y in ring:
        p = (round(float(x), 4), round(float(y), 4))
        if not out or out[-1] != p:
            out.append(p)
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()
    return out


def outline_coords(outline) -> list[tuple[float, float]] | None:
    """Vertex list of a cleaned outline that passes the schema's polygon checks, or None.

    Rounding to 0.1 mm can make a pinched outline touch itself; such a ring is repaired by a
    zero buffer (largest piece) once, and given up on (None) when that does not help.
    """
    from shapely.geometry import MultiPolygon, Polygon

    from ..schema import polygon_problem

    coords = polygon_coords(outline)
    if len(coords) >= 3 and polygon_problem(coords) is None:
        return coords
    fixed = Polygon(coords).buffer(0) if len(coords) >= 3 else Polygon()
    if isinstance(fixed, MultiPolygon):
        fixed = max(fixed.geoms, key=lambda g: g.area)
    if fixed.is_empty or fixed.area <= 0:
        return None
    coords = polygon_coords(Polygon(fixed.exterior))
    if len(coords) >= 3 and polygon_problem(coords) is None:
        return coords
    return None


def _mesh_points(mesh: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (F, 3) triangle indices of a mesh entry; raises ValueError."""
    xyz = mesh.get("xyz")
    faces = mesh.get("faces")
    if not isinstance(xyz, list) or not isinstance(faces, list):
        raise ValueError(f"{where}: 'xyz' or 'faces' missing or not a list")
    try:
        v = np.asarray(xyz, dtype=float)
        f = np.asarray(faces, dtype=np.int64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{where}: non-numeric vertices or faces") from exc
    if v.size % 3 or f.size % 3:
        raise ValueError(f"{where}: 'xyz' or 'faces' length is not a multiple of 3")
    v = v.reshape(-1, 3)  # (V, 3)
    f = f.reshape(-1, 3)  # (F, 3)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"{where}: face index out of range (mesh has {len(v)} vertices)")
    return v, f


def _floor_triangles(mesh: dict, where: str, warnings: list[str]) -> tuple[list, float | None]:
    """Shapely triangles of a Floor mesh on our floor plane, plus its height (3D-FRONT y)."""
    from shapely.geometry import Polygon

    v, f = _mesh_points(mesh, where)
    if len(f) == 0:
        warnings.append(f"{where}: floor mesh has no triangles")
        return [], None
    tri = v[f]  # (F, 3 corners, 3 coords)
    finite = (np.isfinite(tri) & (np.abs(tri) < MAX_COORD)).all(axis=(1, 2))  # (F,)
    if not finite.all():
        warnings.append(
            f"{where}: skipped {int((~finite).sum())} of {len(f)} floor triangles with "
            "non-finite (NaN/inf) vertices"
        )
    out = []
    for t in tri[finite]:
        poly = Polygon([to_floor_plane(p[0], p[2]) for p in t])
        if poly.is_valid and poly.area > 1e-10:
            out.append(poly)
    height = float(np.median(tri[finite][:, :, 1])) if finite.any() else None
    return out, height


def _box(cx: float, cy: float, width: float, depth: float, yaw: float):
    from shapely.geometry import Polygon

    c, s = math.cos(yaw), math.sin(yaw)
    hw, hd = width / 2, depth / 2
    corners = [(-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd)]
    return Polygon([(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners])


def _is_door_text(text: Any) -> bool:
    return isinstance(text, str) and "door" in text.lower() and "cabinet" not in text.lower()


def _is_window_text(text: Any) -> bool:
    return isinstance(text, str) and "window" in text.lower()


def _triple(value: Any) -> tuple[float, float, float] | None:
    if isinstance(value, list) and len(value) == 1 and isinstance(value[0], list):
        value = value[0]  # some files wrap the triple in a list
    if isinstance(value, list) and len(value) == 3:
        try:
            return (float(value[0]), float(value[1]), float(value[2]))
        except (TypeError, ValueError):
            return None
    return None


def _model_size(furn: dict, child: dict) -> tuple[float, float, float] | None:
    """Unscaled model extents (width, depth, height) in metres, or None when the file has none.

    3D-FRONT files disagree on the axis order, measured on the 7 houses in ../shared/data:
    ``furniture[].size`` and a placement's ``replace_bbox`` (cm) are (x, depth, height), as is
    ``bbox`` when it equals ``size``; but in entries that carry a ``category`` key, ``bbox`` is
    (x, height, depth) (y up). We prefer ``size``, then ``replace_bbox``, then ``bbox``.
    """
    size = _triple(furn.get("size"))
    if size is not None:
        return size
    rb = child.get("replace_bbox")
    if isinstance(rb, dict) and all(k in rb for k in ("xLen", "yLen", "zLen")):
        try:
            return (float(rb["xLen"]) / 100, float(rb["yLen"]) / 100, float(rb["zLen"]) / 100)
        except (TypeError, ValueError):
            pass
    bbox = _triple(furn.get("bbox"))
    if bbox is not None and "category" in furn:
        return (bbox[0], bbox[2], bbox[1])
    return bbox


def _ref(child: Any) -> str | None:
    """The ``ref`` of a room child (None when the child or its ref is malformed)."""
    ref = child.get("ref") if isinstance(child, dict) else None
    return ref if isinstance(ref, str) else None


def _vec(child: dict, key: str, n: int, default: list[float]) -> list[float]:
    value = child.get(key, default)
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(f"'{key}' should be a list of {n} numbers")
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"'{key}' has an entry that is not a number") from exc
    if not all(math.isfinite(v) and abs(v) < MAX_COORD for v in out):
        raise ValueError(f"'{key}' has a non-finite or absurd number")
    return out


# ---------------------------------------------------------------------------------------------
# The importer


def load_model_info(path: str | Path) -> dict[str, str]:
    """3D-FUTURE ``model_info.json`` as ``{model id (a furniture "jid"): category}``.

    The file is a list of ``{"model_id", "category", "super-category", ...}`` entries; the
    category (else the super-category) names the model.
    """
    name = str(path)
    raw = loads_json(read_bytes(path), name)
    if not isinstance(raw, list):
        raise InputError(f"{name}: expected a JSON list of 3D-FUTURE model entries")
    out: dict[str, str] = {}
    for entry in raw:
        if not isinstance(entry, dict) or not isinstance(entry.get("model_id"), str):
            continue
        text = entry.get("category") or entry.get("super-category")
        if isinstance(text, str) and text:
            out[entry["model_id"]] = text
    if not out:
        raise InputError(f"{name}: no entry with a model_id and a category")
    return out


def parse_front3d(
    raw: Any, name: str = "<input>", model_info: dict[str, str] | None = None
) -> SceneGraph:
    """Scene graph of a parsed 3D-FRONT house dict; raises :class:`InputError` naming ``name``.

    ``model_info`` (see :func:`load_model_info`) names furniture whose entry has neither
    ``category`` nor ``title``, through its ``jid``.
    """
    try:
        return _parse(raw, name, model_info or {})
    except InputError as exc:
        msg = str(exc)
        if not msg.startswith(f"{name}:"):
            raise InputError(f"{name}: {msg}") from exc
        raise
    except (TypeError, ValueError, AttributeError, KeyError, IndexError, OverflowError) as exc:
        # A structure none of the checks above foresaw: still one line, never a traceback.
        raise InputError(
            f"{name}: unexpected 3D-FRONT content ({type(exc).__name__}: {exc})"
        ) from exc


@dataclass
class _House:
    """The parts of a 3D-FRONT house file the stages read, indexed."""

    rooms_raw: list
    meshes: list
    mesh_by_uid: dict[str, dict]
    furn_by_uid: dict[str, dict]
    door_refs: set[str]


@dataclass
class _RoomLayer:
    rooms: list[Room] = field(default_factory=list)
    shapes: dict[str, Any] = field(default_factory=dict)  # room id -> cleaned outline
    source_ids: dict[str, str] = field(default_factory=dict)  # room id -> instanceid
    room_of_source: dict[int, str] = field(default_factory=dict)  # scene.room index -> room id


def _read_house(raw: Any) -> _House:
    """Stage 0: the top-level structure, checked, with meshes and furniture by uid."""
    if not isinstance(raw, dict):
        raise InputError(f"expected a JSON object at the top level, got {type(raw).__name__}")
    scene_raw = _require(raw, "scene", "house", dict)
    rooms_raw = _require(scene_raw, "room", "scene", list)
    meshes = _require(raw, "mesh", "house", list)
    furniture = raw.get("furniture", [])
    if not isinstance(furniture, list):
        raise InputError(f"house.furniture should be list, got {type(furniture).__name__}")
    door_refs: set[str] = set()
    ext = raw.get("extension")
    if isinstance(ext, dict) and isinstance(ext.get("door"), list):
        for entry in ext["door"]:
            if isinstance(entry, dict) and isinstance(entry.get("ref"), list):
                door_refs.update(r for r in entry["ref"] if isinstance(r, str))
    return _House(
        rooms_raw=rooms_raw,
        meshes=meshes,
        mesh_by_uid={
            m["uid"]: m for m in meshes if isinstance(m, dict) and isinstance(m.get("uid"), str)
        },
        furn_by_uid={
            f["uid"]: f for f in furniture if isinstance(f, dict) and isinstance(f.get("uid"), str)
        },
        door_refs=door_refs,
    )


def _room_children(room_raw: Any) -> list:
    """A room entry's children (none when the entry or its list is malformed)."""
    if not isinstance(room_raw, dict) or not isinstance(room_raw.get("children"), list):
        return []
    return [c for c in room_raw["children"] if isinstance(c, dict)]


# Rooms --------------------------------------------------------------------------------------


def _room_surfaces(
    children: list, house: _House, where: str, warnings: list[str]
) -> tuple[list, list[float], list[float], int]:
    """(floor triangles, floor heights, ceiling heights, number of floor meshes) of a room."""
    tris: list = []
    heights: list[float] = []
    ceilings: list[float] = []
    n_floor_meshes = 0
    for child in children:
        mesh = house.mesh_by_uid.get(_ref(child))
        if mesh is None:
            continue
        mwhere = f"{where} mesh {mesh.get('uid')!r}"
        if mesh.get("type") == "Floor":
            n_floor_meshes += 1
            try:
                t, h = _floor_triangles(mesh, mwhere, warnings)
            except ValueError as exc:
                warnings.append(f"{exc}; floor mesh skipped")
                continue
            tris.extend(t)
            if h is not None:
                heights.append(h)
        elif mesh.get("type") == "Ceiling":
            try:
                v, _ = _mesh_points(mesh, mwhere)
            except ValueError:
                continue
            ys = v[:, 1][np.isfinite(v[:, 1]) & (np.abs(v[:, 1]) < MAX_COORD)]
            if ys.size:
                ceilings.append(float(np.median(ys)))
    return tris, heights, ceilings, n_floor_meshes


def _room_label(rtype: str | None, where: str, warnings: list[str]) -> str:
    if rtype in FRONT3D_ROOM_ALIASES:
        return FRONT3D_ROOM_ALIASES[rtype]
    warnings.append(f"{where}: unknown room type {rtype!r}, labelled other_room")
    return "other_room"


def _room_of_entry(
    room_raw: dict, ri: int, rid: str, house: _House, warnings: list[str]
) -> tuple[Room, Any] | None:
    """One ``scene.room[]`` entry as a room and its outline (None: skipped, with a warning)."""
    from shapely.ops import unary_union

    where = f"scene.room[{ri}]"
    rtype = room_raw.get("type") if isinstance(room_raw.get("type"), str) else None
    rinst = room_raw.get("instanceid", f"room{ri}")
    children = room_raw.get("children", [])
    if not isinstance(children, list):
        warnings.append(f"{where} ({rinst}): 'children' is not a list, room skipped")
        return None
    tris, heights, ceilings, n_floor_meshes = _room_surfaces(
        children, house, f"{where} ({rinst})", warnings
    )
    if not tris:
        why = "no floor mesh" if n_floor_meshes == 0 else "its floor meshes have no usable area"
        warnings.append(f"{where} ({rinst}, type {rtype!r}): {why}, room skipped")
        return None
    outline, notes = clean_outline(unary_union(tris))
    warnings.extend(f"{where} ({rinst}): {note}" for note in notes)
    coords = outline_coords(outline) if outline is not None else None
    if coords is None:
        warnings.append(f"{where} ({rinst}): floor polygon is degenerate, room skipped")
        return None
    label = _room_label(rtype, f"{where} ({rinst})", warnings)
    floor_h = float(np.median(heights)) if heights else None
    ceil_h = float(max(ceilings)) if ceilings else None
    if floor_h is not None and ceil_h is not None and ceil_h <= floor_h:
        ceil_h = None
    room = Room(
        id=rid,
        label=label,
        polygon=coords,
        floor_height=None if floor_h is None else round(floor_h, 4),
        ceiling_height=None if ceil_h is None else round(ceil_h, 4),
    )
    return room, outline


def _import_rooms(house: _House, warnings: list[str]) -> _RoomLayer:
    """Stage 1: every room entry with a usable floor mesh becomes a room."""
    layer = _RoomLayer()
    for ri, room_raw in enumerate(house.rooms_raw):
        if not isinstance(room_raw, dict):
            warnings.append(f"scene.room[{ri}]: not an object, skipped")
            continue
        found = _room_of_entry(room_raw, ri, f"R{len(layer.rooms)}", house, warnings)
        if found is None:
            continue
        room, outline = found
        layer.rooms.append(room)
        layer.shapes[room.id] = outline
        layer.source_ids[room.id] = str(room_raw.get("instanceid", f"room{ri}"))
        layer.room_of_source[ri] = room.id
    if not layer.rooms:
        raise InputError("no room with a usable floor mesh")
    return layer


# Connections --------------------------------------------------------------------------------


def _mesh_portals(house: _House) -> tuple[list[tuple[Any, str]], int]:
    """Door, Hole and floor-reaching Pocket meshes as floor-plane portals (and a bad count)."""
    from shapely.geometry import MultiPoint

    portals: list[tuple[Any, str]] = []
    bad = 0
    for m in house.meshes:
        if not isinstance(m, dict) or m.get("type") not in PORTAL_MESH_TYPES:
            continue
        try:
            v, _ = _mesh_points(m, f"mesh {m.get('uid')!r}")
        except ValueError:
            bad += 1
            continue
        v = v[(np.isfinite(v) & (np.abs(v) < MAX_COORD)).all(axis=1)]
        if len(v) == 0:
            bad += 1
            continue
        if m["type"] == "Pocket" and v[:, 1].min() > POCKET_MAX_SILL:
            continue  # a window's reveal: it does not reach the floor
        hull = MultiPoint([to_floor_plane(p[0], p[2]) for p in v]).convex_hull
        portals.append((hull.buffer(PORTAL_BUFFER), f"{m['type']} mesh {m.get('uid')}"))
    return portals, bad


def _is_door_placement(child: dict, furn: dict, house: _House) -> bool:
    return (
        _ref(child) in house.door_refs
        or _is_door_text(furn.get("title"))
        or _is_door_text(furn.get("category"))
    )


def _door_placement_portals(house: _House) -> tuple[list[tuple[Any, str]], int]:
    """Door furniture placements as oriented floor boxes (and a count of unreadable ones)."""
    portals: list[tuple[Any, str]] = []
    bad = 0
    for room_raw in house.rooms_raw:
        for child in _room_children(room_raw):
            furn = house.furn_by_uid.get(_ref(child))
            if furn is None or not _is_door_placement(child, furn, house):
                continue
            try:
                pos = _vec(child, "pos", 3, [0, 0, 0])
                scale = _vec(child, "scale", 3, [1, 1, 1])
                yaw = quaternion_yaw(_vec(child, "rot", 4, [0, 0, 0, 1]))
            except ValueError:
                bad += 1
                continue
            cx, cy = to_floor_plane(pos[0], pos[2])
            size = _model_size(furn, child)
            width = (size[0] if size and size[0] > 0 else DOOR_WIDTH) * abs(scale[0])
            portals.append(
                (_box(cx, cy, max(width, 0.3), DOOR_DEPTH, yaw), f"door {child.get('ref')}")
            )
    return portals, bad


def _portal_edges(portals: list[tuple[Any, str]], shapes: dict[str, Any]) -> dict:
    """Each portal joins the two floors it overlaps most; doors first, then holes, then bare
    openings, so that each edge is named by its best kind."""
    portals = sorted(
        portals,
        key=lambda gw: 2 if gw[1].startswith("Pocket") else 1 if gw[1].startswith("Hole") else 0,
    )
    edges: dict[frozenset[str], str] = {}
    for geom, what in portals:
        overlaps = []
        for rid, shape in shapes.items():
            if geom.intersects(shape):
                area = geom.intersection(shape).area
                if area >= MIN_PORTAL_OVERLAP:
                    overlaps.append((area, rid))
        overlaps.sort(reverse=True)
        if len(overlaps) >= 2:
            edges.setdefault(frozenset((overlaps[0][1], overlaps[1][1])), what)
    return edges


def _open_passage_edges(shapes: dict[str, Any], edges: dict[frozenset[str], str]) -> None:
    """Two floors that touch with no wall between them are an open passage."""
    ids = list(shapes)
    grown = {rid: shapes[rid].buffer(OPEN_BUFFER) for rid in ids}
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            key = frozenset((a, b))
            if key in edges or not grown[a].intersects(grown[b]):
                continue
            shared = grown[a].intersection(grown[b]).area / (2 * OPEN_BUFFER)
            if shared >= MIN_OPEN_LENGTH:
                edges[key] = "open passage"


def _edge_kind(what: str) -> str:
    if what == "open passage":
        return "open"
    if what.startswith("Hole"):
        return "hole"
    if what.startswith("Pocket"):
        return "opening"
    return "door"


def _import_connections(
    house: _House, layer: _RoomLayer, warnings: list[str]
) -> tuple[list[Connection], dict[str, int]]:
    """Stage 2: portals (meshes, door placements) and open passages; counts by kind."""
    mesh_portals, bad_meshes = _mesh_portals(house)
    door_portals, bad_doors = _door_placement_portals(house)
    if bad_meshes + bad_doors:
        warnings.append(
            f"skipped {bad_meshes + bad_doors} door/hole entries with unreadable geometry"
        )
    edges = _portal_edges(mesh_portals + door_portals, layer.shapes)
    _open_passage_edges(layer.shapes, edges)
    order = {rid: i for i, rid in enumerate(layer.shapes)}
    connections = []
    sources: dict[str, int] = {"door": 0, "hole": 0, "opening": 0, "open": 0}
    for key, what in sorted(edges.items(), key=lambda kv: sorted(order[r] for r in kv[0])):
        a, b = sorted(key, key=lambda r: order[r])
        connections.append(Connection(source=a, target=b))
        sources[_edge_kind(what)] += 1
    return connections, sources


# Objects ------------------------------------------------------------------------------------


class _Tally:
    """Skipped placements by reason and unmapped names."""

    def __init__(self) -> None:
        self.skipped: dict[str, int] = {}
        self.unmapped: dict[str, int] = {}

    def skip(self, reason: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1

    def warnings(self) -> list[str]:
        out = []
        if self.skipped:
            parts = ", ".join(f"{n} {why}" for why, n in sorted(self.skipped.items()))
            out.append(f"skipped {sum(self.skipped.values())} furniture placement(s): {parts}")
        if self.unmapped:
            top = sorted(self.unmapped.items(), key=lambda kv: (-kv[1], kv[0]))[:8]
            out.append("unmapped furniture categories: " + ", ".join(f"{k!r} x{n}" for k, n in top))
        return out


def _furniture_label(
    child: dict, furn: dict, house: _House, model_info: dict[str, str], tally: _Tally
) -> str | None:
    """Our category of a placement (None: a door, a window or unmapped, counted)."""
    title, category = furn.get("title"), furn.get("category")
    title = title if isinstance(title, str) else None
    category = category if isinstance(category, str) and category else None
    if category is None and not title and model_info.get(furn.get("jid")):
        category = model_info[furn["jid"]]
    if _ref(child) in house.door_refs or _is_door_text(title) or _is_door_text(category):
        tally.skip("doors (used for connectivity)")
        return None
    if _is_window_text(title) or _is_window_text(category):
        tally.skip("windows")
        return None
    label = front3d_object_label(category, title)
    if label is None:
        tally.skip("no category we map")
        key = category or title or "(no category or title)"
        tally.unmapped[key] = tally.unmapped.get(key, 0) + 1
    return label


def _placement_box(
    child: dict, furn: dict, tally: _Tally
) -> tuple[float, float, float, float, float, float, float] | None:
    """(X, Y, bottom z, width, depth, height, yaw) of a placement (None: skipped, counted)."""
    try:
        pos = _vec(child, "pos", 3, [0, 0, 0])
        scale = _vec(child, "scale", 3, [1, 1, 1])
        yaw = quaternion_yaw(_vec(child, "rot", 4, [0, 0, 0, 1]))
    except ValueError:
        tally.skip("unreadable placement (pos/rot/scale)")
        return None
    size = _model_size(furn, child)
    if size is None:
        tally.skip("no size (no bbox in the file)")
        return None
    # (width, depth, height) of the model times the placement's scale along the
    # model's local x, z (depth) and y (up) axes.
    width = abs(size[0] * scale[0])
    depth = abs(size[1] * scale[2])
    height = abs(size[2] * scale[1])
    if not all(math.isfinite(v) and v > 1e-3 for v in (width, depth, height)):
        tally.skip("zero or non-finite size")
        return None
    X, Y = to_floor_plane(pos[0], pos[2])
    return X, Y, pos[1], width, depth, height, yaw


def _import_objects(
    house: _House, layer: _RoomLayer, model_info: dict[str, str], warnings: list[str]
) -> list[SceneObject]:
    """Stage 3: furniture placements as objects of their room (or the room holding them)."""
    from shapely.geometry import Point

    objects: list[SceneObject] = []
    tally = _Tally()
    for ri, room_raw in enumerate(house.rooms_raw):
        for child in _room_children(room_raw):
            furn = house.furn_by_uid.get(_ref(child))
            if furn is None:
                continue
            label = _furniture_label(child, furn, house, model_info, tally)
            if label is None:
                continue
            box = _placement_box(child, furn, tally)
            if box is None:
                continue
            X, Y, z0, width, depth, height, yaw = box
            rid = layer.room_of_source.get(ri)
            if rid is None:
                hits = [r for r, s in layer.shapes.items() if s.contains(Point(X, Y))]
                if not hits:
                    tally.skip("in a skipped room and inside no imported room")
                    continue
                rid = hits[0]
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            objects.append(
                SceneObject(
                    id=f"O{len(objects)}",
                    room=rid,
                    label=label,
                    position=(round(X, 4), round(Y, 4), round(z0 + height / 2, 4)),
                    size=(round(width, 4), round(depth, 4), round(height, 4)),
                    yaw=round(yaw, 6) + 0.0,  # no "-0.0" in files
                )
            )
    warnings.extend(tally.warnings())
    return objects


def _parse(raw: Any, name: str, model_info: dict[str, str]) -> SceneGraph:
    """The stages: house structure, rooms, connections, objects, then the scene graph."""
    house = _read_house(raw)
    warnings: list[str] = []
    layer = _import_rooms(house, warnings)
    connections, sources = _import_connections(house, layer, warnings)
    objects = _import_objects(house, layer, model_info, warnings)
    scene = SceneGraph(
        building=Building(id="B0", name=str(raw.get("uid") or name)),
        rooms=layer.rooms,
        connections=connections,
        objects=objects,
        metadata={
            "source": "3d-front",
            "source_file": name,
            "room_source_ids": layer.source_ids,
            "connection_sources": sources,
            "import_warnings": warnings,
        },
    )
    problems = check_scene(scene)
    if problems:
        raise InputError(f"imported scene is invalid: {problems[0]}")
    return scene


def load_front3d(path: str | Path, model_info: dict[str, str] | None = None) -> SceneGraph:
    """Import one 3D-FRONT house JSON file (``-`` = stdin).

    Raises :class:`InputError` (one line naming the file) when the file cannot be used at all;
    everything skipped is listed in ``scene.metadata["import_warnings"]``.
    """
    name = "<stdin>" if str(path) == "-" else str(path)
    data = read_bytes(path)
    raw = loads_json(data, name)
    return parse_front3d(raw, name=name, model_info=model_info)


# ---------------------------------------------------------------------------------------------
# The paper's filters


def filter_reason(scene: SceneGraph, max_room_length: float = MAX_ROOM_LENGTH) -> str | None:
    """Why the paper's 3D-FRONT filters drop ``scene`` (None when it is kept).

    Dropped: a room longer than ``max_room_length`` (longer side of its axis-aligned box) or a
    room not reachable from the others through the connections.
    """
    for room in scene.rooms:
        xs = [p[0] for p in room.polygon]
        ys = [p[1] for p in room.polygon]
        length = max(max(xs) - min(xs), max(ys) - min(ys))
        if length > max_room_length:
            return (
                f"room {room.id} ({room.label}) is {length:.2f} m long "
                f"(limit {max_room_length:g} m)"
            )
    if len(scene.rooms) > 1:
        adj: dict[str, set[str]] = {r.id: set() for r in scene.rooms}
        for c in scene.connections:
            adj[c.source].add(c.target)
            adj[c.target].add(c.source)
        # The largest connected group is "the others"; everything else is unreachable.
        groups: list[set[str]] = []
        left = set(adj)
        while left:
            s = left.pop()
            comp = {s}
            stack = [s]
            while stack:
                for nb in adj[stack.pop()]:
                    if nb not in comp:
                        comp.add(nb)
                        stack.append(nb)
            left -= comp
            groups.append(comp)
        if len(groups) > 1:
            groups.sort(key=len, reverse=True)
            lost = sorted((r for g in groups[1:] for r in g), key=lambda r: int(r[1:]))
            labels = {r.id: r.label for r in scene.rooms}
            names = ", ".join(f"{r} ({labels[r]})" for r in lost)
            return f"room(s) {names} not reachable from the others"
    return None


def import_front3d(
    paths: Iterable[str | Path], filters: bool = True, model_info: dict[str, str] | None = None
) -> tuple[list[tuple[str, SceneGraph]], list[tuple[str, str]]]:
    """Import many 3D-FRONT houses; go on after a bad file.

    Returns ``(imported, dropped)``: ``imported`` is ``(name, scene)`` with ``name`` the file
    stem; ``dropped`` is ``(name, reason)`` where ``reason`` starts with ``"error: "`` when the
    file could not be imported and ``"filtered: "`` when the paper's filters dropped the scene
    (see :func:`filter_reason`). ``model_info``: as for :func:`parse_front3d`.
    """
    imported: list[tuple[str, SceneGraph]] = []
    dropped: list[tuple[str, str]] = []
    for p in paths:
        stem = "stdin" if str(p) == "-" else Path(p).stem
        try:
            scene = load_front3d(p, model_info=model_info)
        except InputError as exc:
            dropped.append((stem, FAILED_PREFIX + str(exc)))
            continue
        if filters:
            reason = filter_reason(scene)
            if reason:
                dropped.append((stem, FILTERED_PREFIX + reason))
                continue
        imported.append((stem, scene))
    return imported, dropped
