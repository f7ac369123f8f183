"""The shared vocabulary: room categories, object categories, colours and alias tables.

Every importer, the synthetic generator, the predictors and the renderer use these tables,
so that a label means the same thing everywhere. Indices into ``ROOM_LABELS`` and
``OBJECT_LABELS`` are what the networks see; never reorder them without bumping the
checkpoint format.

Alias tables map the source datasets' own names to ours:

* ``FRONT3D_ROOM_ALIASES``: 3D-FRONT ``scene.room[].type`` strings.
* ``MP3D_REGION_ALIASES``: Matterport3D region label codes (the one-letter codes of the
  ``R`` lines of a ``.house`` file, see the Matterport3D data organisation notes).
* ``FRONT3D_OBJECT_ALIASES``: lower-case keywords searched in a 3D-FRONT furniture
  ``category`` or ``title`` (first match wins, most specific keywords first).
* ``MPCAT40_OBJECT_ALIASES``: mpcat40 category names (``MPCAT40_NAMES`` by index).
* ``HYDRA_LABELSPACES``: Hydra's shipped object label spaces (label id -> name).
* ``ROOM_NAME_SYNONYMS`` / ``OBJECT_NAME_SYNONYMS``: free-form names (Hydra label spaces) that
  the tables above miss; :func:`room_label_from_name` and :func:`object_label_from_name` use
  them all.
"""

from __future__ import annotations

import difflib
import re
from typing import Final

# ---------------------------------------------------------------------------------------------
# Rooms: 17 categories (the paper's C = 17). Order groups similar categories together.
ROOM_LABELS: Final[tuple[str, ...]] = (
    "living_room",
    "dining_room",
    "living_dining_room",
    "lounge",
    "kitchen",
    "master_bedroom",
    "bedroom",
    "kids_room",
    "study",
    "bathroom",
    "toilet",
    "laundry",
    "hallway",
    "stairwell",
    "storage",
    "balcony",
    "other_room",
)
NUM_ROOM_LABELS: Final[int] = len(ROOM_LABELS)
ROOM_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(ROOM_LABELS)}

# Colours for the ``layout`` render: similar categories get similar hues (paper, appendix).
# Living spaces warm oranges, kitchen red, sleeping rooms blues, study purple, wet rooms
# cyan/teal, circulation greys, storage brown, outdoor green.
ROOM_COLOURS: Final[dict[str, tuple[int, int, int]]] = {
    "living_room": (244, 164, 96),
    "dining_room": (238, 130, 60),
    "living_dining_room": (250, 190, 110),
    "lounge": (230, 180, 140),
    "kitchen": (214, 60, 60),
    "master_bedroom": (40, 80, 200),
    "bedroom": (80, 130, 230),
    "kids_room": (130, 170, 250),
    "study": (150, 90, 200),
    "bathroom": (0, 170, 190),
    "toilet": (60, 200, 200),
    "laundry": (100, 190, 160),
    "hallway": (150, 150, 150),
    "stairwell": (110, 110, 110),
    "storage": (150, 110, 70),
    "balcony": (90, 180, 80),
    "other_room": (200, 200, 120),
}
UNKNOWN_ROOM_COLOUR: Final[tuple[int, int, int]] = (210, 210, 210)

# ---------------------------------------------------------------------------------------------
# Objects: 31 categories covering bedroom, living, dining, kitchen, bathroom and study.
OBJECT_LABELS: Final[tuple[str, ...]] = (
    "double_bed",
    "single_bed",
    "kids_bed",
    "nightstand",
    "wardrobe",
    "dresser",
    "desk",
    "chair",
    "armchair",
    "sofa",
    "coffee_table",
    "side_table",
    "tv_stand",
    "bookshelf",
    "shelf",
    "cabinet",
    "dining_table",
    "dining_chair",
    "sideboard",
    "kitchen_cabinet",
    "refrigerator",
    "stove",
    "sink",
    "washing_machine",
    "toilet",
    "bathtub",
    "shower",
    "floor_lamp",
    "ceiling_lamp",
    "plant",
    "stool",
)
NUM_OBJECT_LABELS: Final[int] = len(OBJECT_LABELS)
OBJECT_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(OBJECT_LABELS)}

