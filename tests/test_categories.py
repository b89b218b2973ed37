import pytest

from mjnav.categories import (
    CATEGORIES,
    CATEGORY_ID,
    SYNONYMS,
    TARGET_CATEGORIES,
    UnknownCategoryError,
    category_id,
    normalise_name,
    resolve_category,
    resolve_category_or_other,
)


def test_vocabulary_is_l2ms_27_classes_in_l2ms_order():
    assert len(CATEGORIES) == 27
    assert CATEGORIES[:7] == ("void", "chair", "door", "table", "cushion", "sofa", "bed")
    assert CATEGORY_ID["structure"] == 15 and CATEGORY_ID["free-space"] == 17
    assert CATEGORY_ID["clothes"] == 26
    assert all(t in CATEGORY_ID for t in TARGET_CATEGORIES)


def test_every_synonym_maps_into_the_vocabulary():
    assert set(SYNONYMS.values()) <= set(CATEGORIES)


@pytest.mark.parametrize(
    "name, expected",
    [
        ("armchair", "chair"),
        ("nightstand", "chest_of_drawers"),
        ("Night Stand", "chest_of_drawers"),
        ("fridge", "appliances"),
        ("kitchenFridge", "appliances"),
        ("oven", "appliances"),
        ("microwave", "appliances"),
        ("tv", "tv_monitor"),
        ("televisionModern", "tv_monitor"),
        ("bench", "seating"),
        ("desk", "table"),
        ("wardrobe", "cabinet"),
        ("bookcaseOpen", "other"),
        ("bedDouble", "bed"),
        ("bathroomSink", "sink"),
        ("pottedPlant", "plant"),
        ("toiletSquare", "toilet"),
        ("loungeSofa", "sofa"),
        ("chairRounded", "chair"),
        ("ottoman", "stool"),
        ("coffee_table.001", "table"),
        ("modern_office_chair_black", "chair"),
        ("wall", "structure"),
        ("floor", "free-space"),
        ("chest_of_drawers", "chest_of_drawers"),
    ],
)
def test_common_names_resolve_as_decided(name, expected):
    assert resolve_category(name) == expected


def test_unknown_names_resolve_to_none_or_other_with_a_warning():
    assert resolve_category("zorblax") is None
    with pytest.warns(UserWarning, match="zorblax"):
        assert resolve_category_or_other("zorblax") == "other"


def test_user_mapping_takes_precedence_and_is_checked():
    assert resolve_category("bench", extra={"bench": "chair"}) == "chair"
    with pytest.raises(UnknownCategoryError, match="not a category"):
        resolve_category("thing", extra={"thing": "spaceship"})


def test_category_id_error_lists_the_valid_names():
    with pytest.raises(UnknownCategoryError, match="chest_of_drawers"):
        category_id("dresser")


def test_normalise_splits_camel_case_and_drops_numbers():
    assert normalise_name("bedDouble.001") == "bed_double"
    assert normalise_name("Coffee Table (2)") == "coffee_table"
