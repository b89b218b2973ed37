"""The house-statistics report of ``tools/house_stats.py``: tables, JSON and plots."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mjnav.categories import TARGET_CATEGORIES
from mjnav.errors import ConfigError
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.generate import split_dir
from mjnav.scene.house import SPLITS, HouseConfig, generate_house, split_seed
from mjnav.scene.stats import (
    category_frequency,
    classes_per_house,
    co_occurrence,
    describe,
    house_summary,
    near_fraction,
    presence_by_room_type,
    room_type_given_category,
    size_distribution,
)

# Pairs whose co-occurrence the report always states (the priors L2M can learn).
KEY_PAIRS = (
    ("chair", "table"),
    ("cushion", "sofa"),
    ("chest_of_drawers", "bed"),
    ("tv_monitor", "cabinet"),
    ("stool", "counter"),
)


@dataclass
class HouseStatsConfig:
    """Schema of ``conf/house_stats.yaml``."""

    split: str = "train"
    input: str = ""  # bundles folder; empty: the split's folder for house_size
    house_size: str = "large"  # of the houses read or generated (mjnav.scene.house.SIZE_PRESETS)
    episodes: str = ""  # an episodes file: its shortest-route lengths are reported too
    num_houses: int = 100  # houses generated in memory when the folder holds no bundles
    output: str = "outputs/house_stats"
    near_m: float = 0.5


def load_summaries(cfg: HouseStatsConfig) -> tuple[list[dict], str]:
    """Manifests of the split's bundles, or in-memory houses of its first seeds if none exist."""
    if cfg.split not in SPLITS:
        raise ConfigError(f"split={cfg.split!r} is not one of {', '.join(SPLITS)}")
    folder = split_dir(cfg.split, cfg.input, cfg.house_size)
    manifests = sorted(folder.glob("*/manifest.json")) if folder.is_dir() else []
    if manifests:
        return [
            json.loads(p.read_text()) for p in manifests
        ], f"{len(manifests)} bundles in {folder}"
    library = FurnitureLibrary()
    houses = [
        house_summary(
            generate_house(split_seed(cfg.split, i), HouseConfig(size=cfg.house_size), library)
        )
        for i in tqdm(range(cfg.num_houses), desc=f"houses {cfg.split}", unit="house")
    ]
    return houses, f"{cfg.num_houses} houses of split {cfg.split} generated in memory"


def _markdown(presence: dict[str, dict[str, float]]) -> str:
    cats = sorted({c for d in presence.values() for c in d})
    lines = ["| room type | " + " | ".join(cats) + " |", "|---" * (len(cats) + 1) + "|"]
    for room_type, d in sorted(presence.items()):
        lines.append(f"| {room_type} | " + " | ".join(f"{d.get(c, 0):.2f}" for c in cats) + " |")
    return "\n".join(lines)


def _sizes_markdown(stats: dict) -> str:
    """Rooms, floor area, target instances (and route lengths) per house: median [p10, p90]."""
    s = stats["sizes"]
    rows = [("rooms per house", s["rooms"]), ("floor area (m²)", s["floor_area_m2"])]
    rows += [(f"{c} instances", d) for c, d in s["instances_per_house"].items()]
    rows += [(f"shortest route, {n} (m)", d) for n, d in stats.get("shortest_route_m", {}).items()]
    lines = ["| per house | median | 10th–90th percentile | min–max |", "|---|---|---|---|"]
    for name, d in rows:
        lines.append(
            f"| {name} | {d['median']:g} | {d['p10']:g}–{d['p90']:g} | {d['min']:g}–{d['max']:g} |"
        )
    return "\n".join(lines)


def _plots(presence: dict, cats: list[str], matrix: np.ndarray, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    room_types = sorted(presence)
    pcats = sorted({c for d in presence.values() for c in d})
    grid = np.array([[presence[t].get(c, 0.0) for c in pcats] for t in room_types])
    fig, axes = plt.subplots(1, 2, figsize=(18, 7))
    for ax, data, rows, cols, title in (
        (axes[0], grid, room_types, pcats, "P(category in room | room type)"),
        (
            axes[1],
            np.nan_to_num(matrix),
            cats,
            cats,
            "P(a column object within 0.5 m | row object)",
        ),
    ):
        im = ax.imshow(data, vmin=0, vmax=1, cmap="viridis")
        ax.set_xticks(range(len(cols)), cols, rotation=70, fontsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_title(title)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    fig.savefig(out / "house_stats.png", dpi=110)
    plt.close(fig)


def run(cfg: HouseStatsConfig) -> dict:
    """Compute the statistics, write ``stats.json``, ``stats.md`` and ``house_stats.png`` into
    ``cfg.output``; returns the statistics."""
    houses, source = load_summaries(cfg)
    presence = presence_by_room_type(houses)
    cats, matrix = co_occurrence(houses, cfg.near_m)
    stats = {
        "source": source,
        "presence_by_room_type": presence,
        "room_type_given_category": room_type_given_category(houses),
        "category_frequency": category_frequency(houses),
        "classes_per_house": {
            "median": float(np.median(classes_per_house(houses))),
            "min": int(min(classes_per_house(houses))),
        },
        "near": {f"{a}~{b}": near_fraction(houses, a, b, cfg.near_m) for a, b in KEY_PAIRS},
        "co_occurrence": {
            "categories": cats,
            "matrix": np.round(np.nan_to_num(matrix), 3).tolist(),
        },
        "sizes": size_distribution(houses, TARGET_CATEGORIES),
    }
    if cfg.episodes:
        from mjnav.task.episode import load_episodes

        eps = load_episodes(cfg.episodes)
        by_n: dict[int, list[float]] = {}
        for e in eps:
            by_n.setdefault(len(e.object_categories), []).append(e.info["geodesic_distance"])
        stats["shortest_route_m"] = {f"N={n}": describe(v) for n, v in sorted(by_n.items())}
    out = Path(cfg.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(stats, indent=1))
    near = "\n".join(f"- {k}: {v:.2f}" for k, v in stats["near"].items())
    text = (
        f"# House statistics ({source})\n\n{_sizes_markdown(stats)}\n\n{_markdown(presence)}\n\n"
        f"Within {cfg.near_m} m:\n{near}\n"
    )
    (out / "stats.md").write_text(text)
    _plots(presence, cats, matrix, out)
    stats["report"] = text
    return stats
