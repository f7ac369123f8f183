"""The sgpredict scene-graph format: one building per file.

A scene graph is a three-layer building-room-object (BRO) hierarchy:

* ``rooms``: floor-plan polygons (metres, x-y floor plane, counter-clockwise) with a room
  category (or ``null`` = unknown, to be predicted) and a status:
  ``observed`` (fully explored), ``partial`` (only part seen: the polygon is the seen part) or
  ``predicted``;
* ``connections``: undirected traversability edges between rooms;
* ``objects``: furniture and fixtures, each in one room, as oriented boxes.

Structure (types, finite numbers, positive sizes, known labels) is checked by the pydantic
models; relations between entries (unique ids, references, polygon simplicity, duplicate edges)
are checked by :func:`check_scene`, which returns every problem found rather than the first.
``load_scene`` in :mod:`sgpredict.io.json` runs both.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .vocab import OBJECT_LABELS, ROOM_LABELS, close_matches

FORMAT_NAME = "sgpredict.scene_graph"
FORMAT_VERSION = "1.0"

RoomStatus = Literal["observed", "partial", "predicted"]
ConnectionStatus = Literal["observed", "predicted"]
ObjectStatus = Literal["observed", "predicted"]

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Point2 = tuple[FiniteFloat, FiniteFloat]
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Size3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]


def _unknown_label_message(label: str, choices: tuple[str, ...]) -> str:
    close = close_matches(label, choices)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return f"unknown label {label!r}{hint}"


def signed_area(polygon: list[tuple[float, float]] | tuple[tuple[float, float], ...]) -> float:
    """Shoelace signed area: positive for counter-clockwise vertex order."""
    total = 0.0
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        total += x0 * y1 - x1 * y0
    return 0.5 * total


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=False)


class Building(_Strict):
    """The building node at the top of the hierarchy."""

    id: str = "B0"
    name: str | None = None


class Room(_Strict):
    """A room node: category, floor-plan polygon and observation status."""

    id: str = Field(min_length=1)
    label: str | None = Field(
        default=None, description="one of the 17 room categories, or null = unknown"
    )
    polygon: list[Point2] = Field(
        min_length=3,
        description="floor-plan outline in metres (x, y), counter-clockwise, not closed "
        "(the last vertex is not a repeat of the first)",
    )
    floor_height: FiniteFloat | None = None
    ceiling_height: FiniteFloat | None = None
    status: RoomStatus = "observed"
    observed_polygon: list[Point2] | None = Field(
        default=None,
        description="for a room completed from a partial observation: the part that was seen "
        "(its polygon is then the completed outline and its status 'predicted')",
    )

    @field_validator("label")
    @classmethod
    def _known_room_label(cls, value: str | None) -> str | None:
        if value is not None and value not in ROOM_LABELS:
            raise ValueError(_unknown_label_message(value, ROOM_LABELS))
        return value

    @field_validator("polygon", "observed_polygon")
    @classmethod
    def _open_ccw(cls, value: list[Point2] | None) -> list[Point2] | None:
        # Accept a closed ring (last == first) by dropping the repeat; make the order CCW.
        if value is None:
            return None
        if len(value) < 3:
            raise ValueError(f"a polygon needs at least 3 vertices, has {len(value)}")
        if len(value) > 3 and value[0] == value[-1]:
            value = value[:-1]
        if signed_area(value) < 0:
            value = list(reversed(value))
        return value


class Connection(_Strict):
    """An undirected traversability edge between two rooms."""

    source: str
    target: str
    status: ConnectionStatus = "observed"


class SceneObject(_Strict):
    """An object node: an oriented box on the floor of one room."""

    id: str = Field(min_length=1)
    room: str = Field(description="id of the room the object belongs to")
    label: str
    position: Vec3 = Field(description="box centre (x, y, z) in metres, z up")
    size: Size3 = Field(description="full box extents along its own axes (x, y, z) in metres")
    yaw: FiniteFloat = Field(default=0.0, description="rotation about z, radians")
    status: ObjectStatus = "observed"

    @field_validator("label")
    @classmethod
    def _known_object_label(cls, value: str) -> str:
        if value not in OBJECT_LABELS:
            raise ValueError(_unknown_label_message(value, OBJECT_LABELS))
        return value


class SceneGraph(_Strict):
    """One building: its rooms, their connections and their objects."""

    format: Literal["sgpredict.scene_graph"] = FORMAT_NAME
    version: Literal["1.0"] = FORMAT_VERSION
    building: Building = Field(default_factory=Building)
    rooms: list[Room] = Field(default_factory=list)
    connections: list[Connection] = Field(default_factory=list)
    objects: list[SceneObject] = Field(default_factory=list)
    metadata: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _recognise_format(cls, data: Any) -> Any:
        if isinstance(data, dict) and "format" in data and data["format"] != FORMAT_NAME:
            raise ValueError(
                f"not an sgpredict scene graph (format is {data['format']!r}, "
                f"expected {FORMAT_NAME!r})"
            )
        return data

    # Convenience accessors -------------------------------------------------------------------
    def room_by_id(self) -> dict[str, Room]:
        return {room.id: room for room in self.rooms}

    def objects_in(self, room_id: str) -> list[SceneObject]:
        return [obj for obj in self.objects if obj.room == room_id]


# ---------------------------------------------------------------------------------------------
# Semantic checks: relations between entries.


class Problem(BaseModel):
    """One validation problem: where (a JSON path such as ``rooms[2].polygon``) and why."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}" if self.where else self.message


