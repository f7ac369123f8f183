"""Placement clean-up of predicted objects: square them to the walls and keep them in the room.

A post-processing step of ours, not MiDiffusion's or the paper's: the diffusion model's objects
are decoded as they come out of the reverse process, and a small CPU-trained model leaves some
of them slightly rotated or poking through a wall. For every *predicted* object of a room:

1. yaw snapping: when the yaw is within ``yaw_tolerance`` of a wall direction of the room (its
   dominant edge direction, modulo 90 degrees), it is set to that direction;
2. keep inside: when more than ``inside_tolerance`` of the footprint's area lies outside the
   room polygon, the object is moved to the nearest position where its whole footprint fits
   (the room eroded by the footprint: the intersection of the room translated by each corner
   offset, exact for a convex room; in a non-convex room, where a reflex corner can still poke
   into the footprint, the nearest grid points of that region are tried until one fits); an
   object that fits nowhere is dropped;
3. wall snapping (with the predictor's ``wall_snap`` setting): an object of a category that
   stands against a wall in the training data (:func:`wall_categories`) is moved with its back
   onto the nearest wall, facing into the room (:func:`snap_to_wall`), when that wall is within
   ``max_gap`` and the new pose fits; the synthetic generator puts every object of those
   categories against a wall, the network leaves many of them standing off it;
4. centre snapping (with the predictor's ``centre_snap`` setting): of the predicted objects of
   a category that hangs at the room's centroid in the training data (:func:`centre_categories`:
   ceiling lamps), the one nearest the centroid is moved onto it when it lies within
   ``max_distance`` and no object of its category is there yet.

Observed objects are never touched. Everything is deterministic (no randomness).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.ops import nearest_points

#: Default tolerance of yaw snapping (radians): 20 degrees.
YAW_TOLERANCE = math.radians(20.0)
#: Footprint share allowed outside the room before an object is moved (the metric's is 10 %).
INSIDE_TOLERANCE = 0.02
#: Clearance (m) kept from the walls when an object is moved.
WALL_MARGIN = 0.01
#: Grid step (m) and number of grid points tried when the nearest position does not fit.
SEARCH_STEP = 0.1
MAX_SEARCH = 400


@dataclass(frozen=True)
class Placement:
    """The cleaned pose of one object; ``moved`` / ``snapped`` say what changed."""

    position: tuple[float, float, float]
    yaw: float
    moved: bool
    snapped: bool


def wall_direction(polygon: np.ndarray) -> float:
    """Dominant edge direction (radians, in (-pi/4, pi/4]) of a polygon (V, 2), length-weighted.

    Directions are averaged on the circle of 4 x angle, so edges 90 degrees apart agree.
    """
    p = np.asarray(polygon, dtype=np.float64)  # (V, 2)
    d = np.roll(p, -1, axis=0) - p  # (V, 2) edge vectors
    length = np.hypot(d[:, 0], d[:, 1])  # (V,)
    if length.sum() <= 0:
        return 0.0
    angle = np.arctan2(d[:, 1], d[:, 0])  # (V,)
    c = float((length * np.cos(4 * angle)).sum())
    s = float((length * np.sin(4 * angle)).sum())
    return math.atan2(s, c) / 4.0


def snap_yaw(yaw: float, wall: float, tolerance: float = YAW_TOLERANCE) -> tuple[float, bool]:
    """``yaw`` set to the nearest wall direction ``wall + k pi/2`` when within ``tolerance``."""
    k = round((yaw - wall) / (math.pi / 2))
    target = wall + k * math.pi / 2
    if abs(yaw - target) <= tolerance:
        target = math.atan2(math.sin(target), math.cos(target))  # wrapped to (-pi, pi]
        return target, abs(target - yaw) > 1e-12
    return yaw, False


def corner_offsets(size: tuple[float, float, float], yaw: float) -> np.ndarray:
    """(4, 2) footprint corners relative to the object's centre (size = full extents)."""
    hx, hy = size[0] / 2.0, size[1] / 2.0
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])  # (4, 2)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, -s], [s, c]]).T  # (4, 2)


