"""Procedural houses, deterministic by seed: layout → structure → furniture by room recipes."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from mjnav.errors import ConfigError
from mjnav.scene.bundle import SceneDescription
from mjnav.scene.decompose import CoacdConfig
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.layout import Layout, generate_layout
from mjnav.scene.layout_large import floor_area, generate_large_layout
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import Part, box, model_from_parts
from mjnav.scene.placement import PlacementRules, RoomFurnisher
from mjnav.scene.recipes import RECIPES
from mjnav.scene.templates_primitive import door_frame

GENERATOR_VERSION = "house-2"
LOG = logging.getLogger("mjnav.house")

# Houses by seed range, so that evaluation houses are never seen in training.
SPLITS: dict[str, tuple[int, int]] = {
    "train": (0, 1_000_000),
    "val": (1_000_000, 1_100_000),
    "test": (2_000_000, 2_100_000),
}
TILED_ROOMS = ("bathroom", "kitchen", "laundry")


# House sizes: rooms (hallways included) and floor area inside the walls (m²). ``small`` is the
# first generator (one footprint cut into rooms: quick tests); ``large`` reaches Matterport3D's
# scale on one floor (mjnav.scene.layout_large) and is what the thesis protocol uses.
SIZE_PRESETS: dict[str, dict[str, tuple[float, float]]] = {
    "small": {"rooms": (3, 8), "area_m2": (15.0, 150.0)},
    "large": {"rooms": (8, 20), "area_m2": (100.0, 350.0)},
}
MIN_ROOM_AREA_M2, MAX_ROOM_AREA_M2 = 5.0, 40.0  # what one room can take, for feasibility
LAYOUT_ATTEMPTS = 40


@dataclass
class HouseConfig:
    """Schema of ``house:`` in ``conf/generate_houses.yaml`` (``house.size=small``). Room counts and areas left unset take the size
    preset's (``SIZE_PRESETS``)."""

    size: str = "large"  # large (Matterport3D-scale) or small (quick tests)
    num_rooms_min: int | None = None
    num_rooms_max: int | None = None
    floor_area_min_m2: float | None = None
    floor_area_max_m2: float | None = None
    wall_height_m: float = 2.6
    wall_thickness_m: float = 0.15
    door_width_m: float = 0.95
    door_height_m: float = 2.1
    ceiling: bool = True  # false: cut-away houses (for top-down views)
    l_shape_prob: float = 0.35  # small houses: the chance of an L-shaped footprint
    rules: PlacementRules = field(default_factory=PlacementRules)

    def rooms_range(self) -> tuple[int, int]:
        lo, hi = self._range("rooms", self.num_rooms_min, self.num_rooms_max)
        return int(lo), int(hi)

    def area_range(self) -> tuple[float, float]:
        return self._range("area_m2", self.floor_area_min_m2, self.floor_area_max_m2)

    def _range(self, key: str, lo: float | None, hi: float | None) -> tuple[float, float]:
        """(lo, hi) of the preset's ``key``, where the config leaves them unset."""
        plo, phi = SIZE_PRESETS[self.size][key]
        return float(plo if lo is None else lo), float(phi if hi is None else hi)

    def validate(self) -> None:
        if self.size not in SIZE_PRESETS:
            raise ConfigError(f"house.size={self.size!r}: use one of {', '.join(SIZE_PRESETS)}")
        (lo, hi), (rmin, rmax) = SIZE_PRESETS[self.size]["rooms"], self.rooms_range()
        if not lo <= rmin <= rmax <= hi:
            raise ConfigError(
                f"house.num_rooms_min/max must satisfy {lo} <= min <= max <= {hi} for "
                f"size={self.size}, got {rmin}/{rmax}"
            )
        amin, amax = self.area_range()
        if not 0 < amin <= amax:
            raise ConfigError(
                f"house.floor_area_min/max_m2 must satisfy 0 < min <= max, got {amin}/{amax}"
            )
        if rmin * MIN_ROOM_AREA_M2 > amax or rmax * MAX_ROOM_AREA_M2 < amin:
            raise ConfigError(
                f"{rmin}..{rmax} rooms do not fit in {amin:g}..{amax:g} m² (a room takes "
                f"{MIN_ROOM_AREA_M2:g}..{MAX_ROOM_AREA_M2:g} m²); for size={self.size} the "
                f"preset is {SIZE_PRESETS[self.size]}"
            )
        if self.door_width_m < 2 * self.rules.body.radius_m + 0.2:
            raise ConfigError(f"house.door_width_m={self.door_width_m} is too narrow for the agent")


@dataclass
class House:
    seed: int
    layout: Layout
    objects: list[SceneObject]
    config: HouseConfig
    layout_attempt: int = 0  # > 0: laid out with the derived seed [seed, layout_attempt]

    def by_category(self, category: str) -> list[SceneObject]:
        return [o for o in self.objects if o.category == category]


def split_seed(split: str, index: int) -> int:
    """The seed of house ``index`` of ``split`` (train / val / test)."""
    if split not in SPLITS:
        raise ConfigError(f"unknown split '{split}'; use one of {', '.join(SPLITS)}")
    lo, hi = SPLITS[split]
    if not 0 <= index < hi - lo:
        raise ConfigError(f"house index {index} is outside split '{split}' (0..{hi - lo - 1})")
    return lo + index


def split_of_seed(seed: int) -> str:
    for name, (lo, hi) in SPLITS.items():
        if lo <= seed < hi:
            return name
    return "custom"


def _slab(rects: list[tuple], z0: float, thickness: float) -> list[Part]:
    return [
        box((x0 + x1) / 2, (y0 + y1) / 2, z0, x1 - x0, y1 - y0, thickness)
        for x0, y0, x1, y1 in rects
    ]


