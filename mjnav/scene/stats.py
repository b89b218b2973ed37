"""Statistics over houses: the evidence that they carry priors worth learning.

Works on manifest-like dicts (``{"rooms": [{id, type}], "objects": [{category, room_id,
bbox_min, bbox_max}]}``), so it reads bundles on disk and houses in memory alike.
"""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np

from mjnav.categories import CATEGORIES

NON_OBJECTS = ("structure", "free-space", "void", "door")


def house_summary(house) -> dict:
    """A manifest-like dict of an in-memory :class:`~mjnav.scene.house.House`."""
    rooms = [{"id": r.id, "type": r.type, "rect": list(r.rect)} for r in house.layout.rooms]
    objects = [
        {
            "category": o.category,
            "room_id": o.room_id,
            "bbox_min": o.aabb[0].tolist(),
            "bbox_max": o.aabb[1].tolist(),
        }
        for o in house.objects
    ]
    thickness = {"house_config": {"wall_thickness_m": house.layout.wall_thickness_m}}
    return {"rooms": rooms, "objects": objects, "source": thickness}


def size_distribution(houses: list[dict], targets: tuple[str, ...]) -> dict:
    """Per house: rooms, floor area inside the walls (m²), instances of each target class;
    as median, 10th and 90th percentile, min and max."""
    rooms, areas, instances = [], [], {c: [] for c in targets}
    for h in houses:
        t = h.get("source", {}).get("house_config", {}).get("wall_thickness_m", 0.15)
        rooms.append(len(h["rooms"]))
        areas.append(
            sum(
                (r["rect"][2] - r["rect"][0] - t) * (r["rect"][3] - r["rect"][1] - t)
                for r in h["rooms"]
            )
        )
        counts = Counter(o["category"] for o in _furniture(h))
        for c in targets:
            instances[c].append(counts.get(c, 0))
    return {
        "houses": len(houses),
        "rooms": describe(rooms),
        "floor_area_m2": describe(areas),
        "instances_per_house": {c: describe(v) for c, v in instances.items()},
    }


def describe(values) -> dict:
    """Median, 10th / 90th percentile, min, max and mean of ``values``."""
    a = np.asarray(values, dtype=float)
    if not len(a):
        return {}
    q = np.percentile(a, [10, 50, 90])
    return {
        "median": round(float(q[1]), 2),
        "p10": round(float(q[0]), 2),
        "p90": round(float(q[2]), 2),
        "min": round(float(a.min()), 2),
        "max": round(float(a.max()), 2),
        "mean": round(float(a.mean()), 2),
    }


def _furniture(house: dict) -> list[dict]:
    return [o for o in house["objects"] if o["category"] not in NON_OBJECTS]


def presence_by_room_type(houses: list[dict]) -> dict[str, dict[str, float]]:
    """P(a room of type t holds at least one object of category c), per t and c."""
    rooms_of_type: Counter = Counter()
    with_cat: dict[str, Counter] = defaultdict(Counter)
    for h in houses:
        types = {r["id"]: r["type"] for r in h["rooms"]}
        rooms_of_type.update(types.values())
        seen = {(o["room_id"], o["category"]) for o in _furniture(h) if o["room_id"] is not None}
        for room_id, category in seen:
            with_cat[types[room_id]][category] += 1
    return {
        t: {c: with_cat[t][c] / n for c in CATEGORIES if with_cat[t][c]}
        for t, n in rooms_of_type.items()
    }


def room_type_given_category(houses: list[dict]) -> dict[str, dict[str, float]]:
    """P(room type | an object of category c), from all objects."""
    counts: dict[str, Counter] = defaultdict(Counter)
    for h in houses:
        types = {r["id"]: r["type"] for r in h["rooms"]}
        for o in _furniture(h):
            if o["room_id"] is not None:
                counts[o["category"]][types[o["room_id"]]] += 1
    return {c: {t: n / sum(cnt.values()) for t, n in cnt.items()} for c, cnt in counts.items()}


def _gap_m(a: dict, b: dict) -> float:
    """Horizontal gap between two objects' boxes (0 when they touch or overlap)."""
    lo_a, hi_a = np.array(a["bbox_min"][:2]), np.array(a["bbox_max"][:2])
    lo_b, hi_b = np.array(b["bbox_min"][:2]), np.array(b["bbox_max"][:2])
    gap = np.maximum(0.0, np.maximum(lo_a - hi_b, lo_b - hi_a))
    return float(np.linalg.norm(gap))


def near_fraction(houses: list[dict], first: str, second: str, within_m: float = 0.5) -> float:
    """Share of ``first`` objects with a ``second`` object within ``within_m`` (e.g. chairs
    beside tables). NaN when there is no ``first`` object."""
    hits = total = 0
    for h in houses:
        objs = _furniture(h)
        bs = [o for o in objs if o["category"] == second]
        for a in (o for o in objs if o["category"] == first):
            total += 1
            hits += any(_gap_m(a, b) <= within_m for b in bs if b is not a)
    return hits / total if total else float("nan")


def co_occurrence(houses: list[dict], within_m: float = 0.5) -> tuple[list[str], np.ndarray]:
    """Categories present and the matrix M[i, j] = share of i objects with a j within ``within_m``."""
    cats = sorted({o["category"] for h in houses for o in _furniture(h)}, key=CATEGORIES.index)
    m = np.array([[near_fraction(houses, a, b, within_m) for b in cats] for a in cats])
    return cats, m


def classes_per_house(houses: list[dict]) -> list[int]:
    """Number of distinct categories (of the 27, structure and free-space included) per house."""
    return [len({o["category"] for o in h["objects"]}) for h in houses]


def category_frequency(houses: list[dict]) -> dict[str, float]:
    """Share of houses that hold at least one object of each category."""
    counts = Counter(c for h in houses for c in {o["category"] for o in h["objects"]})
    return {c: counts[c] / len(houses) for c in CATEGORIES if counts[c]}
