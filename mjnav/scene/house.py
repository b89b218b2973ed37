"""Procedural houses, deterministic by seed: layout → structure → furniture by room recipes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjnav.errors import ConfigError
from mjnav.scene.bundle import SceneDescription
from mjnav.scene.decompose import CoacdConfig
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.layout import Layout, generate_layout
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import Part, box, model_from_parts
from mjnav.scene.placement import PlacementRules, RoomFurnisher
from mjnav.scene.recipes import RECIPES
from mjnav.scene.templates_primitive import door_frame

GENERATOR_VERSION = "house-1"

# Houses by seed range, so that evaluation houses are never seen in training.
SPLITS: dict[str, tuple[int, int]] = {
    "train": (0, 1_000_000),
    "val": (1_000_000, 1_100_000),
    "test": (2_000_000, 2_100_000),
}
TILED_ROOMS = ("bathroom", "kitchen")


@dataclass
class HouseConfig:
    """Schema of ``conf/scene/house.yaml``."""

    num_rooms_min: int = 3
    num_rooms_max: int = 8
    wall_height_m: float = 2.6
    wall_thickness_m: float = 0.15
    door_width_m: float = 0.95
    door_height_m: float = 2.1
    ceiling: bool = True  # false: cut-away houses (for top-down views)
    l_shape_prob: float = 0.35
    rules: PlacementRules = field(default_factory=PlacementRules)

    def validate(self) -> None:
        if not 3 <= self.num_rooms_min <= self.num_rooms_max <= 8:
            raise ConfigError(
                f"house.num_rooms_min/max must satisfy 3 <= min <= max <= 8, got "
                f"{self.num_rooms_min}/{self.num_rooms_max}"
            )
        if self.door_width_m < 2 * self.rules.agent_radius_m + 0.2:
            raise ConfigError(f"house.door_width_m={self.door_width_m} is too narrow for the agent")


@dataclass
class House:
    seed: int
    layout: Layout
    objects: list[SceneObject]
    config: HouseConfig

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
    rng = np.random.default_rng(seed)
    num_rooms = int(rng.integers(cfg.num_rooms_min, cfg.num_rooms_max + 1))
    layout = generate_layout(
        num_rooms, rng, cfg.door_width_m, cfg.wall_thickness_m, cfg.l_shape_prob
    )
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
    return House(seed, layout, objects, cfg)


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
        "split": split_of_seed(house.seed),
        "house_config": asdict(house.config),
    }
    return SceneDescription(
        name or f"house_{house.seed:07d}", house.objects, rooms, doors, house.layout.bounds, source
    )
