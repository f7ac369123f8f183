"""Hydra scene graphs (spark_dsg) in and out.

**Import** (:func:`load_hydra`): a Hydra 3D scene graph becomes a *partial* sgpredict scene
graph, as the paper extracts it (appendix "Partial Scene Graph Extraction from Hydra"); every
step is spelled out in docs/hydra.md:

* each room node with child places becomes a room with status ``partial``; its polygon is the
  boundary of its places' free space: the union of one disc per child place, centred at the
  place's (x, y) with radius the place's ``distance`` (its free-space radius), each disc a
  16-gon; closed by 5 cm (``+5 cm`` then ``-5 cm`` buffer), the largest piece kept, holes
  filled, simplified by Douglas-Peucker at 5 cm. A 2D place (``Place2dNodeAttributes``) adds its
  ``boundary`` polygon instead of a disc. A room without places is skipped with a warning;
* the room label is kept when the graph's room labelspace names it and the name maps to one of
  ours (see :func:`room_label_from_name`), else ``None`` (unknown);
* two rooms are connected when a child place of one shares a place-layer edge with a child
  place of the other (Hydra's own room-room edges are added too);
* objects hang off places: each is re-attached to the room of its parent place; a place with no
  room inherits the room of the nearest place (fewest place-layer edges) that has one; an
  object whose parent is a room keeps it. Its box is the node's bounding box (centre,
  dimensions, yaw from the box rotation). Labels go through the object labelspace (the graph's
  own, or one given by the caller, see :data:`LABELSPACES`) and :func:`object_label_from_name`;
  unmapped objects are skipped and counted in the warnings;
* one building over all rooms (Hydra's building nodes are not needed).

A graph written by :func:`save_hydra` carries each node's sgpredict fields in its metadata
(``polygon``, ``label``, ``status``, ...); those are read back exactly, so an exported graph
imports to the same rooms, connections and objects.

**Export** (:func:`save_hydra`): building ``B(0)``, rooms ``R(i)`` (polygon, label, status in
``attrs.metadata``; ``is_predicted`` for predicted rooms; axis-aligned bounding box of the
polygon), objects ``O(j)`` (oriented bounding box, ``is_predicted``), parent edges
building-room and room-object, sibling edges room-room; labelspaces for the room and object
layers hold our vocabulary. ``.json`` or binary ``.sparkdsg``, chosen by the file suffix.

spark_dsg is an optional dependency (``pip install sgpredict[hydra]``): it is imported inside
the functions, so the rest of the package works without it.
"""

from __future__ import annotations

import math
import os
import re
import sys
import tempfile
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..errors import InputError
from ..schema import Building, Connection, Room, SceneGraph, SceneObject, check_scene
from ..vocab import (
    HYDRA_LABELSPACES,
    OBJECT_INDEX,
    OBJECT_LABELS,
    ROOM_INDEX,
    ROOM_LABELS,
    object_label_from_name,
    room_label_from_name,
)

# spark_dsg layer ids (fixed by spark_dsg)
OBJECTS, PLACES, ROOMS, BUILDINGS = 2, 3, 4, 5

DISC_QUAD_SEGS = 4  # segments per quarter circle: each place disc is a 16-gon
CLOSE_RADIUS = 0.05  # closing of the union of discs (m)
SIMPLIFY_TOL = 0.05  # Douglas-Peucker tolerance of the room outline (m)
MIN_PIECE_AREA = 0.05  # m^2: smaller separate pieces / holes are dropped silently
METADATA_VERSION = 1

# Object label spaces that Hydra ships as configuration (see sgpredict.vocab).
LABELSPACES = HYDRA_LABELSPACES


def _require_spark_dsg():
    try:
        import spark_dsg
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise InputError(
            "reading or writing Hydra scene graphs needs spark_dsg: pip install sgpredict[hydra]"
        ) from exc
    return spark_dsg


