"""Encoding a room and its objects as fixed-size object slots in the room frame, and back.

The object layer sees one room at a time (paper, "Object-level Scene Graph Generation"): a
room's objects are the graph G^O = {(z^{O,i}, x^{O,i})}_{1 <= i <= M} with at most M = 21 slots.
Each slot holds

* a class z in 0..31: the 31 object categories of :data:`sgpredict.vocab.OBJECT_LABELS`, then
  ``EMPTY`` = 31 for a slot without an object (the mask-and-replace diffusion adds its own
  ``[MASK]`` state = 32 on top, which never appears in data);
* a geometry x in R^8: translation (x, y, z) and size (sx, sy, sz), each min-max scaled to
  [-1, 1] with training-set bounds, then yaw as (cos, sin). Empty slots hold zeros. With
  ``ObjectBounds.xy_mode == "room"`` (ours) the floor position (x, y) is instead divided by the
  room's own half-extent (:func:`room_extent`), so every room's objects span [-1, 1]: with one
  training-set bound a 3 m room used only +-0.22 of the range and the noise of the Gaussian
  process drowned its placements until the last few reverse steps. The boundary points keep
  the training-set scale, so the network still sees how large the room is.

Coordinates are in the *room frame*: the centroid of the room polygon at the origin, heights
measured from the room floor. The room itself is described by 256 points on its boundary with
outward normals (x, y, nx, ny), positions scaled by the same bound as object translations, and
by its category index.

:class:`ObjectBounds` holds the training-set bounds; it is stored in the checkpoint config so a
model always decodes with the bounds it was trained with.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from shapely.geometry import Polygon

from ..geometry.sampling import sample_boundary
from ..schema import Room, SceneGraph, SceneObject
from ..vocab import NUM_OBJECT_LABELS, NUM_ROOM_LABELS, OBJECT_INDEX, OBJECT_LABELS, ROOM_INDEX

MAX_OBJECTS: int = 21  # M, slots per room
EMPTY: int = NUM_OBJECT_LABELS  # 31: the class of an empty slot
NUM_CLASSES: int = NUM_OBJECT_LABELS + 1  # 32 = K: object categories + empty (no [MASK])
GEOMETRY_DIM: int = 8  # (tx, ty, tz, sx, sy, sz, cos yaw, sin yaw)
NUM_BOUNDARY_POINTS: int = 256
#: Clip of scaled floor positions when decoding with per-room scaling.
XY_ROOM_LIMIT: float = 1.25
UNKNOWN_ROOM: int = NUM_ROOM_LABELS  # room-category index used when a room has no label
NUM_ROOM_CLASSES: int = NUM_ROOM_LABELS + 1


def room_extent(room: Room) -> float:
    """Half-extent (m) of ``room`` in its frame: the largest |x| or |y| of a vertex.

    Shared by x and y and unchanged by quarter turns about the origin, so the 90-degree
    augmentation stays exact with per-room scaling."""
    ox, oy, _ = room_origin(room)
    pts = np.asarray(room.polygon, dtype=np.float64) - [ox, oy]  # (V, 2)
    return max(float(np.abs(pts).max()), 0.05)


def room_origin(room: Room) -> tuple[float, float, float]:
    """The room frame's origin in world coordinates: polygon centroid and floor height."""
    c = Polygon(room.polygon).centroid
    return float(c.x), float(c.y), float(room.floor_height or 0.0)


