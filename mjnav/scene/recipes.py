"""What goes where: room-type priors with co-occurrence, as short recipes per room type.

Each recipe places anchors first (a bed, a sofa, a table) and then what belongs with them
(nightstands beside the bed, cushions on the sofa, chairs around the table), so the houses carry
the spatial and semantic regularities that L2M learns to predict beyond the field of view.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mjnav.scene.objects import SceneObject
from mjnav.scene.placement import OPPOSITE, SIDES, RoomFurnisher


def _choice(f: RoomFurnisher, options: list[str]) -> str:
    return options[int(f.rng.integers(len(options)))]


def _maybe(f: RoomFurnisher, p: float) -> bool:
    return bool(f.rng.random() < p)


def chairs_around(
    f: RoomFurnisher, table: SceneObject, max_chairs: int = 8, template: str = "chair/four_leg"
) -> int:
    """Chairs facing ``table`` on its sides, about one per 0.6 m of edge."""
    lo, hi = table.model.bounds
    gap = 0.06
    model = f.library.sample(template, f.rng)
    depth = model.extents[1]
    placed = 0
    sides = [  # (local centre of the side's chair row, direction along the row, length, chair yaw)
        (np.array([0.0, lo[1] - gap - depth / 2]), np.array([1.0, 0.0]), hi[0] - lo[0], 0.0),
        (np.array([0.0, hi[1] + gap + depth / 2]), np.array([1.0, 0.0]), hi[0] - lo[0], np.pi),
        (np.array([lo[0] - gap - depth / 2, 0.0]), np.array([0.0, 1.0]), hi[1] - lo[1], -np.pi / 2),
        (np.array([hi[0] + gap + depth / 2, 0.0]), np.array([0.0, 1.0]), hi[1] - lo[1], np.pi / 2),
    ]
    for centre, along, length, dyaw in sides:
        n = max(1, int(length / 0.62)) if length > 0.5 else 0
        for k in range(n):
            if placed >= max_chairs:
                return placed
            offset = (k - (n - 1) / 2) * length / n
            if f.relative(table, template, tuple(centre + along * offset), dyaw, model=model):
                placed += 1
    return placed


def cushions_on(f: RoomFurnisher, seat: SceneObject, template: str, count: int) -> None:
    """``count`` cushions (or pillows) along the back of a sofa or the head of a bed."""
    y = f.seat_line(seat)
    if y is None:
        return
    lo, hi = seat.model.bounds
    width = hi[0] - lo[0]
    model = f.library.sample(template, f.rng)
    for k in range(count):
        x = (k - (count - 1) / 2) * width / (count + 0.5)
        f.relative(seat, template, (x, y + model.extents[1] / 2 + 0.01), on_top=True, model=model)


def beside(f: RoomFurnisher, anchor: SceneObject, template: str, side: int) -> SceneObject | None:
    """A piece against the same wall as ``anchor``, just left (-1) or right (+1) of it."""
    model = f.library.sample(template, f.rng)
    lo, hi = anchor.model.bounds
    w = model.extents[0]
    x = (hi[0] + 0.03 + w / 2) if side > 0 else (lo[0] - 0.03 - w / 2)
    return f.relative(anchor, template, (x, lo[1] + model.extents[1] / 2), model=model)


def in_front(
    f: RoomFurnisher, anchor: SceneObject, template: str, gap_m: float, facing: bool = False
) -> SceneObject | None:
    """A piece in front of ``anchor``; with ``facing``, turned to face it (a chair at a desk)."""
    model = f.library.sample(template, f.rng)
    hi_y = anchor.model.bounds[1][1]
    local = (0.0, hi_y + gap_m + model.extents[1] / 2)
    return f.relative(anchor, template, local, np.pi if facing else 0.0, model=model)


def on_top(
    f: RoomFurnisher, anchor: SceneObject, template: str, x_frac: float = 0.0
) -> SceneObject | None:
    lo, hi = anchor.model.bounds
    x = x_frac * (hi[0] - lo[0]) / 2
    return f.relative(anchor, template, (x, (lo[1] + hi[1]) / 2), on_top=True)


def hang(
    f: RoomFurnisher, template: str, z_range: tuple[float, float], sides=SIDES
) -> SceneObject | None:
    """A wall-mounted piece (picture, towel, wall cabinet) with its bottom at a height in z_range."""
    return f.against_wall(template, sides, z=float(f.rng.uniform(*z_range)))


def decorate(f: RoomFurnisher, pictures: int, plant_p: float) -> None:
    for _ in range(pictures):
        hang(f, "picture/framed", (1.15, 1.5))
    if _maybe(f, plant_p):
        f.against_wall(_choice(f, ["plant/potted", "plant/tall"]))


def living_room(f: RoomFurnisher) -> None:
    first = _choice(f, ["sofa/straight", "sofa/straight", "sofa/sectional", "sofa/curved"])
    sofa = f.against_wall([first, "sofa/straight"], attempts=30)
    if sofa is not None:
        cushions_on(f, sofa, "cushion/upright", int(f.rng.integers(2, 4)))
        if _maybe(f, 0.85):
            in_front(f, sofa, "table/coffee", 0.4)
        stand = f.against_wall("cabinet/tv_stand", (OPPOSITE[sofa.info["wall"]],), t=0.5)
        if stand is not None:
            on_top(f, stand, "tv_monitor/tv")
        hang(f, "picture/framed", (1.15, 1.45), (sofa.info["wall"],))
    for _ in range(int(f.rng.integers(0, 3))):
        f.against_wall("chair/armchair")
    if _maybe(f, 0.3):
        f.against_wall("fireplace/surround")
    if _maybe(f, 0.35):
        f.against_wall(_choice(f, ["other/bookshelf", "other/floor_lamp"]))
    if _maybe(f, 0.3):
        f.against_wall("stool/ottoman")
    if _maybe(f, 0.3):
        table = f.free_standing("table/round")
        if table is not None:
            chairs_around(f, table, 4)
    decorate(f, int(f.rng.integers(1, 3)), 0.8)


def kitchen(f: RoomFurnisher) -> None:
    if _maybe(f, 0.4):
        counter = f.against_wall("counter/l_shaped", corner=True) or f.against_wall(
            "counter/straight"
        )
    else:
        counter = f.against_wall("counter/straight", attempts=30)
    if counter is not None:
        on_top(f, counter, "appliances/microwave", 0.4)
        for _ in range(2):
            hang(f, "cabinet/wall", (1.55, 1.6), (counter.info["wall"],))
    f.against_wall("sink/kitchen")
    f.against_wall("appliances/fridge")
    f.against_wall("appliances/stove")
    if _maybe(f, 0.5):
        f.against_wall("cabinet/small")
    if _maybe(f, 0.35):
        f.against_wall("appliances/washer")
    if _maybe(f, 0.35):
        island = f.free_standing("counter/island", (0.9,))
        if island is not None:
            chairs_around(f, island, 3, "stool/round")
    elif _maybe(f, 0.6):
        table = f.free_standing(_choice(f, ["table/small", "table/round"]))
        if table is not None:
            chairs_around(f, table, 4)
    decorate(f, int(f.rng.integers(0, 2)), 0.4)


def dining_room(f: RoomFurnisher) -> None:
    first = _choice(f, ["table/dining", "table/dining", "table/round"])
    table = f.free_standing(
        [first, "table/dining", "table/small", "table/round"], (0.8, 0.6, 0.45), attempts=30
    )
    if table is not None:
        chairs_around(f, table, 8)
    if _maybe(f, 0.8):
        board = f.against_wall("cabinet/sideboard")
        if board is not None and _maybe(f, 0.4):
            on_top(f, board, "plant/potted")
    decorate(f, int(f.rng.integers(1, 3)), 0.6)


def bedroom(f: RoomFurnisher) -> None:
    first = _choice(f, ["bed/double", "bed/double", "bed/single"])
    bed = f.against_wall([first, first, "bed/single"], attempts=30)
    if bed is not None:
        for side in (-1, 1):
            if _maybe(f, 0.8):
                beside(f, bed, "chest_of_drawers/nightstand", side)
        cushions_on(f, bed, "cushion/pillow", 2 if bed.model.extents[0] > 1.2 else 1)
        if _maybe(f, 0.3):
            lo, hi = bed.model.bounds
            f.relative(bed, "clothes/pile", (0.0, hi[1] - 0.4), on_top=True)
        hang(f, "picture/framed", (1.2, 1.5), (bed.info["wall"],))
    if _maybe(f, 0.75):
        f.against_wall("cabinet/wardrobe")
    if _maybe(f, 0.6):
        dresser = f.against_wall("chest_of_drawers/dresser")
        if dresser is not None and _maybe(f, 0.3):
            on_top(f, dresser, "tv_monitor/desk")
    if _maybe(f, 0.3):
        desk = f.against_wall("table/desk")
        if desk is not None:
            in_front(f, desk, "chair/office", 0.1, facing=True)
    if _maybe(f, 0.25):
        f.against_wall("chair/armchair")
    if _maybe(f, 0.25):
        f.against_wall("clothes/coat_stand")
    if _maybe(f, 0.12):
        f.against_wall(_choice(f, ["gym_equipment/bike", "gym_equipment/treadmill"]))
    decorate(f, int(f.rng.integers(0, 2)), 0.4)


def bathroom(f: RoomFurnisher) -> None:
    if _maybe(f, 0.55):
        f.against_wall(_choice(f, ["bathtub/basin", "bathtub/oval"]))
    else:
        f.against_wall("shower/corner", corner=True)
    f.against_wall("toilet/" + _choice(f, ["round", "square"]))
    f.against_wall("sink/" + _choice(f, ["vanity", "pedestal"]))
    for _ in range(int(f.rng.integers(1, 3))):
        hang(f, "towel/hanging", (0.85, 1.0))
    if _maybe(f, 0.4):
        f.against_wall("cabinet/small")
    if _maybe(f, 0.2):
        f.against_wall("appliances/washer")
    if _maybe(f, 0.3):
        f.against_wall("plant/potted")


def office(f: RoomFurnisher) -> None:
    desk = f.against_wall("table/desk", attempts=30)
    if desk is not None:
        in_front(f, desk, "chair/office", 0.1, facing=True)
        on_top(f, desk, "tv_monitor/desk", 0.3)
    if _maybe(f, 0.7):
        f.against_wall("other/bookshelf")
    if _maybe(f, 0.5):
        f.against_wall("cabinet/small")
    if _maybe(f, 0.3):
        f.against_wall(_choice(f, ["gym_equipment/bike", "gym_equipment/treadmill"]))
    if _maybe(f, 0.3):
        f.against_wall("chair/armchair")
    decorate(f, int(f.rng.integers(0, 2)), 0.6)


def hallway(f: RoomFurnisher) -> None:
    if _maybe(f, 0.5):
        f.against_wall("seating/bench")
    if _maybe(f, 0.4):
        f.against_wall("clothes/coat_stand")
    if _maybe(f, 0.4):
        f.against_wall("cabinet/small")
    decorate(f, int(f.rng.integers(0, 3)), 0.4)


def laundry(f: RoomFurnisher) -> None:
    f.against_wall("appliances/washer", attempts=30)
    if _maybe(f, 0.6):
        f.against_wall("appliances/washer")  # a dryer beside it
    if _maybe(f, 0.6):
        f.against_wall("sink/vanity")
    if _maybe(f, 0.7):
        f.against_wall("cabinet/small")
    if _maybe(f, 0.4):
        f.against_wall("other/bookshelf")  # shelving
    for _ in range(int(f.rng.integers(0, 2))):
        hang(f, "towel/hanging", (0.85, 1.0))


RECIPES: dict[str, Callable[[RoomFurnisher], None]] = {
    "living_room": living_room,
    "kitchen": kitchen,
    "dining_room": dining_room,
    "bedroom": bedroom,
    "bathroom": bathroom,
    "office": office,
    "hallway": hallway,
    "laundry": laundry,
}