def load_labelspace(spec: str | Path) -> dict[int, str]:
    """An object labelspace by name (a key of :data:`LABELSPACES`) or from a file.

    A file is Hydra's label-space YAML (``- {label: 5, name: chair}`` entries) or JSON
    (``{"5": "chair", ...}``).
    """
    if str(spec) in LABELSPACES:
        return dict(LABELSPACES[str(spec)])
    path = Path(spec)
    if not path.is_file():
        names = ", ".join(LABELSPACES)
        raise InputError(f"{spec}: not a labelspace name ({names}) nor a file")
    text = path.read_text(encoding="utf-8", errors="replace")
    if path.suffix == ".json":
        import json

        try:
            raw = json.loads(text)
            return {int(k): str(v) for k, v in raw.items()}
        except (ValueError, AttributeError, RecursionError) as exc:
            raise InputError(f"{path}: expected a JSON object {{label id: name}}") from exc
    found = re.findall(r"label\s*:\s*(\d+)\s*,\s*name\s*:\s*['\"]?([^}'\"]+?)['\"]?\s*}", text)
    if not found:
        raise InputError(f"{path}: no '- {{label: N, name: X}}' entries found")
    return {int(k): v.strip() for k, v in found}


# ---------------------------------------------------------------------------------------------
# Import


def _labelspace(G, layer: int) -> dict[int, str]:
    try:
        return dict(G.get_labelspace(layer, 0).labels_to_names)
    except Exception:  # noqa: BLE001 - older graphs have no labelspaces at all
        return {}


def _finite(values, n: int | None = None) -> bool:
    """True when ``values`` is a non-empty array of finite numbers (of length ``n`` if given)."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return False
    if n is not None and arr.shape != (n,):
        return False
    return bool(arr.size) and bool(np.all(np.isfinite(arr)))


def _place_footprint(attrs, dsg) -> Any:
    """Shapely footprint of one place: its 2D boundary, or a disc of radius ``distance``."""
    from shapely.geometry import Point, Polygon

    if isinstance(attrs, dsg.Place2dNodeAttributes):
        boundary = np.asarray(attrs.boundary, dtype=float)
        if boundary.ndim == 2 and len(boundary) >= 3 and _finite(boundary):
            poly = Polygon(boundary[:, :2]).buffer(0)
            if poly.area > 0:
                return poly
    pos = np.asarray(attrs.position, dtype=float)
    radius = float(getattr(attrs, "distance", 0.0) or 0.0)
    if not _finite(pos) or not math.isfinite(radius) or radius <= 0:
        return None
    return Point(pos[0], pos[1]).buffer(radius, quad_segs=DISC_QUAD_SEGS)


def places_outline(footprints: list) -> tuple[Any, list[str]]:
    """Room outline from place footprints: union, closing, largest piece, simplification."""
    from shapely.ops import unary_union

    from ..geometry.polygons import closed_outline

    outline, dropped, _ = closed_outline(unary_union(footprints), CLOSE_RADIUS, SIMPLIFY_TOL)
    notes: list[str] = []
    dropped = [a for a in dropped if a >= MIN_PIECE_AREA]
    if dropped:
        kept = outline.area if outline is not None else 0.0
        notes.append(
            f"its places form {len(dropped) + 1} separate areas: kept the largest "
            f"({kept:.2f} m^2), dropped {sum(dropped):.2f} m^2"
        )
    return outline, notes


def _str_id(dsg, node_id: int) -> str:
    return str(dsg.NodeSymbol(node_id))


def _meta(attrs) -> dict:
    try:
        value = attrs.metadata.get()
    except Exception:  # noqa: BLE001
        return {}
    return _plain(value) if isinstance(value, Mapping) else {}


def _plain(value: Any) -> Any:
    """Metadata as plain dicts and lists (spark_dsg returns read-only mapping proxies)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _points(value: Any) -> list[tuple[float, float]] | None:
    if not isinstance(value, list) or len(value) < 3:
        return None
    try:
        pts = [(float(p[0]), float(p[1])) for p in value]
    except (TypeError, ValueError, IndexError):
        return None
    return pts if all(math.isfinite(c) for p in pts for c in p) else None


