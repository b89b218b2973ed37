"""Procedural floor plans: rooms of named types, walls with thickness, doors connecting them all.

A footprint (a rectangle or an L of two rectangles) is cut into rooms by a treemap of their target
areas; rooms that share enough wall are adjacent; doors follow a spanning tree rooted at the
living room (bathrooms are only ever leaves), plus an occasional extra door that makes a loop.
Coordinates are metres in the world frame, the footprint's lower-left corner at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjnav.errors import ConfigError

ROOM_TYPES = (
    "living_room",
    "kitchen",
    "dining_room",
    "bedroom",
    "bathroom",
    "office",
    "hallway",
    "laundry",
)

# Target floor area (m²) range and the shortest side (m) of each room type.
ROOM_AREA_M2 = {
    "living_room": (18.0, 30.0),
    "kitchen": (10.0, 16.0),
    "dining_room": (10.0, 16.0),
    "bedroom": (10.5, 22.0),
    "bathroom": (5.0, 8.0),
    "office": (8.0, 12.0),
    "hallway": (6.0, 9.0),
    "laundry": (5.0, 9.0),  # large houses only (mjnav.scene.layout_large)
}
ROOM_MIN_SIDE_M = {"hallway": 1.6, "bathroom": 2.0}
DEFAULT_MIN_SIDE_M = 2.5
MAX_ASPECT = {"hallway": 4.5}
DEFAULT_MAX_ASPECT = 2.4


@dataclass
class Room:
    """A room: its type and its wall-centreline rectangle (x0, y0, x1, y1), m."""

    id: int
    type: str
    rect: tuple[float, float, float, float]

    def interior(self, wall_thickness_m: float) -> tuple[float, float, float, float]:
        """The floor inside the walls."""
        h = wall_thickness_m / 2
        x0, y0, x1, y1 = self.rect
        return (x0 + h, y0 + h, x1 - h, y1 - h)

    @property
    def polygon(self) -> list[list[float]]:
        x0, y0, x1, y1 = self.rect
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


@dataclass
class Door:
    """An opening of ``width_m`` in the wall between two rooms.

    axis: ``"x"`` for a wall along x (at y = ``line``), ``"y"`` for a wall along y (at x = ``line``);
    centre: the opening's centre along the wall.
    """

    id: int
    rooms: tuple[int, int]
    axis: str
    line: float
    centre: float
    width_m: float

    @property
    def position(self) -> tuple[float, float]:
        return (self.centre, self.line) if self.axis == "x" else (self.line, self.centre)


@dataclass
class Layout:
    rooms: list[Room]
    doors: list[Door]
    walls: list[tuple[float, float, float, float]] = field(default_factory=list)  # footprints
    wall_thickness_m: float = 0.15

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        r = np.array([room.rect for room in self.rooms])
        h = self.wall_thickness_m / 2
        return (r[:, 0].min() - h, r[:, 1].min() - h, r[:, 2].max() + h, r[:, 3].max() + h)


def choose_room_types(num_rooms: int, rng: np.random.Generator) -> list[str]:
    """Room types for a house of ``num_rooms`` (3–8): a living room, a bedroom, a bathroom and,
    from four rooms on, a kitchen; then a mix of the other types."""
    if not 3 <= num_rooms <= 8:
        raise ConfigError(f"house.num_rooms must lie in 3..8, got {num_rooms}")
    types = ["living_room", "bedroom", "bathroom", "kitchen"][:num_rooms]
    optional = ["bedroom", "dining_room", "hallway", "office", "bedroom", "bathroom"]
    rng.shuffle(optional)
    optional.sort(key=lambda t: t == "bathroom")  # a second bathroom only in large houses
    return types + optional[: num_rooms - len(types)]


def _treemap(
    rect: tuple[float, float, float, float],
    items: list[tuple[str, float]],
    rng: np.random.Generator,
) -> list[tuple[str, tuple[float, float, float, float]]]:
    """Cut ``rect`` into one rectangle per (type, area) item, areas in proportion."""
    if len(items) == 1:
        return [(items[0][0], rect)]
    order = list(items)
    rng.shuffle(order)
    total = sum(a for _, a in order)
    acc, best, best_err = 0.0, 1, np.inf
    for k in range(1, len(order)):
        acc += order[k - 1][1]
        if abs(acc / total - 0.5) < best_err:
            best, best_err = k, abs(acc / total - 0.5)
    left, right = order[:best], order[best:]
    frac = sum(a for _, a in left) / total
    x0, y0, x1, y1 = rect
    if x1 - x0 >= y1 - y0:
        xm = round(x0 + frac * (x1 - x0), 2)
        return _treemap((x0, y0, xm, y1), left, rng) + _treemap((xm, y0, x1, y1), right, rng)
    ym = round(y0 + frac * (y1 - y0), 2)
    return _treemap((x0, y0, x1, ym), left, rng) + _treemap((x0, ym, x1, y1), right, rng)


def _room_ok(room_type: str, rect: tuple[float, float, float, float]) -> bool:
    w, d = rect[2] - rect[0], rect[3] - rect[1]
    short, long_ = min(w, d), max(w, d)
    aspect = MAX_ASPECT.get(room_type, DEFAULT_MAX_ASPECT)
    return short >= ROOM_MIN_SIDE_M.get(room_type, DEFAULT_MIN_SIDE_M) and long_ / short <= aspect


def _footprints(total_area: float, l_shaped: bool, rng: np.random.Generator) -> list[tuple]:
    aspect = rng.uniform(1.0, 1.6)
    if not l_shaped:
        w = np.sqrt(total_area * aspect)
        return [(0.0, 0.0, round(w, 2), round(total_area / w, 2))]
    wing_frac = rng.uniform(0.25, 0.4)
    main_area = total_area * (1 - wing_frac)
    w = np.sqrt(main_area * aspect)
    d = main_area / w
    wing_w = w * rng.uniform(0.45, 0.65)
    wing_d = total_area * wing_frac / wing_w
    x0 = 0.0 if rng.random() < 0.5 else w - wing_w
    return [
        (0.0, 0.0, round(w, 2), round(d, 2)),
        (round(x0, 2), round(d, 2), round(x0 + wing_w, 2), round(d + wing_d, 2)),
    ]


def _split_items(items: list[tuple[str, float]], frac: float) -> tuple[list, list]:
    """Greedy: the largest rooms first into the part whose share is least filled."""
    total = sum(a for _, a in items)
    parts: tuple[list, list] = ([], [])
    filled = [0.0, 0.0]
    for item in sorted(items, key=lambda it: -it[1]):
        k = 0 if filled[0] / frac <= filled[1] / (1 - frac) else 1
        parts[k].append(item)
        filled[k] += item[1] / total
    return parts


def plan_rooms(num_rooms: int, rng: np.random.Generator, l_shape_prob: float = 0.35) -> list[Room]:
    """Rooms that tile a footprint; retries until every room has a sensible size and shape."""
    types = choose_room_types(num_rooms, rng)
    for _ in range(400):
        items = [(t, float(rng.uniform(*ROOM_AREA_M2[t]))) for t in types]
        total = sum(a for _, a in items)
        footprints = _footprints(total, num_rooms >= 4 and rng.random() < l_shape_prob, rng)
        if len(footprints) == 1:
            cells = _treemap(footprints[0], items, rng)
        else:
            (a, b) = footprints
            area_a = (a[2] - a[0]) * (a[3] - a[1])
            first, second = _split_items(items, area_a / total)
            if not first or not second:
                continue
            cells = _treemap(a, first, rng) + _treemap(b, second, rng)
        if all(_room_ok(t, r) for t, r in cells):
            return [Room(i, t, tuple(float(v) for v in r)) for i, (t, r) in enumerate(cells)]
    raise ConfigError(f"could not lay out {num_rooms} rooms of types {types}; try another seed")


def shared_walls(
    rooms: list[Room], min_overlap_m: float
) -> list[tuple[int, int, str, float, float, float]]:
    """Pairs of rooms that share a wall at least ``min_overlap_m`` long.

    Returns (room a, room b, axis, line, start, end) with axis ``"x"`` for a wall along x.
    """
    out = []
    for i, a in enumerate(rooms):
        for b in rooms[i + 1 :]:
            ax0, ay0, ax1, ay1 = a.rect
            bx0, by0, bx1, by1 = b.rect
            for line_a, line_b, axis, lo, hi in (
                (ax1, bx0, "y", max(ay0, by0), min(ay1, by1)),
                (ax0, bx1, "y", max(ay0, by0), min(ay1, by1)),
                (ay1, by0, "x", max(ax0, bx0), min(ax1, bx1)),
                (ay0, by1, "x", max(ax0, bx0), min(ax1, bx1)),
            ):
                if abs(line_a - line_b) < 1e-6 and hi - lo >= min_overlap_m:
                    out.append((a.id, b.id, axis, line_a, lo, hi))
    return out


def connect_rooms(
    rooms: list[Room],
    rng: np.random.Generator,
    door_width_m: float,
    wall_thickness_m: float,
    extra_door_prob: float = 0.3,
) -> list[Door]:
    """Doors along a spanning tree from the living room; bathrooms only as leaves."""
    margin = wall_thickness_m / 2 + 0.2
    adjacent = shared_walls(rooms, door_width_m + 2 * margin)
    by_id = {r.id: r for r in rooms}
    connected = {next(r.id for r in rooms if r.type == "living_room")}
    chosen = []
    while len(connected) < len(rooms):
        frontier = [e for e in adjacent if (e[0] in connected) != (e[1] in connected)]
        if not frontier:
            raise ConfigError("rooms are not all adjacent: the layout cannot be connected")
        inner = {e: e[0] if e[0] in connected else e[1] for e in frontier}
        preferred = [e for e in frontier if by_id[inner[e]].type != "bathroom"]
        if not preferred:
            raise ConfigError("only a bathroom could connect the remaining rooms")
        hubs = [e for e in preferred if by_id[inner[e]].type in ("hallway", "living_room")]
        pool = hubs if hubs and rng.random() < 0.7 else preferred
        edge = pool[int(rng.integers(len(pool)))]
        chosen.append(edge)
        connected |= {edge[0], edge[1]}
    loops = [
        e
        for e in adjacent
        if e not in chosen and "bathroom" not in (by_id[e[0]].type, by_id[e[1]].type)
    ]
    if loops and rng.random() < extra_door_prob:
        chosen.append(loops[int(rng.integers(len(loops)))])
    doors = []
    for k, (a, b, axis, line, lo, hi) in enumerate(chosen):
        first, last = lo + margin + door_width_m / 2, hi - margin - door_width_m / 2
        centre = rng.uniform(first, max(first, last))
        doors.append(Door(k, (a, b), axis, line, round(float(centre), 3), door_width_m))
    return doors


def _union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + 1e-6:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def wall_footprints(rooms: list[Room], doors: list[Door], thickness_m: float) -> list[tuple]:
    """Wall boxes (x0, y0, x1, y1): every room edge, merged per line, cut at the doors."""
    lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for r in rooms:
        x0, y0, x1, y1 = r.rect
        for axis, line, lo, hi in (
            ("x", y0, x0, x1),
            ("x", y1, x0, x1),
            ("y", x0, y0, y1),
            ("y", x1, y0, y1),
        ):
            lines.setdefault((axis, round(line, 4)), []).append((lo, hi))
    h = thickness_m / 2
    walls = []
    for (axis, line), intervals in sorted(lines.items()):
        for lo, hi in _union(intervals):
            pieces = [(lo - h, hi + h)]
            for d in doors:
                if d.axis == axis and abs(d.line - line) < 1e-4:
                    a, b = d.centre - d.width_m / 2, d.centre + d.width_m / 2
                    pieces = [
                        p
                        for s, e in pieces
                        for p in ((s, min(e, a)), (max(s, b), e))
                        if p[1] - p[0] > 1e-3
                    ]
            for s, e in pieces:
                walls.append(
                    (s, line - h, e, line + h) if axis == "x" else (line - h, s, line + h, e)
                )
    return walls


def generate_layout(
    num_rooms: int,
    rng: np.random.Generator,
    door_width_m: float = 0.9,
    wall_thickness_m: float = 0.15,
    l_shape_prob: float = 0.35,
) -> Layout:
    """A connected floor plan of ``num_rooms`` rooms."""
    for _ in range(50):
        rooms = plan_rooms(num_rooms, rng, l_shape_prob)
        try:
            doors = connect_rooms(rooms, rng, door_width_m, wall_thickness_m)
        except ConfigError:
            continue
        walls = wall_footprints(rooms, doors, wall_thickness_m)
        return Layout(rooms, doors, walls, wall_thickness_m)
    raise ConfigError(f"could not connect a {num_rooms}-room layout; try another seed")
