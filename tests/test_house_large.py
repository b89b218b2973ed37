"""Large houses (Matterport3D's scale on one floor): size ranges, hallways, doors, reachability,
determinism and config errors."""

import numpy as np
import pytest
from test_layout import door_graph, reachable_rooms

from mjnav.categories import TARGET_CATEGORIES
from mjnav.errors import ConfigError
from mjnav.scene.bundle import content_hash, write_bundle
from mjnav.scene.grids import connected_components
from mjnav.scene.house import SIZE_PRESETS, HouseConfig, generate_house, house_layout, house_scene
from mjnav.scene.layout_large import floor_area
from mjnav.scene.loader import load_bundle
from mjnav.scene.objects import aabb_overlap
from mjnav.task.goals import SceneGoals

LARGE = HouseConfig(size="large")


@pytest.fixture(scope="module")
def layouts():
    return [house_layout(1_000_000 + i, LARGE)[0] for i in range(50)]


@pytest.fixture(scope="module")
def large_bundles(library, tmp_path_factory):
    out = tmp_path_factory.mktemp("large")
    return [
        load_bundle(
            write_bundle(house_scene(generate_house(seed, LARGE, library)), out / str(seed))
        )
        for seed in (1_000_000, 1_000_001)
    ]


def test_the_size_presets_hold_their_ranges_over_50_seeds(layouts):
    (rmin, rmax), (amin, amax) = SIZE_PRESETS["large"]["rooms"], SIZE_PRESETS["large"]["area_m2"]
    rooms = [len(lay.rooms) for lay in layouts]
    areas = [floor_area(lay) for lay in layouts]
    assert rmin <= min(rooms) and max(rooms) <= rmax
    assert amin <= min(areas) and max(areas) <= amax
    assert np.percentile(rooms, 90) >= 15 and np.percentile(rooms, 10) <= 10  # the range is used
    small = [house_layout(1_000_000 + i, HouseConfig(size="small"))[0] for i in range(50)]
    assert max(len(lay.rooms) for lay in small) <= 8 and max(map(floor_area, small)) <= 150


def test_large_houses_have_hallway_spines_and_the_rooms_a_house_has(layouts):
    for lay in layouts:
        types = [r.type for r in lay.rooms]
        needed = ["living_room", "kitchen", "dining_room", "office", "hallway"]
        for t in needed + (["laundry"] if len(types) >= 9 else []):
            assert t in types, t
        assert types.count("bedroom") >= 2 and types.count("bathroom") >= 1
        hallways = {r.id for r in lay.rooms if r.type == "hallway"}
        by_id = {r.id: r for r in lay.rooms}
        for d in lay.doors:
            a, b = (by_id[i].type for i in d.rooms)
            if "bathroom" in (a, b):  # off a hallway, or en-suite off a bedroom
                other = b if a == "bathroom" else a
                assert other in ("hallway", "bedroom"), (a, b)
        # every bedroom opens onto a hallway
        for r in lay.rooms:
            if r.type == "bedroom":
                assert any(r.id in d.rooms and (set(d.rooms) & hallways) for d in lay.doors)
    shapes = {len([r for r in lay.rooms if r.type == "hallway"]) for lay in layouts}
    assert shapes >= {1, 2, 3}  # I; L or T; U footprints


def test_every_room_is_reachable_through_the_doors(layouts):
    for lay in layouts:
        graph = door_graph(lay)
        assert reachable_rooms(graph, lay.rooms[0].id) == set(graph)


def test_no_two_rooms_overlap(layouts):
    for lay in layouts:
        for i, a in enumerate(lay.rooms):
            for b in lay.rooms[i + 1 :]:
                dx = min(a.rect[2], b.rect[2]) - max(a.rect[0], b.rect[0])
                dy = min(a.rect[3], b.rect[3]) - max(a.rect[1], b.rect[1])
                assert dx <= 1e-6 or dy <= 1e-6, (a, b)


