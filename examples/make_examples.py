"""Writes the hand-made example scene graphs in this folder.

The geometry below was designed by hand (metres); this script only serialises it so that
the JSON files stay consistent with the format. Run: python examples/make_examples.py
"""

from __future__ import annotations

import math
from pathlib import Path

from sgpredict.io.json import dump_scene
from sgpredict.schema import Building, Connection, Room, SceneGraph, SceneObject

HERE = Path(__file__).resolve().parent


def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def obj(oid, room, label, x, y, sx, sy, sz, yaw_deg=0.0, status="observed", z=None):
    return SceneObject(
        id=oid,
        room=room,
        label=label,
        position=(x, y, sz / 2 if z is None else z),
        size=(sx, sy, sz),
        yaw=math.radians(yaw_deg),
        status=status,
    )


def apartment() -> SceneGraph:
    rooms = [
        Room(
            id="R0",
            label="living_dining_room",
            status="observed",
            polygon=[(0, 0), (7, 0), (7, 3), (4, 3), (4, 4.5), (0, 4.5)],
            floor_height=0.0,
            ceiling_height=2.8,
        ),
        Room(id="R1", label="kitchen", polygon=rect(7, 0, 10, 3)),
        Room(id="R2", label="hallway", polygon=rect(4, 3, 10, 4.5)),
        Room(id="R3", label="bedroom", polygon=rect(0, 4.5, 3.5, 8.5)),
        Room(id="R4", label="bathroom", polygon=rect(3.5, 4.5, 6, 7)),
        Room(id="R5", label="storage", polygon=rect(3.5, 7, 6, 8.5)),
        Room(id="R6", label="master_bedroom", polygon=rect(6, 4.5, 10, 8.5)),
        Room(id="R7", label="balcony", polygon=rect(-1.5, 0, 0, 3)),
    ]
    pairs = [
        ("R0", "R1"),
        ("R0", "R2"),
        ("R0", "R7"),
        ("R0", "R3"),
        ("R2", "R4"),
        ("R2", "R6"),
        ("R6", "R5"),
        ("R2", "R1"),
    ]
    objects = [
        obj("O0", "R0", "sofa", 2.0, 0.6, 2.2, 0.9, 0.8, 0),
        obj("O1", "R0", "coffee_table", 2.0, 1.8, 1.1, 0.6, 0.45, 0),
        obj("O2", "R0", "tv_stand", 2.0, 4.2, 1.8, 0.45, 0.5, 180),
        obj("O3", "R0", "dining_table", 5.5, 1.5, 1.6, 0.9, 0.75, 0),
        obj("O4", "R0", "dining_chair", 5.0, 0.85, 0.45, 0.45, 0.9, 0),
        obj("O5", "R0", "dining_chair", 6.0, 0.85, 0.45, 0.45, 0.9, 0),
        obj("O6", "R0", "dining_chair", 5.0, 2.15, 0.45, 0.45, 0.9, 180),
        obj("O7", "R0", "dining_chair", 6.0, 2.15, 0.45, 0.45, 0.9, 180),
        obj("O8", "R1", "kitchen_cabinet", 8.5, 0.3, 2.6, 0.6, 0.9, 0),
        obj("O9", "R1", "refrigerator", 9.65, 2.0, 0.7, 0.7, 1.8, 90),
        obj("O10", "R1", "stove", 7.3, 1.5, 0.6, 0.6, 0.9, -90),
        obj("O11", "R3", "double_bed", 1.75, 7.4, 1.6, 2.0, 0.5, 180),
        obj("O12", "R3", "nightstand", 0.55, 8.25, 0.45, 0.4, 0.5, 180),
        obj("O13", "R3", "nightstand", 2.95, 8.25, 0.45, 0.4, 0.5, 180),
        obj("O14", "R3", "wardrobe", 0.3, 5.5, 1.6, 0.6, 2.1, -90),
        obj("O15", "R4", "toilet", 5.6, 6.6, 0.4, 0.65, 0.8, 180),
        obj("O16", "R4", "sink", 4.2, 6.75, 0.6, 0.45, 0.85, 180),
        obj("O17", "R4", "bathtub", 4.75, 4.9, 1.7, 0.75, 0.6, 0),
        obj("O18", "R6", "double_bed", 8.0, 7.4, 1.8, 2.1, 0.5, 180),
        obj("O19", "R6", "wardrobe", 9.7, 5.6, 2.0, 0.6, 2.2, 90),
        obj("O20", "R6", "desk", 6.5, 5.5, 0.6, 1.2, 0.75, -90),
        obj("O21", "R6", "chair", 7.0, 5.5, 0.5, 0.5, 0.9, 90),
        obj("O22", "R5", "shelf", 4.75, 8.2, 2.0, 0.4, 1.8, 180),
        obj("O23", "R7", "plant", -0.75, 2.5, 0.5, 0.5, 1.0, 0),
    ]
    return SceneGraph(
        building=Building(id="B0", name="example apartment"),
        rooms=rooms,
        connections=[Connection(source=a, target=b) for a, b in pairs],
        objects=objects,
        metadata={"source": "hand-made example", "units": "metres"},
    )