OBJECT_COLOURS: Final[dict[str, tuple[int, int, int]]] = {
    name: (
        int(60 + (i * 67) % 180),
        int(60 + (i * 113) % 180),
        int(60 + (i * 29) % 180),
    )
    for i, name in enumerate(OBJECT_LABELS)
}

# ---------------------------------------------------------------------------------------------
# Alias tables.
FRONT3D_ROOM_ALIASES: Final[dict[str, str]] = {
    "LivingRoom": "living_room",
    "DiningRoom": "dining_room",
    "LivingDiningRoom": "living_dining_room",
    "Lounge": "lounge",
    "Auditorium": "lounge",
    "Kitchen": "kitchen",
    "MasterBedroom": "master_bedroom",
    "Bedroom": "bedroom",
    "SecondBedroom": "bedroom",
    "ElderlyRoom": "bedroom",
    "NannyRoom": "bedroom",
    "KidsRoom": "kids_room",
    "Library": "study",
    "Bathroom": "bathroom",
    "MasterBathroom": "bathroom",
    "SecondBathroom": "bathroom",
    "Toilet": "toilet",
    "Laundry": "laundry",
    "LaundryRoom": "laundry",
    "Hallway": "hallway",
    "Aisle": "hallway",
    "Corridor": "hallway",
    "Stairwell": "stairwell",
    "StorageRoom": "storage",
    "CloakRoom": "storage",
    "EquipmentRoom": "storage",
    "Balcony": "balcony",
    "Terrace": "balcony",
    "Courtyard": "balcony",
    "Garage": "other_room",
    "OtherRoom": "other_room",
}

# Matterport3D region codes (R lines of .house files).
MP3D_REGION_ALIASES: Final[dict[str, str | None]] = {
    "a": "bathroom",  # bathroom (should have a toilet and a sink)
    "b": "bedroom",
    "c": "storage",  # closet
    "d": "dining_room",
    "e": "hallway",  # entryway/foyer/lobby
    "f": "lounge",  # familyroom/lounge
    "g": "other_room",  # garage
    "h": "hallway",
    "i": "study",  # library
    "j": "laundry",  # laundryroom/mudroom
    "k": "kitchen",
    "l": "living_room",
    "m": "other_room",  # meetingroom/conferenceroom
    "n": "lounge",  # lounge
    "o": "study",  # office
    "p": "balcony",  # porch/terrace/deck
    "r": "other_room",  # rec/game
    "s": "stairwell",  # stairs
    "t": "toilet",
    "u": "storage",  # utilityroom/toolroom
    "v": "other_room",  # tv
    "w": "other_room",  # workout/gym/exercise
    "x": "balcony",  # outdoor areas containing grass, plants, bushes, trees, etc.
    "y": "balcony",  # balcony
    "z": "other_room",  # other room
    "B": "other_room",  # bar
    "C": "other_room",  # classroom
    "D": "dining_room",  # dining booth
    "S": "other_room",  # spa/sauna
    "Z": None,  # junk: reflections of mirrors, random points floating in space, etc.
    "-": None,  # no label
}

