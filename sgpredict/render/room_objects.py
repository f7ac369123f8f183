"""Per-room object render for object-layer FID/KID (MiDiffusion-style top-down image).

One room: its floor polygon filled in a neutral grey, its objects' footprints (oriented boxes)
filled with their category colour (``vocab.OBJECT_COLOURS``) on top, on a white background.
The image covers ``extent`` x ``extent`` metres (default 8 m, 256 x 256 px) centred on the
centre of the room polygon's bounding box. Objects are drawn from the lowest top (``z +
height / 2``) to the highest, ties broken by label then id, so what would be seen from above
ends up on top and the same room always gives the same bytes. No anti-aliasing, no lines.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

from ..schema import Room, SceneGraph, SceneObject
from ..vocab import OBJECT_COLOURS
from .layout import PixelFrame

ROOM_OBJECTS_SIZE = 256
ROOM_OBJECTS_EXTENT = 8.0
FLOOR_COLOUR = (200, 200, 200)
BACKGROUND = (255, 255, 255)


def footprint(obj: SceneObject) -> np.ndarray:
    """The (4, 2) corners of an object's floor footprint, counter-clockwise, world frame."""
    hx, hy = obj.size[0] / 2.0, obj.size[1] / 2.0
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])  # (4, 2)
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    rot = np.array([[c, -s], [s, c]])  # (2, 2) local -> world
    return local @ rot.T + np.array(obj.position[:2])  # (4, 2)


def room_centre(room: Room) -> tuple[float, float]:
    pts = np.asarray(room.polygon, dtype=np.float64)  # (V, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))


def render_room_objects(
    scene: SceneGraph,
    room_id: str,
    size: int = ROOM_OBJECTS_SIZE,
    extent: float = ROOM_OBJECTS_EXTENT,
) -> Image.Image:
    """RGB image (size x size) of room ``room_id`` of ``scene`` with its objects."""
    room = scene.room_by_id()[room_id]
    return render_room(room, scene.objects_in(room_id), size=size, extent=extent)


def render_room(
    room: Room,
    objects: list[SceneObject],
    size: int = ROOM_OBJECTS_SIZE,
    extent: float = ROOM_OBJECTS_EXTENT,
) -> Image.Image:
    """RGB image of one room polygon and the given objects (see the module docstring)."""
    frame = PixelFrame(room_centre(room), size, extent)
    image = Image.new("RGB", (size, size), BACKGROUND)
    draw = ImageDraw.Draw(image)
    draw.polygon(frame.to_pixels(room.polygon), fill=FLOOR_COLOUR)
    order = sorted(objects, key=lambda o: (o.position[2] + o.size[2] / 2.0, o.label, o.id))
    for obj in order:
        draw.polygon(frame.to_pixels(footprint(obj)), fill=OBJECT_COLOURS[obj.label])
    return image
