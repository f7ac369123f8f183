"""Procedural apartment floor plans: Manhattan rooms tiling a footprint, and their doors.

The plan is built on a 5 cm grid in stages (docs/data.md has the numbers):

1. a *program* (which rooms, with a target area each, :func:`sample_program`);
2. a *tiling* of a rectangular footprint (at most 12 m x 12 m) by zones: a public zone
   (living / dining / kitchen), an optional hallway over part of a strip (the rest of the strip
   joins the living area) and one or two rows of private rooms (bedrooms, bathrooms, study),
   sliced proportionally to the target areas (double-loaded corridor for large homes);
3. *shapes*: over-long rectangles shortened into their neighbours, corner blocks moved between
   neighbours, a footprint corner removed (an L-shaped flat), an ensuite bathroom and storage
   rooms cut from room corners, balconies cut from (or added outside) an outside wall: rooms
   become rectangles, L, U and T shapes;
4. checks (room count, simple Manhattan polygons, length, width, aspect); a failure redraws.

Doors (:func:`assign_doors`) are placed only between rooms that share a straight wall segment of
at least :data:`DOOR_MIN_WALL` metres, with per-category preferences (hubs first), and every
room is made reachable; a plan where that is impossible is rejected and resampled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon, box
from shapely.geometry.polygon import orient
from shapely.ops import linemerge

GRID = 0.05  # metres: every coordinate is a multiple of this
DOOR_WIDTH = 0.9  # metres: a door needs a straight shared wall at least this long
DOOR_MIN_WALL = 0.9
MAX_SIDE = 12.0  # the evaluation window (and the paper's max room length)
MIN_WIDTH = {"bathroom": 1.5, "toilet": 1.2, "laundry": 1.4, "storage": 1.2, "other_room": 1.8}
MAX_ASPECT = 2.8  # longest / shortest side of a room's bounding box (not hallways, balconies)

HUBS = ("hallway", "living_room", "living_dining_room", "dining_room", "lounge")
SMALL = ("bathroom", "toilet", "laundry", "storage", "other_room")

# Target floor area ranges per category, square metres (tuned against 3D-FRONT, docs/data.md).
AREA_RANGE: dict[str, tuple[float, float]] = {
    "living_dining_room": (22.0, 42.0),
    "living_room": (13.0, 24.0),
    "dining_room": (7.0, 14.0),
    "lounge": (10.0, 18.0),
    "kitchen": (3.5, 7.5),
    "master_bedroom": (12.0, 19.0),
    "bedroom": (8.5, 14.0),
    "kids_room": (8.0, 12.0),
    "study": (6.0, 11.0),
    "bathroom": (3.0, 6.0),
    "toilet": (1.8, 3.0),
    "laundry": (2.5, 5.0),
    "storage": (1.8, 4.0),
    "other_room": (4.0, 12.0),
    "balcony": (3.0, 7.5),
}

# Door preferences: the categories a room would rather open onto, best first.
DOOR_PREFERENCE: dict[str, tuple[str, ...]] = {
    "kitchen": ("dining_room", "living_dining_room", "living_room", "hallway", "lounge"),
    "master_bedroom": ("hallway", "living_dining_room", "living_room", "lounge", "dining_room"),
    "bedroom": ("hallway", "living_dining_room", "living_room", "lounge", "dining_room"),
    "kids_room": ("hallway", "living_dining_room", "living_room", "lounge", "dining_room"),
    "study": ("hallway", "living_dining_room", "living_room", "lounge", "master_bedroom"),
    "bathroom": ("hallway", "master_bedroom", "living_dining_room", "living_room", "bedroom"),
    "toilet": ("hallway", "living_dining_room", "living_room", "dining_room", "bathroom"),
    "laundry": ("kitchen", "hallway", "bathroom", "balcony", "living_dining_room"),
    "storage": ("hallway", "master_bedroom", "bedroom", "living_dining_room", "living_room"),
    "other_room": ("hallway", "living_dining_room", "living_room", "lounge", "dining_room"),
    "balcony": ("living_room", "living_dining_room", "master_bedroom", "bedroom", "lounge"),
}


def snap(v: float) -> float:
    """``v`` rounded to the 5 cm grid."""
    return round(round(v / GRID) * GRID, 2)


@dataclass
class PlanRoom:
    """One room of a plan under construction."""

    label: str
    poly: Polygon
    host: int | None = None  # room this one was carved from (its natural door)


@dataclass
class Plan:
    """A floor plan: rooms tiling a footprint, and doors between them."""

    rooms: list[PlanRoom] = field(default_factory=list)
    # door: (room a, room b, (x0, y0, x1, y1) door segment on their shared wall)
    doors: list[tuple[int, int, tuple[float, float, float, float]]] = field(default_factory=list)


class PlanRejected(Exception):
    """The sampled plan breaks a constraint; the caller samples again."""


# ---------------------------------------------------------------------------------------------
# Program


def sample_program(rng: np.random.Generator) -> dict:
    """Which rooms the apartment has: public, private (in row order) and extras."""
    big = rng.random() < 0.06  # a rare large home (more bedrooms, bathrooms, closets)
    n_bed = int(rng.choice([1, 2, 3, 4], p=[0.25, 0.42, 0.27, 0.06]))
    if big:
        n_bed += int(rng.integers(1, 3))
    bedrooms: list[str] = []
    for i in range(n_bed):
        if i == 0 and rng.random() < 0.85:
            bedrooms.append("master_bedroom")
        else:
            bedrooms.append(str(rng.choice(["bedroom", "kids_room"], p=[0.78, 0.22])))
    if rng.random() < 0.18 + 0.2 * big:
        bedrooms.append("study")

    r = rng.random()
    if r < 0.82:
        public = ["living_dining_room"]
    elif r < 0.92:
        public = ["living_room", "dining_room"]
    else:
        public = ["living_room"]
    if rng.random() < 0.04 + 0.3 * big:
        public.append("lounge")
    has_kitchen = rng.random() < 0.88
    n_bath = 1 if n_bed <= 2 else int(rng.choice([1, 2], p=[0.6, 0.4]))
    if big:
        n_bath += 1
    if rng.random() < 0.15:
        n_bath = 0  # 3D-FRONT homes often leave the bathroom out
    extras: list[str] = []
    if rng.random() < 0.06 + 0.3 * big:
        extras.append("toilet")
    if rng.random() < 0.06 + 0.3 * big:
        extras.append("laundry")
    n_storage = int(rng.choice([0, 1, 2], p=[0.78, 0.19, 0.03])) + int(big)
    extras += ["storage"] * n_storage
    if rng.random() < 0.30:
        extras.append("other_room")
    n_balcony = int(rng.choice([0, 1, 2], p=[0.42, 0.46, 0.12]))
    hallway = rng.random() < (0.25 + 0.1 * min(n_bed, 3) + 0.3 * big)
    ensuite = n_bath >= 2 and "master_bedroom" in bedrooms and rng.random() < 0.75
    return {
        "public": public,
        "kitchen": has_kitchen,
        "bedrooms": bedrooms,
        "n_bath": n_bath,
        "ensuite": ensuite,
        "extras": extras,
        "n_balcony": n_balcony,
        "hallway": hallway,
    }


def _area(rng: np.random.Generator, label: str, scale: float = 1.0) -> float:
    lo, hi = AREA_RANGE[label]
    return float(rng.uniform(lo, hi)) * scale


# ---------------------------------------------------------------------------------------------
# Geometry helpers


def _slice(
    x0: float, y0: float, x1: float, y1: float, weights: list[float], along_x: bool
) -> list[tuple[float, float, float, float]]:
    """Cut a rectangle into strips proportional to ``weights`` (cuts on the grid)."""
    total = sum(weights)
    out = []
    lo, hi = (x0, x1) if along_x else (y0, y1)
    acc = 0.0
    start = lo
    for i, w in enumerate(weights):
        acc += w
        end = hi if i == len(weights) - 1 else snap(lo + (hi - lo) * acc / total)
        out.append((start, y0, end, y1) if along_x else (x0, start, x1, end))
        start = end
    return out


def _clean(geom) -> Polygon:
    """A single clean Manhattan polygon from a shapely result (raises PlanRejected if not)."""
    if isinstance(geom, MultiPolygon):
        raise PlanRejected("room split in pieces")
    if not isinstance(geom, Polygon) or geom.is_empty or len(geom.interiors) > 0:
        raise PlanRejected("room not a simple polygon")
    coords = [(snap(x), snap(y)) for x, y in geom.exterior.coords[:-1]]
    poly = Polygon(coords).simplify(0.0)
    if not poly.is_valid or poly.area < 1.0:
        raise PlanRejected("room degenerate")
    return orient(poly, 1.0)


def _thin(poly: Polygon, half_width: float) -> bool:
    """True when part of ``poly`` is narrower than ``2 * half_width``."""
    with np.errstate(all="ignore"):  # GEOS mitre joins on exact right angles warn spuriously
        inner = poly.buffer(-half_width, join_style="mitre")
        if inner.is_empty:
            return True
        opened = inner.buffer(half_width, join_style="mitre")
    area = opened.area
    return not np.isfinite(area) or area < poly.area - 1e-6


def shared_wall(a: Polygon, b: Polygon) -> tuple[float, tuple[float, float, float, float]]:
    """Longest straight wall segment shared by two rooms: (length, (x0, y0, x1, y1))."""
    ax0, ay0, ax1, ay1 = a.bounds
    bx0, by0, bx1, by1 = b.bounds
    if ax0 > bx1 + 1e-6 or bx0 > ax1 + 1e-6 or ay0 > by1 + 1e-6 or by0 > ay1 + 1e-6:
        return 0.0, (0.0, 0.0, 0.0, 0.0)
    inter = a.exterior.intersection(b.exterior)
    best = (0.0, (0.0, 0.0, 0.0, 0.0))
    if inter.is_empty:
        return best
    lines = []
    for g in getattr(inter, "geoms", [inter]):
        if g.geom_type == "LineString":
            lines.append(g)
        elif g.geom_type == "MultiLineString":
            lines.extend(g.geoms)
    if not lines:
        return best
    merged = linemerge(lines) if len(lines) > 1 else lines[0]
    for g in getattr(merged, "geoms", [merged]):
        coords = list(g.coords)
        # split at corners: a straight run only
        for (px, py), (qx, qy) in zip(coords[:-1], coords[1:], strict=True):
            length = abs(qx - px) + abs(qy - py)
            if length > best[0]:
                best = (length, (px, py, qx, qy))
        # merge collinear consecutive pieces
        run_start = coords[0]
        for k in range(1, len(coords) - 1):
            (ax, ay), (bx, by), (cx, cy) = coords[k - 1], coords[k], coords[k + 1]
            collinear = (ax == bx == cx) or (ay == by == cy)
            if not collinear:
                run_start = coords[k]
            else:
                length = abs(cx - run_start[0]) + abs(cy - run_start[1])
                if length > best[0]:
                    best = (length, (run_start[0], run_start[1], cx, cy))
    return best


# ---------------------------------------------------------------------------------------------
# Tiling


def _room_areas(rng: np.random.Generator, labels: list[str], scale: float) -> list[float]:
    return [_area(rng, lab, scale) for lab in labels]


def _private_row(
    rng: np.random.Generator, labels: list[str], areas: list[float]
) -> tuple[list[list[str]], list[float]]:
    """Group the private rooms into slots: consecutive small rooms may share a slot (stacked)."""
    slots: list[list[str]] = []
    weights: list[float] = []
    i = 0
    while i < len(labels):
        if (
            i + 1 < len(labels)
            and labels[i] in SMALL
            and labels[i + 1] in SMALL
            and rng.random() < 0.6
        ):
            slots.append([labels[i], labels[i + 1]])
            weights.append(areas[i] + areas[i + 1])
            i += 2
        else:
            slots.append([labels[i]])
            weights.append(areas[i])
            i += 1
    return slots, weights


def _fill_row(
    rng: np.random.Generator,
    rect: tuple[float, float, float, float],
    slots: list[list[str]],
    weights: list[float],
    front_low: bool,
    rooms: list[PlanRoom],
) -> None:
    """Slice ``rect`` along x into slots; a two-room slot is stacked along y (front = hall side)."""
    x0, y0, x1, y1 = rect
    for slot, (a, b, c, d) in zip(slots, _slice(x0, y0, x1, y1, weights, True), strict=True):
        if len(slot) == 1:
            rooms.append(PlanRoom(slot[0], box(a, b, c, d)))
            continue
        cut = snap(b + (d - b) * float(rng.uniform(0.4, 0.6)))
        lower, upper = box(a, b, c, cut), box(a, cut, c, d)
        front, back = (lower, upper) if front_low else (upper, lower)
        rooms.append(PlanRoom(slot[0], front))
        rooms.append(PlanRoom(slot[1], back))


def _public_zone(
    rng: np.random.Generator,
    rect: tuple[float, float, float, float],
    labels: list[str],
    areas: list[float],
    along_x: bool,
    rooms: list[PlanRoom],
) -> None:
    """Slice the public zone; the kitchen sits at one end next to the dining area."""
    order = list(zip(labels, areas, strict=True))
    # kitchen next to dining / living-dining: put dining between kitchen and living
    kitchen = [p for p in order if p[0] == "kitchen"]
    dining = [p for p in order if p[0] == "dining_room"]
    rest = [p for p in order if p[0] not in ("kitchen", "dining_room")]
    seq = kitchen + dining + rest
    if rng.random() < 0.5:
        seq = seq[::-1]
    x0, y0, x1, y1 = rect
    pieces = _slice(x0, y0, x1, y1, [a for _, a in seq], along_x)
    for (lab, _), (a, b, c, d) in zip(seq, pieces, strict=True):
        rooms.append(PlanRoom(lab, box(a, b, c, d)))


def _fix_elongated(rng: np.random.Generator, rooms: list[PlanRoom]) -> None:
    """Shorten rectangles longer than MAX_ASPECT times their width (a kitchen strip, a
    bathroom in a deep row): the far end goes to a neighbour sharing that whole side, which
    becomes L-shaped."""
    for idx, r in enumerate(rooms):
        if r.label in ("hallway", "balcony") or len(r.poly.exterior.coords) != 5:
            continue
        x0, y0, x1, y1 = r.poly.bounds
        w, h = x1 - x0, y1 - y0
        long_, short = max(w, h), min(w, h)
        if long_ <= (MAX_ASPECT - 0.3) * short:
            continue
        keep = snap(min(long_ - 1.0, max(1.5 * short, AREA_RANGE[r.label][0] / short)))
        keep = snap(min(keep, 2.2 * short))
        if keep <= 0 or long_ - keep < 0.9:
            continue
        at_low = rng.random() < 0.5
        if w >= h:
            mine = box(x0, y0, x0 + keep, y1) if at_low else box(x1 - keep, y0, x1, y1)
            rest = box(x0 + keep, y0, x1, y1) if at_low else box(x0, y0, x1 - keep, y1)
        else:
            mine = box(x0, y0, x1, y0 + keep) if at_low else box(x0, y1 - keep, x1, y1)
            rest = box(x0, y0 + keep, x1, y1) if at_low else box(x0, y0, x1, y1 - keep)
        best = None
        for j, q in enumerate(rooms):
            if j == idx or q.label in ("hallway", "balcony"):
                continue
            length, _ = shared_wall(rest, q.poly)
            if (
                length
                < max(rest.bounds[2] - rest.bounds[0], rest.bounds[3] - rest.bounds[1]) - 1e-6
            ):
                continue
            try:
                merged = _clean(q.poly.union(rest))
            except PlanRejected:
                continue
            if len(merged.exterior.coords) > 9:
                continue
            if best is None or q.poly.area > rooms[best[0]].poly.area:
                best = (j, merged)
        if best is not None:
            rooms[best[0]].poly = best[1]
            r.poly = mine


def _partial_hallway(
    rng: np.random.Generator, rooms: list[PlanRoom], width: float, y0: float, hall_w: float
) -> None:
    """A hallway over part of the band y0..y0+hall_w; the rest of the band joins the public
    rooms below it (which become L-shaped or deeper)."""
    y1 = y0 + hall_w
    length = snap(min(width - 1.0, float(rng.uniform(1.8, 4.0))))
    r = rng.random()
    hx0 = (
        0.0
        if r < 0.3
        else (snap(width - length) if r < 0.6 else snap(float(rng.uniform(0, width - length))))
    )
    hx1 = snap(hx0 + length)
    # snap the hallway ends to public-room boundaries when close (no thin leftovers)
    cuts = sorted({rm.poly.bounds[0] for rm in rooms} | {rm.poly.bounds[2] for rm in rooms})
    for c in cuts:
        if abs(c - hx0) < 0.8:
            hx0 = c
        if abs(c - hx1) < 0.8:
            hx1 = c
    if hx1 - hx0 < 1.5:
        hx0, hx1 = 0.0, width
    below = [(rm, rm.poly.bounds) for rm in rooms if abs(rm.poly.bounds[3] - y0) < 1e-6]
    rooms.append(PlanRoom("hallway", box(hx0, y0, hx1, y1)))
    for p0, p1 in ((0.0, hx0), (hx1, width)):
        if p1 - p0 < 1e-6:
            continue
        for rm, (a, _, c, _) in below:
            lo, hi = max(a, p0), min(c, p1)
            if hi - lo > 1e-6:
                rm.poly = rm.poly.union(box(lo, y0, hi, y1))


def _tile(rng: np.random.Generator, prog: dict) -> list[PlanRoom]:
    """Rectangles tiling the footprint, one per program room (before carves)."""
    public = list(prog["public"]) + (["kitchen"] if prog["kitchen"] else [])
    private = list(prog["bedrooms"])
    n_row_bath = prog["n_bath"] - (1 if prog["ensuite"] else 0)
    private += ["bathroom"] * n_row_bath
    # extras: storage may be carved later; the others join the private row
    row_extras = [e for e in prog["extras"] if e != "storage"]
    private += row_extras
    order = rng.permutation(len(private))
    private = [private[i] for i in order]
    scale = 1.0
    for _attempt in range(6):
        pub_areas = _room_areas(rng, public, scale)
        # a private room is at least MIN_WIDTH wide along its row (rows are ~3.6 m deep)
        priv_areas = [
            max(a, MIN_WIDTH.get(lab, 2.4) * 3.6)
            for a, lab in zip(_room_areas(rng, private, scale), private, strict=True)
        ]
        hall_w = snap(float(rng.uniform(1.0, 1.5))) if prog["hallway"] else 0.0
        a_pub, a_priv = sum(pub_areas), sum(priv_areas)
        double = prog["hallway"] and len(private) >= 5 and rng.random() < 0.8
        rooms: list[PlanRoom] = []
        if not double:
            depth_priv = float(rng.uniform(3.0, 4.4))
            width = min(MAX_SIDE, max(5.0, a_priv / depth_priv, a_pub / 7.5))
            width = snap(width * float(rng.uniform(0.95, 1.05)))
            width = min(width, MAX_SIDE)
            depth_priv = snap(min(5.2, max(2.8, a_priv / width)))
            depth_pub = snap(max(3.0, a_pub / width))
            depth = depth_pub + hall_w + depth_priv
            if depth > MAX_SIDE or width / max(1e-6, len(private)) < 1.5:
                scale *= 0.9
                continue
            slots, weights = _private_row(rng, private, priv_areas)
            _public_zone(rng, (0.0, 0.0, width, depth_pub), public, pub_areas, True, rooms)
            if hall_w > 0:
                _partial_hallway(rng, rooms, width, depth_pub, hall_w)
            _fill_row(rng, (0.0, depth_pub + hall_w, width, depth), slots, weights, True, rooms)
        else:
            half = len(private) // 2 + (len(private) % 2 if rng.random() < 0.5 else 0)
            south, north = private[:half], private[half:]
            s_areas, n_areas = priv_areas[:half], priv_areas[half:]
            depth_row = float(rng.uniform(3.0, 4.2))
            length = max(sum(s_areas), sum(n_areas)) / depth_row
            d_s = snap(max(2.8, sum(s_areas) / length))
            d_n = snap(max(2.8, sum(n_areas) / length))
            depth = d_s + hall_w + d_n
            w_pub = snap(max(3.0, a_pub / depth))
            width = snap(w_pub + length)
            if depth > MAX_SIDE or width > MAX_SIDE:
                scale *= 0.9
                continue
            _public_zone(rng, (0.0, 0.0, w_pub, depth), public, pub_areas, False, rooms)
            rooms.append(PlanRoom("hallway", box(w_pub, d_s, width, d_s + hall_w)))
            s_slots, s_w = _private_row(rng, south, s_areas)
            n_slots, n_w = _private_row(rng, north, n_areas)
            _fill_row(rng, (w_pub, 0.0, width, d_s), s_slots, s_w, False, rooms)
            _fill_row(rng, (w_pub, d_s + hall_w, width, depth), n_slots, n_w, True, rooms)
        return rooms
    raise PlanRejected("program does not fit the 12 m window")


# ---------------------------------------------------------------------------------------------
# Carves: L / U / T shapes


def _carve(
    rooms: list[PlanRoom], host: int, piece: Polygon, label: str | None, min_host: float
) -> bool:
    """Cut ``piece`` out of room ``host``: a new room ``label`` (or given to a neighbour)."""
    base = rooms[host].poly
    if not base.buffer(1e-6).contains(piece):
        return False
    rest = base.difference(piece)
    try:
        rest = _clean(rest)
        piece = _clean(piece)
    except PlanRejected:
        return False
    if rest.area < min_host or _thin(rest, 0.55):
        return False
    rooms[host].poly = rest
    if label is not None:
        rooms.append(PlanRoom(label, piece, host=host))
    return True


def _exterior_edges(poly: Polygon, footprint: Polygon) -> list[tuple[tuple, tuple]]:
    """Edges of ``poly`` lying on the footprint boundary (outside walls)."""
    ring = footprint.exterior
    coords = list(poly.exterior.coords)
    out = []
    for p, q in zip(coords[:-1], coords[1:], strict=True):
        mid = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)
        if all(ring.distance(Point(v)) < 1e-6 for v in (p, q, mid)):
            out.append((p, q))
    return out


def _corner_piece(rng: np.random.Generator, poly: Polygon, w: float, d: float) -> Polygon | None:
    """A w x d box (either way round) at a random corner of ``poly``, inside it."""
    coords = list(poly.exterior.coords)[:-1]
    inside = poly.buffer(1e-6)
    shapely.prepare(inside)
    cand = [
        (i, sx, sy, swap)
        for i in range(len(coords))
        for sx in (1, -1)
        for sy in (1, -1)
        for swap in (False, True)
    ]
    for k in rng.permutation(len(cand)):
        i, sx, sy, swap = cand[int(k)]
        px, py = coords[i]
        ww, dd = (d, w) if swap else (w, d)
        x0, x1 = sorted((px, snap(px + sx * ww)))
        y0, y1 = sorted((py, snap(py + sy * dd)))
        b = box(x0, y0, x1, y1)
        if inside.contains(b):
            return b
    return None


def _carves(rng: np.random.Generator, prog: dict, rooms: list[PlanRoom]) -> None:
    footprint = shapely.union_all([r.poly for r in rooms])
    if not isinstance(footprint, Polygon):
        raise PlanRejected("footprint not one polygon")
    labels = [r.label for r in rooms]

    # an L-shaped footprint: a corner block of the footprint is not part of the flat
    if rng.random() < 0.3:
        minx, miny, maxx, maxy = footprint.bounds
        corner = (
            minx if rng.random() < 0.5 else maxx,
            miny if rng.random() < 0.5 else maxy,
        )
        w, d = snap(float(rng.uniform(1.5, 3.5))), snap(float(rng.uniform(1.5, 3.5)))
        cx, cy = corner
        x0, x1 = (cx, cx + w) if cx == minx else (cx - w, cx)
        y0, y1 = (cy, cy + d) if cy == miny else (cy - d, cy)
        piece = box(x0, y0, x1, y1)
        for host, r in enumerate(rooms):
            if r.poly.buffer(1e-6).contains(piece) and r.label not in ("hallway", "kitchen"):
                if _carve(rooms, host, piece, None, 0.8 * AREA_RANGE[r.label][0]):
                    footprint = shapely.union_all([q.poly for q in rooms])
                break

    # ensuite bathroom from a corner of the master bedroom
    if prog["ensuite"] and "master_bedroom" in labels:
        host = labels.index("master_bedroom")
        piece = _corner_piece(
            rng,
            rooms[host].poly,
            snap(float(rng.uniform(1.6, 2.3))),
            snap(float(rng.uniform(1.8, 2.6))),
        )
        if piece is None or not _carve(rooms, host, piece, "bathroom", 9.0):
            # fall back: the bathroom becomes a separate room off the hallway/living area
            _carve_any(rng, rooms, "bathroom", ("hallway", "living_dining_room", "living_room"))

    # storage rooms: a corner of the hallway, living room or a bedroom
    for _ in range(prog["extras"].count("storage")):
        _carve_any(
            rng,
            rooms,
            "storage",
            ("hallway", "living_dining_room", "living_room", "master_bedroom", "bedroom"),
        )

    # balconies on the outside wall of a living room or bedroom
    for _ in range(prog["n_balcony"]):
        hosts = [
            i
            for i, r in enumerate(rooms)
            if r.label
            in ("living_room", "living_dining_room", "master_bedroom", "bedroom", "lounge")
        ]
        rng.shuffle(hosts)
        hosts.sort(key=lambda i: 0 if "living" in rooms[i].label else 1)
        if rng.random() < 0.3:
            hosts = hosts[::-1]
        for host in hosts:
            if _balcony(rng, rooms, host, footprint):
                break


def _carve_any(
    rng: np.random.Generator, rooms: list[PlanRoom], label: str, hosts: tuple[str, ...]
) -> bool:
    cands = [i for i, r in enumerate(rooms) if r.label in hosts and r.host is None]
    rng.shuffle(cands)
    lo, hi = AREA_RANGE[label]
    for host in cands:
        hall = rooms[host].label == "hallway"
        for _ in range(3):
            w = snap(float(rng.uniform(1.2, 2.2)))
            d = snap(float(rng.uniform(lo, hi)) / w)
            if hall:
                minx, miny, maxx, maxy = rooms[host].poly.bounds
                d = snap(min(maxx - minx, maxy - miny))  # full hallway depth: an end closet
            piece = _corner_piece(rng, rooms[host].poly, w, d)
            if piece is not None and _carve(rooms, host, piece, label, 4.0 if hall else 8.0):
                return True
    return False


def _balcony(rng: np.random.Generator, rooms: list[PlanRoom], host: int, footprint) -> bool:
    poly = rooms[host].poly
    edges = _exterior_edges(poly, footprint)
    edges = [e for e in edges if abs(e[1][0] - e[0][0]) + abs(e[1][1] - e[0][1]) >= 2.0]
    if not edges:
        return False
    (px, py), (qx, qy) = edges[int(rng.integers(len(edges)))]
    length = abs(qx - px) + abs(qy - py)
    depth = snap(float(rng.uniform(1.0, 1.5)))
    if length <= 3.5 and rng.random() < 0.6:
        span = length
    else:
        span = snap(min(length, float(rng.uniform(1.8, 3.2))))
    start = 0.0 if rng.random() < 0.5 else snap(length - span)
    if rng.random() < 0.2:
        start = snap((length - span) / 2)  # a recessed balcony in the middle: host becomes U
    ux, uy = (qx - px) / length, (qy - py) / length
    nx, ny = -uy, ux  # inward normal of a CCW ring
    ax, ay = px + ux * start, py + uy * start
    bx, by = ax + ux * span, ay + uy * span
    cx, cy = bx + nx * depth, by + ny * depth
    xs, ys = (ax, bx, cx), (ay, by, cy)
    piece = box(snap(min(xs)), snap(min(ys)), snap(max(xs)), snap(max(ys)))
    if rng.random() < 0.7 and _carve(rooms, host, piece, "balcony", 8.0):
        return True
    # a projecting balcony outside the wall, if the whole plan still fits the window
    dx, dy = ax - nx * depth, ay - ny * depth
    xs, ys = (ax, bx, dx), (ay, by, dy)
    out = box(snap(min(xs)), snap(min(ys)), snap(max(xs)), snap(max(ys)))
    fx0, fy0, fx1, fy1 = footprint.bounds
    ox0, oy0, ox1, oy1 = out.bounds
    if max(fx1, ox1) - min(fx0, ox0) > MAX_SIDE or max(fy1, oy1) - min(fy0, oy0) > MAX_SIDE:
        return False
    if any(r.poly.intersection(out).area > 1e-9 for r in rooms):
        return False
    rooms.append(PlanRoom("balcony", out, host=host))
    return True


def _transfers(rng: np.random.Generator, rooms: list[PlanRoom]) -> None:
    """Move a corner block from one room to a neighbour across their shared wall: both become
    L-shaped (or the receiver T/U-shaped). A few per plan, at random."""
    n_moves = int(rng.choice([0, 1, 2, 3], p=[0.35, 0.35, 0.2, 0.1]))
    skip = ("balcony", "hallway")
    if n_moves == 0:
        return
    pairs = []
    for i, a in enumerate(rooms):
        for j in range(i + 1, len(rooms)):
            b = rooms[j]
            if a.label in skip or b.label in skip:
                continue
            length, seg = shared_wall(a.poly, b.poly)
            if length >= 2.0:
                pairs.append((i, j, length, seg))
                pairs.append((j, i, length, seg))
    for _ in range(n_moves):
        if not pairs:
            return
        i, j, length, (x0, y0, x1, y1) = pairs[int(rng.integers(len(pairs)))]
        # rooms i and j change shape: their other shared walls are stale
        pairs = [p for p in pairs if p[0] not in (i, j) and p[1] not in (i, j)]
        span = snap(float(rng.uniform(0.9, min(3.0, 0.6 * length))))
        depth = snap(float(rng.uniform(0.8, 1.8)))
        horizontal = abs(y1 - y0) < 1e-9
        lo_end = rng.random() < 0.5
        if horizontal:
            xa, xb = sorted((x0, x1))
            px0, px1 = (xa, xa + span) if lo_end else (xb - span, xb)
            # the piece lies on room i's side of the wall
            side = 1.0 if rooms[i].poly.contains(Point((px0 + px1) / 2, y0 + 0.01)) else -1.0
            piece = box(px0, min(y0, y0 + side * depth), px1, max(y0, y0 + side * depth))
        else:
            ya, yb = sorted((y0, y1))
            py0, py1 = (ya, ya + span) if lo_end else (yb - span, yb)
            side = 1.0 if rooms[i].poly.contains(Point(x0 + 0.01, (py0 + py1) / 2)) else -1.0
            piece = box(min(x0, x0 + side * depth), py0, max(x0, x0 + side * depth), py1)
        a, b = rooms[i], rooms[j]
        if not a.poly.buffer(1e-6).contains(piece):
            continue
        try:
            new_a = _clean(a.poly.difference(piece))
            new_b = _clean(b.poly.union(piece))
        except PlanRejected:
            continue
        min_a = 0.7 * AREA_RANGE.get(a.label, (4.0, 4.0))[0]
        if new_a.area < min_a or _thin(new_a, 0.55) or _thin(new_b, 0.55):
            continue
        if len(new_b.exterior.coords) > 11 or len(new_a.exterior.coords) > 11:
            continue
        a.poly, b.poly = new_a, new_b


# ---------------------------------------------------------------------------------------------
# Doors


def assign_doors(rng: np.random.Generator, rooms: list[PlanRoom]) -> list[tuple]:
    """Doors between rooms (a, b, segment): hubs linked, each room off its preferred neighbour.

    Every room ends up reachable from the main hub; raises :class:`PlanRejected` when no
    shared wall allows it.
    """
    n = len(rooms)
    walls: dict[tuple[int, int], tuple[float, tuple]] = {}
    for i in range(n):
        for j in range(i + 1, n):
            length, seg = shared_wall(rooms[i].poly, rooms[j].poly)
            if length >= DOOR_MIN_WALL:
                walls[(i, j)] = (length, seg)

    def wall(i: int, j: int):
        return walls.get((min(i, j), max(i, j)))

    doors: set[tuple[int, int]] = set()
    labels = [r.label for r in rooms]
    # hubs: hallway-living always, living-dining open plan, hallway-hallway
    for (i, j), _ in walls.items():
        if labels[i] in HUBS and labels[j] in HUBS:
            if "hallway" in (labels[i], labels[j]) or rng.random() < 0.85:
                doors.add((i, j))
    for i, lab in enumerate(labels):
        if lab in HUBS:
            continue
        if rooms[i].host is not None and wall(i, rooms[i].host) is not None:
            host = rooms[i].host
            doors.add((min(i, host), max(i, host)))
            continue
        prefs = DOOR_PREFERENCE.get(lab, HUBS)
        neigh = [j for j in range(n) if j != i and wall(i, j) is not None]
        if not neigh:
            raise PlanRejected(f"{lab} has no wall wide enough for a door")
        ranked = sorted(
            neigh,
            key=lambda j: (
                prefs.index(labels[j]) if labels[j] in prefs else len(prefs),
                -wall(i, j)[0],
            ),
        )
        best = ranked[0]
        if labels[best] in prefs:
            doors.add((min(i, best), max(i, best)))
        # else: no preferred neighbour; the reachability pass below links it
        # kitchens sometimes have a second door (to a hallway or balcony)
        if lab == "kitchen" and len(ranked) > 1 and rng.random() < 0.15:
            j = ranked[1]
            if labels[j] in HUBS or labels[j] == "balcony":
                doors.add((min(i, j), max(i, j)))

    # reachability from the biggest hub
    hubs = [i for i in range(n) if labels[i] in HUBS]
    if not hubs:
        raise PlanRejected("no hub")
    root = max(hubs, key=lambda i: rooms[i].poly.area)
    for _ in range(n):
        reached = _reach(n, doors, root)
        if len(reached) == n:
            break
        # connect an unreached room adjacent to the reached set, preferring hubs on the other side
        best = None
        for (i, j), (length, _) in walls.items():
            if (i in reached) == (j in reached):
                continue
            inner, outer = (i, j) if i in reached else (j, i)
            prefs = DOOR_PREFERENCE.get(labels[outer], HUBS)
            score = (
                prefs.index(labels[inner]) if labels[inner] in prefs else len(prefs),
                _THROUGH_COST.get(labels[inner], 1),  # rather not through a bathroom
                -length,
            )
            if best is None or score < best[0]:
                best = (score, (min(i, j), max(i, j)))
        if best is None:
            raise PlanRejected("a room cannot be reached")
        doors.add(best[1])
    else:
        if len(_reach(n, doors, root)) < n:
            raise PlanRejected("a room cannot be reached")

    out = []
    for i, j in sorted(doors):
        length, (x0, y0, x1, y1) = wall(i, j)
        # door of DOOR_WIDTH on the shared wall, often near one end
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        free = length - DOOR_WIDTH
        r = rng.random()
        t = 0.1 * free if r < 0.35 else (0.9 * free if r < 0.7 else float(rng.uniform(0, free)))
        t = min(max(t, 0.0), free)
        sx, sy = x0 + ux * t, y0 + uy * t
        out.append((i, j, (sx, sy, sx + ux * DOOR_WIDTH, sy + uy * DOOR_WIDTH)))
    return out


# How bad a room is as the way into another one (when no preferred door exists).
_THROUGH_COST = {lab: 0 for lab in HUBS} | {
    "bathroom": 3,
    "toilet": 3,
    "storage": 3,
    "laundry": 2,
    "balcony": 3,
}


def _reach(n: int, doors: set[tuple[int, int]], root: int) -> set[int]:
    adj: dict[int, list[int]] = {i: [] for i in range(n)}
    for i, j in doors:
        adj[i].append(j)
        adj[j].append(i)
    seen = {root}
    stack = [root]
    while stack:
        k = stack.pop()
        for m in adj[k]:
            if m not in seen:
                seen.add(m)
                stack.append(m)
    return seen


# ---------------------------------------------------------------------------------------------
# Whole plan


def _transform(rooms: list[PlanRoom], k: int, mirror: bool) -> None:
    """Rotate the plan by k * 90 degrees, mirror it, and centre its bounding box at the origin."""
    allp = shapely.union_all([r.poly for r in rooms])
    minx, miny, maxx, maxy = allp.bounds
    cx, cy = snap((minx + maxx) / 2), snap((miny + maxy) / 2)
    for r in rooms:
        pts = []
        for x, y in r.poly.exterior.coords[:-1]:
            x, y = x - cx, y - cy
            if mirror:
                x = -x
            for _ in range(k):
                x, y = -y, x
            pts.append((snap(x), snap(y)))
        r.poly = orient(Polygon(pts), 1.0)


def sample_plan(rng: np.random.Generator, max_tries: int = 50) -> Plan:
    """A complete floor plan (rooms + doors), resampling until every constraint holds."""
    last = None
    for _ in range(max_tries):
        try:
            prog = sample_program(rng)
            rooms = _tile(rng, prog)
            _fix_elongated(rng, rooms)
            _transfers(rng, rooms)
            _carves(rng, prog, rooms)
            if not 3 <= len(rooms) <= 22:
                raise PlanRejected("room count")
            for r in rooms:
                r.poly = _clean(r.poly)
                minx, miny, maxx, maxy = r.poly.bounds
                if max(maxx - minx, maxy - miny) > MAX_SIDE + 1e-6:
                    raise PlanRejected("room longer than 12 m")
                if _thin(r.poly, 0.55 if r.label != "hallway" else 0.45):
                    raise PlanRejected("room too thin")
                short = min(maxx - minx, maxy - miny)
                if (
                    r.label not in ("hallway", "balcony")
                    and max(maxx - minx, maxy - miny) > MAX_ASPECT * short
                ):
                    raise PlanRejected("room too elongated")
            _transform(rooms, int(rng.integers(4)), bool(rng.random() < 0.5))
            doors = assign_doors(rng, rooms)
            return Plan(rooms=rooms, doors=doors)
        except PlanRejected as exc:
            last = exc
            continue
    raise RuntimeError(f"could not sample a valid plan in {max_tries} tries ({last})")
