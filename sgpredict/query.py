"""Statistics over K completed hypotheses, for exploration and object search.

From ``K`` samples completed from the same partial input (``sgpredict complete --samples K``).
By default every figure covers only what lies **beyond the frontier**: predicted rooms (status
``predicted`` and no ``observed_polygon``: not in the input), the predicted part of completed
partial rooms (polygon minus ``observed_polygon``) and predicted objects. What was observed is
the same in every sample and tells a robot nothing about where to look; ``include_observed``
counts it too.

* per room category: the probability that at least one such room exists and the expected
  number of them;
* an occupancy-probability grid: for each cell, the share of samples in which the cell lies
  inside such room space (``cell`` metres square, covering the union of all samples' rooms);
* for a named object category: the share of samples in which such an object covers each cell
  (its oriented floor footprint, grown by ``cell / 2`` so small objects register), the most
  likely cell and the rooms that hold such an object most often.

Grids are numpy arrays, row 0 at the top (largest y), like an image.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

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

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) in metres."""
        return (
            self.x0,
            self.x0 + self.width * self.cell,
            self.y1 - self.height * self.cell,
            self.y1,
        )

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


def _counted_room(room, include_observed: bool) -> bool:
    """Whether a room counts towards the room-category figures."""
    return bool(room.label) and (include_observed or _new_room(room))


def _room_space(grid: Grid, scene: SceneGraph, include_observed: bool) -> np.ndarray:
    """(H, W) mask of the cells inside the scene's counted room space."""
    if include_observed:
        return grid.rasterise([r.polygon for r in scene.rooms])
    mask = grid.rasterise([r.polygon for r in scene.rooms if _new_room(r)])
    for room in scene.rooms:
        if room.status == "predicted" and room.observed_polygon is not None:
            mask |= grid.rasterise([room.polygon]) & ~grid.rasterise([room.observed_polygon])
    return mask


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
    include_observed: bool = False

    @property
    def values(self) -> np.ndarray:
        """The queried grid: the object probability when an object was asked for, else the
        occupancy."""
        return self.object_probability if self.object_probability is not None else self.occupancy

    def describe(self) -> str:
        """What the grid values are, in words."""
        scope = "observed or predicted" if self.include_observed else "predicted"
        if self.object_label is not None:
            return f"probability that a {scope} {self.object_label} covers the cell"
        where = "room space" if self.include_observed else "room space beyond the frontier"
        return f"probability that the cell is {where}"

    def grid_json(self, decimals: int = 4) -> dict:
        """The grid for a planner: origin, cell size, shape, values and what they are."""
        g = self.grid
        x_min, x_max, y_min, y_max = g.extent
        return {
            "quantity": "object" if self.object_label is not None else "occupancy",
            "description": self.describe(),
            "cell_m": g.cell,
            "origin": {"x": g.x0, "y": g.y1, "corner": "top-left"},
            "x_min": g.x0,
            "x_max": x_max,
            "y_min": y_min,
            "y_max": g.y1,
            "shape": [g.height, g.width],
            "width": g.width,
            "height": g.height,
            "layout": "values[row][col]; row 0 at the top (largest y); the centre of cell "
            "(row, col) is (x_min + (col + 0.5) * cell_m, y_max - (row + 0.5) * cell_m)",
            "values": np.round(self.values, decimals).tolist(),
        }

    def to_json(self) -> dict:
        frontier = (
            "every room"
            if self.include_observed
            else "a room with status 'predicted' and no observed_polygon"
        )
        out: dict = {
            "samples": self.num_samples,
            "query": {
                "object": self.object_label,
                "include_observed": self.include_observed,
                "counts": "observed and predicted rooms and objects"
                if self.include_observed
                else "predicted rooms, predicted parts of completed rooms and predicted objects",
            },
            "beyond_frontier": {
                "definition": frontier,
                "probability_exists": self.room_probability,
                "expected_count": self.room_expected_count,
            },
            "grid": self.grid_json(),
            "occupancy_mean": float(self.occupancy.mean()),
        }
        if self.object_label is not None and self.object_probability is not None:
            prob = self.object_probability
            best_cell = None
            if prob.size and prob.max() > 0:
                # The most likely cell: of the cells at the maximum, the one nearest their mean.
                best = np.argwhere(prob == prob.max())  # (n, 2) rows, cols
                row, col = best[np.argmin(((best - best.mean(axis=0)) ** 2).sum(axis=1))]
                x, y = self.grid.cell_centre(int(row), int(col))
                best_cell = {
                    "x": round(x, 3),
                    "y": round(y, 3),
                    "probability": float(prob[row, col]),
                }
            out["object"] = {
                "label": self.object_label,
                "probability_any": float(prob.max()) if prob.size else 0.0,
                "most_likely_cell": best_cell,
                "rooms": self.object_rooms,
            }
        return out


def query(
    scenes: list[SceneGraph],
    object_label: str | None = None,
    cell: float = 0.25,
    include_observed: bool = False,
) -> QueryResult:
    """Statistics of ``scenes`` (K hypotheses of the same building).

    By default only what lies beyond the frontier counts (see the module docstring);
    ``include_observed`` counts the observed rooms and objects too.
    """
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
        labels = [r.label for r in scene.rooms if _counted_room(r, include_observed)]
        counts.update(labels)
        exists.update(set(labels))
    grid = Grid.covering(scenes, cell)
    occupancy = np.zeros((grid.height, grid.width))
    for scene in scenes:
        occupancy += _room_space(grid, scene, include_observed)
    result = QueryResult(
        num_samples=k,
        room_probability={lab: exists[lab] / k for lab in ROOM_LABELS},
        room_expected_count={lab: counts[lab] / k for lab in ROOM_LABELS},
        grid=grid,
        occupancy=occupancy / k,
        include_observed=include_observed,
    )
    if object_label is not None:
        prob = np.zeros((grid.height, grid.width))
        rooms = Counter()
        for scene in scenes:
            found = [
                o
                for o in scene.objects
                if o.label == object_label and (include_observed or o.status == "predicted")
            ]
            prob += grid.rasterise([_footprint(o.position, o.size, o.yaw, cell / 2) for o in found])
            rooms.update({o.room for o in found})
        result.object_label = object_label
        result.object_probability = prob / k
        result.object_rooms = {rid: n / k for rid, n in rooms.most_common()}
    return result


def heatmap_png(result: QueryResult, scenes: list[SceneGraph] | SceneGraph | None = None) -> bytes:
    """The heat map of the queried grid over the completed layouts of ``scenes`` (every
    sample's room outlines faint, the observed outline bold), with a colour bar, a scale bar
    and a title naming what was queried and over how many samples."""
    from .render.query_map import render_query_map

    if isinstance(scenes, SceneGraph):
        scenes = [scenes]
    if result.object_label is not None:
        what = result.object_label.replace("_", " ")
        where = " (observed or predicted)" if result.include_observed else " beyond the frontier"
        title = f"where is a {what}{where}? {result.num_samples} samples"
        bar = f"P({what} covers the cell)"
    else:
        title = (
            f"room space, {result.num_samples} samples"
            if result.include_observed
            else f"room space beyond the frontier, {result.num_samples} samples"
        )
        bar = "P(cell is predicted room space)" if not result.include_observed else "P(room)"
    return render_query_map(result.values, result.grid.extent, list(scenes or []), title, bar)
