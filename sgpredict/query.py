"""Statistics over K completed hypotheses, for exploration and object search.

From ``K`` samples completed from the same partial input (``sgpredict complete --samples K``):

* per room category: the probability that at least one room of that category exists beyond
  the frontier (a room with status ``predicted`` that was not in the input, i.e. has no
  ``observed_polygon``) and the expected number of such rooms;
* an occupancy-probability grid: for each cell, the share of samples in which the cell lies
  inside some room (``cell`` metres square, covering the union of all samples' rooms);
* for a named object category: the share of samples in which an object of that category covers
  each cell (its oriented floor footprint, grown by ``cell / 2`` so small objects register),
  the most likely cell and the rooms that hold such an object most often.

Grids are numpy arrays, row 0 at the top (largest y), like an image.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from .errors import InputError
from .schema import SceneGraph
from .vocab import OBJECT_LABELS, ROOM_LABELS, close_matches


@dataclass
class Grid:
    """A square-cell grid over a rectangle of the floor plane."""

    x0: float
    y1: float  # top edge (row 0)
    cell: float
    width: int
    height: int

    @classmethod
    def covering(cls, scenes: list[SceneGraph], cell: float, margin: float = 0.5) -> Grid:
        pts = np.concatenate(
            [np.asarray(r.polygon, dtype=np.float64) for s in scenes for r in s.rooms]
        )
        lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
        width = max(1, math.ceil((hi[0] - lo[0]) / cell))
        height = max(1, math.ceil((hi[1] - lo[1]) / cell))
        return cls(float(lo[0]), float(hi[1]), cell, width, height)

    def to_pixels(self, polygon) -> list[tuple[float, float]]:
        pts = np.asarray(polygon, dtype=np.float64)
        return [((x - self.x0) / self.cell, (self.y1 - y) / self.cell) for x, y in pts]

    def cell_centre(self, row: int, col: int) -> tuple[float, float]:
        return (self.x0 + (col + 0.5) * self.cell, self.y1 - (row + 0.5) * self.cell)

    def rasterise(self, polygons: list) -> np.ndarray:
        """Boolean mask (height, width): cells whose centre is inside any polygon."""
        import shapely

        cols = self.x0 + (np.arange(self.width) + 0.5) * self.cell
        rows = self.y1 - (np.arange(self.height) + 0.5) * self.cell
        xs, ys = np.meshgrid(cols, rows)  # (H, W) each
        mask = np.zeros((self.height, self.width), dtype=bool)
        for poly in polygons:
            geom = shapely.Polygon(np.asarray(poly, dtype=np.float64))
            if geom.is_empty or geom.area <= 0:
                continue
            shapely.prepare(geom)
            mask |= shapely.contains_xy(geom, xs, ys)
        return mask


def _footprint(position, size, yaw, grow: float) -> np.ndarray:
    hx, hy = size[0] / 2 + grow, size[1] / 2 + grow
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(position[:2])


def _new_room(room) -> bool:
    return room.status == "predicted" and room.observed_polygon is None


@dataclass
class QueryResult:
    num_samples: int
    room_probability: dict[str, float]
    room_expected_count: dict[str, float]
    grid: Grid
    occupancy: np.ndarray  # (H, W) share of samples
    object_label: str | None = None
    object_probability: np.ndarray | None = None  # (H, W)
    object_rooms: dict[str, float] | None = None  # room id -> share of samples

    def to_json(self) -> dict:
        out: dict = {
            "samples": self.num_samples,
            "beyond_frontier": {
                "definition": "a room with status 'predicted' and no observed_polygon",
                "probability_exists": self.room_probability,
                "expected_count": self.room_expected_count,
            },
            "grid": {
                "cell_m": self.grid.cell,
                "x_min": self.grid.x0,
                "y_max": self.grid.y1,
                "width": self.grid.width,
                "height": self.grid.height,
            },
            "occupancy_mean": float(self.occupancy.mean()),
        }
        if self.object_label is not None and self.object_probability is not None:
            prob = self.object_probability
            # The most likely cell: of the cells at the maximum, the one nearest their mean.
            best = np.argwhere(prob == prob.max())  # (n, 2) rows, cols
            row, col = best[np.argmin(((best - best.mean(axis=0)) ** 2).sum(axis=1))]
            x, y = self.grid.cell_centre(int(row), int(col))
            out["object"] = {
                "label": self.object_label,
                "probability_any": float(prob.max()) if prob.size else 0.0,
                "most_likely_cell": {
                    "x": round(x, 3),
                    "y": round(y, 3),
                    "probability": float(prob[row, col]),
                },
                "rooms": self.object_rooms,
            }
        return out


def query(
    scenes: list[SceneGraph], object_label: str | None = None, cell: float = 0.25
) -> QueryResult:
    """Statistics of ``scenes`` (K hypotheses of the same building)."""
    if not scenes:
        raise InputError("query needs at least one completed scene")
    if cell <= 0:
        raise InputError(f"--cell must be positive, got {cell}")
    if object_label is not None and object_label not in OBJECT_LABELS:
        close = close_matches(object_label, OBJECT_LABELS)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise InputError(f"unknown object category {object_label!r}{hint}")
    if not any(s.rooms for s in scenes):
        raise InputError("query: the scenes have no rooms")
    k = len(scenes)
    exists = Counter()
    counts = Counter()
    for scene in scenes:
        labels = [r.label for r in scene.rooms if _new_room(r) and r.label]
        counts.update(labels)
        exists.update(set(labels))
    grid = Grid.covering(scenes, cell)
    occupancy = np.zeros((grid.height, grid.width))
    for scene in scenes:
        occupancy += grid.rasterise([r.polygon for r in scene.rooms])
    result = QueryResult(
        num_samples=k,
        room_probability={lab: exists[lab] / k for lab in ROOM_LABELS},
        room_expected_count={lab: counts[lab] / k for lab in ROOM_LABELS},
        grid=grid,
        occupancy=occupancy / k,
    )
    if object_label is not None:
        prob = np.zeros((grid.height, grid.width))
        rooms = Counter()
        for scene in scenes:
            found = [o for o in scene.objects if o.label == object_label]
            prob += grid.rasterise([_footprint(o.position, o.size, o.yaw, cell / 2) for o in found])
            rooms.update({o.room for o in found})
        result.object_label = object_label
        result.object_probability = prob / k
        result.object_rooms = {rid: n / k for rid, n in rooms.most_common()}
    return result


def heatmap_png(result: QueryResult, scene: SceneGraph | None = None, scale: int = 8) -> bytes:
    """A heat image of the object (or occupancy) probability, observed outlines in black."""
    from .render.layout import png_bytes

    prob = result.object_probability if result.object_probability is not None else result.occupancy
    # White (0) to red (1).
    v = np.clip(prob, 0.0, 1.0)
    rgb = np.stack([np.full_like(v, 255), 255 * (1 - v), 255 * (1 - v)], axis=-1).astype(np.uint8)
    image = Image.fromarray(rgb, "RGB").resize(
        (result.grid.width * scale, result.grid.height * scale), Image.NEAREST
    )
    if scene is not None:
        draw = ImageDraw.Draw(image)
        for room in scene.rooms:
            outline = room.observed_polygon or (
                room.polygon if room.status in ("observed", "partial") else None
            )
            if outline is None:
                continue
            pts = [(x * scale, y * scale) for x, y in result.grid.to_pixels(outline)]
            draw.line([*pts, pts[0]], fill=(0, 0, 0), width=2)
    return png_bytes(image)
