"""Fill the notches of a generated layout's footprint (ours, not the paper's).

After the clean-up (:mod:`sgpredict.geometry.compact`) the rooms of a generated layout no
longer overlap and connected rooms share walls, but rooms of sizes that do not add up leave the
footprint ragged: the union of the rooms covers about 73 % of its bounding box, where real and
synthetic apartments cover about 97 % (``benchmarks/layout_stats.py``). The free space of the
bounding box falls into *notches* (free regions open to the outside) and *voids* (enclosed).

:func:`fill_notches` hands each free region of at most ``max_area`` m^2 to the rooms around
it, on a grid of the region's own wall lines: the region is cut into rectangular cells by the
lines through its vertices, and cells are given, ring by ring from the rooms inward, to the
neighbouring movable room that shares the longest edge with them, so every room grows by
whole strips and the walls stay straight lines of the layout. A room whose grown outline would
not be one hole-free polygon keeps its old one. Larger free regions are kept: an L-shaped flat
is a footprint with a corner missing. Fixed rooms (a completion's input) never change.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: m^2: free regions of the footprint's bounding box up to this size are filled.
NOTCH_MAX_AREA = 8.0


def fill_notches(
    polygons: Sequence[np.ndarray],
    fixed: Sequence[bool] | None = None,
    max_area: float = NOTCH_MAX_AREA,
    within: object | None = None,
) -> list[np.ndarray]:
    """Polygons (V', 2) with the small free regions of their bounding box given to the
    neighbouring movable rooms (see the module docstring); fixed rooms unchanged. With
    ``within`` (a shapely geometry) only the free space inside it is filled."""
    import shapely
    from shapely.geometry import box

    from .compact import neighbour_sharing_most
    from .polygons import clean_polygon, to_shapely

    n = len(polygons)
    out = [np.asarray(p, dtype=np.float64).copy() for p in polygons]
    is_fixed = [False] * n if fixed is None else [bool(x) for x in fixed]
    if len(is_fixed) != n:
        raise ValueError("fixed must have one entry per polygon")
    if n == 0 or max_area <= 0 or all(is_fixed):
        return out
    # Walls that two rooms share but whose coordinates differ in the last bits (rooms decoded
    # and moved one by one) make GEOS overlays of grown rooms unreliable: put the movable
    # rooms on a nanometre grid first.
    # (a ring that only rounding would pinch keeps its coordinates)
    out = [p if is_fixed[i] else _on_grid(p) for i, p in enumerate(out)]
    geoms = [to_shapely(p).buffer(0) for p in out]
    union = shapely.union_all(geoms)
    if union.is_empty:
        return out
    free = box(*union.bounds)
    if within is not None:
        free = free.intersection(within)
    free = free.difference(union)
    regions = [g for g in getattr(free, "geoms", [free]) if g.geom_type == "Polygon"]
    grown = list(geoms)
    for region in regions:
        if not 1e-4 < region.area <= max_area:
            continue
        cells = _cells(region, geoms)
        owner = [-1] * len(cells)
        while True:  # one ring of cells per round, so no room reaches past another's cells
            claims = []
            widened = [g.buffer(1e-6, join_style="mitre") for g in grown]
            for c, cell in enumerate(cells):
                if owner[c] >= 0:
                    continue
                best = neighbour_sharing_most(widened, is_fixed, cell.boundary)
                if best >= 0:
                    claims.append((c, best))
            if not claims:
                break
            for c, i in claims:
                owner[c] = i
            for i in {i for _, i in claims}:
                mine = [cells[c] for c, o in claims if o == i]
                merged = shapely.union_all([grown[i], *mine])  # seal float-level cracks:
                grown[i] = merged.buffer(1e-9, join_style="mitre").buffer(-1e-9, join_style="mitre")
        for i in set(o for o in owner if o >= 0):
            candidate = grown[i]
            if candidate.geom_type != "Polygon" or candidate.interiors:
                grown[i] = geoms[i]  # would not be one hole-free room: keep the old outline
                continue
            ring = clean_polygon(candidate)
            if ring is None or not to_shapely(ring).is_valid:  # e.g. a ring pinched at a corner
                grown[i] = geoms[i]
                continue
            out[i] = ring
            geoms[i] = grown[i] = to_shapely(ring).buffer(0)
    return out


def _on_grid(polygon: np.ndarray) -> np.ndarray:
    from .polygons import to_shapely

    rounded = np.round(polygon, 9)
    return rounded if to_shapely(rounded).is_valid else polygon


def footprint_compactness(polygons: Sequence[np.ndarray]) -> float:
    """Area of the union of ``polygons`` over the area of its bounding box, in [0, 1]
    (1: the rooms tile a rectangle; the synthetic apartments average 0.97); 0 for none."""
    import shapely

    from .polygons import to_shapely

    if len(polygons) == 0:
        return 0.0
    union = shapely.union_all([to_shapely(p).buffer(0) for p in polygons])
    if union.is_empty:
        return 0.0
    x0, y0, x1, y1 = union.bounds
    return float(union.area / max((x1 - x0) * (y1 - y0), 1e-12))


def _cells(region, rooms) -> list:
    """Rectangular cells of ``region`` cut by the lines through its vertices and through the
    vertices of the rooms on its rim (where two rooms meet along it)."""
    import shapely
    from shapely.geometry import box

    coords = [np.asarray(region.exterior.coords)] + [np.asarray(r.coords) for r in region.interiors]
    rim = region.buffer(1e-5, join_style="mitre")
    x0, y0, x1, y1 = rim.bounds
    for room in rooms:
        v = shapely.get_coordinates(room)  # (V, 2), every part and ring
        inside = (v[:, 0] >= x0) & (v[:, 0] <= x1) & (v[:, 1] >= y0) & (v[:, 1] <= y1)
        if inside.any():
            coords.append(v[inside])
    pts = np.concatenate(coords)
    xs, ys = _lines(pts[:, 0]), _lines(pts[:, 1])
    cells = []
    for x0, x1 in zip(xs[:-1], xs[1:], strict=True):
        for y0, y1 in zip(ys[:-1], ys[1:], strict=True):
            if x1 - x0 < 1e-6 or y1 - y0 < 1e-6:
                continue
            cell = box(x0, y0, x1, y1)
            if region.contains(cell.centroid):
                cells.append(cell)
    return cells


def _lines(values: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Sorted distinct coordinates, values within ``tol`` of the previous one dropped."""
    v = np.sort(values)
    keep = np.concatenate([[True], np.diff(v) > tol])
    return v[keep]
