"""Episodes of the multi-object task in a Habitat-like ``json.gz`` format."""

from __future__ import annotations

import gzip
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mjnav.errors import MjnavError
from mjnav.files import atomic_path

# 2: ``info.geodesic_distance`` is the exact shortest walkable route (mjnav.task.routes), with its
#    waypoints in ``info.shortest_path``; version 1 (no field) measured it set to set, a lower bound
EPISODE_FORMAT_VERSION = 2


class EpisodeFileError(MjnavError, ValueError):
    """An episodes file that cannot be read."""


@dataclass
class Episode:
    """One episode: a scene, a start pose and N distinct target categories (any order).

    start_position: [x, y, z] m; start_rotation: quaternion [w, x, y, z] about z (MuJoCo's order);
    goals: category → [{object_id, position}]; info: geodesic_distance (the shortest route d, m),
    best_order, best_instances, shortest_path (its waypoints [x, y], m: the start, every turn
    and the cell where each category is reached), start_yaw.
    """

    episode_id: str
    scene_id: str
    start_position: list[float]
    start_rotation: list[float]
    object_categories: list[str]
    goals: dict[str, list[dict]]
    info: dict = field(default_factory=dict)

    @property
    def start_yaw(self) -> float:
        return float(self.info["start_yaw"])


def save_episodes(episodes: list[Episode], path: str | Path, extra: dict | None = None) -> Path:
    """Write ``{"format_version", "episodes": [...]}`` (+ ``extra``) as gzipped JSON, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp, gzip.open(tmp, "wt", encoding="utf-8") as f:
        data = {"format_version": EPISODE_FORMAT_VERSION, **(extra or {})}
        json.dump({**data, "episodes": [asdict(e) for e in episodes]}, f)
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """Read an episodes file; EpisodeFileError names the file and what is wrong (an older
    format version included: its routes were measured differently)."""
    path = Path(path)
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
        version = data.get("format_version", 1)
        if version != EPISODE_FORMAT_VERSION:
            raise EpisodeFileError(
                f"episodes file {path} has format version {version}; this mjnav reads version "
                f"{EPISODE_FORMAT_VERSION} (exact shortest routes; version 1 stored a lower bound). "
                f"Regenerate it with tools/generate_episodes.py (delete {path.parent} first if "
                "it is a generated episodes folder)"
            )
        return [Episode(**e) for e in data["episodes"]]
    except FileNotFoundError:
        raise EpisodeFileError(
            f"episodes file {path} does not exist; make it with tools/generate_episodes.py"
        ) from None
    except (OSError, EOFError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise EpisodeFileError(
            f"episodes file {path} is unreadable or not an episodes file ({type(e).__name__}: {e}); regenerate it"
        ) from None