def _box_yaw(bbox) -> float:
    try:
        R = np.asarray(bbox.world_R_center, dtype=float)  # (3, 3) box axes in the world
    except Exception:  # noqa: BLE001
        return 0.0
    if R.shape != (3, 3) or not _finite(R):
        return 0.0
    return math.atan2(R[1, 0], R[0, 0])


@dataclass
class _RoomLayer:
    """The imported rooms and how the Hydra nodes map onto them."""

    rooms: list[Room] = field(default_factory=list)
    room_id_of: dict[int, str] = field(default_factory=dict)  # Hydra room node id -> room id
    shapes: dict[str, Any] = field(default_factory=dict)  # room id -> shapely polygon
    place_room: dict[int, str] = field(default_factory=dict)  # place node id -> room id
    source_ids: dict[str, str] = field(default_factory=dict)  # room id -> Hydra node name
    from_export: int = 0  # rooms read back from sgpredict metadata


def _check_layers(G, name: str) -> None:
    for layer in (PLACES, ROOMS):
        if not G.has_layer(layer):
            raise InputError(f"{name}: the scene graph has no layer {layer} (places/rooms)")
    if not _layer_nodes(G, ROOMS):
        raise InputError(f"{name}: the scene graph has no room nodes")


def _layer_nodes(G, layer: int) -> list:
    """The nodes of a layer in order of node id (none when the graph lacks the layer)."""
    if not G.has_layer(layer):
        return []
    return sorted(G.get_layer(layer).nodes, key=lambda n: int(n.id.value))


def _numeric_labels(G) -> list[int]:
    """The semantic labels of the objects that carry no sgpredict metadata."""
    labels = []
    for node in _layer_nodes(G, OBJECTS):
        meta = _meta(node.attributes)
        if meta.get("sgpredict_id") is None or meta.get("label") not in OBJECT_LABELS:
            labels.append(int(node.attributes.semantic_label))
    return labels


def _object_names(G, labelspace: dict[int, str] | None, warnings: list[str]) -> dict[int, str]:
    """The object label space: the one given (``--labelspace``), else the graph's own.

    Without either, numeric labels cannot be named; the warning says which ``--labelspace``
    would read them (Hydra-GNN's Matterport3D graphs use mpcat40 ids, uHumans2 its own table).
    """
    if labelspace:
        return dict(labelspace)
    own = _labelspace(G, OBJECTS)
    if own:
        return own
    labels = _numeric_labels(G)
    if not labels:
        return {}
    ids = sorted(set(labels))
    shown = ", ".join(str(i) for i in ids[:8]) + (", ..." if len(ids) > 8 else "")
    fits = sorted(
        (n for n, space in LABELSPACES.items() if all(i in space for i in ids)),
        key=lambda n: n != "mpcat40",
    )
    if fits:
        hint = " or ".join(f"--labelspace {n}" for n in fits) + (
            " would name them (mpcat40: Hydra-GNN's Matterport3D graphs; uhumans2_apartment: "
            "the uHumans2 scenes)"
        )
    else:
        hint = "--labelspace FILE (a Hydra label-space YAML, or JSON {id: name}) would name them"
    warnings.append(
        f"the graph has no object labelspace and none was given: {len(labels)} object(s) with "
        f"numeric labels ({shown}) cannot be named; {hint}"
    )
    return {}


def _floor_estimate(G) -> float | None:
    """5th percentile of (place height - free-space radius): the floor, for lamps."""
    lows = [
        float(n.attributes.position[2]) - float(n.attributes.distance)
        for n in G.get_layer(PLACES).nodes
        if hasattr(n.attributes, "distance") and _finite(n.attributes.position)
    ]
    return float(np.percentile(lows, 5)) if lows else None


# Rooms --------------------------------------------------------------------------------------


