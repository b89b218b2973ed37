"""Shared fixtures: real houses and real bundles, generated once per test session."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from mjnav.scene.bundle import BundleConfig, write_bundle  # noqa: E402
from mjnav.scene.decompose import CoacdConfig  # noqa: E402
from mjnav.scene.furniture import FurnitureLibrary  # noqa: E402
from mjnav.scene.house import generate_house, house_scene  # noqa: E402
from mjnav.scene.loader import load_bundle  # noqa: E402


@pytest.fixture(scope="session")
def coacd_cache(tmp_path_factory) -> CoacdConfig:
    """A CoACD config with a cache private to this test session (cold at first)."""
    return CoacdConfig(cache_dir=str(tmp_path_factory.mktemp("coacd_cache")))


@pytest.fixture(scope="session")
def library(coacd_cache) -> FurnitureLibrary:
    return FurnitureLibrary(coacd_cache)


@pytest.fixture(scope="session")
def house(library):
    return generate_house(1_000_003, library=library)


@pytest.fixture(scope="session")
def bundle(house, tmp_path_factory):
    path = write_bundle(
        house_scene(house), tmp_path_factory.mktemp("bundles") / "house", BundleConfig()
    )
    return load_bundle(path)
