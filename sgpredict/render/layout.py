"""Pixel-exact top-down renders: ``layout`` (the paper's evaluation image) and ``overlay``.

Both use Pillow and numpy only, with no anti-aliasing, so that the same scene always gives
the same bytes: FID/KID are computed on these images.

Frame: the image covers ``extent`` x ``extent`` metres (12 m) centred on the centre of the
bounding box of all room polygons; x grows to the right, y grows up (image rows go down).
Rooms are filled in file order with their category colour (``vocab.ROOM_COLOURS``); a room
whose label is unknown is light grey.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, ImageDraw

from ..schema import SceneGraph
from ..vocab import ROOM_COLOURS, UNKNOWN_ROOM_COLOUR

WHITE = (255, 255, 255)
BLACK = (0, 0, 0)
LAYOUT_SIZE = 256
LAYOUT_EXTENT = 12.0
OVERLAY_ALPHA = 0.6


def scene_centre(scene: SceneGraph) -> tuple[float, float]:
    """Centre of the bounding box of every room polygon (0, 0 for a scene without rooms)."""
    if not scene.rooms:
        return (0.0, 0.0)
    pts = np.concatenate([np.asarray(r.polygon, dtype=np.float64) for r in scene.rooms])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))


class PixelFrame:
    """Maps metres to pixel coordinates for a square image centred on ``centre``."""

    def __init__(self, centre: tuple[float, float], size: int, extent: float) -> None:
        self.cx, self.cy = centre
        self.size = size
        self.scale = size / extent  # pixels per metre

    def to_pixels(self, polygon) -> list[tuple[float, float]]:
        pts = np.asarray(polygon, dtype=np.float64)  # (V, 2) metres
        px = (pts[:, 0] - self.cx) * self.scale + self.size / 2.0
        py = self.size / 2.0 - (pts[:, 1] - self.cy) * self.scale
        # Round to 1/64 px so tiny float differences between platforms cannot move an edge.
        return [(round(x * 64) / 64, round(y * 64) / 64) for x, y in zip(px, py, strict=True)]


def room_colour(label: str | None) -> tuple[int, int, int]:
    return ROOM_COLOURS.get(label, UNKNOWN_ROOM_COLOUR) if label else UNKNOWN_ROOM_COLOUR


def _blend(colour: tuple[int, int, int], alpha: float) -> tuple[int, int, int]:
    return tuple(int(round(alpha * c + (1.0 - alpha) * 255)) for c in colour)  # type: ignore[return-value]


def render_layout(
    scene: SceneGraph,
    size: int = LAYOUT_SIZE,
    extent: float = LAYOUT_EXTENT,
    centre: tuple[float, float] | None = None,
) -> Image.Image:
    """The paper's evaluation image: white background, rooms filled by category colour.

    No lines and no text. ``centre`` overrides the scene centre (to render several scenes in
    one frame).
    """
    frame = PixelFrame(centre or scene_centre(scene), size, extent)
    image = Image.new("RGB", (size, size), WHITE)
    draw = ImageDraw.Draw(image)
    for room in scene.rooms:
        draw.polygon(frame.to_pixels(room.polygon), fill=room_colour(room.label))
    return image


def observed_outlines(scene: SceneGraph) -> list[list[tuple[float, float]]]:
    """The observed part of a scene: outlines of observed rooms and of seen parts."""
    outlines = []
    for room in scene.rooms:
        if room.observed_polygon is not None:
            outlines.append(list(room.observed_polygon))
        elif room.status in ("observed", "partial"):
            outlines.append(list(room.polygon))
    return outlines


def render_overlay(
    scene: SceneGraph,
    size: int = LAYOUT_SIZE,
    extent: float = LAYOUT_EXTENT,
    centre: tuple[float, float] | None = None,
    observed: SceneGraph | None = None,
    line_width: int | None = None,
) -> Image.Image:
    """The paper's figure style: layout colours blended at 0.6 alpha with white, and the
    observed part's boundary as a solid black outline.

    ``observed`` is the partial input the scene was completed from; by default the observed
    part is read from the scene itself (observed rooms and ``observed_polygon`` of completed
    partial rooms).
    """
    frame = PixelFrame(centre or scene_centre(scene), size, extent)
    image = Image.new("RGB", (size, size), WHITE)
    draw = ImageDraw.Draw(image)
    for room in scene.rooms:
        draw.polygon(
            frame.to_pixels(room.polygon), fill=_blend(room_colour(room.label), OVERLAY_ALPHA)
        )
    width = line_width or max(1, round(size / 128))
    for outline in observed_outlines(observed if observed is not None else scene):
        pts = frame.to_pixels(outline)
        draw.line([*pts, pts[0]], fill=BLACK, width=width, joint="curve")
    return image


def png_bytes(image: Image.Image) -> bytes:
    """PNG bytes with no metadata and fixed compression (byte-identical across runs)."""
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=False, compress_level=6)
    return buffer.getvalue()