def _room_from_export(meta: dict, rid: str, where: str, warnings: list[str]) -> Room | None:
    """A room written by :func:`save_hydra`, its sgpredict fields taken back exactly."""
    status = meta.get("status")
    try:
        return Room(
            id=str(meta.get("sgpredict_id") or rid),
            label=meta.get("label") if meta.get("label") in ROOM_LABELS else None,
            polygon=_points(meta.get("polygon")),
            floor_height=meta.get("floor_height"),
            ceiling_height=meta.get("ceiling_height"),
            status=status if status in ("observed", "partial", "predicted") else "partial",
            observed_polygon=_points(meta.get("observed_polygon")),
        )
    except ValidationError as exc:
        why = exc.errors(include_url=False)[0]["msg"]
        warnings.append(f"{where}: unusable sgpredict metadata ({why}): room skipped")
        return None


def _room_label(attrs, room_names: dict[int, str], where: str, warnings: list[str]) -> str | None:
    sem = int(attrs.semantic_label)
    if sem == attrs.NO_SEMANTIC_LABEL or sem not in room_names:
        return None
    label = room_label_from_name(room_names[sem])
    if label is None:
        warnings.append(
            f"{where}: room label {room_names[sem]!r} has no sgpredict category, kept as unknown"
        )
    return label


def _room_from_places(
    attrs, places: list, rid: str, where: str, room_names: dict[int, str], dsg, warnings: list[str]
) -> Room | None:
    """A partial room whose outline is the free space of its places (None: skipped)."""
    from .front3d import outline_coords

    if not places:
        warnings.append(f"{where}: has no places, so no observed geometry: room skipped")
        return None
    feet = [f for f in (_place_footprint(p.attributes, dsg) for p in places) if f is not None]
    if len(feet) < len(places):
        warnings.append(
            f"{where}: ignored {len(places) - len(feet)} of {len(places)} places with "
            "a non-finite position or no free-space radius"
        )
    outline, notes = places_outline(feet) if feet else (None, [])
    warnings.extend(f"{where}: {n}" for n in notes)
    coords = outline_coords(outline) if outline is not None else None
    if coords is None:
        warnings.append(f"{where}: its places give a degenerate outline: room skipped")
        return None
    label = _room_label(attrs, room_names, where, warnings)
    return Room(id=rid, label=label, polygon=coords, status="partial")


def _import_rooms(G, dsg, name: str, warnings: list[str]) -> _RoomLayer:
    """Stage 1: every room node with places (or sgpredict metadata) becomes a room."""
    from shapely.geometry import Polygon

    layer = _RoomLayer()
    room_names = _labelspace(G, ROOMS)
    for node in _layer_nodes(G, ROOMS):
        hid = int(node.id.value)
        where = f"room {_str_id(dsg, hid)}"
        meta = _meta(node.attributes)
        rid = f"R{len(layer.rooms)}"
        places = [G.get_node(c) for c in node.children()]
        places = [c for c in places if c.layer == PLACES]
        if _points(meta.get("polygon")) is not None:
            room = _room_from_export(meta, rid, where, warnings)
            layer.from_export += room is not None
        else:
            room = _room_from_places(node.attributes, places, rid, where, room_names, dsg, warnings)
        if room is None:
            continue
        layer.rooms.append(room)
        layer.room_id_of[hid] = room.id
        layer.shapes[room.id] = Polygon(room.polygon)
        layer.source_ids[room.id] = _str_id(dsg, hid)
        for p in places:
            layer.place_room[int(p.id.value)] = room.id
    if not layer.rooms:
        raise InputError(f"{name}: no room with places or a polygon: nothing to import")
    return layer


# Connections ------------------------------------------------------------------------------