@dataclass(frozen=True)
class ObjectBounds:
    """Training-set bounds for min-max scaling to [-1, 1].

    ``xy_extent``: half-width of the square that holds every room vertex and object centre in
    the room frame (shared by x and y so that 90-degree rotations stay in range, and shared by
    the boundary points so walls and objects use one scale). ``z_min``/``z_max``: object centre
    heights above the floor. ``size_min``/``size_max``: per-axis full extents.
    """

    xy_extent: float
    z_min: float
    z_max: float
    size_min: tuple[float, float, float]
    size_max: tuple[float, float, float]
    #: "dataset": floor positions scaled by ``xy_extent`` (MiDiffusion); "room": by the
    #: room's own half-extent (:func:`room_extent`, ours).
    xy_mode: str = "dataset"

    @classmethod
    def fit(cls, scenes: list[SceneGraph]) -> ObjectBounds:
        """Bounds of every labelled room and its objects in ``scenes`` (the training split)."""
        extent = 0.0
        zs: list[float] = []
        sizes: list[tuple[float, float, float]] = []
        for scene in scenes:
            rooms = scene.room_by_id()
            for room in scene.rooms:
                ox, oy, _ = room_origin(room)
                pts = np.asarray(room.polygon, dtype=np.float64) - [ox, oy]
                extent = max(extent, float(np.abs(pts).max()))
            for obj in scene.objects:
                room = rooms.get(obj.room)
                if room is None:
                    continue
                ox, oy, oz = room_origin(room)
                extent = max(extent, abs(obj.position[0] - ox), abs(obj.position[1] - oy))
                zs.append(obj.position[2] - oz)
                sizes.append(obj.size)
        if not sizes:
            raise ValueError("no objects in the scenes: cannot fit object bounds")
        s = np.asarray(sizes)
        return cls(
            xy_extent=max(extent, 1e-3),
            z_min=float(min(zs)),
            z_max=float(max(zs)),
            size_min=tuple(float(v) for v in s.min(axis=0)),  # type: ignore[arg-type]
            size_max=tuple(float(v) for v in s.max(axis=0)),  # type: ignore[arg-type]
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObjectBounds:
        return cls(
            xy_extent=float(data["xy_extent"]),
            z_min=float(data["z_min"]),
            z_max=float(data["z_max"]),
            size_min=tuple(float(v) for v in data["size_min"]),  # type: ignore[arg-type]
            size_max=tuple(float(v) for v in data["size_max"]),  # type: ignore[arg-type]
            xy_mode=str(data.get("xy_mode", "dataset")),
        )

    def with_xy_mode(self, mode: str) -> ObjectBounds:
        if mode not in ("dataset", "room"):
            raise ValueError(f"unknown xy_mode {mode!r}; choose dataset or room")
        return ObjectBounds(self.xy_extent, self.z_min, self.z_max, self.size_min,
                            self.size_max, mode)  # fmt: skip

    def xy_scale(self, room: Room) -> float:
        """Metres per unit of scaled floor position for objects of ``room``."""
        return room_extent(room) if self.xy_mode == "room" else self.xy_extent

    # Scaling ----------------------------------------------------------------------------------
    def _lo_hi(self, xy_extent: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        e = self.xy_extent if xy_extent is None else xy_extent
        lo = np.array([-e, -e, self.z_min, *self.size_min], dtype=np.float64)  # (6,)
        hi = np.array([e, e, self.z_max, *self.size_max], dtype=np.float64)  # (6,)
        return lo, np.maximum(hi, lo + 1e-6)

    def scale(self, trans_size: np.ndarray, xy_extent: float | None = None) -> np.ndarray:
        """(..., 6) metres (room frame) -> (..., 6) in [-1, 1] (``xy_extent``: floor scale)."""
        lo, hi = self._lo_hi(xy_extent)
        return 2.0 * (trans_size - lo) / (hi - lo) - 1.0

    def unscale(self, scaled: np.ndarray, xy_extent: float | None = None) -> np.ndarray:
        """(..., 6) in [-1, 1] -> (..., 6) metres; values are clipped to [-1, 1] first (floor
        positions to +-1.25 with per-room scaling: an object may stand past a wall's vertex)."""
        lo, hi = self._lo_hi(xy_extent)
        limit = np.ones(6)
        if self.xy_mode == "room":
            limit[:2] = XY_ROOM_LIMIT
        return lo + (np.clip(scaled, -limit, limit) + 1.0) * 0.5 * (hi - lo)


@dataclass
class EncodedRoom:
    """One room as arrays (numpy; collated to tensors by :func:`collate`).

    labels (M,) int64 in 0..31; geometry (M, 8) float32; present (M,) bool = slot holds an
    object; boundary (P, 4) float32 scaled points with normals; room_label int.
    """

    labels: np.ndarray
    geometry: np.ndarray
    present: np.ndarray
    boundary: np.ndarray
    room_label: int


def room_boundary(
    room: Room, bounds: ObjectBounds, n: int = NUM_BOUNDARY_POINTS, rng=None
) -> np.ndarray:
    """(n, 4) boundary points (x, y, nx, ny) of ``room`` in the room frame, x and y scaled."""
    ox, oy, _ = room_origin(room)
    pts = np.asarray(room.polygon, dtype=np.float64) - [ox, oy]  # (V, 2)
    b = sample_boundary(pts, n, rng=rng, with_normals=True)  # (n, 4)
    b[:, :2] /= bounds.xy_extent
    return b.astype(np.float32)


def encode_objects(
    room: Room, objects: list[SceneObject], bounds: ObjectBounds
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slots for ``objects`` (at most M, extra ones dropped) of ``room``, in input order.

    Returns labels (M,) int64, geometry (M, 8) float32 and present (M,) bool.
    """
    ox, oy, oz = room_origin(room)
    labels = np.full(MAX_OBJECTS, EMPTY, dtype=np.int64)  # (M,)
    geometry = np.zeros((MAX_OBJECTS, GEOMETRY_DIM), dtype=np.float32)  # (M, 8)
    present = np.zeros(MAX_OBJECTS, dtype=bool)  # (M,)
    objs = objects[:MAX_OBJECTS]
    if objs:
        ts = np.array(
            [[o.position[0] - ox, o.position[1] - oy, o.position[2] - oz, *o.size] for o in objs],
            dtype=np.float64,
        )  # (k, 6)
        yaw = np.array([o.yaw for o in objs], dtype=np.float64)  # (k,)
        k = len(objs)
        geometry[:k, :6] = bounds.scale(ts, bounds.xy_scale(room))
        geometry[:k, 6] = np.cos(yaw)
        geometry[:k, 7] = np.sin(yaw)
        labels[:k] = [OBJECT_INDEX[o.label] for o in objs]
        present[:k] = True
    return labels, geometry, present


def room_category(room: Room) -> int:
    """Index of the room's category (``UNKNOWN_ROOM`` for a room without label)."""
    return ROOM_INDEX[room.label] if room.label is not None else UNKNOWN_ROOM


def encode_room(
    room: Room,
    objects: list[SceneObject],
    bounds: ObjectBounds,
    boundary: np.ndarray | None = None,
) -> EncodedRoom:
    """A room and its objects as slots (objects first, in input order, then empty slots)."""
    labels, geometry, present = encode_objects(room, objects, bounds)
    if boundary is None:
        boundary = room_boundary(room, bounds)
    return EncodedRoom(labels, geometry, present, boundary, room_category(room))


def augment_batch(
    batch: dict[str, torch.Tensor], generator: torch.Generator, rotate: bool = True
) -> dict[str, torch.Tensor]:
    """Training augmentation of a collated batch: random slot order and 90-degree turns.

    * Slots are permuted independently per room (slot order carries no meaning; the network
      has no slot positional encoding, so this only matters for anything order-dependent).
    * Each room is turned by k x 90 degrees (k uniform in 0..3, one draw per room) about the
      room-frame origin. Exact in scaled coordinates because x and y share one bound:
      (x, y) -> R_k (x, y) for translations, boundary points and normals; (cos, sin) of yaw
      rotates like a vector (yaw + k 90 deg); sizes stay (they are along the object's axes).
      Empty slots stay zero. ``rotate=False`` skips the turns (k = 0).
    """
    labels, geometry, present = batch["labels"], batch["geometry"], batch["present"]
    b, m = labels.shape
    perm = torch.rand(b, m, generator=generator).argsort(dim=1)  # (B, M)
    labels = labels.gather(1, perm)  # (B, M)
    present = present.gather(1, perm)  # (B, M)
    geometry = geometry.gather(1, perm[..., None].expand(-1, -1, geometry.shape[-1]))  # (B, M, 8)
    k = torch.randint(0, 4, (b,), generator=generator)  # (B,) quarter turns
    if not rotate:
        k = torch.zeros_like(k)
    cos = torch.tensor([1.0, 0.0, -1.0, 0.0])[k]  # (B,)
    sin = torch.tensor([0.0, 1.0, 0.0, -1.0])[k]  # (B,)
    rot = torch.stack([torch.stack([cos, -sin], -1), torch.stack([sin, cos], -1)], -2)  # (B,2,2)
    geometry = geometry.clone()
    geometry[..., 0:2] = geometry[..., 0:2] @ rot.transpose(1, 2)  # (B, M, 2)
    geometry[..., 6:8] = geometry[..., 6:8] @ rot.transpose(1, 2)  # (B, M, 2)
    geometry = geometry * present[..., None]
    boundary = batch["boundary"].clone()  # (B, P, 4)
    boundary[..., 0:2] = boundary[..., 0:2] @ rot.transpose(1, 2)
    boundary[..., 2:4] = boundary[..., 2:4] @ rot.transpose(1, 2)
    out = dict(batch)
    out.update(labels=labels, geometry=geometry, present=present, boundary=boundary)
    return out


def collate(rooms: list[EncodedRoom]) -> dict[str, torch.Tensor]:
    """Batch of rooms as tensors: labels (B, M), geometry (B, M, 8), present (B, M),
    boundary (B, P, 4), room_label (B,)."""
    return {
        "labels": torch.from_numpy(np.stack([r.labels for r in rooms])),
        "geometry": torch.from_numpy(np.stack([r.geometry for r in rooms])),
        "present": torch.from_numpy(np.stack([r.present for r in rooms])),
        "boundary": torch.from_numpy(np.stack([r.boundary for r in rooms])),
        "room_label": torch.tensor([r.room_label for r in rooms], dtype=torch.long),
    }


def decode_slots(
    class_probs: np.ndarray | None,
    labels: np.ndarray,
    geometry: np.ndarray,
    room: Room,
    bounds: ObjectBounds,
) -> list[tuple[str, tuple[float, float, float], tuple[float, float, float], float]]:
    """Slots of one room -> (label, world position, size, yaw) for every non-empty slot.

    ``labels`` (M,) are sampled classes; with ``class_probs`` (M, 32) a slot is empty when
    the empty probability beats every object class (MiDiffusion's rule) and otherwise takes the
    most probable object class. Sizes are clipped to at least 1 cm, yaw = atan2(sin, cos).
    """
    ox, oy, oz = room_origin(room)
    metric = bounds.unscale(geometry[:, :6].astype(np.float64), bounds.xy_scale(room))  # (M, 6)
    out = []
    for i in range(len(labels)):
        if class_probs is not None:
            p = class_probs[i]
            if p[EMPTY] >= p[:EMPTY].max():
                continue
            cls = int(np.argmax(p[:EMPTY]))
        else:
            cls = int(labels[i])
            if cls >= EMPTY:
                continue
        tx, ty, tz, sx, sy, sz = (float(v) for v in metric[i])
        yaw = math.atan2(float(geometry[i, 7]), float(geometry[i, 6]))
        size = (max(sx, 0.01), max(sy, 0.01), max(sz, 0.01))
        out.append((OBJECT_LABELS[cls], (tx + ox, ty + oy, tz + oz), size, yaw))
    return out
