"""Furniture for a synthetic room: category-specific groups placed against walls.

Orientation convention (used by every object sgpredict writes): an object's local frame has
``+x`` along its width, ``+y`` pointing out of its *front* (the side you face it from: the
seat of a sofa, the doors of a wardrobe, the foot of a bed) and ``+z`` up. ``yaw`` rotates
local axes onto world axes counter-clockwise about ``z``; ``size`` is the full extent along the
local axes (x, y, z). An object standing against a wall has its back on the wall and its front
facing into the room: with inward wall normal ``n``, ``yaw = atan2(-n_x, n_y)`` (so a wall at
the room's south side, normal ``(0, 1)``, gives ``yaw = 0``).

Floor objects stand on the floor (``z`` = half their height); ceiling lamps hang just below
the ceiling. Every footprint lies inside the room polygon, keeps clear of door swings, and
overlaps no other floor object. Because rooms are Manhattan, all yaws are multiples of 90
degrees and footprints are axis-aligned boxes (``(x0, y0, x1, y1)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon, box

# Full sizes (width x, depth y, height z) as uniform ranges, metres.
SIZES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "double_bed": ((1.55, 2.0), (2.0, 2.25), (0.9, 1.2)),
    "single_bed": ((0.95, 1.25), (1.95, 2.1), (0.8, 1.1)),
    "kids_bed": ((0.95, 1.2), (1.7, 2.0), (0.8, 1.6)),
    "nightstand": ((0.4, 0.55), (0.35, 0.45), (0.45, 0.6)),
    "wardrobe": ((1.0, 2.4), (0.55, 0.65), (1.9, 2.3)),
    "dresser": ((0.8, 1.4), (0.4, 0.5), (0.75, 1.0)),
    "desk": ((1.0, 1.5), (0.55, 0.7), (0.73, 0.78)),
    "chair": ((0.45, 0.6), (0.45, 0.6), (0.8, 1.0)),
    "armchair": ((0.7, 0.9), (0.7, 0.9), (0.75, 0.95)),
    "sofa": ((1.8, 2.8), (0.85, 1.0), (0.75, 0.9)),
    "coffee_table": ((0.9, 1.3), (0.5, 0.7), (0.35, 0.45)),
    "side_table": ((0.4, 0.6), (0.4, 0.6), (0.45, 0.6)),
    "tv_stand": ((1.4, 2.2), (0.35, 0.45), (0.4, 0.55)),
    "bookshelf": ((0.8, 1.2), (0.3, 0.4), (1.6, 2.1)),
    "shelf": ((0.6, 1.2), (0.3, 0.4), (0.8, 1.8)),
    "cabinet": ((0.6, 1.2), (0.35, 0.5), (0.8, 1.2)),
    "dining_table": ((1.2, 1.8), (0.8, 1.0), (0.72, 0.78)),
    "dining_chair": ((0.42, 0.5), (0.45, 0.55), (0.85, 1.0)),
    "sideboard": ((1.2, 1.8), (0.4, 0.5), (0.75, 0.9)),
    "kitchen_cabinet": ((0.6, 1.2), (0.58, 0.62), (0.85, 0.9)),
    "refrigerator": ((0.6, 0.9), (0.65, 0.75), (1.7, 1.9)),
    "stove": ((0.6, 0.75), (0.58, 0.62), (0.85, 0.9)),
    "sink": ((0.5, 0.8), (0.45, 0.6), (0.8, 0.9)),
    "washing_machine": ((0.6, 0.62), (0.55, 0.65), (0.85, 0.9)),
    "toilet": ((0.38, 0.45), (0.65, 0.75), (0.75, 0.85)),
    "bathtub": ((0.7, 0.8), (1.5, 1.75), (0.5, 0.6)),
    "shower": ((0.8, 1.0), (0.8, 1.0), (2.0, 2.1)),
    "floor_lamp": ((0.3, 0.45), (0.3, 0.45), (1.4, 1.8)),
    "ceiling_lamp": ((0.4, 0.8), (0.4, 0.8), (0.15, 0.6)),
    "plant": ((0.3, 0.6), (0.3, 0.6), (0.5, 1.5)),
    "stool": ((0.35, 0.45), (0.35, 0.45), (0.45, 0.75)),
}

DOOR_CLEARANCE = 0.8  # metres kept free on each side of a door
CEILING_GAP = 0.02


@dataclass
class Placed:
    """An object placed in a room: label, centre (x, y, z), size (w, d, h), yaw."""

    label: str
    x: float
    y: float
    z: float
    w: float
    d: float
    h: float
    yaw: float
    aabb: tuple[float, float, float, float]


def sample_size(rng: np.random.Generator, label: str) -> tuple[float, float, float]:
    (w0, w1), (d0, d1), (h0, h1) = SIZES[label]
    return (
        round(float(rng.uniform(w0, w1)), 3),
        round(float(rng.uniform(d0, d1)), 3),
        round(float(rng.uniform(h0, h1)), 3),
    )


def yaw_from_normal(nx: float, ny: float) -> float:
    """The yaw that turns local +y (the front) onto direction (nx, ny)."""
    yaw = math.atan2(-nx, ny)
    return 0.0 if abs(yaw) < 1e-12 else yaw


def _aabb(
    cx: float, cy: float, w: float, d: float, yaw: float
) -> tuple[float, float, float, float]:
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    hx = 0.5 * (w * c + d * s)
    hy = 0.5 * (w * s + d * c)
    return (cx - hx, cy - hy, cx + hx, cy + hy)


def _overlap(a: tuple, b: tuple, eps: float = 1e-6) -> bool:
    return a[0] < b[2] - eps and b[0] < a[2] - eps and a[1] < b[3] - eps and b[1] < a[3] - eps


class RoomFurnisher:
    """Places objects in one room, rejecting any that leave the room, overlap or block a door."""

    def __init__(
        self,
        rng: np.random.Generator,
        poly: Polygon,
        doors: list[tuple[float, float, float, float]],
        ceiling: float,
    ) -> None:
        self.rng = rng
        self.poly = poly
        # axis-aligned edges of the (Manhattan) outline, for the exact box-in-room test
        ring = list(poly.exterior.coords)
        self._vedges: list[tuple[float, float, float]] = []  # (x, y_lo, y_hi)
        self._hedges: list[tuple[float, float, float]] = []  # (y, x_lo, x_hi)
        self._manhattan = True
        for (ax, ay), (bx, by) in zip(ring[:-1], ring[1:], strict=True):
            if abs(ax - bx) < 1e-12:
                self._vedges.append((ax, min(ay, by), max(ay, by)))
            elif abs(ay - by) < 1e-12:
                self._hedges.append((ay, min(ax, bx), max(ax, bx)))
            else:
                self._manhattan = False
        self.inside = None
        if not self._manhattan:
            self.inside = poly.buffer(1e-6)
            shapely.prepare(self.inside)
        self.ceiling = ceiling
        self.placed: list[Placed] = []
        self.keepouts: list[tuple[float, float, float, float]] = []
        for x0, y0, x1, y1 in doors:
            if abs(x1 - x0) > abs(y1 - y0):  # horizontal door: clear above and below
                self.keepouts.append(
                    (min(x0, x1), y0 - DOOR_CLEARANCE, max(x0, x1), y0 + DOOR_CLEARANCE)
                )
            else:
                self.keepouts.append(
                    (x0 - DOOR_CLEARANCE, min(y0, y1), x0 + DOOR_CLEARANCE, max(y0, y1))
                )
        coords = list(poly.exterior.coords)
        self.walls = []  # (p, q, length, unit dir, inward normal)
        for (px, py), (qx, qy) in zip(coords[:-1], coords[1:], strict=True):
            length = math.hypot(qx - px, qy - py)
            if length < 1e-9:
                continue
            ux, uy = (qx - px) / length, (qy - py) / length
            self.walls.append(((px, py), (qx, qy), length, (ux, uy), (-uy, ux)))
        self.used_walls: set[int] = set()

    # -- tests ---------------------------------------------------------------------------------
    def contains_box(self, aabb: tuple, eps: float = 1e-6) -> bool:
        """Whether the axis-aligned box lies in the room (touching walls allowed).

        Exact for Manhattan rooms: no wall may pass through the box's interior, and then the
        box is inside when its centre is (ray casting). Other rooms use shapely."""
        if not self._manhattan:
            return bool(self.inside.contains(box(*aabb)))
        x0, y0, x1, y1 = aabb
        for x, lo, hi in self._vedges:
            if x0 + eps < x < x1 - eps and lo < y1 - eps and hi > y0 + eps:
                return False
        for y, lo, hi in self._hedges:
            if y0 + eps < y < y1 - eps and lo < x1 - eps and hi > x0 + eps:
                return False
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        crossings = 0
        for x, lo, hi in self._vedges:
            if x > cx and lo <= cy < hi:
                crossings += 1
        return crossings % 2 == 1

    def fits(self, aabb: tuple, ignore: tuple = ()) -> bool:
        if not self.contains_box(aabb):
            return False
        for k in self.keepouts:
            if _overlap(aabb, k):
                return False
        for p in self.placed:
            if p.label == "ceiling_lamp" or p in ignore:
                continue
            if _overlap(aabb, p.aabb):
                return False
        return True

    def add(self, label: str, x: float, y: float, size: tuple, yaw: float) -> Placed:
        w, d, h = size
        z = self.ceiling - CEILING_GAP - h / 2 if label == "ceiling_lamp" else h / 2
        p = Placed(label, x, y, z, w, d, h, yaw, _aabb(x, y, w, d, yaw))
        self.placed.append(p)
        return p

    # -- placement primitives ------------------------------------------------------------------
    def on_wall_at(
        self, label: str, size: tuple, wall: int, t: float, gap: float = 0.01
    ) -> Placed | None:
        """Object with its back on wall ``wall``, centred ``t`` metres along it, if it fits."""
        (px, py), _, length, (ux, uy), (nx, ny) = self.walls[wall]
        w, d, _ = size
        if t < w / 2 - 1e-9 or t > length - w / 2 + 1e-9:
            return None
        cx = px + ux * t + nx * (d / 2 + gap)
        cy = py + uy * t + ny * (d / 2 + gap)
        yaw = yaw_from_normal(nx, ny)
        aabb = _aabb(cx, cy, w, d, yaw)
        if not self.fits(aabb):
            return None
        return self.add(label, round(cx, 3), round(cy, 3), size, yaw)

    def on_wall(
        self,
        label: str,
        size: tuple | None = None,
        walls: list[int] | None = None,
        tries: int = 12,
        corner: bool = False,
    ) -> tuple[Placed, int, float] | None:
        """Against a random wall (longer walls likelier); ``corner``: pushed into a wall end."""
        size = size or sample_size(self.rng, label)
        cand = walls if walls is not None else list(range(len(self.walls)))
        cand = [i for i in cand if self.walls[i][2] >= size[0] + 0.02]
        if not cand:
            return None
        lengths = np.array([self.walls[i][2] for i in cand])
        for _ in range(tries):
            k = cand[int(self.rng.choice(len(cand), p=lengths / lengths.sum()))]
            length = self.walls[k][2]
            lo, hi = size[0] / 2 + 0.01, length - size[0] / 2 - 0.01
            if corner:
                t = lo if self.rng.random() < 0.5 else hi
            else:
                t = float(self.rng.uniform(lo, hi))
            p = self.on_wall_at(label, size, k, t)
            if p is not None:
                return p, k, t
        return None

    def free(
        self, label: str, size: tuple, yaw: float, clearance: float = 0.0, tries: int = 30
    ) -> Placed | None:
        """A free-standing object somewhere in the room, with ``clearance`` metres around it
        inside the room and free of other objects (door swings may use that margin)."""
        box_ = _aabb(0.0, 0.0, size[0], size[1], yaw)
        hx, hy = box_[2] + clearance, box_[3] + clearance
        minx, miny, maxx, maxy = self.poly.bounds
        if maxx - minx < 2 * hx or maxy - miny < 2 * hy:
            return None
        for _ in range(tries):
            x = float(self.rng.uniform(minx + hx, maxx - hx))
            y = float(self.rng.uniform(miny + hy, maxy - hy))
            own = _aabb(x, y, size[0], size[1], yaw)
            if not self.fits(own):
                continue
            margin = (x - hx, y - hy, x + hx, y + hy)
            if not self.contains_box(margin):
                continue
            if any(_overlap(margin, p.aabb) for p in self.placed if p.label != "ceiling_lamp"):
                continue
            return self.add(label, round(x, 3), round(y, 3), size, yaw)
        return None

    def remove(self, placed: Placed) -> None:
        self.placed = [p for p in self.placed if p is not placed]

    def in_front(
        self, base: Placed, label: str, size: tuple, dist: float, facing: bool
    ) -> Placed | None:
        """Object ``dist`` metres in front of ``base`` (gap between them), facing it or not."""
        fx, fy = -math.sin(base.yaw), math.cos(base.yaw)
        off = base.d / 2 + dist + size[1] / 2
        x, y = base.x + fx * off, base.y + fy * off
        yaw = base.yaw + math.pi if facing else base.yaw
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        if abs(yaw) < 1e-12:
            yaw = 0.0
        if not self.fits(_aabb(x, y, size[0], size[1], yaw)):
            return None
        return self.add(label, round(x, 3), round(y, 3), size, yaw)

    def beside(
        self, base: Placed, label: str, size: tuple, side: int, gap: float = 0.02
    ) -> Placed | None:
        """Object beside ``base`` (``side`` = +1 its local +x, -1 its -x), backs aligned."""
        ux, uy = math.cos(base.yaw), math.sin(base.yaw)
        fx, fy = -math.sin(base.yaw), math.cos(base.yaw)
        off = base.w / 2 + gap + size[0] / 2
        back = -base.d / 2 + size[1] / 2  # align the backs (both against the same wall)
        x = base.x + side * ux * off + fx * back
        y = base.y + side * uy * off + fy * back
        if not self.fits(_aabb(x, y, size[0], size[1], base.yaw)):
            return None
        return self.add(label, round(x, 3), round(y, 3), size, base.yaw)

    def opposite_wall(self, base: Placed) -> tuple[int, float, float] | None:
        """The wall straight in front of ``base``: (wall index, position along it, distance)."""
        fx, fy = -math.sin(base.yaw), math.cos(base.yaw)
        best = None
        for k, ((px, py), _, length, (ux, uy), (nx, ny)) in enumerate(self.walls):
            if nx * fx + ny * fy > -0.99:  # must face back at the object
                continue
            # distance along f to the wall line, and position along the wall
            denom = nx * fx + ny * fy
            dist = ((px - base.x) * nx + (py - base.y) * ny) / denom
            if dist <= 0:
                continue
            hx, hy = base.x + fx * dist, base.y + fy * dist
            t = (hx - px) * ux + (hy - py) * uy
            if 0 <= t <= length and (best is None or dist < best[2]):
                best = (k, t, dist)
        return best

    def ceiling_lamp(self) -> None:
        size = sample_size(self.rng, "ceiling_lamp")
        pt = self.poly.representative_point() if self.rng.random() < 0.5 else self.poly.centroid
        if not self.poly.contains(pt):
            pt = self.poly.representative_point()
        w = size[0] / 2
        a = (pt.x - w, pt.y - size[1] / 2, pt.x + w, pt.y + size[1] / 2)
        if self.contains_box(a):
            self.add("ceiling_lamp", round(pt.x, 3), round(pt.y, 3), size, 0.0)

    def maybe(self, p: float) -> bool:
        return bool(self.rng.random() < p)


# ---------------------------------------------------------------------------------------------
# Groups


def _bed_group(f: RoomFurnisher, bed: str) -> Placed | None:
    size = sample_size(f.rng, bed)
    got = f.on_wall(bed, size, tries=20)
    if got is None:
        return None
    b, k, _ = got
    f.used_walls.add(k)
    n_stands = 2 if bed == "double_bed" and f.maybe(0.8) else int(f.maybe(0.6))
    ns = sample_size(f.rng, "nightstand")
    sides = [1, -1] if f.maybe(0.5) else [-1, 1]
    for side in sides[:n_stands]:
        f.beside(b, "nightstand", ns, side)
    return b


def _desk_group(f: RoomFurnisher, chair_p: float = 0.9) -> None:
    free = [i for i in range(len(f.walls)) if i not in f.used_walls]
    got = f.on_wall("desk", walls=free or None)
    if got is None:
        return
    desk, k, _ = got
    f.used_walls.add(k)
    if f.maybe(chair_p):
        f.in_front(desk, "chair", sample_size(f.rng, "chair"), 0.03, facing=True)


def _sofa_group(f: RoomFurnisher) -> None:
    """Sofa against a wall, facing a TV stand on the opposite wall, coffee table between."""
    sofa = None
    tv_ok = False
    for attempt in range(6):
        got = f.on_wall("sofa", tries=10)
        if got is None:
            break
        sofa, k, _ = got
        opp = f.opposite_wall(sofa)
        if opp is not None and 2.2 <= opp[2] <= 6.0:
            wk, t, _ = opp
            tv = sample_size(f.rng, "tv_stand")
            length = f.walls[wk][2]
            for shift in (0.0, 0.3, -0.3, 0.6, -0.6):
                tt = min(max(t + shift, tv[0] / 2 + 0.01), length - tv[0] / 2 - 0.01)
                if f.on_wall_at("tv_stand", tv, wk, tt) is not None:
                    f.used_walls.add(wk)
                    tv_ok = True
                    break
        if tv_ok or attempt == 5:
            break
        f.remove(sofa)
        sofa = None
    if sofa is None:
        got = f.on_wall("sofa", tries=10)
        if got is None:
            return
        sofa, k, _ = got
    f.used_walls.add(k)
    ct = None
    if f.maybe(0.9):
        ct = f.in_front(
            sofa,
            "coffee_table",
            sample_size(f.rng, "coffee_table"),
            float(f.rng.uniform(0.35, 0.5)),
            facing=False,
        )
    if ct is not None:
        for side in (1, -1):
            if f.maybe(0.3):
                # armchair at the side of the coffee table, facing it
                a = sample_size(f.rng, "armchair")
                ux, uy = math.cos(ct.yaw), math.sin(ct.yaw)
                off = ct.w / 2 + 0.35 + a[1] / 2
                x, y = ct.x + side * ux * off, ct.y + side * uy * off
                yaw = math.atan2(
                    math.sin(ct.yaw + side * math.pi / 2), math.cos(ct.yaw + side * math.pi / 2)
                )
                if f.fits(_aabb(x, y, a[0], a[1], yaw)):
                    f.add("armchair", round(x, 3), round(y, 3), a, yaw)
    if f.maybe(0.45):
        f.beside(
            sofa,
            "side_table",
            sample_size(f.rng, "side_table"),
            1 if f.maybe(0.5) else -1,
            gap=0.05,
        )


def _dining_group(f: RoomFurnisher, small: bool = False) -> None:
    size = list(sample_size(f.rng, "dining_table"))
    if small:
        size[0] = round(float(f.rng.uniform(0.8, 1.2)), 3)
        size[1] = round(float(f.rng.uniform(0.7, 0.8)), 3)
    size_t = tuple(size)
    yaw = 0.0 if f.maybe(0.5) else math.pi / 2
    table = f.free("dining_table", size_t, yaw, clearance=0.5, tries=60)
    if table is None:
        return
    chair = sample_size(f.rng, "dining_chair")
    per_side = 1 if size_t[0] < 1.1 else (2 if size_t[0] < 1.65 else 3)
    ux, uy = math.cos(yaw), math.sin(yaw)
    fx, fy = -math.sin(yaw), math.cos(yaw)
    seats = []
    for side in (1, -1):  # long sides, chairs facing the table
        for j in range(per_side):
            along = (j - (per_side - 1) / 2) * (size_t[0] / per_side)
            off = size_t[1] / 2 + chair[1] / 2 + 0.03
            x = table.x + ux * along + side * fx * off
            y = table.y + uy * along + side * fy * off
            cyaw = yaw + (math.pi if side > 0 else 0.0)
            seats.append((x, y, cyaw))
    if f.maybe(0.3):
        for side in (1, -1):  # heads of the table
            off = size_t[0] / 2 + chair[1] / 2 + 0.03
            seats.append(
                (table.x + side * ux * off, table.y + side * uy * off, yaw + side * math.pi / 2)
            )
    drop = f.maybe(0.25)
    for i, (x, y, cyaw) in enumerate(seats):
        if drop and i == len(seats) - 1:
            break
        cyaw = math.atan2(math.sin(cyaw), math.cos(cyaw))
        cyaw = 0.0 if abs(cyaw) < 1e-12 else cyaw
        if f.fits(_aabb(x, y, chair[0], chair[1], cyaw)):
            f.add("dining_chair", round(x, 3), round(y, 3), chair, cyaw)


def _kitchen_run(f: RoomFurnisher) -> None:
    """Refrigerator, sink, stove and cabinets side by side along the walls (longest first)."""
    order = sorted(range(len(f.walls)), key=lambda i: -f.walls[i][2])
    modules = [
        "refrigerator",
        "kitchen_cabinet",
        "sink",
        "kitchen_cabinet",
        "stove",
        "kitchen_cabinet",
    ]
    if f.maybe(0.5):
        modules = modules[::-1]
    essential = {"refrigerator", "sink", "stove"}
    extra_walls = 1 if f.maybe(0.5) else 0
    for k in order[:4]:
        length = f.walls[k][2]
        t = 0.01
        placed_here = 0
        while modules and t < length:
            label = modules[0]
            size = sample_size(f.rng, label)
            if f.on_wall_at(label, size, k, t + size[0] / 2) is None:
                t += 0.1
                if t + size[0] > length:  # does not fit on this wall: try the next one
                    break
                continue
            modules.pop(0)
            placed_here += 1
            t += size[0] + 0.005
        if placed_here:
            f.used_walls.add(k)
        if not essential & set(modules):
            if extra_walls <= 0:
                break
            extra_walls -= 1
            modules = ["kitchen_cabinet"] * int(f.rng.integers(1, 3))
    if not any(p.label == "kitchen_cabinet" for p in f.placed):
        f.on_wall("kitchen_cabinet")


def _bathroom(f: RoomFurnisher) -> None:
    """Bathtub or shower in a corner, then toilet and sink along the walls."""
    wet = "bathtub" if f.poly.area > 3.8 and f.maybe(0.5) else "shower"
    if f.on_wall(wet, corner=True, tries=20) is None and f.on_wall(wet, tries=20) is None:
        f.on_wall("shower", size=(0.8, 0.8, 2.0), corner=True, tries=20)
    f.on_wall("toilet", tries=30)
    f.on_wall("sink", tries=30)
    if f.maybe(0.3):
        f.on_wall("washing_machine")
    if f.maybe(0.3):
        f.on_wall("cabinet")


# The fixtures a room of these categories should have; up to ESSENTIAL_TRIES attempts are made
# (keeping the one with the most of them).
ESSENTIAL: dict[str, tuple[frozenset[str], ...]] = {
    "bathroom": (frozenset({"toilet"}), frozenset({"sink"}), frozenset({"bathtub", "shower"})),
    "toilet": (frozenset({"toilet"}),),
    "kitchen": (frozenset({"refrigerator"}), frozenset({"sink"}), frozenset({"stove"})),
    "master_bedroom": (frozenset({"double_bed"}),),
    "kids_room": (frozenset({"kids_bed"}),),
    "bedroom": (frozenset({"double_bed", "single_bed"}),),
    "living_room": (frozenset({"sofa"}), frozenset({"tv_stand"})),
    "living_dining_room": (frozenset({"sofa"}), frozenset({"dining_table"})),
    "dining_room": (frozenset({"dining_table"}),),
}
ESSENTIAL_TRIES = 4


def furnish_room(
    rng: np.random.Generator,
    label: str,
    poly: Polygon,
    doors: list[tuple[float, float, float, float]],
    ceiling: float,
) -> list[Placed]:
    """Objects for one room of category ``label`` (0 to 21 of them)."""
    need = ESSENTIAL.get(label, ())
    best: list[Placed] = []
    best_score = -1
    for _ in range(ESSENTIAL_TRIES if need else 1):
        placed = _furnish_once(rng, label, poly, doors, ceiling)
        have = {p.label for p in placed}
        score = sum(bool(group & have) for group in need)
        if score > best_score:
            best, best_score = placed, score
        if score == len(need):
            break
    return best


def _furnish_once(
    rng: np.random.Generator,
    label: str,
    poly: Polygon,
    doors: list[tuple[float, float, float, float]],
    ceiling: float,
) -> list[Placed]:
    f = RoomFurnisher(rng, poly, doors, ceiling)
    area = poly.area
    if label in ("master_bedroom", "bedroom", "kids_room"):
        bed = {"master_bedroom": "double_bed", "kids_room": "kids_bed"}.get(label)
        if bed is None:
            bed = "double_bed" if f.maybe(0.6) else "single_bed"
        _bed_group(f, bed)
        free = [i for i in range(len(f.walls)) if i not in f.used_walls]
        if f.maybe(0.85):
            got = f.on_wall("wardrobe", walls=free or None, corner=f.maybe(0.6))
            if got is not None:
                f.used_walls.add(got[1])
        if f.maybe(0.45 if label != "kids_room" else 0.6):
            _desk_group(f)
        if f.maybe(0.3):
            f.on_wall("dresser")
        if f.maybe(0.25):
            f.on_wall("bookshelf" if label == "kids_room" else "cabinet")
        if f.maybe(0.2):
            f.on_wall("armchair", corner=True)
        if f.maybe(0.2):
            f.on_wall("plant", corner=True)
        if f.maybe(0.75):
            f.ceiling_lamp()
    elif label in ("living_room", "lounge", "living_dining_room"):
        _sofa_group(f)
        if label == "living_dining_room" or f.maybe(0.15):
            _dining_group(f)
            if f.maybe(0.4):
                f.on_wall("sideboard")
        if f.maybe(0.35):
            f.on_wall("bookshelf")
        if f.maybe(0.35):
            f.on_wall("cabinet")
        for _ in range(int(rng.integers(0, 3))):
            f.on_wall("plant", corner=True)
        if f.maybe(0.35):
            f.on_wall("floor_lamp", corner=True)
        if f.maybe(0.2):
            f.on_wall("shelf")
        if f.maybe(0.85):
            f.ceiling_lamp()
            if label == "living_dining_room" and area > 25 and f.maybe(0.7):
                f.ceiling_lamp()
    elif label == "dining_room":
        _dining_group(f)
        if f.maybe(0.5):
            f.on_wall("sideboard")
        if f.maybe(0.3):
            f.on_wall("cabinet")
        if f.maybe(0.3):
            f.on_wall("plant", corner=True)
        if f.maybe(0.8):
            f.ceiling_lamp()
    elif label == "kitchen":
        _kitchen_run(f)
        if area > 9 and f.maybe(0.3):
            _dining_group(f, small=True)
        if f.maybe(0.15):
            f.on_wall("stool")
        if f.maybe(0.6):
            f.ceiling_lamp()
    elif label == "study":
        _desk_group(f, chair_p=0.95)
        for _ in range(int(rng.integers(1, 3))):
            f.on_wall("bookshelf")
        if f.maybe(0.4):
            f.on_wall("armchair", corner=True)
        if f.maybe(0.3):
            f.on_wall("single_bed")
        if f.maybe(0.3):
            f.on_wall("plant", corner=True)
        if f.maybe(0.7):
            f.ceiling_lamp()
    elif label == "bathroom":
        _bathroom(f)
        if f.maybe(0.4):
            f.ceiling_lamp()
    elif label == "toilet":
        f.on_wall("toilet", tries=16)
        if f.maybe(0.8):
            f.on_wall("sink", tries=16)
    elif label == "laundry":
        f.on_wall("washing_machine", tries=16)
        if f.maybe(0.5):
            f.on_wall("washing_machine")
        if f.maybe(0.6):
            f.on_wall("sink")
        if f.maybe(0.6):
            f.on_wall("cabinet")
        if f.maybe(0.4):
            f.on_wall("shelf")
    elif label == "storage":
        for _ in range(int(rng.integers(0, 4))):
            f.on_wall(str(rng.choice(["shelf", "cabinet", "wardrobe"])))
    elif label == "hallway":
        if f.maybe(0.5):
            f.on_wall("cabinet")
        if f.maybe(0.3):
            f.on_wall("plant", corner=True)
        if f.maybe(0.2):
            f.on_wall("shelf")
        if f.maybe(0.5):
            f.ceiling_lamp()
    elif label == "balcony":
        for _ in range(int(rng.integers(0, 3))):
            f.on_wall("plant", corner=f.maybe(0.5))
        if f.maybe(0.35):
            f.on_wall("chair")
        if f.maybe(0.2):
            f.on_wall("side_table")
        if f.maybe(0.2):
            f.on_wall("washing_machine")
    else:  # other_room: a mixed bag
        n = int(rng.integers(0, 6))
        for lab in rng.choice(
            [
                "cabinet",
                "shelf",
                "desk",
                "chair",
                "sofa",
                "bookshelf",
                "plant",
                "armchair",
                "single_bed",
            ],
            size=n,
        ):
            f.on_wall(str(lab))
        if f.maybe(0.5):
            f.ceiling_lamp()
    return f.placed[:21]