def place_inside(
    room: shapely.Geometry,
    position: tuple[float, float, float],
    size: tuple[float, float, float],
    yaw: float,
    wall: float | None = None,
    yaw_tolerance: float = YAW_TOLERANCE,
    inside_tolerance: float = INSIDE_TOLERANCE,
) -> Placement | None:
    """The cleaned pose of one predicted object in ``room`` (a shapely polygon), or None when
    its footprint fits nowhere in the room. ``wall``: the room's :func:`wall_direction`."""
    snapped = False
    if wall is not None:
        yaw, snapped = snap_yaw(yaw, wall, yaw_tolerance)
    offsets = corner_offsets(size, yaw)  # (4, 2)
    x, y = float(position[0]), float(position[1])
    foot = shapely.Polygon(offsets + np.array([x, y]))
    if foot.area > 0 and foot.difference(room).area <= inside_tolerance * foot.area:
        return Placement((x, y, float(position[2])), yaw, False, snapped)
    inner = room.buffer(-WALL_MARGIN, join_style="mitre")
    region = inner
    for dx, dy in offsets:
        region = region.intersection(affinity.translate(inner, -dx, -dy))
        if region.is_empty:
            return None
    if region.area <= 0 and region.length <= 0:
        return None

    def fits(px: float, py: float) -> bool:
        moved = shapely.Polygon(offsets + np.array([px, py]))
        return moved.difference(room).area <= inside_tolerance * moved.area

    target = nearest_points(region, shapely.Point(x, y))[0]
    best = (float(target.x), float(target.y))
    if not fits(*best):
        # In a non-convex room a reflex corner can poke into a footprint whose corners are all
        # inside: try the region's grid points nearest the object first.
        best = None
        x0, y0, x1, y1 = region.bounds
        gx, gy = np.meshgrid(np.arange(x0, x1 + 1e-9, SEARCH_STEP),
                             np.arange(y0, y1 + 1e-9, SEARCH_STEP))  # fmt: skip
        cand = np.stack([gx.ravel(), gy.ravel()], axis=1)  # (K, 2)
        cand = cand[np.argsort(np.hypot(cand[:, 0] - x, cand[:, 1] - y))]
        allowed = region.buffer(1e-9)
        for px, py in cand[:MAX_SEARCH]:
            if allowed.contains(shapely.Point(px, py)) and fits(px, py):
                best = (float(px), float(py))
                break
        if best is None:
            return None
    return Placement((best[0], best[1], float(position[2])), yaw, True, snapped)


#: Scene-metadata key under which the predictor records the raw (pre-clean-up) pose of every
#: predicted object that the clean-up changed, and the objects it dropped.
RAW_METADATA_KEY = "objects_raw"


def raw_record(
    moved: dict[str, tuple[tuple[float, float, float], float]],
    dropped: list[tuple[str, str, tuple[float, float, float], tuple[float, float, float], float]],
) -> dict:
    """The JSON-able record stored under :data:`RAW_METADATA_KEY`.

    ``moved``: object id -> (raw position, raw yaw) for kept objects whose pose changed;
    ``dropped``: (room id, label, position, size, yaw) of objects that fit nowhere.
    """
    return {
        "moved": {
            oid: {"position": [float(v) for v in pos], "yaw": float(yaw)}
            for oid, (pos, yaw) in moved.items()
        },
        "dropped": [
            {
                "room": room,
                "label": label,
                "position": [float(v) for v in pos],
                "size": [float(v) for v in size],
                "yaw": float(yaw),
            }
            for room, label, pos, size, yaw in dropped
        ],
    }


def merge_raw_records(old: dict | None, new: dict) -> dict:
    """Two :func:`raw_record` dicts combined (a scene furnished in several calls)."""
    if not old:
        return new
    return {
        "moved": {**old.get("moved", {}), **new["moved"]},
        "dropped": [*old.get("dropped", []), *new["dropped"]],
    }


# ---------------------------------------------------------------------------------------------
# Wall snapping

#: Gap (m) between a footprint and a wall up to which the object counts as against that wall.
AGAINST_WALL = 0.05
#: Share of a category's training objects against a wall from which the category is snapped.
WALL_SHARE = 0.9
#: Gap (m) kept between the back of a snapped object and its wall.
WALL_GAP = 0.01
#: Default largest gap (m) between a predicted object and a wall that snapping closes (chosen on
#: the validation split: 0.3, 0.6, 1.0 and 3.0 m tried; checkpoints/objects.md).
SNAP_MAX_GAP = 3.0
#: Added to the gap (m) of a wall that the object would need a quarter turn to face from.
QUARTER_TURN_COST = 0.3
#: Default largest slide (m) along the wall when the snapped spot is taken.
SNAP_SLIDE = 0.5
#: Largest share of the smaller footprint a snapped object may share with another object.
SNAP_OVERLAP = 0.05


