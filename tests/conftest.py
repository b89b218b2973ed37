"""Shared fixtures: real houses and real bundles, generated once per test session."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import importlib.util  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from types import ModuleType  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy import ndimage  # noqa: E402

from mjnav.scene.bundle import BundleConfig, write_bundle  # noqa: E402
from mjnav.scene.decompose import CoacdConfig  # noqa: E402
from mjnav.scene.furniture import FurnitureLibrary  # noqa: E402
from mjnav.scene.house import HouseConfig, generate_house, house_scene  # noqa: E402
from mjnav.scene.loader import load_bundle  # noqa: E402

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def load_tool(name: str) -> ModuleType:
    """tools/<name>.py as a module, loaded from its file (which registers ``<name>_schema`` in
    Hydra's config store); once per session, and without putting tools/ on ``sys.path``."""
    key = f"mjnav_tool_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, TOOLS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


@pytest.fixture(scope="session")
def coacd_cache(tmp_path_factory) -> CoacdConfig:
    """A CoACD config with a cache private to this test session (cold at first)."""
    return CoacdConfig(cache_dir=str(tmp_path_factory.mktemp("coacd_cache")))


@pytest.fixture(scope="session")
def library(coacd_cache) -> FurnitureLibrary:
    return FurnitureLibrary(coacd_cache)


@pytest.fixture(scope="session")
def house(library):
    return generate_house(1_000_003, HouseConfig(size="small"), library=library)  # quick


@pytest.fixture(scope="session")
def bundle(house, tmp_path_factory):
    path = write_bundle(
        house_scene(house), tmp_path_factory.mktemp("bundles") / "house", BundleConfig()
    )
    return load_bundle(path)


def open_spot(bundle, min_clearance_m: float = 1.0) -> np.ndarray:
    """World x, y of the navigable cell farthest from any obstacle."""
    clear = ndimage.distance_transform_edt(bundle.navigation) * bundle.nav_spec.cell_m
    assert clear.max() >= min_clearance_m
    return bundle.nav_spec.to_world(np.array(np.unravel_index(clear.argmax(), clear.shape)))


@pytest.fixture
def one_house_episodes(bundle, tmp_path):
    """An ``EpisodesConfig`` factory over a copy of the test house as the split's only scene
    (``val_00000``), writing into ``tmp_path / "e"``; keyword arguments override fields."""
    from mjnav.task.generate import EpisodesConfig

    scenes = tmp_path / "scenes"
    shutil.copytree(bundle.path, scenes / "val_00000")

    def make(**fields) -> EpisodesConfig:
        base = dict(
            num_scenes=1, scenes_dir=str(scenes), output=str(tmp_path / "e"), progress=False
        )
        return EpisodesConfig(**{**base, **fields})

    return make


@pytest.fixture(scope="session")
def map_data(bundle, tmp_path_factory):
    """A tiny map-data file (6 windows of 4 steps, 32² crops) of the test house and its config."""
    from mjnav.datagen import CollectConfig
    from mjnav.datagen import run as collect

    out = tmp_path_factory.mktemp("map") / "tiny.h5"
    cfg = CollectConfig(
        scenes=[str(bundle.path)],
        windows_per_house=6,
        window=4,
        crop_size=32,
        output=str(out),
        progress=False,
    )
    return collect(cfg), cfg