# Keywords searched (in order) in a 3D-FRONT furniture category/title, lower-cased.
FRONT3D_OBJECT_ALIASES: Final[tuple[tuple[str, str], ...]] = (
    ("cabinet/shelf/desk", "cabinet"),  # 3D-FRONT's combined super-category
    ("kids bed", "kids_bed"),
    ("bunk bed", "kids_bed"),
    ("single bed", "single_bed"),
    ("double bed", "double_bed"),
    ("king-size bed", "double_bed"),
    ("bed frame", "double_bed"),
    ("nightstand", "nightstand"),
    ("night table", "nightstand"),
    ("night stand", "nightstand"),
    ("wardrobe", "wardrobe"),
    ("dressing table", "dresser"),
    ("dresser", "dresser"),
    ("drawer chest", "dresser"),
    ("corner/side table", "side_table"),
    ("side table", "side_table"),
    ("coffee table", "coffee_table"),
    ("tea table", "coffee_table"),
    ("dining table", "dining_table"),
    ("dining set", "dining_table"),
    ("dinning set", "dining_table"),
    ("desk", "desk"),
    ("dining chair", "dining_chair"),
    ("lounge chair", "armchair"),
    ("armchair", "armchair"),
    ("barstool", "stool"),
    ("stool", "stool"),
    ("chair", "chair"),
    ("sofa", "sofa"),
    ("tv stand", "tv_stand"),
    ("media unit", "tv_stand"),
    ("bookcase", "bookshelf"),
    ("bookshelf", "bookshelf"),
    ("jewelry armoire", "wardrobe"),
    ("armoire", "wardrobe"),
    ("storage unit", "cabinet"),
    ("wine cabinet", "sideboard"),
    ("sideboard", "sideboard"),
    ("shoe cabinet", "cabinet"),
    ("children cabinet", "cabinet"),
    ("shelf", "shelf"),
    ("cabinet", "cabinet"),
    ("refrigerator", "refrigerator"),
    ("fridge", "refrigerator"),
    ("pendant lamp", "ceiling_lamp"),
    ("pendant light", "ceiling_lamp"),
    ("ceiling lamp", "ceiling_lamp"),
    ("floor lamp", "floor_lamp"),
    ("wall lamp", "floor_lamp"),
    ("plant", "plant"),
    ("table", "side_table"),
    ("bed", "double_bed"),
)

MPCAT40_OBJECT_ALIASES: Final[dict[str, str]] = {
    "chair": "chair",
    "table": "side_table",
    "sofa": "sofa",
    "bed": "double_bed",
    "cabinet": "cabinet",
    "chest_of_drawers": "dresser",
    "plant": "plant",
    "sink": "sink",
    "toilet": "toilet",
    "stool": "stool",
    "shower": "shower",
    "bathtub": "bathtub",
    "tv_monitor": "tv_stand",
    "lighting": "ceiling_lamp",
    "shelving": "shelf",
    "appliances": "refrigerator",
    "seating": "armchair",
    "furniture": "cabinet",
    "counter": "kitchen_cabinet",
}


def close_matches(name: str, choices: tuple[str, ...] | list[str], n: int = 3) -> list[str]:
    """Up to ``n`` valid names that look like ``name`` (for error messages)."""
    lowered = name.lower().replace(" ", "_").replace("-", "_")
    found = difflib.get_close_matches(lowered, list(choices), n=n, cutoff=0.5)
    if not found:
        found = [c for c in choices if lowered and (lowered in c or c in lowered)][:n]
    return found


def front3d_object_label(category: str | None, title: str | None) -> str | None:
    """Our object category for a 3D-FRONT furniture entry, or None when nothing matches."""
    for text in (category, title):
        if not text:
            continue
        lowered = text.lower()
        for keyword, label in FRONT3D_OBJECT_ALIASES:
            if keyword in lowered:
                return label
    return None


# ---------------------------------------------------------------------------------------------
# Matterport3D's mpcat40 categories and the label spaces of Hydra scene graphs

# The 42 mpcat40 categories by index (Matterport3D's mpcat40.tsv, column "mpcat40").
MPCAT40_NAMES: Final[tuple[str, ...]] = (
    "void", "wall", "floor", "chair", "door", "table", "picture", "cabinet", "cushion", "window",
    "sofa", "bed", "curtain", "chest_of_drawers", "plant", "sink", "stairs", "ceiling", "toilet",
    "stool", "towel", "mirror", "tv_monitor", "shower", "column", "bathtub", "counter",
    "fireplace", "lighting", "beam", "railing", "shelving", "blinds", "gym_equipment", "seating",
    "board_panel", "furniture", "appliances", "clothes", "objects", "misc", "unlabeled",
)  # fmt: skip

