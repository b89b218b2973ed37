"""The one category vocabulary of mjnav: L2M's 27 semantic classes (mpcat40-derived) and a
synonym table that maps common object names onto them.

The ids are stable: they are the channel indices of L2M's semantic maps, in L2M's order, so a
map predicted here can be compared with one predicted by L2M. Never reorder them.

Mapping policy (decided once, tested in ``tests/test_categories.py``): a name maps to the class
that Matterport3D's ``category_mapping.tsv`` gives it through mpcat40, folded onto L2M's 27 as
L2M does — walls, ceilings, columns, stairs, railings and beams are ``structure``; floors are
``free-space``; mpcat40's shelving, lighting, mirror, curtain, blinds, board_panel, furniture,
objects and misc are ``other``. So a bookcase is ``other`` (mpcat40 "shelving"), a nightstand and
a dresser are ``chest_of_drawers``, a desk is a ``table``, a bench is ``seating``, an ottoman is a
``stool``, a wardrobe and a cupboard are ``cabinet``, and every kitchen or laundry machine is
``appliances``.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from mjnav.errors import MjnavError

CATEGORIES: tuple[str, ...] = (
    "void",
    "chair",
    "door",
    "table",
    "cushion",
    "sofa",
    "bed",
    "plant",
    "sink",
    "toilet",
    "tv_monitor",
    "shower",
    "bathtub",
    "counter",
    "appliances",
    "structure",
    "other",
    "free-space",
    "picture",
    "cabinet",
    "chest_of_drawers",
    "stool",
    "towel",
    "fireplace",
    "gym_equipment",
    "seating",
    "clothes",
)
NUM_CATEGORIES = len(CATEGORIES)
CATEGORY_ID: dict[str, int] = {name: i for i, name in enumerate(CATEGORIES)}

VOID = CATEGORY_ID["void"]
STRUCTURE = CATEGORY_ID["structure"]
OTHER = CATEGORY_ID["other"]
FREE_SPACE = CATEGORY_ID["free-space"]

# The five target classes of the thesis's multi-object experiments (section 4.2).
TARGET_CATEGORIES: tuple[str, ...] = ("chair", "sofa", "table", "bed", "cabinet")

# Common names (normalised: lower case, words joined by "_") → one of CATEGORIES.
SYNONYMS: dict[str, str] = {
    # chair
    "armchair": "chair",
    "office_chair": "chair",
    "dining_chair": "chair",
    "desk_chair": "chair",
    "rocking_chair": "chair",
    "recliner": "chair",
    "swivel_chair": "chair",
    "chairs": "chair",
    "high_chair": "chair",
    "lounge_chair": "chair",
    "chair_rounded": "chair",
    # door
    "doorway": "door",
    "door_frame": "door",
    "doorframe": "door",
    "sliding_door": "door",
    # table
    "desk": "table",
    "coffee_table": "table",
    "dining_table": "table",
    "side_table": "table",
    "end_table": "table",
    "console_table": "table",
    "kitchen_table": "table",
    "round_table": "table",
    "table_round": "table",
    "writing_desk": "table",
    "tables": "table",
    # cushion
    "pillow": "cushion",
    "throw_pillow": "cushion",
    "cushions": "cushion",
    "pillows": "cushion",
    # sofa
    "couch": "sofa",
    "loveseat": "sofa",
    "sectional": "sofa",
    "settee": "sofa",
    "lounge_sofa": "sofa",
    "sofa_bed": "sofa",
    "futon": "sofa",
    "sofas": "sofa",
    # bed
    "bed_double": "bed",
    "bed_single": "bed",
    "double_bed": "bed",
    "single_bed": "bed",
    "bunk_bed": "bed",
    "crib": "bed",
    "cot": "bed",
    "beds": "bed",
    # plant
    "potted_plant": "plant",
    "houseplant": "plant",
    "flower": "plant",
    "flowers": "plant",
    "flower_pot": "plant",
    "vase_with_flowers": "plant",
    "tree": "plant",
    "plants": "plant",
    # sink
    "basin": "sink",
    "washbasin": "sink",
    "wash_basin": "sink",
    "bathroom_sink": "sink",
    "kitchen_sink": "sink",
    "vanity": "sink",
    "lavatory": "sink",
    # toilet
    "wc": "toilet",
    "toilet_square": "toilet",
    "commode": "toilet",
    "urinal": "toilet",
    "bidet": "toilet",
    # tv_monitor
    "tv": "tv_monitor",
    "television": "tv_monitor",
    "television_modern": "tv_monitor",
    "monitor": "tv_monitor",
    "screen": "tv_monitor",
    "computer_monitor": "tv_monitor",
    "display": "tv_monitor",
    "tv_screen": "tv_monitor",
    # shower
    "shower_stall": "shower",
    "shower_cabin": "shower",
    "shower_head": "shower",
    "shower_tray": "shower",
    # bathtub
    "tub": "bathtub",
    "bath": "bathtub",
    "bath_tub": "bathtub",
    "jacuzzi": "bathtub",
    # counter
    "countertop": "counter",
    "kitchen_counter": "counter",
    "kitchen_island": "counter",
    "island": "counter",
    "worktop": "counter",
    "bar": "counter",
    # appliances
    "fridge": "appliances",
    "refrigerator": "appliances",
    "kitchen_fridge": "appliances",
    "oven": "appliances",
    "stove": "appliances",
    "cooker": "appliances",
    "range": "appliances",
    "microwave": "appliances",
    "dishwasher": "appliances",
    "washing_machine": "appliances",
    "washer": "appliances",
    "dryer": "appliances",
    "freezer": "appliances",
    "appliance": "appliances",
    "toaster": "appliances",
    "kettle": "appliances",
    # structure
    "wall": "structure",
    "walls": "structure",
    "ceiling": "structure",
    "column": "structure",
    "pillar": "structure",
    "beam": "structure",
    "stairs": "structure",
    "staircase": "structure",
    "railing": "structure",
    "window": "structure",
    "room": "structure",
    # free-space
    "floor": "free-space",
    "ground": "free-space",
    "rug": "free-space",
    "carpet": "free-space",
    "mat": "free-space",
    # other
    "lamp": "other",
    "floor_lamp": "other",
    "light": "other",
    "lighting": "other",
    "mirror": "other",
    "curtain": "other",
    "blinds": "other",
    "bookcase": "other",
    "bookcase_open": "other",
    "bookshelf": "other",
    "shelf": "other",
    "shelves": "other",
    "shelving": "other",
    "misc": "other",
    "object": "other",
    "objects": "other",
    "box": "other",
    "furniture": "other",
    "board": "other",
    "whiteboard": "other",
    "clock": "other",
    "vase": "other",
    "book": "other",
    "books": "other",
    # picture
    "painting": "picture",
    "poster": "picture",
    "photo": "picture",
    "frame": "picture",
    "picture_frame": "picture",
    "artwork": "picture",
    "pictures": "picture",
    # cabinet
    "wardrobe": "cabinet",
    "cupboard": "cabinet",
    "kitchen_cabinet": "cabinet",
    "closet": "cabinet",
    "sideboard": "cabinet",
    "tv_stand": "cabinet",
    "cabinets": "cabinet",
    "armoire": "cabinet",
    "buffet": "cabinet",
    "filing_cabinet": "cabinet",
    "shoe_cabinet": "cabinet",
    "locker": "cabinet",
    # chest_of_drawers
    "nightstand": "chest_of_drawers",
    "night_stand": "chest_of_drawers",
    "bedside_table": "chest_of_drawers",
    "dresser": "chest_of_drawers",
    "drawers": "chest_of_drawers",
    "chest": "chest_of_drawers",
    "drawer": "chest_of_drawers",
    # stool
    "ottoman": "stool",
    "pouf": "stool",
    "bar_stool": "stool",
    "footstool": "stool",
    "footrest": "stool",
    "stools": "stool",
    # towel
    "towels": "towel",
    "bath_towel": "towel",
    "hand_towel": "towel",
    # fireplace
    "fire_place": "fireplace",
    "hearth": "fireplace",
    "chimney": "fireplace",
    # gym_equipment
    "treadmill": "gym_equipment",
    "exercise_bike": "gym_equipment",
    "weights": "gym_equipment",
    "dumbbell": "gym_equipment",
    "rowing_machine": "gym_equipment",
    "gym": "gym_equipment",
    "exercise_machine": "gym_equipment",
    # seating
    "bench": "seating",
    "pew": "seating",
    "banquette": "seating",
    "window_seat": "seating",
    "seat": "seating",
    # clothes
    "clothing": "clothes",
    "shirt": "clothes",
    "jacket": "clothes",
    "coat": "clothes",
    "coat_rack": "clothes",
    "laundry": "clothes",
    "dress": "clothes",
}

_WORD_SPLIT = re.compile(r"[^a-z0-9]+")
_CAMEL = re.compile(r"(?<=[a-z0-9])(?=[A-Z])")


class UnknownCategoryError(MjnavError, KeyError):
    """A name that neither the vocabulary nor the synonym table knows."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def normalise_name(name: str) -> str:
    """Lower-case, split camelCase and punctuation, join words with '_', drop trailing digits.

    ``"bedDouble.001"`` → ``"bed_double"``; ``"Coffee Table (2)"`` → ``"coffee_table"``.
    """
    words = _WORD_SPLIT.split(_CAMEL.sub("_", name).lower())
    words = [w for w in words if w and not w.isdigit()]
    return "_".join(words)