def _self_intersection(polygon: list[tuple[float, float]]) -> tuple[float, float] | None:
    """A point where the ring crosses or touches itself, or None if the ring is simple."""
    import re

    from shapely.geometry import LinearRing
    from shapely.validation import explain_validity

    ring = LinearRing(polygon)
    if ring.is_simple:
        return None
    reason = explain_validity(shapely_polygon(polygon))
    match = re.search(r"\[([-0-9.eE+]+) ([-0-9.eE+]+)", reason)
    if match:
        return (float(match.group(1)), float(match.group(2)))
    # A ring that is not simple but whose polygon reads as valid: report its first vertex.
    return (float(polygon[0][0]), float(polygon[0][1]))


def shapely_polygon(polygon):
    """The shapely Polygon of a room outline."""
    from shapely.geometry import Polygon

    return Polygon(polygon)


def polygon_problem(polygon: list[tuple[float, float]]) -> str | None:
    """Why a ring is not a valid room outline (None when it is simple with non-zero area)."""
    if len(polygon) < 3:
        return f"needs at least 3 vertices, has {len(polygon)}"
    for i in range(len(polygon)):
        if polygon[i] == polygon[(i + 1) % len(polygon)]:
            x, y = polygon[i]
            return f"repeated vertex at ({x:.2f}, {y:.2f})"
    where = _self_intersection(polygon)
    if where is not None:
        return f"self-intersection near ({where[0]:.2f}, {where[1]:.2f})"
    if abs(signed_area(polygon)) < 1e-9:
        return "zero area"
    return None


def check_scene(scene: SceneGraph) -> list[Problem]:
    """Every relational problem of a structurally valid scene graph (empty list = valid)."""
    problems: list[Problem] = []
    room_ids: dict[str, int] = {}
    for i, room in enumerate(scene.rooms):
        if room.id in room_ids:
            problems.append(
                Problem(
                    where=f"rooms[{i}].id",
                    message=f"duplicate room id {room.id!r} "
                    f"(first used by rooms[{room_ids[room.id]}])",
                )
            )
        else:
            room_ids[room.id] = i
        issue = polygon_problem(list(room.polygon))
        if issue:
            problems.append(Problem(where=f"rooms[{i}].polygon", message=issue))
        if (
            room.floor_height is not None
            and room.ceiling_height is not None
            and room.ceiling_height <= room.floor_height
        ):
            problems.append(
                Problem(
                    where=f"rooms[{i}].ceiling_height",
                    message=f"ceiling {room.ceiling_height} is not above floor {room.floor_height}",
                )
            )
        if room.status == "predicted" and room.label is None:
            problems.append(
                Problem(where=f"rooms[{i}].label", message="a predicted room needs a label")
            )

    seen_edges: dict[frozenset[str], int] = {}
    for i, edge in enumerate(scene.connections):
        for end in ("source", "target"):
            rid = getattr(edge, end)
            if rid not in room_ids:
                problems.append(
                    Problem(where=f"connections[{i}].{end}", message=f"unknown room {rid!r}")
                )
        if edge.source == edge.target:
            problems.append(
                Problem(where=f"connections[{i}]", message=f"self-loop on room {edge.source!r}")
            )
            continue
        key = frozenset((edge.source, edge.target))
        if key in seen_edges:
            problems.append(
                Problem(
                    where=f"connections[{i}]",
                    message=f"duplicate connection {edge.source!r}-{edge.target!r} "
                    f"(also connections[{seen_edges[key]}])",
                )
            )
        else:
            seen_edges[key] = i

    object_ids: dict[str, int] = {}
    for i, obj in enumerate(scene.objects):
        if obj.id in object_ids:
            problems.append(
                Problem(
                    where=f"objects[{i}].id",
                    message=f"duplicate object id {obj.id!r} "
                    f"(first used by objects[{object_ids[obj.id]}])",
                )
            )
        else:
            object_ids[obj.id] = i
        if obj.id in room_ids:
            problems.append(
                Problem(where=f"objects[{i}].id", message=f"id {obj.id!r} is also a room id")
            )
        if obj.room not in room_ids:
            problems.append(
                Problem(where=f"objects[{i}].room", message=f"unknown room {obj.room!r}")
            )
        if not math.isfinite(obj.yaw):
            problems.append(Problem(where=f"objects[{i}].yaw", message="not a finite number"))
    return problems