def wall_gap(room: shapely.Geometry, position, size, yaw: float) -> float:
    """Distance (m) from the floor footprint of an object to the boundary of ``room``."""
    foot = shapely.Polygon(corner_offsets(size, yaw) + np.asarray(position[:2], dtype=float))
    return float(room.boundary.distance(foot))


def wall_categories(scenes, share: float = WALL_SHARE) -> list[str]:
    """Object categories of which at least ``share`` of the objects in ``scenes`` (the training
    split) stand against a wall (floor footprint within :data:`AGAINST_WALL` of it), sorted.
    Ceiling lamps are never counted (they hang free of the walls)."""
    near: dict[str, list[bool]] = {}
    for obj, poly in _objects_in_rooms(scenes):
        if obj.label != "ceiling_lamp":
            gap = wall_gap(poly, obj.position, obj.size, obj.yaw)
            near.setdefault(obj.label, []).append(gap <= AGAINST_WALL)
    return _common_categories(near, share)


def _objects_in_rooms(scenes):
    """(object, shapely polygon of its room) for every object of ``scenes`` in a known room."""
    for scene in scenes:
        rooms = scene.room_by_id()
        polys: dict[str, shapely.Polygon] = {}
        for obj in scene.objects:
            room = rooms.get(obj.room)
            if room is None:
                continue
            if room.id not in polys:
                polys[room.id] = shapely.Polygon(room.polygon)
            yield obj, polys[room.id]


def _common_categories(hits: dict[str, list[bool]], share: float) -> list[str]:
    """The categories of which at least ``share`` of the objects are hits, sorted."""
    return sorted(k for k, v in hits.items() if v and float(np.mean(v)) >= share)


def wall_snap_settings(scenes, max_gap: float = SNAP_MAX_GAP, slide: float = SNAP_SLIDE) -> dict:
    """The ``wall_snap`` sampling setting of an object-layer checkpoint: the categories of
    :func:`wall_categories` of ``scenes`` (the training split), the largest gap closed and the
    largest slide along the wall (:func:`snap_to_wall`)."""
    return {
        "categories": wall_categories(scenes),
        "max_gap": float(max_gap),
        "slide": float(slide),
    }


def _walls(room: shapely.Geometry) -> list[tuple[np.ndarray, np.ndarray, float, np.ndarray]]:
    """(start, unit direction, length, inward unit normal) of every edge of the room's outer
    ring."""
    ring = room.exterior if isinstance(room, shapely.Polygon) else None
    if ring is None:
        return []
    pts = np.asarray(ring.coords, dtype=np.float64)  # (V + 1, 2)
    sign = 1.0 if ring.is_ccw else -1.0  # the inward normal is the left of a ccw edge
    out = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        length = float(np.hypot(*(b - a)))
        if length < 1e-9:
            continue
        u = (b - a) / length
        out.append((a, u, length, sign * np.array([-u[1], u[0]])))
    return out