def _import_connections(G, layer: _RoomLayer) -> list[Connection]:
    """Stage 2: place-place edges across rooms, plus Hydra's room-room edges."""
    order = {r.id: i for i, r in enumerate(layer.rooms)}
    edges: dict[frozenset[str], str] = {}
    for edge in G.get_layer(PLACES).edges:
        a, b = layer.place_room.get(int(edge.source)), layer.place_room.get(int(edge.target))
        if a and b and a != b:
            edges.setdefault(frozenset((a, b)), "observed")
    for edge in G.get_layer(ROOMS).edges:
        a, b = layer.room_id_of.get(int(edge.source)), layer.room_id_of.get(int(edge.target))
        if a and b and a != b:
            status = _meta(edge.info).get("status")
            edges[frozenset((a, b))] = status if status in ("observed", "predicted") else "observed"
    connections = []
    for key, status in sorted(edges.items(), key=lambda kv: sorted(order[r] for r in kv[0])):
        a, b = sorted(key, key=order.__getitem__)
        connections.append(Connection(source=a, target=b, status=status))
    return connections


# Objects ----------------------------------------------------------------------------------


class _Tally:
    """Counts of skipped objects by reason and of unmapped label names."""

    def __init__(self) -> None:
        self.skipped: dict[str, int] = {}
        self.unmapped: dict[str, int] = {}
        self.via_nearest = 0

    def skip(self, why: str) -> None:
        self.skipped[why] = self.skipped.get(why, 0) + 1

    def warnings(self) -> list[str]:
        out = []
        if self.via_nearest:
            out.append(
                f"{self.via_nearest} object(s) hang off places that belong to no room: attached "
                "to the room of the nearest place (through place edges) that has one"
            )
        if self.skipped:
            parts = ", ".join(f"{n} {why}" for why, n in sorted(self.skipped.items()))
            out.append(f"skipped {sum(self.skipped.values())} object(s): {parts}")
        if self.unmapped:
            top = sorted(self.unmapped.items(), key=lambda kv: (-kv[1], kv[0]))
            out.append("unmapped object labels: " + ", ".join(f"{k!r} x{n}" for k, n in top))
        return out


def _nearest_room_through_places(G, layer: _RoomLayer, start: int) -> str | None:
    """The room of the nearest place (fewest place-layer edges) that has one."""
    seen, queue = {start}, deque([start])
    while queue:
        pid = queue.popleft()
        if pid in layer.place_room:
            return layer.place_room[pid]
        for nb in G.get_node(pid).siblings():
            nb = int(nb)
            if nb not in seen:
                seen.add(nb)
                queue.append(nb)
    return None


def _object_parent_room(G, node, layer: _RoomLayer, tally: _Tally) -> str | None:
    """The room of an object through its parent: a room, or a place (or its nearest roomed)."""
    parent = node.get_parent()
    if parent is None:
        return None
    pnode = G.get_node(parent)
    if pnode.layer == ROOMS:
        return layer.room_id_of.get(int(parent))
    if pnode.layer != PLACES:
        return None
    rid = layer.place_room.get(int(parent))
    if rid is None:
        rid = _nearest_room_through_places(G, layer, int(parent))
        tally.via_nearest += rid is not None
    return rid


def _object_box(attrs, meta: dict, exported: bool) -> tuple[tuple, tuple, float] | None:
    """(position, size, yaw): the exported fields, else the node's bounding box."""
    if (
        exported
        and _finite(meta.get("position"), 3)
        and _finite(meta.get("size"), 3)
        and _finite([meta.get("yaw", 0.0)], 1)
    ):
        position = tuple(float(v) for v in meta["position"])
        size = tuple(float(v) for v in meta["size"])
        return position, size, float(meta.get("yaw", 0.0))
    bbox = attrs.bounding_box
    try:
        centre = np.asarray(bbox.world_P_center, dtype=float)
        dims = np.asarray(bbox.dimensions, dtype=float)
    except Exception:  # noqa: BLE001
        return None
    if not (_finite(centre) and _finite(dims) and np.all(dims > 1e-3)):
        return None
    yaw = _box_yaw(bbox)
    return tuple(float(v) for v in centre), tuple(float(v) for v in dims), yaw