def structure_objects(layout: Layout, cfg: HouseConfig, first_id: int) -> list[SceneObject]:
    """Walls (structure), floors (free-space), the ceiling and door frames (door)."""
    h = cfg.wall_height_m
    walls = [
        box((x0 + x1) / 2, (y0 + y1) / 2, 0.0, x1 - x0, y1 - y0, h)
        for x0, y0, x1, y1 in layout.walls
    ]
    floors = {"floor": [], "floor_tile": []}
    for room in layout.rooms:
        floors["floor_tile" if room.type in TILED_ROOMS else "floor"].append(room.rect)
    origin = np.zeros(3)
    objects = [
        SceneObject(
            first_id,
            "structure",
            model_from_parts("structure", "structure/walls", {"wall": walls}),
            origin,
            info={"kind": "walls"},
        )
    ]
    floor_parts = {m: _slab(r, -0.1, 0.1) for m, r in floors.items() if r}
    objects.append(
        SceneObject(
            first_id + 1,
            "free-space",
            model_from_parts("free-space", "structure/floor", floor_parts),
            origin,
            info={"kind": "floor"},
        )
    )
    if cfg.ceiling:
        ceiling = {"ceiling": _slab([r.rect for r in layout.rooms], h, 0.05)}
        objects.append(
            SceneObject(
                first_id + 2,
                "structure",
                model_from_parts("structure", "structure/ceiling", ceiling),
                origin,
                info={"kind": "ceiling"},
            )
        )
    next_id = first_id + len(objects)
    for door in layout.doors:
        parts = door_frame(door.width_m, layout.wall_thickness_m, cfg.door_height_m)
        model = model_from_parts("door", "door/frame", parts)
        x, y = door.position
        yaw = 0.0 if door.axis == "x" else np.pi / 2
        obj = SceneObject(
            next_id, "door", model, np.array([x, y, 0.0]), yaw, info={"door_id": door.id}
        )
        objects.append(obj)
        next_id += 1
    return objects


def generate_house(
    seed: int,
    cfg: HouseConfig | None = None,
    library: FurnitureLibrary | None = None,
    coacd: CoacdConfig | None = None,
) -> House:
    """The house of ``seed``: same seed and config → the same house, object for object."""
    cfg = cfg or HouseConfig()
    cfg.validate()
    library = library or FurnitureLibrary(coacd)
    layout, attempt = house_layout(seed, cfg)
    objects = structure_objects(layout, cfg, first_id=1)
    next_id = len(objects) + 1
    for room in layout.rooms:
        room_rng = np.random.default_rng([seed, room.id])
        furnisher = RoomFurnisher(
            room, layout.wall_thickness_m, layout.doors, library, room_rng, next_id, cfg.rules
        )
        RECIPES[room.type](furnisher)
        objects += furnisher.objects
        next_id = furnisher.next_id
    return House(seed, layout, objects, cfg, attempt)


def house_layout(seed: int, cfg: HouseConfig) -> tuple[Layout, int]:
    """The floor plan of ``seed`` within ``cfg``'s size ranges, and the attempt that made it: a
    seed whose plan falls outside them (or cannot be laid out) is retried with the derived
    seeds [seed, 1], [seed, 2], … (logged), never replaced by a house of another size."""
    rmin, rmax = cfg.rooms_range()
    amin, amax = cfg.area_range()
    for attempt in range(LAYOUT_ATTEMPTS):
        rng = np.random.default_rng(seed if attempt == 0 else [seed, attempt])
        num_rooms = int(rng.integers(rmin, rmax + 1))
        try:
            if cfg.size == "large":
                layout = generate_large_layout(
                    num_rooms, rng, cfg.door_width_m, cfg.wall_thickness_m
                )
            else:
                layout = generate_layout(
                    num_rooms, rng, cfg.door_width_m, cfg.wall_thickness_m, cfg.l_shape_prob
                )
        except ConfigError as e:
            LOG.info("house %d, attempt %d: %s; retrying with a derived seed", seed, attempt, e)
            continue
        area = floor_area(layout)
        if rmin <= len(layout.rooms) <= rmax and amin <= area <= amax:
            if attempt:
                LOG.info("house %d: laid out at attempt %d (derived seed)", seed, attempt)
            return layout, attempt
        LOG.info(
            "house %d, attempt %d: %d rooms, %.0f m² outside %d..%d rooms, %g..%g m²; retrying",
            seed,
            attempt,
            len(layout.rooms),
            area,
            rmin,
            rmax,
            amin,
            amax,
        )
    raise ConfigError(
        f"house {seed}: no {cfg.size} layout with {rmin}..{rmax} rooms in {amin:g}..{amax:g} m² "
        f"after {LAYOUT_ATTEMPTS} derived seeds; widen the ranges"
    )


def house_scene(house: House, name: str | None = None) -> SceneDescription:
    """The house as a bundle's scene description (rooms, doors, objects, provenance)."""
    from dataclasses import asdict

    rooms = [
        {"id": r.id, "type": r.type, "rect": list(r.rect), "polygon": r.polygon}
        for r in house.layout.rooms
    ]
    doors = [
        {
            "id": d.id,
            "rooms": list(d.rooms),
            "axis": d.axis,
            "position": list(d.position),
            "width_m": d.width_m,
        }
        for d in house.layout.doors
    ]
    source = {
        "generator": GENERATOR_VERSION,
        "seed": house.seed,
        "layout_attempt": house.layout_attempt,
        "split": split_of_seed(house.seed),
        "house_config": asdict(house.config),
    }
    return SceneDescription(
        name or f"house_{house.seed:07d}", house.objects, rooms, doors, house.layout.bounds, source
    )
