"""Generating a split's houses as bundles: resumable (finished bundles are kept), shardable
(``shard`` of ``num_shards``, for Hydra multirun or a cluster array job), with a progress bar."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from tqdm import tqdm

from mjnav.errors import BundleError, ConfigError
from mjnav.scene.bundle import BundleConfig, write_bundle
from mjnav.scene.decompose import CoacdConfig
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.house import SPLITS, HouseConfig, generate_house, house_scene, split_seed
from mjnav.scene.loader import load_bundle

SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"


@dataclass
class GenerateConfig:
    """Schema of ``conf/generate_houses.yaml``."""

    split: str = "train"
    num_houses: int = 10
    start: int = 0  # index of the first house within the split
    output: str = ""  # empty: scenes/<split> (large houses) or scenes/<split>_<house.size>
    shard: int = 0
    num_shards: int = 1
    progress: bool = True
    house: HouseConfig = field(default_factory=HouseConfig)
    bundle: BundleConfig = field(default_factory=BundleConfig)
    coacd: CoacdConfig = field(default_factory=CoacdConfig)

    def validate(self) -> None:
        if self.split not in SPLITS:
            raise ConfigError(f"split={self.split!r} is not one of {', '.join(SPLITS)}")
        if self.num_houses < 1 or self.start < 0:
            raise ConfigError(
                f"num_houses must be >= 1 and start >= 0, got {self.num_houses}, {self.start}"
            )
        if self.house.rules.body != self.bundle.body:
            raise ConfigError(
                f"house.rules.body={self.house.rules.body} differs from bundle.body="
                f"{self.bundle.body}: furniture would keep room for another agent than the "
                "bundle's grids are made for; set bundle.body.* only (conf/generate_houses.yaml "
                "gives the house the bundle's body)"
            )
        if not 0 <= self.shard < self.num_shards:
            raise ConfigError(
                f"shard must lie in 0..num_shards-1, got shard={self.shard}, num_shards={self.num_shards}"
            )


def bundle_name(split: str, index: int) -> str:
    return f"{split}_{index:05d}"


def split_dir(split: str, output: str = "", size: str = "large") -> Path:
    """Where a split's houses live: ``output``, else scenes/<split> (large houses, the default)
    or scenes/<split>_<size> (another size preset, so that sizes never share a folder)."""
    if output:
        return Path(output)
    return SCENES_DIR / (split if size == "large" else f"{split}_{size}")


OLD_BODY_FIELDS = {"agent_radius_m": "radius_m", "body_height_m": "height_m"}


def _current_form(house_config: dict | None) -> dict | None:
    """A manifest's house config in today's form: bundles written before the body was one
    record (``rules.body``) name its fields flat in ``rules``; the same values are the same
    config, so those bundles are kept, not refused."""
    rules = (house_config or {}).get("rules")
    if not isinstance(rules, dict) or "body" in rules:
        return house_config
    body = {new: rules[old] for old, new in OLD_BODY_FIELDS.items() if old in rules}
    if "success_distance_m" in rules:
        body["success_distance_m"] = rules["success_distance_m"]
    kept = {k: v for k, v in rules.items() if k not in (*OLD_BODY_FIELDS, "success_distance_m")}
    return {**house_config, "rules": {"body": body, **kept}}


def _is_complete(path: Path, house_cfg: HouseConfig) -> bool:
    """Whether ``path`` holds a complete bundle made with ``house_cfg`` (ConfigError if it was
    made with another: mixing two configs in one split folder would go unnoticed)."""
    try:
        bundle = load_bundle(path)
    except BundleError:
        return False
    made_with = _current_form(bundle.manifest.get("source", {}).get("house_config"))
    if made_with != json.loads(json.dumps(asdict(house_cfg))):
        raise ConfigError(
            f"{path} was generated with another house config; choose another output folder or "
            "delete the old bundles"
        )
    return True


def run(cfg: GenerateConfig) -> list[Path]:
    """Generate houses ``start .. start + num_houses - 1`` of ``cfg.split`` (this shard's share);
    returns all their bundle paths. Existing complete bundles are kept, not regenerated."""
    cfg.validate()
    out_dir = split_dir(cfg.split, cfg.output, cfg.house.size)
    out_dir.mkdir(parents=True, exist_ok=True)
    indices = [
        i for i in range(cfg.start, cfg.start + cfg.num_houses) if i % cfg.num_shards == cfg.shard
    ]
    library = FurnitureLibrary(cfg.coacd)
    paths, made = [], 0
    bar = tqdm(indices, desc=f"houses {cfg.split}", unit="house", disable=not cfg.progress)
    for index in bar:
        path = out_dir / bundle_name(cfg.split, index)
        for stale in out_dir.glob(f".{path.name}.*"):  # temp folders of an interrupted run
            shutil.rmtree(stale, ignore_errors=True)
        if not _is_complete(path, cfg.house):
            house = generate_house(split_seed(cfg.split, index), cfg.house, library)
            write_bundle(house_scene(house, path.name), path, replace(cfg.bundle, overwrite=True))
            made += 1
        paths.append(path)
        bar.set_postfix(new=made, kept=len(paths) - made)
    return paths