def _object_label(
    attrs, position, size, names: dict[int, str], floor: float | None, tally: _Tally
) -> str | None:
    """Our category of an object's semantic label through the label space (None: unmapped)."""
    sem = int(attrs.semantic_label)
    text = names.get(sem)
    bottom = position[2] - size[2] / 2
    label = object_label_from_name(text, None if floor is None else bottom - floor)
    if label is None:
        tally.skip("label we do not map")
        key = text if text else f"label {sem}"
        tally.unmapped[key] = tally.unmapped.get(key, 0) + 1
    return label


def _import_objects(
    G, layer: _RoomLayer, names: dict[int, str], warnings: list[str]
) -> list[SceneObject]:
    """Stage 3: objects re-attached to rooms through their places, labelled, boxed."""
    from shapely.geometry import Point

    floor = _floor_estimate(G)
    tally = _Tally()
    objects: list[SceneObject] = []
    used_ids = {r.id for r in layer.rooms}
    for node in _layer_nodes(G, OBJECTS):
        attrs = node.attributes
        meta = _meta(attrs)
        exported = meta.get("sgpredict_id") is not None and meta.get("label") in OBJECT_LABELS
        rid = _object_parent_room(G, node, layer, tally)
        box = _object_box(attrs, meta, exported)
        if box is None:
            tally.skip("no usable bounding box")
            continue
        position, size, yaw = box
        if rid is None:
            point = Point(position[0], position[1])
            rid = next((r for r, shp in layer.shapes.items() if shp.contains(point)), None)
            if rid is None:
                tally.skip("not attached to any room")
                continue
        if exported:
            label = meta["label"]
        else:
            label = _object_label(attrs, position, size, names, floor, tally)
            if label is None:
                continue
        status = meta.get("status") if meta.get("status") in ("observed", "predicted") else None
        if status is None:
            status = "predicted" if bool(attrs.is_predicted) else "observed"
        oid = str(meta.get("sgpredict_id") or f"O{len(objects)}")
        if oid in used_ids:
            oid = f"O{len(objects)}_{int(node.id.value)}"
        used_ids.add(oid)
        try:
            obj = SceneObject(
                id=oid,
                room=rid,
                label=label,
                position=position,
                size=size,
                yaw=yaw if exported else math.atan2(math.sin(yaw), math.cos(yaw)) + 0.0,
                status=status,
            )
        except ValidationError:
            tally.skip("invalid box values")
            continue
        objects.append(obj)
    warnings.extend(tally.warnings())
    return objects


def _building_name(G, name: str) -> str | None:
    """The exported building name, else the file stem."""
    for node in _layer_nodes(G, BUILDINGS):
        bname = _meta(node.attributes).get("building_name")
        if isinstance(bname, str):
            return bname
    return Path(name).stem if name not in ("<stdin>", "<input>") else None


def hydra_to_scene(
    G, name: str = "<input>", labelspace: dict[int, str] | None = None
) -> SceneGraph:
    """Partial sgpredict scene graph of a loaded spark_dsg ``DynamicSceneGraph``.

    ``labelspace`` (label id -> name) names the objects; without it the graph's own object
    labelspace is used. The stages: rooms, connections, objects, building.
    """
    dsg = _require_spark_dsg()
    _check_layers(G, name)
    warnings: list[str] = []
    object_names = _object_names(G, labelspace, warnings)
    layer = _import_rooms(G, dsg, name, warnings)
    connections = _import_connections(G, layer)
    objects = _import_objects(G, layer, object_names, warnings)
    scene = SceneGraph(
        building=Building(id="B0", name=_building_name(G, name)),
        rooms=layer.rooms,
        connections=connections,
        objects=objects,
        metadata={
            "source": "hydra",
            "source_file": name,
            "hydra_room_ids": layer.source_ids,
            "from_sgpredict_export": layer.from_export == len(layer.rooms),
            "import_warnings": warnings,
        },
    )
    problems = check_scene(scene)
    if problems:
        raise InputError(f"{name}: imported scene is invalid: {problems[0]}")
    return scene


