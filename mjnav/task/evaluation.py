"""mjnav's side of a navigation evaluation: the episodes and the folder of their houses, and
the simulator's parts the protocol (``policy.evaluation.Simulator``) is built from — importable
callables only, so that worker processes and cluster jobs can unpickle them by name."""

from __future__ import annotations

import functools
from pathlib import Path

from mjnav.errors import ConfigError
from mjnav.scene.generate import split_dir
from mjnav.scene.preview import category_palette
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.task.episode import Episode, load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.generate import run as generate_episodes
from mjnav.task.tracker import TaskConfig, open_house, tracker_for


def episodes_and_scenes(
    episodes: str, generate: EpisodesConfig, scenes_dir: str = ""
) -> tuple[list[Episode], Path]:
    """The episodes of the file ``episodes`` (empty: ``generate``'s set, generated once and
    cached) and the folder of their houses (``scenes_dir``, else the split's), checked to hold
    every house the episodes name."""
    path = Path(episodes) if episodes else generate_episodes(generate)
    eps = load_episodes(path)
    scenes = Path(scenes_dir) if scenes_dir else generate.scenes_folder()
    if episodes and not scenes_dir and eps:
        scenes = split_dir(eps[0].scene_id.rsplit("_", 1)[0], "", generate.house_size)
    missing = sorted(
        {e.scene_id for e in eps if not (scenes / e.scene_id / "manifest.json").exists()}
    )
    if missing:
        raise ConfigError(
            f"{path}: scenes {', '.join(missing[:5])} are not in {scenes}; generate them "
            "(tools/generate_houses.py) or set scenes_dir"
        )
    return eps, scenes


def simulator_parts(sim: SimConfig, task: TaskConfig, rgb: bool) -> dict:
    """Keyword arguments of ``policy.evaluation.Simulator``: batched envs (depth, labels and
    ``rgb`` when asked; observations as views — the engine consumes each step at once), house
    loading, task trackers, the camera height and the videos' palette."""
    modalities = ["depth", "semantic", *(["rgb"] if rgb else [])]
    sim = SimConfig(**{**vars(sim), "modalities": modalities})
    return {
        "make_env": functools.partial(MjNavVectorEnv, cfg=sim, copy=False),
        "open_house": open_house,
        "tracker": functools.partial(tracker_for, task=task),
        "camera_height_m": sim.agent.camera_height_m,
        "palette": category_palette(),
    }
