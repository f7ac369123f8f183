"""Where a room fits best: the translation that puts most of it inside a free region (ours).

:func:`best_translation` rasterises the free region and the room on one grid of ``cell`` m
and correlates the two masks (an FFT convolution), which gives the free area the room would
cover at every grid position at once, less the area of an ``avoid`` region (other rooms) it
would cover. Of the positions that score the most (within one cell's area of the best), the
nearest to where the room stands wins. The room's shape never
changes, only its position.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.signal import fftconvolve
from shapely.geometry.base import BaseGeometry

from .polygons import to_shapely

#: m: the grid of :func:`best_translation`.
PLACEMENT_CELL = 0.1


def _mask(geom: BaseGeometry, x0: float, y0: float, width: int, height: int, cell: float):
    """(height, width) bool: the cells (row = y, ascending) whose centre lies in ``geom``."""
    xs = x0 + (np.arange(width) + 0.5) * cell
    ys = y0 + (np.arange(height) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys)
    return shapely.contains_xy(geom, gx, gy)


def best_translation(
    polygon: np.ndarray,
    free: BaseGeometry,
    avoid: BaseGeometry | None = None,
    cell: float = PLACEMENT_CELL,
) -> tuple[np.ndarray, float]:
    """The translation (2,) m that puts the most of ``polygon`` (V, 2) inside ``free`` and
    the least inside ``avoid`` (shapely geometries; the area in ``free`` less the area in
    ``avoid``), the nearest of the best (within one cell's area), and the fraction of the
    polygon's area inside ``free`` once moved (on the grid; 0 when ``free`` is empty)."""
    room = to_shapely(np.asarray(polygon, dtype=np.float64)).buffer(0)
    if free.is_empty or room.is_empty or room.area <= 0:
        return np.zeros(2), 0.0
    rx0, ry0, rx1, ry1 = room.bounds
    rw, rh = int(np.ceil((rx1 - rx0) / cell)), int(np.ceil((ry1 - ry0) / cell))
    fx0, fy0, fx1, fy1 = free.bounds
    gx0, gy0 = fx0 - rw * cell, fy0 - rh * cell  # room positions from just off free's bounds
    gw = int(np.ceil((fx1 - fx0) / cell)) + 2 * rw
    gh = int(np.ceil((fy1 - fy0) / cell)) + 2 * rh
    shapely.prepare(free)
    inside = _mask(free, gx0, gy0, gw, gh, cell).astype(np.float64)  # (gh, gw)
    grid = inside
    if avoid is not None and not avoid.is_empty:
        grid = inside - _mask(avoid, gx0, gy0, gw, gh, cell)
    shape = _mask(room, rx0, ry0, rw, rh, cell).astype(np.float64)  # (rh, rw)
    cells = float(shape.sum())
    if cells == 0:
        return np.zeros(2), 0.0
    # score[i, j]: free cells less avoided cells under the room, its box's corner at cell (i, j)
    flipped = shape[::-1, ::-1]
    score = fftconvolve(grid, flipped, mode="valid")  # (gh - rh + 1, gw - rw + 1)
    rows, cols = np.nonzero(score >= score.max() - 1.0)
    shifts = np.stack([gx0 + cols * cell - rx0, gy0 + rows * cell - ry0], axis=1)  # (M, 2)
    k = int(np.argmin(np.hypot(shifts[:, 0], shifts[:, 1])))
    covered = fftconvolve(inside, flipped, mode="valid")[rows[k], cols[k]]
    return shifts[k], float(covered / cells)