def test_large_bundles_every_room_and_target_class_reachable_from_every_start(large_bundles):
    for bundle in large_bundles:
        labels, _ = connected_components(bundle.navigation)
        main = np.bincount(labels.ravel())[1:].argmax() + 1
        centres = bundle.nav_spec.centres()
        for room in bundle.manifest["rooms"]:
            x0, y0, x1, y1 = room["rect"]
            inside = (centres[..., 0] > x0) & (centres[..., 0] < x1)
            inside &= (centres[..., 1] > y0) & (centres[..., 1] < y1)
            assert (labels[inside] == main).any(), f"room {room['id']} ({room['type']})"
        goals = SceneGoals.from_bundle(bundle)
        assert set(TARGET_CATEGORIES) <= goals.categories
        for c in TARGET_CATEGORIES:  # reachable from every cell of the main region
            field = goals.category_field(c)
            assert np.isfinite(field[goals.main_component]).all(), c


def test_large_houses_furniture_does_not_overlap(library):
    house = generate_house(1_000_002, LARGE, library)
    walls = next(o for o in house.objects if o.info.get("kind") == "walls")
    boxes = [np.stack([h.min(0), h.max(0)]) for h in walls.world_hulls]
    furniture = [o for o in house.objects if o.category not in ("structure", "free-space")]
    for i, a in enumerate(furniture):
        if a.category != "door":
            assert not any(aabb_overlap(a.aabb, w, margin=1e-3) for w in boxes), a.id
        for b in furniture[i + 1 :]:
            if a.support_id != b.id and b.support_id != a.id:
                assert not aabb_overlap(a.aabb, b.aabb, margin=1e-3), (a.id, b.id)


def test_same_seed_gives_the_same_large_bundle(library, tmp_path, large_bundles):
    again = write_bundle(house_scene(generate_house(1_000_000, LARGE, library)), tmp_path / "a")
    assert content_hash(again) == content_hash(large_bundles[0].path)


@pytest.mark.parametrize(
    "fields, match",
    [
        (
            {
                "num_rooms_min": 20,
                "num_rooms_max": 20,
                "floor_area_min_m2": 20.0,
                "floor_area_max_m2": 40.0,
            },
            "20..20 rooms do not fit in 20..40 m²",
        ),
        ({"num_rooms_min": 0, "num_rooms_max": 0}, "8 <= min <= max <= 20"),
        ({"num_rooms_min": 12, "num_rooms_max": 10}, "8 <= min <= max <= 20"),
        ({"floor_area_min_m2": -5.0}, "0 < min <= max"),
        ({"size": "huge"}, "use one of small, large"),
        ({"size": "small", "num_rooms_max": 12}, "3 <= min <= max <= 8"),
    ],
)
def test_impossible_size_requests_fail_at_config_time(fields, match):
    with pytest.raises(ConfigError, match=match):
        HouseConfig(**fields).validate()


def test_a_seed_that_cannot_be_laid_out_is_retried_with_a_derived_seed_and_logged(caplog):
    # a narrow area window: most first attempts miss it
    cfg = HouseConfig(size="large", num_rooms_min=8, num_rooms_max=9, floor_area_max_m2=118.0)
    with caplog.at_level("INFO", logger="mjnav.house"):
        attempts = [house_layout(1_000_000 + i, cfg)[1] for i in range(12)]
    assert any(a > 0 for a in attempts)
    assert "derived seed" in caplog.text
    for i, a in enumerate(attempts):
        lay, again = house_layout(1_000_000 + i, cfg)
        assert again == a and floor_area(lay) <= 118.0 and len(lay.rooms) <= 9


def test_large_houses_keep_the_room_type_priors(library):
    from mjnav.scene.stats import house_summary, near_fraction, presence_by_room_type

    summaries = [house_summary(generate_house(1_000_010 + i, LARGE, library)) for i in range(10)]
    presence = presence_by_room_type(summaries)
    assert presence["bedroom"]["bed"] > 0.9
    assert presence["bathroom"]["toilet"] > 0.9
    assert presence["living_room"]["sofa"] > 0.9
    assert presence["kitchen"]["appliances"] > 0.9
    assert presence["laundry"]["appliances"] > 0.9
    assert presence["kitchen"].get("bed", 0.0) < 0.05
    assert near_fraction(summaries, "chair", "table", within_m=0.5) > 0.6
