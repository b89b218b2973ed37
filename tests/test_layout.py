import numpy as np
import pytest

from mjnav.errors import ConfigError
from mjnav.scene.layout import ROOM_TYPES, choose_room_types, generate_layout, shared_walls


def _area(rect):
    return (rect[2] - rect[0]) * (rect[3] - rect[1])


@pytest.mark.parametrize("seed", range(40))
def test_rooms_tile_the_footprint_without_overlap_and_doors_connect_all(seed):
    rng = np.random.default_rng(seed)
    n = 3 + seed % 6
    layout = generate_layout(n, rng)
    assert len(layout.rooms) == n
    rects = [r.rect for r in layout.rooms]
    for i, a in enumerate(rects):
        for b in rects[i + 1 :]:
            overlap = max(0, min(a[2], b[2]) - max(a[0], b[0])) * max(
                0, min(a[3], b[3]) - max(a[1], b[1])
            )
            assert overlap < 1e-6
    # doors form a connected graph over all rooms
    adjacency = door_graph(layout)
    assert reachable_rooms(adjacency, layout.rooms[0].id) == set(adjacency)
    # bathrooms are leaves: one door each
    for r in layout.rooms:
        if r.type == "bathroom":
            assert len(adjacency[r.id]) == 1


def test_room_sizes_are_realistic():
    sides = {t: [] for t in ROOM_TYPES}
    for seed in range(150):
        rng = np.random.default_rng(seed)
        for r in generate_layout(3 + seed % 6, rng).rooms:
            w, d = r.rect[2] - r.rect[0], r.rect[3] - r.rect[1]
            sides[r.type].append((min(w, d), max(w, d)))
    bed = np.array(sides["bedroom"])
    assert np.percentile(bed[:, 0], 10) >= 2.5 and np.percentile(bed[:, 1], 90) <= 6.5
    bath = np.array(sides["bathroom"])
    assert bath[:, 0].min() >= 2.0 and np.median(bath.prod(1)) < 9


def test_some_footprints_are_l_shaped():
    l_shapes = 0
    for seed in range(40):
        layout = generate_layout(6, np.random.default_rng(seed))
        x0, y0, x1, y1 = layout.bounds
        box_area = (x1 - x0 - 0.15) * (y1 - y0 - 0.15)
        if sum(_area(r.rect) for r in layout.rooms) < 0.95 * box_area:
            l_shapes += 1
    assert 5 <= l_shapes <= 35


def test_doors_are_cut_out_of_walls():
    layout = generate_layout(5, np.random.default_rng(3))
    for d in layout.doors:
        x, y = d.position
        for x0, y0, x1, y1 in layout.walls:
            assert not (x0 < x < x1 and y0 < y < y1), "a wall covers a door's centre"
    assert shared_walls(layout.rooms, 1.0)


def test_bad_room_count_is_a_clear_error():
    with pytest.raises(ConfigError, match="num_rooms"):
        choose_room_types(9, np.random.default_rng(0))


def door_graph(layout) -> dict[int, set[int]]:
    """Room id → the rooms one door away."""
    graph = {r.id: set() for r in layout.rooms}
    for d in layout.doors:
        graph[d.rooms[0]].add(d.rooms[1])
        graph[d.rooms[1]].add(d.rooms[0])
    return graph


def reachable_rooms(graph: dict[int, set[int]], start: int) -> set[int]:
    seen, todo = set(), [start]
    while todo:
        k = todo.pop()
        if k not in seen:
            seen.add(k)
            todo += graph[k]
    return seen