# Object label spaces that Hydra ships as configuration (label id -> name), for graphs whose
# file carries none. Names as in Hydra's config/label_spaces/*.yaml (Hydra's mpcat40 table
# calls its last entry "unknown").
HYDRA_LABELSPACES: Final[dict[str, dict[int, str]]] = {
    "uhumans2_apartment": {
        0: "unknown", 1: "appliance", 2: "books", 3: "floor", 4: "ceiling", 5: "chair",
        6: "vase", 7: "couch", 8: "plant", 9: "furniture", 10: "computer", 11: "lamp",
        12: "painting", 13: "plant", 14: "bed", 15: "stairs", 16: "table", 17: "screens",
        18: "trashcan", 19: "wall", 20: "human",
    },
    "mpcat40": {i: name for i, name in enumerate(MPCAT40_NAMES[:-1] + ("unknown",))},
}  # fmt: skip

# Room names (normalised: lower case, '_' for spaces) that the alias tables above miss.
ROOM_NAME_SYNONYMS: Final[dict[str, str | None]] = {
    "living": "living_room",
    "livingroom": "living_room",
    "family_room": "lounge",
    "dining": "dining_room",
    "bed_room": "bedroom",
    "master_bed_room": "master_bedroom",
    "bath": "bathroom",
    "bath_room": "bathroom",
    "restroom": "toilet",
    "wc": "toilet",
    "corridor": "hallway",
    "hall": "hallway",
    "entryway": "hallway",
    "foyer": "hallway",
    "entrance": "hallway",
    "office": "study",
    "library": "study",
    "closet": "storage",
    "stairs": "stairwell",
    "staircase": "stairwell",
    "terrace": "balcony",
    "porch": "balcony",
    "garage": "other_room",
    "unknown": None,
    "room": None,
}

# Object names (normalised) that the alias tables above miss.
OBJECT_NAME_SYNONYMS: Final[dict[str, str | None]] = {
    "couch": "sofa",
    "bed": "double_bed",
    "fridge": "refrigerator",
    "appliance": "refrigerator",
    "tv": "tv_stand",
    "television": "tv_stand",
    "screens": "tv_stand",
    "potted_plant": "plant",
    "nightstand": "nightstand",
    "night_stand": "nightstand",
    "bookcase": "bookshelf",
    "oven": "stove",
    "washer": "washing_machine",
    "tub": "bathtub",
}

CEILING_LAMP_HEIGHT: Final[float] = 1.0  # m: a lamp whose bottom is this high is a ceiling lamp


def normalise_name(name: str) -> str:
    """Lower case, runs of spaces, dashes and slashes as one ``_``."""
    return re.sub(r"[\s\-/]+", "_", name.strip().lower())


def room_label_from_name(name: str | None) -> str | None:
    """Our room category for a free-form room name (None = not meaningful).

    Our names, then :data:`ROOM_NAME_SYNONYMS`, then the 3D-FRONT type names.
    """
    if not name:
        return None
    key = normalise_name(name)
    if key in ROOM_LABELS:
        return key
    if key in ROOM_NAME_SYNONYMS:
        return ROOM_NAME_SYNONYMS[key]
    for alias, label in FRONT3D_ROOM_ALIASES.items():
        if normalise_name(alias) == key or alias.lower() == key.replace("_", ""):
            return label
    return None


def object_label_from_name(name: str | None, bottom_above_floor: float | None = None) -> str | None:
    """Our object category for a free-form object name (None = unmapped).

    ``lamp``/``lighting`` is a ceiling lamp when its box bottom is at least
    :data:`CEILING_LAMP_HEIGHT` above the floor (or the height is unknown), else a floor lamp.
    Then our names, :data:`OBJECT_NAME_SYNONYMS`, :data:`MPCAT40_OBJECT_ALIASES` and the
    3D-FRONT keyword table.
    """
    if not name:
        return None
    key = normalise_name(name)
    if key in ("lamp", "lighting", "light"):
        if bottom_above_floor is not None and bottom_above_floor >= CEILING_LAMP_HEIGHT:
            return "ceiling_lamp"
        return "floor_lamp" if bottom_above_floor is not None else "ceiling_lamp"
    if key in OBJECT_LABELS:
        return key
    if key in OBJECT_NAME_SYNONYMS:
        return OBJECT_NAME_SYNONYMS[key]
    if key in MPCAT40_OBJECT_ALIASES:
        return MPCAT40_OBJECT_ALIASES[key]
    return front3d_object_label(name.replace("_", " "), None)