def load_hydra(
    path: str | Path, labelspace: str | Path | dict[int, str] | None = None
) -> SceneGraph:
    """Import a Hydra scene graph file (``.json`` or ``.sparkdsg``; ``-`` = stdin).

    ``labelspace``: object labels for graphs that carry none (a :data:`LABELSPACES` name, a
    label-space file, or a dict). Raises :class:`InputError` naming the file on bad input.
    """
    dsg = _require_spark_dsg()
    name = "<stdin>" if str(path) == "-" else str(path)
    space = load_labelspace(labelspace) if isinstance(labelspace, (str, Path)) else labelspace
    notes: list[str] = []
    if str(path) == "-":
        data = sys.stdin.buffer.read()
        suffix = ".json" if data.lstrip()[:1] == b"{" else ".sparkdsg"
        fd, tmp = tempfile.mkstemp(suffix=suffix)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        try:
            G = _load_graph(dsg, tmp, name, notes)
        finally:
            os.unlink(tmp)
    else:
        p = Path(path)
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir():
            raise InputError(f"{p}: is a folder, expected a file")
        G = _load_graph(dsg, str(p), name, notes)
    scene = hydra_to_scene(G, name=name, labelspace=space)
    scene.metadata["import_warnings"] = notes + scene.metadata["import_warnings"]
    return scene


class _NativeOutput:
    """Captures what native code prints on file descriptors 1 and 2 (spark_dsg's C++ logger
    writes warnings to stdout, which would corrupt ``-o -`` pipelines)."""

    def __enter__(self) -> _NativeOutput:
        sys.stdout.flush()
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = (os.dup(1), os.dup(2))
        os.dup2(self._file.fileno(), 1)
        os.dup2(self._file.fileno(), 2)
        self.text = ""
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os.dup2(self._saved[0], 1)
            os.dup2(self._saved[1], 2)
            os.close(self._saved[0])
            os.close(self._saved[1])
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", errors="replace")
        self._file.close()

    def lines(self) -> list[str]:
        out = []
        for line in self.text.splitlines():
            line = re.sub(r"^\[SPARK-DSG\]\s*(\[\w+\]\s*)?", "", line.strip())
            if line:
                out.append(f"spark_dsg: {line}")
        return out


def _load_graph(dsg, path: str, name: str, notes: list[str] | None = None):
    with open(path, "rb") as handle:
        head = handle.read(64)
    if not head.strip():
        raise InputError(f"{name}: empty file, expected a spark_dsg scene graph")
    native = _NativeOutput()
    try:
        with native:
            G = dsg.DynamicSceneGraph.load(path)
    except Exception as exc:  # noqa: BLE001 - spark_dsg raises RuntimeError/ValueError/...
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{name}: not a readable spark_dsg scene graph ({msg[:160]})") from exc
    if notes is not None:
        notes.extend(native.lines())
    return G


# ---------------------------------------------------------------------------------------------
# Export