def apartment_partial() -> SceneGraph:
    """The same apartment seen through the patch x in [-1.5, 4], y in [0, 8.5]."""
    full = apartment()
    keep_objects = {"O0", "O1", "O2", "O11", "O12", "O13", "O14", "O23"}
    rooms = [
        Room(id="R7", label="balcony", polygon=rect(-1.5, 0, 0, 3), status="observed"),
        Room(id="R3", label="bedroom", polygon=rect(0, 4.5, 3.5, 8.5), status="observed"),
        Room(
            id="R0",
            label="living_dining_room",
            polygon=rect(0, 0, 4, 4.5),
            status="partial",
            floor_height=0.0,
            ceiling_height=2.8,
        ),
        # A room seen only through its doorway: its category is unknown, to be predicted.
        Room(id="R4", label=None, polygon=rect(3.5, 4.5, 4, 7), status="partial"),
    ]
    return SceneGraph(
        building=full.building,
        rooms=rooms,
        connections=[Connection(source="R0", target="R7"), Connection(source="R0", target="R3")],
        objects=[o for o in full.objects if o.id in keep_objects],
        metadata={"source": "hand-made example", "observed_patch": [-1.5, 0.0, 4.0, 8.5]},
    )


def office() -> SceneGraph:
    rooms = [
        Room(id="R0", label="hallway", polygon=[(0, 4), (14, 4), (14, 5.5), (0, 5.5)]),
        Room(id="R1", label="study", polygon=rect(0, 0, 6, 4)),
        Room(id="R2", label="study", polygon=rect(6, 0, 10, 4)),
        Room(id="R3", label="other_room", polygon=rect(10, 0, 14, 4)),
        Room(id="R4", label="kitchen", polygon=rect(0, 5.5, 3.5, 9)),
        Room(
            id="R5",
            label="lounge",
            polygon=[(3.5, 5.5), (9, 5.5), (9, 9), (6, 9), (6, 7.5), (3.5, 7.5)],
        ),
        Room(id="R6", label="toilet", polygon=rect(9, 5.5, 11, 7.5)),
        Room(id="R7", label="toilet", polygon=rect(11, 5.5, 13, 7.5)),
        Room(id="R8", label="storage", polygon=rect(13, 5.5, 14, 7.5)),
        Room(id="R9", label="stairwell", polygon=rect(9, 7.5, 14, 9)),
        Room(id="R10", label="storage", polygon=rect(3.5, 7.5, 6, 9)),
    ]
    pairs = [("R0", r) for r in ("R1", "R2", "R3", "R4", "R5", "R6", "R7", "R8")] + [
        ("R5", "R10"),
        ("R5", "R9"),
        ("R4", "R5"),
    ]
    objects = []
    k = 0
    for room, x0 in (("R1", 0.0), ("R2", 6.0)):
        width = 6.0 if room == "R1" else 4.0
        for i in range(int(width // 2)):
            cx = x0 + 1.0 + 2.0 * i
            objects.append(obj(f"O{k}", room, "desk", cx, 1.0, 1.4, 0.7, 0.75, 0))
            k += 1
            objects.append(obj(f"O{k}", room, "chair", cx, 1.7, 0.55, 0.55, 1.0, 180))
            k += 1
    objects += [
        obj(f"O{k}", "R3", "dining_table", 12.0, 2.0, 2.4, 1.1, 0.75, 0),
        obj(f"O{k + 1}", "R3", "chair", 11.2, 1.2, 0.5, 0.5, 0.9, 0),
        obj(f"O{k + 2}", "R3", "chair", 12.8, 1.2, 0.5, 0.5, 0.9, 0),
        obj(f"O{k + 3}", "R3", "chair", 11.2, 2.8, 0.5, 0.5, 0.9, 180),
        obj(f"O{k + 4}", "R3", "chair", 12.8, 2.8, 0.5, 0.5, 0.9, 180),
        obj(f"O{k + 5}", "R4", "kitchen_cabinet", 1.75, 8.7, 3.3, 0.6, 0.9, 180),
        obj(f"O{k + 6}", "R4", "refrigerator", 0.4, 6.2, 0.7, 0.7, 1.8, -90),
        obj(f"O{k + 7}", "R5", "sofa", 5.0, 5.95, 2.0, 0.85, 0.8, 0),
        obj(f"O{k + 8}", "R5", "coffee_table", 5.0, 6.9, 1.0, 0.5, 0.45, 0),
        obj(f"O{k + 9}", "R6", "toilet", 10.0, 7.1, 0.4, 0.65, 0.8, 180),
        obj(f"O{k + 10}", "R7", "toilet", 12.0, 7.1, 0.4, 0.65, 0.8, 180),
        obj(f"O{k + 11}", "R8", "shelf", 13.5, 6.5, 0.4, 1.6, 1.8, 90),
    ]
    return SceneGraph(
        building=Building(id="B0", name="example office floor"),
        rooms=rooms,
        connections=[Connection(source=a, target=b) for a, b in pairs],
        objects=objects,
        metadata={"source": "hand-made example", "units": "metres"},
    )


if __name__ == "__main__":
    dump_scene(apartment(), HERE / "apartment_full.json")
    dump_scene(apartment_partial(), HERE / "apartment_partial.json")
    dump_scene(office(), HERE / "office_floor.json")
    print("wrote examples/apartment_full.json, apartment_partial.json, office_floor.json")