def snap_to_wall(
    room: shapely.Geometry,
    position: tuple[float, float, float],
    size: tuple[float, float, float],
    yaw: float,
    obstacles: list[shapely.Geometry] = (),
    max_gap: float = SNAP_MAX_GAP,
    slide: float = 0.0,
) -> tuple[tuple[float, float, float], float] | None:
    """The pose (position, yaw) of an object moved with its back onto the nearest wall, facing
    into the room, or None when no wall lies within ``max_gap`` or no such pose fits.

    Walls within ``max_gap`` of the footprint are tried by gap, plus
    :data:`QUARTER_TURN_COST` for those the object stands sideways to (a quarter turn changes
    its footprint; a half turn keeps it). The object slides
    along the wall's inward normal (its position along the wall is kept, clamped to the
    wall's ends), and where that pose is taken, up to ``slide`` metres along the wall in steps
    of :data:`SEARCH_STEP`, nearest first; the new footprint must lie inside the room (at most
    :data:`INSIDE_TOLERANCE` outside) and share at most :data:`SNAP_OVERLAP` of the smaller
    footprint with each of ``obstacles``.
    """
    if not isinstance(room, shapely.Polygon) or room.is_empty:
        return None
    foot = shapely.Polygon(corner_offsets(size, yaw) + np.asarray(position[:2], dtype=float))
    front = np.array([-math.sin(yaw), math.cos(yaw)])
    cands = []
    for a, u, length, n in _walls(room):
        gap = float(shapely.LineString([a, a + u * length]).distance(foot))
        if gap > max_gap:
            continue
        quarter = abs(float(front @ n)) < math.cos(math.radians(45.0))
        cands.append((gap + QUARTER_TURN_COST * quarter, a, u, length, n))
    cands.sort(key=lambda c: c[0])
    centre = np.asarray(position[:2], dtype=np.float64)
    k = int(round(max(slide, 0.0) / SEARCH_STEP))
    shifts = [0.0] + [sign * j * SEARCH_STEP for j in range(1, k + 1) for sign in (1, -1)]
    w, d = float(size[0]), float(size[1])
    for _, a, u, length, n in cands:
        new_yaw = math.atan2(-n[0], n[1])
        new_yaw = 0.0 if abs(new_yaw) < 1e-12 else new_yaw
        offsets = corner_offsets(size, new_yaw)
        t0 = float((centre - a) @ u)
        for shift in shifts:
            t = t0 + shift
            if length >= w:
                t = min(max(t, w / 2), length - w / 2)
            new = a + u * t + n * (d / 2 + WALL_GAP)
            moved = shapely.Polygon(offsets + new)
            if moved.difference(room).area > INSIDE_TOLERANCE * moved.area:
                continue
            if any(
                moved.intersection(g).area > SNAP_OVERLAP * min(moved.area, g.area)
                for g in obstacles
                if g.area > 0
            ):
                continue
            return (float(new[0]), float(new[1]), float(position[2])), new_yaw
    return None


# ---------------------------------------------------------------------------------------------
# Centre snapping

#: Distance (m) from the room polygon's centroid up to which an object counts as at the centre.
AT_CENTRE = 0.05
#: Share of a category's training objects at the centre from which the category is snapped.
CENTRE_SHARE = 0.5
#: Default largest distance (m) from the centroid that centre snapping closes.
CENTRE_MAX_DISTANCE = 1.0


def centre_categories(scenes, share: float = CENTRE_SHARE) -> list[str]:
    """Object categories of which at least ``share`` of the objects in ``scenes`` (the training
    split) stand within :data:`AT_CENTRE` of their room polygon's centroid (in the floor plane),
    sorted."""
    near: dict[str, list[bool]] = {}
    for obj, poly in _objects_in_rooms(scenes):
        c = poly.centroid
        d = math.hypot(obj.position[0] - c.x, obj.position[1] - c.y)
        near.setdefault(obj.label, []).append(d <= AT_CENTRE)
    return _common_categories(near, share)


def centre_snap_settings(scenes, max_distance: float = CENTRE_MAX_DISTANCE) -> dict:
    """The ``centre_snap`` sampling setting of an object-layer checkpoint: the categories of
    :func:`centre_categories` of ``scenes`` (the training split) and the largest distance from
    the centroid that snapping closes."""
    return {"categories": centre_categories(scenes), "max_distance": float(max_distance)}


def snap_to_centre(
    room: shapely.Geometry, objects: list, centre_snap: dict, taken: list | tuple = ()
) -> list:
    """``objects`` (label, position, size, yaw, or None), with, per category of
    ``centre_snap["categories"]``, the object nearest the centroid of ``room`` moved onto it
    when it lies within ``centre_snap["max_distance"]``, its footprint fits in the room and no
    object of ``taken`` (label, position) of that category already stands at the centre."""
    c = room.centroid
    if room.is_empty or not room.contains(c):
        return list(objects)
    max_distance = float(centre_snap.get("max_distance", CENTRE_MAX_DISTANCE))
    out = list(objects)
    for cat in centre_snap.get("categories", ()):
        if any(
            label == cat and math.hypot(pos[0] - c.x, pos[1] - c.y) <= AT_CENTRE
            for label, pos in taken
        ):
            continue
        best, best_d = None, max_distance
        for k, obj in enumerate(out):
            if obj is None or obj[0] != cat:
                continue
            d = math.hypot(obj[1][0] - c.x, obj[1][1] - c.y)
            if d <= best_d:
                best, best_d = k, d
        if best is None:
            continue
        label, position, size, yaw = out[best]
        foot = shapely.Polygon(corner_offsets(size, yaw) + np.array([c.x, c.y]))
        if foot.difference(room).area > INSIDE_TOLERANCE * foot.area:
            continue
        out[best] = (label, (float(c.x), float(c.y), float(position[2])), size, yaw)
    return out