def scene_to_hydra(scene: SceneGraph):
    """A spark_dsg ``DynamicSceneGraph`` of a scene graph (see the module docstring)."""
    dsg = _require_spark_dsg()
    from shapely.geometry import Polygon

    G = dsg.DynamicSceneGraph()
    G.set_labelspace(dsg.Labelspace(dict(enumerate(ROOM_LABELS))), ROOMS)
    G.set_labelspace(dsg.Labelspace(dict(enumerate(OBJECT_LABELS))), OBJECTS)

    def f32(values) -> np.ndarray:
        return np.asarray(values, dtype=np.float32)

    centres = []
    room_node: dict[str, Any] = {}
    for i, room in enumerate(scene.rooms):
        poly = Polygon(room.polygon)
        c = poly.centroid
        z0 = room.floor_height if room.floor_height is not None else 0.0
        z1 = room.ceiling_height if room.ceiling_height is not None else z0 + 2.5
        attrs = dsg.RoomNodeAttributes()
        attrs.position = np.array([c.x, c.y, (z0 + z1) / 2], dtype=float)
        attrs.name = room.id
        attrs.is_predicted = room.status == "predicted"
        if room.label is not None:
            attrs.semantic_label = ROOM_INDEX[room.label]
        x0, y0, x1, y1 = poly.bounds
        attrs.bounding_box = dsg.BoundingBox(
            f32([x1 - x0, y1 - y0, z1 - z0]), f32([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2])
        )
        attrs.metadata.set(
            {
                "sgpredict_version": METADATA_VERSION,
                "sgpredict_id": room.id,
                "polygon": [[float(x), float(y)] for x, y in room.polygon],
                "label": room.label,
                "status": room.status,
                "floor_height": room.floor_height,
                "ceiling_height": room.ceiling_height,
                "observed_polygon": None
                if room.observed_polygon is None
                else [[float(x), float(y)] for x, y in room.observed_polygon],
            }
        )
        sym = dsg.NodeSymbol("R", i)
        G.add_node(ROOMS, sym, attrs)
        room_node[room.id] = sym
        centres.append((c.x, c.y))
    building = dsg.SemanticNodeAttributes()
    bx, by = np.mean(centres, axis=0) if centres else (0.0, 0.0)
    building.position = np.array([bx, by, 0.0], dtype=float)
    building.name = scene.building.id
    building.metadata.set(
        {"sgpredict_version": METADATA_VERSION, "building_name": scene.building.name}
    )
    bsym = dsg.NodeSymbol("B", 0)
    G.add_node(BUILDINGS, bsym, building)
    for sym in room_node.values():
        G.insert_edge(bsym, sym)
    for conn in scene.connections:
        info = dsg.EdgeAttributes()
        info.metadata.set({"status": conn.status})
        G.insert_edge(room_node[conn.source], room_node[conn.target], info)
    for j, obj in enumerate(scene.objects):
        attrs = dsg.ObjectNodeAttributes()
        attrs.position = np.array(obj.position, dtype=float)
        attrs.name = obj.id
        attrs.semantic_label = OBJECT_INDEX[obj.label]
        attrs.is_predicted = obj.status == "predicted"
        c, s = math.cos(obj.yaw), math.sin(obj.yaw)
        rot = f32([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        attrs.bounding_box = dsg.BoundingBox(
            dsg.BoundingBoxType.OBB, f32(obj.size), f32(obj.position), rot
        )
        attrs.metadata.set(
            {
                "sgpredict_version": METADATA_VERSION,
                "sgpredict_id": obj.id,
                "label": obj.label,
                "status": obj.status,
                "room": obj.room,
                "position": [float(v) for v in obj.position],
                "size": [float(v) for v in obj.size],
                "yaw": float(obj.yaw),
            }
        )
        sym = dsg.NodeSymbol("O", j)
        G.add_node(OBJECTS, sym, attrs)
        G.insert_edge(room_node[obj.room], sym)
    return G


def save_hydra(scene: SceneGraph, path: str | Path) -> None:
    """Write ``scene`` as a spark_dsg scene graph: ``.sparkdsg`` (binary) or ``.json``.

    ``-`` writes JSON to stdout. The file is written to a temporary name and renamed into
    place, so an existing file is never left half-written.
    """
    _require_spark_dsg()
    problems = check_scene(scene)
    if problems:
        raise InputError(f"cannot export an invalid scene graph: {problems[0]}")
    G = scene_to_hydra(scene)
    if str(path) == "-":
        fd, tmp = tempfile.mkstemp(suffix=".json")
        os.close(fd)
        try:
            with _NativeOutput():
                G.save(tmp, include_mesh=False)
            sys.stdout.buffer.write(Path(tmp).read_bytes())
            sys.stdout.buffer.flush()
        finally:
            os.unlink(tmp)
        return
    target = Path(path)
    if target.suffix not in (".json", ".sparkdsg"):
        raise InputError(f"{target}: the file name must end in .sparkdsg or .json")
    from .files import atomic_write_with

    def write(tmp: Path) -> None:
        with _NativeOutput():
            G.save(str(tmp), include_mesh=False)

    atomic_write_with(target, write, suffix=target.suffix)
