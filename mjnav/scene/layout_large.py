"""Floor plans at Matterport3D's scale: 8–20 rooms on one floor, 100–350 m², off hallways.

A *bar* is a hallway with a strip of rooms on each side (a double-loaded corridor). The main
bar runs along x; the footprint is one bar (I) or the bar with one or two *wings* — bars along y
that leave its north side — at one end (L), in the middle (T) or at both ends (U). A wing's
hallway crosses the main bar's north strip to meet the main hallway, so the hallways form a
spine through the house. Rooms: the public ones first (living room on the south strip at the
west end, kitchen and dining room opposite), then bedrooms, bathrooms, an office and a laundry
room, each on the strip that is shortest so far. Every room opens onto its hallway; a bathroom
next to a bedroom is sometimes en-suite (its only door is to that bedroom); kitchen, dining and
living rooms that share a wall are opened to each other. Coordinates in metres, as in
:mod:`mjnav.scene.layout`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjnav.errors import ConfigError
from mjnav.scene.layout import ROOM_AREA_M2, Door, Layout, Room, shared_walls, wall_footprints

HALLWAY_WIDTH_M = 1.6
STRIP_DEPTH_M = (3.0, 4.4)  # depth of the rooms off a hallway
MIN_WIDTH_M = {"bathroom": 2.0, "laundry": 2.0}
DEFAULT_MIN_WIDTH_M = 2.5
MAX_ASPECT = 2.4
SHAPES = ("I", "L", "T", "U")
ENSUITE_PROB = 0.4
PUBLIC_DOOR_PROB = 0.7


@dataclass
class _Strip:
    """Rooms side by side along a hallway: ``along`` is x for the main bar, y for a wing."""

    name: str
    along: str
    start: float  # where the first room begins (along the hallway)
    lo: float  # the strip's extent across the hallway (lo < hi)
    hi: float
    rooms: list[tuple[str, float]]  # (type, width along the hallway)
    passages: tuple[int, ...] = ()  # a wing hallway crosses before room k

    def length(self, hallway_m: float) -> float:
        return sum(w for _, w in self.rooms) + hallway_m * len(self.passages)


def program(num_rooms: int, rng: np.random.Generator) -> list[str]:
    """Room types of a house with ``num_rooms`` rooms (its hallways, one per bar, excluded from
    the list but counted): kitchen, dining and living room, two bedrooms and a bathroom, an
    office, a laundry room, then bedrooms and bathrooms (about 3 : 2) and a second office."""
    if not 8 <= num_rooms <= 20:
        raise ConfigError(f"a large house has 8..20 rooms, got {num_rooms}")
    types = ["living_room", "kitchen", "dining_room", "bedroom", "bedroom", "bathroom"]
    types += ["office", "laundry"]
    more = ["bedroom", "bathroom", "bedroom", "bedroom", "bathroom"]
    k = 0
    while len(types) < num_rooms - _hallways(num_rooms):
        types.append("office" if k == 6 and rng.random() < 0.5 else more[k % len(more)])
        k += 1
    return types[: num_rooms - _hallways(num_rooms)]


def _hallways(num_rooms: int) -> int:
    """Hallways (bars) for a house of this many rooms: the shape follows from it."""
    return 1 if num_rooms <= 10 else 2 if num_rooms <= 15 else 3


def _shape(num_rooms: int, rng: np.random.Generator) -> str:
    n = _hallways(num_rooms)
    return "I" if n == 1 else ("L", "T")[int(rng.integers(2))] if n == 2 else "U"


def _width(room_type: str, depth: float, rng: np.random.Generator) -> float:
    area = rng.uniform(*ROOM_AREA_M2[room_type])
    lo = MIN_WIDTH_M.get(room_type, DEFAULT_MIN_WIDTH_M)
    return round(float(np.clip(area / depth, max(lo, depth / MAX_ASPECT), depth * MAX_ASPECT)), 2)


def plan_large(num_rooms: int, rng: np.random.Generator) -> tuple[list[Room], list[int]]:
    """Rooms (hallways included) of one large house, and the ids of its hallways."""
    types = program(num_rooms, rng)
    shape = _shape(num_rooms, rng)
    hw = HALLWAY_WIDTH_M
    ds, dn = (round(float(rng.uniform(*STRIP_DEPTH_M)), 2) for _ in range(2))
    south = _Strip("main_south", "x", 0.0, 0.0, ds, [])
    north = _Strip("main_north", "x", 0.0, ds + hw, ds + hw + dn, [])
    south.rooms.append(("living_room", _width("living_room", ds, rng)))
    north.rooms += [
        ("kitchen", _width("kitchen", dn, rng)),
        ("dining_room", _width("dining_room", dn, rng)),
    ]
    wings = [_wing_strips(k, ds + hw + dn, rng) for k in range(len(shape_wings(shape)))]
    strips = [south, north] + [s for w in wings for s in w]
    private = types[3:]
    rng.shuffle(private)
    # in turn over the strips; the main north strip twice per round when two wings leave it,
    # so that there is room between them
    cycle = [north, south] + ([north] if len(wings) == 2 else []) + strips[2:]
    for k, t in enumerate(private):
        strip = cycle[k % len(cycle)]
        strip.rooms.append((t, _width(t, strip.hi - strip.lo, rng)))
    north.passages = _passages(len(north.rooms), shape)
    _even_out(south, north, hw)  # with the passages counted, before the wings are placed
    for (west, east), x in zip(wings, _passage_x(north, hw), strict=True):
        west.lo, west.hi = x - (west.hi - west.lo), x
        east.lo, east.hi = x + hw, x + hw + (east.hi - east.lo)
        _even_out(west, east, hw)
    rooms, hallways = _rooms_of(south, north, wings, hw)
    return rooms, hallways


def shape_wings(shape: str) -> tuple[str, ...]:
    """Where the wings leave the main bar: ``end`` (east end), ``middle``, ``start``."""
    return {"I": (), "L": ("end",), "T": ("middle",), "U": ("start", "end")}[shape]


def _wing_strips(k: int, y0: float, rng: np.random.Generator) -> tuple[_Strip, _Strip]:
    dw, de = (round(float(rng.uniform(*STRIP_DEPTH_M)), 2) for _ in range(2))
    # across-extents are set once the wing's hallway position is known (_place_passages)
    return (
        _Strip(f"wing{k}_west", "y", y0, -dw, 0.0, []),
        _Strip(f"wing{k}_east", "y", y0, 0.0, de, []),
    )


def _passages(n: int, shape: str) -> tuple[int, ...]:
    """Before which of the north strip's ``n`` rooms each wing's hallway crosses it (kitchen
    and dining room, the first two, stay together)."""
    picks = {"start": 2, "middle": max(2, n // 2), "end": n}
    out = sorted({min(picks[w], n) for w in shape_wings(shape)})
    if len(out) < len(shape_wings(shape)):  # both at one spot: the second goes to the end
        out = [out[0], n] if out[0] < n else [2, n]
    return tuple(out)


def _passage_x(strip: _Strip, hw: float) -> list[float]:
    """x where each passage of ``strip`` begins."""
    out, x = [], strip.start
    for k, (_, w) in enumerate(strip.rooms + [("", 0.0)]):
        for _ in range(strip.passages.count(k)):
            out.append(x)
            x += hw
        x += w
    return out


def _even_out(a: _Strip, b: _Strip, hw: float) -> None:
    """Make two facing strips equally long: widen the shorter one's last room, or add a
    laundry / storage room where the gap would make it too long."""
    short, long_ = sorted((a, b), key=lambda s: s.length(hw))
    gap = long_.length(hw) - short.length(hw)
    if gap < 1e-6:
        return
    depth = short.hi - short.lo
    if short.rooms and short.rooms[-1][1] + gap <= depth * MAX_ASPECT:
        t, w = short.rooms[-1]
        short.rooms[-1] = (t, round(w + gap, 2))
    elif gap >= DEFAULT_MIN_WIDTH_M or not short.rooms:
        short.rooms.append(("laundry", round(gap, 2)))
    else:
        t, w = short.rooms[-1]
        short.rooms[-1] = (t, round(w + gap, 2))


def _rooms_of(south, north, wings, hw) -> tuple[list[Room], list[int]]:
    rooms: list[Room] = []

    def add(t, rect):
        rooms.append(Room(len(rooms), t, tuple(round(float(v), 3) for v in rect)))
        return rooms[-1].id

    length = south.length(hw)
    hallways = [add("hallway", (0.0, south.hi, length, north.lo))]
    for strip in (south, north):
        x = strip.start
        for k, (t, w) in enumerate(strip.rooms + [("", 0.0)]):
            x += hw * strip.passages.count(k)
            if t:
                add(t, (x, strip.lo, x + w, strip.hi))
                x += w
    for (west, east), x in zip(wings, _passage_x(north, hw), strict=True):
        top = west.start + west.length(hw)
        hallways.append(add("hallway", (x, north.lo, x + hw, top)))
        for strip in (west, east):
            y = strip.start
            for t, w in strip.rooms:
                add(t, (strip.lo, y, strip.hi, y + w))
                y += w
    return rooms, hallways


def _door_on(a: Room, b: Room, rng, width: float, margin: float, k: int) -> Door | None:
    for ia, ib, axis, line, lo, hi in shared_walls([a, b], width + 2 * margin):
        first, last = lo + margin + width / 2, hi - margin - width / 2
        centre = round(float(rng.uniform(first, max(first, last))), 3)
        return Door(k, (ia, ib), axis, line, centre, width)
    return None


def connect_large(
    rooms: list[Room], hallways: list[int], rng: np.random.Generator, width: float, wall: float
) -> list[Door]:
    """Doors: hallway to hallway, every room to a hallway it touches (an en-suite bathroom to
    its bedroom instead), and the public rooms to each other where they share a wall."""
    margin = wall / 2 + 0.2
    doors: list[Door] = []
    by_id = {r.id: r for r in rooms}

    def link(a: int, b: int) -> bool:
        d = _door_on(by_id[a], by_id[b], rng, width, margin, len(doors))
        if d is not None:
            doors.append(d)
        return d is not None

    for h in hallways[1:]:
        if not link(hallways[0], h):
            raise ConfigError("a wing's hallway does not meet the main hallway")
    adjacent = {(a, b) for a, b, *_ in shared_walls(rooms, width + 2 * margin)}
    adjacent |= {(b, a) for a, b in adjacent}
    for r in rooms:
        if r.id in hallways:
            continue
        beds = [b for b in rooms if b.type == "bedroom" and (r.id, b.id) in adjacent]
        if r.type == "bathroom" and beds and rng.random() < ENSUITE_PROB and link(r.id, beds[0].id):
            continue
        if not any(link(r.id, h) for h in hallways if (r.id, h) in adjacent):
            raise ConfigError(f"room {r.id} ({r.type}) touches no hallway")
    public = [r.id for r in rooms if r.type in ("living_room", "kitchen", "dining_room")]
    for i, a in enumerate(public):
        for b in public[i + 1 :]:
            if (a, b) in adjacent and rng.random() < PUBLIC_DOOR_PROB:
                link(a, b)
    return doors


def generate_large_layout(
    num_rooms: int, rng: np.random.Generator, door_width_m: float, wall_thickness_m: float
) -> Layout:
    """A connected large floor plan with ``num_rooms`` rooms (hallways included)."""
    rooms, hallways = plan_large(num_rooms, rng)
    for r in rooms:
        w, d = r.rect[2] - r.rect[0], r.rect[3] - r.rect[1]
        if min(w, d) < 1.5:
            raise ConfigError(f"room {r.id} ({r.type}) is {w:.2f} × {d:.2f} m: too narrow")
    for i, a in enumerate(rooms):  # wings too close together (retried with another seed)
        for b in rooms[i + 1 :]:
            dx = min(a.rect[2], b.rect[2]) - max(a.rect[0], b.rect[0])
            dy = min(a.rect[3], b.rect[3]) - max(a.rect[1], b.rect[1])
            if dx > 1e-6 and dy > 1e-6:
                raise ConfigError(f"rooms {a.id} and {b.id} overlap: the wings collide")
    doors = connect_large(rooms, hallways, rng, door_width_m, wall_thickness_m)
    walls = wall_footprints(rooms, doors, wall_thickness_m)
    return Layout(rooms, doors, walls, wall_thickness_m)


def floor_area(layout: Layout) -> float:
    """Floor inside the walls (m²)."""
    t = layout.wall_thickness_m
    return float(
        sum((r.rect[2] - r.rect[0] - t) * (r.rect[3] - r.rect[1] - t) for r in layout.rooms)
    )