def category_id(name: str) -> int:
    """The stable integer id of a vocabulary name (exact, e.g. ``"chest_of_drawers"``)."""
    try:
        return CATEGORY_ID[name]
    except KeyError:
        raise UnknownCategoryError(
            f"'{name}' is not one of the {NUM_CATEGORIES} categories: {', '.join(CATEGORIES)}"
        ) from None


def resolve_category(name: str, extra: dict[str, str] | None = None) -> str | None:
    """Map a free-form object name onto the vocabulary, or return None when nothing matches.

    Tries, in order: ``extra`` (a user's mapping, by normalised name), the vocabulary itself,
    the synonym table, then each word and each run of adjacent words of the name (longest first),
    so ``"modern_office_chair_black"`` → ``chair`` and ``"kitchenFridge"`` → ``appliances``.
    """
    key = normalise_name(name)
    tables = [{normalise_name(k): v for k, v in (extra or {}).items()}]
    tables += [{normalise_name(c): c for c in CATEGORIES}, SYNONYMS]
    words = key.split("_")
    candidates = [
        "_".join(words[i : i + n])
        for n in range(len(words), 0, -1)
        for i in range(len(words) - n + 1)
    ]
    for candidate in candidates:
        for table in tables:
            if candidate in table:
                return _checked(table[candidate], name)
    return None


def _checked(category: str, source: str) -> str:
    if category not in CATEGORY_ID:
        raise UnknownCategoryError(
            f"'{source}' is mapped to '{category}', which is not a category; use one of: "
            f"{', '.join(CATEGORIES)}"
        )
    return category


def resolve_category_or_other(name: str, extra: dict[str, str] | None = None) -> str:
    """Like :func:`resolve_category`, but an unknown name becomes ``other`` with a warning."""
    category = resolve_category(name, extra)
    if category is None:
        warnings.warn(f"unknown object name '{name}': mapped to 'other'", stacklevel=2)
        return "other"
    return category


def occupancy_crop(semantic: np.ndarray) -> np.ndarray:
    """Spatial classes of a semantic crop (the ground truth of L2M's occupancy map): void →
    unknown (0), free-space → free (2), every other category → occupied (1)."""
    semantic = np.asarray(semantic)
    out = np.ones(semantic.shape, dtype=np.uint8)
    out[semantic == FREE_SPACE] = 2
    out[semantic == VOID] = 0
    return out
