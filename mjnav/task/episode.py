"""Episodes of the multi-object task in a Habitat-like ``json.gz`` format."""

from __future__ import annotations

import gzip
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mjnav.errors import MjnavError


class EpisodeFileError(MjnavError, ValueError):
    """An episodes file that cannot be read."""


@dataclass
class Episode:
    """One episode: a scene, a start pose and N distinct target categories (any order).

    start_position: [x, y, z] m; start_rotation: quaternion [w, x, y, z] about z (MuJoCo's order);
    goals: category → [{object_id, position}]; info: geodesic_distance (the shortest route d, m),
    best_order, best_instances, start_yaw.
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
    """Write ``{"episodes": [...]}`` (+ ``extra``) as gzipped JSON, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with gzip.open(tmp, "wt", encoding="utf-8") as f:
        json.dump({"episodes": [asdict(e) for e in episodes], **(extra or {})}, f)
    os.replace(tmp, path)
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """Read an episodes file; EpisodeFileError names the file and what is wrong."""
    path = Path(path)
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
        return [Episode(**e) for e in data["episodes"]]
    except FileNotFoundError:
        raise EpisodeFileError(
            f"episodes file {path} does not exist; make it with tools/generate_episodes.py"
        ) from None
    except (OSError, EOFError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise EpisodeFileError(
            f"episodes file {path} is unreadable or not an episodes file ({type(e).__name__}: {e}); regenerate it"
        ) from None
