"""Procedural houses: connected, collision-free, reachable, deterministic, with learnable priors."""

import numpy as np
import pytest

from mjnav.categories import TARGET_CATEGORIES
from mjnav.scene.bundle import BundleConfig, content_hash, write_bundle
from mjnav.scene.grids import connected_components
from mjnav.scene.house import HouseConfig, generate_house, house_scene, split_seed
from mjnav.scene.loader import load_bundle
from mjnav.scene.objects import aabb_overlap
from mjnav.scene.stats import (
    category_frequency,
    classes_per_house,
    house_summary,
    near_fraction,
    presence_by_room_type,
)

STRUCTURE = ("structure", "free-space")
SMALL = HouseConfig(size="small")  # the first generator: these tests pin its behaviour


@pytest.fixture(scope="module")
def hundred_houses(library):
    return [generate_house(split_seed("val", i), SMALL, library=library) for i in range(100)]


@pytest.fixture(scope="module")
def summaries(hundred_houses):
    return [house_summary(h) for h in hundred_houses]


def _furniture(house):
    return [o for o in house.objects if o.category not in STRUCTURE]


def _wall_boxes(house):
    walls = next(o for o in house.objects if o.info.get("kind") == "walls")
    return [np.stack([h.min(0), h.max(0)]) for h in walls.world_hulls]


def test_objects_never_overlap_each_other_or_walls(hundred_houses):
    for house in hundred_houses[:40]:
        furniture = _furniture(house)
        walls = _wall_boxes(house)
        for i, a in enumerate(furniture):
            if a.category != "door":  # door frames sit in the wall openings by design
                assert not any(aabb_overlap(a.aabb, w, margin=1e-3) for w in walls), (
                    house.seed,
                    a.id,
                )
            for b in furniture[i + 1 :]:
                if a.support_id == b.id or b.support_id == a.id:
                    continue
                assert not aabb_overlap(a.aabb, b.aabb, margin=1e-3), (house.seed, a.id, b.id)


def test_supported_objects_rest_on_their_support(hundred_houses):
    count = 0
    for house in hundred_houses[:20]:
        by_id = {o.id: o for o in house.objects}
        for o in house.objects:
            if o.support_id is not None:
                support = by_id[o.support_id]
                below = support.top_at(((o.aabb[0, :2] + o.aabb[1, :2]) / 2)[None])[0]
                assert abs(o.aabb[0, 2] - below) < 0.01
                count += 1
    assert count > 20


@pytest.mark.parametrize("index", range(4))
def test_bundle_is_connected_and_every_object_reachable(library, tmp_path, index):
    house = generate_house(split_seed("val", index), SMALL, library=library)
    bundle = load_bundle(write_bundle(house_scene(house), tmp_path / "b", BundleConfig()))
    labels, n = connected_components(bundle.navigation)
    main = np.bincount(labels.ravel())[1:].argmax() + 1
    spec = bundle.nav_spec
    for room in bundle.manifest["rooms"]:
        x0, y0, x1, y1 = room["rect"]
        centres = spec.centres()
        inside = (
            (centres[..., 0] > x0)
            & (centres[..., 0] < x1)
            & (centres[..., 1] > y0)
            & (centres[..., 1] < y1)
        )
        assert (labels[inside] == main).any(), f"room {room['id']} ({room['type']}) not reachable"
        # no sizeable free pocket of this room is cut off from the rest of the house
        cut_off = inside & bundle.navigation & (labels != main)
        assert cut_off.sum() < 0.1 * (inside & bundle.navigation).sum()
    for o in bundle.manifest["objects"]:
        if o["category"] in STRUCTURE:
            continue
        cells = bundle.view_points(o["id"])
        assert len(cells) > 0, f"object {o['id']} ({o['category']}) has no view point"
        rc = spec.to_cell(cells)
        assert (labels[rc[:, 0], rc[:, 1]] == main).any(), f"object {o['id']} unreachable"


def test_same_seed_gives_an_identical_bundle(library, tmp_path):
    a = write_bundle(house_scene(generate_house(7, SMALL, library=library)), tmp_path / "a")
    b = write_bundle(house_scene(generate_house(7, SMALL, library=library)), tmp_path / "b")
    c = write_bundle(house_scene(generate_house(8, SMALL, library=library)), tmp_path / "c")
    assert content_hash(a) == content_hash(b)
    assert content_hash(a) != content_hash(c)


def test_priors_hold_over_100_seeds(summaries):
    presence = presence_by_room_type(summaries)
    assert presence["bedroom"]["bed"] > 0.9
    assert presence["kitchen"].get("bed", 0.0) < 0.05
    assert presence["bathroom"]["toilet"] > 0.9
    assert presence["living_room"]["sofa"] > 0.9
    assert presence["kitchen"]["appliances"] > 0.9
    assert presence["bathroom"].get("sofa", 0.0) < 0.05
    assert near_fraction(summaries, "chair", "table", within_m=0.5) > 0.6
    assert (
        near_fraction(summaries, "cushion", "sofa", 0.05)
        + near_fraction(summaries, "cushion", "bed", 0.05)
        > 0.9
    )


def test_a_typical_house_holds_15_classes_and_most_hold_the_five_targets(summaries):
    assert np.median(classes_per_house(summaries)) >= 15
    freq = category_frequency(summaries)
    for target in TARGET_CATEGORIES:
        assert freq.get(target, 0.0) >= 0.8, target


def test_curved_and_hollow_furniture_goes_through_coacd(hundred_houses):
    decomposed = {o.model.template for h in hundred_houses for o in h.objects if o.model.decomposed}
    assert {"bathtub/basin", "sofa/curved", "counter/l_shaped"} & decomposed
    primitive = next(
        o for h in hundred_houses for o in h.objects if o.model.template == "chair/four_leg"
    )
    assert not primitive.model.decomposed and all(p.kind == "box" for p in primitive.model.parts)


def test_house_config_is_validated():
    with pytest.raises(Exception, match="num_rooms"):
        HouseConfig(size="small", num_rooms_min=2).validate()


def test_view_points_are_not_behind_walls(house, bundle):
    """Success is judged within 1 m of an object *around* walls: the cells the plain Euclidean
    rule would add on the far side of a wall are dropped, and they lie in another room."""
    from mjnav.scene.grids import view_points

    spec = bundle.nav_spec
    rooms = bundle.manifest["rooms"]
    centres = spec.centres()

    def room_of(cells):
        xy = centres.reshape(-1, 2)[cells]
        out = np.full(len(cells), -1)
        for k, r in enumerate(rooms):
            x0, y0, x1, y1 = r["rect"]
            out[(xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)] = k
        return out

    dropped_any, other_room, dropped_total = 0, 0, 0
    for o in house.objects:
        if o.category in ("structure", "free-space", "door", "window"):  # those span two rooms
            continue
        plain = set(view_points(o, bundle.navigation, spec, 1.0).tolist())
        rc = spec.to_cell(bundle.view_points(o.id))
        around = set((rc[:, 0] * spec.shape[1] + rc[:, 1]).tolist())
        assert around <= plain
        dropped = np.array(sorted(plain - around), dtype=int)
        if len(dropped) and len(around):
            dropped_any += 1
            rooms_around = room_of(np.array(sorted(around)))
            home = np.bincount(rooms_around[rooms_around >= 0]).argmax()
            other_room += int((room_of(dropped) != home).sum())
            dropped_total += len(dropped)
    assert dropped_any > 0
    assert other_room >= 0.7 * dropped_total  # the rest: round a door jamb, more than 1 m
