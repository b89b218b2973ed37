"""Driving the agent through a scene to a video: RGB | depth | semantics | top-down path."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from mjnav.errors import ConfigError
from mjnav.geometry import ACTION_NAMES, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate
from mjnav.scene.loader import load_bundle
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.viz import depth_image, fit_height, semantic_image, top_down


@dataclass
class DriveConfig:
    """Schema of ``conf/drive.yaml``."""

    scene: str = ""  # a bundle folder; empty: the first default val house (generated if missing)
    steps: int = 200
    actions: list[str] = field(default_factory=list)  # names or ids; empty: a random walk
    seed: int = 0
    output: str = "outputs/drive/drive.mp4"
    fps: int = 8
    sim: SimConfig = field(
        default_factory=lambda: SimConfig(num_workers=0, modalities=["depth", "semantic", "rgb"])
    )


def parse_actions(actions: list) -> list[int]:
    """Action names (``move_forward``) or ids → ids; ConfigError names a bad one."""
    out = []
    for a in actions:
        if str(a).isdigit() and int(a) < len(ACTION_NAMES):
            out.append(int(a))
        elif str(a) in ACTION_NAMES:
            out.append(ACTION_NAMES.index(str(a)))
        else:
            raise ConfigError(f"unknown action {a!r}; use one of {', '.join(ACTION_NAMES)} or 0..3")
    return out


def random_walk(rng: np.random.Generator, collided: bool) -> int:
    """Mostly forward; after a collision, turn away."""
    if collided:
        return int(rng.choice([TURN_LEFT, TURN_RIGHT]))
    return int(rng.choice([MOVE_FORWARD, TURN_LEFT, TURN_RIGHT], p=[0.75, 0.125, 0.125]))


def run(cfg: DriveConfig) -> Path:
    """Drive, write the MP4, return its path."""
    scene = cfg.scene or str(generate(GenerateConfig(split="val", num_houses=1, progress=False))[0])
    bundle = load_bundle(scene)
    if "rgb" not in cfg.sim.modalities:
        cfg.sim.modalities = list(cfg.sim.modalities) + ["rgb"]
    plan = parse_actions(cfg.actions)
    steps = len(plan) if plan else cfg.steps
    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)
    env = MjNavVectorEnv([scene], cfg.sim)
    rng = np.random.default_rng(cfg.seed)
    writer = None
    try:
        obs, info = env.reset(seed=cfg.seed)
        path = [info["pose"][0].copy()]
        collided = False
        for t in tqdm(range(steps + 1), desc="drive", unit="step"):
            frame = _frame(bundle, obs, np.array(path), cfg.sim.agent.max_depth_m)
            if writer is None:
                writer = cv2.VideoWriter(
                    str(tmp),
                    cv2.VideoWriter_fourcc(*"mp4v"),
                    cfg.fps,
                    (frame.shape[1], frame.shape[0]),
                )
            writer.write(frame[..., ::-1])
            if t == steps:
                break
            action = plan[t] if plan else random_walk(rng, collided)
            obs, _, _, _, info = env.step(np.array([action]))
            collided = bool(info["collided"][0])
            path.append(info["pose"][0].copy())
    finally:
        env.close()
        if writer is not None:
            writer.release()
    tmp.replace(out)
    return out


def _frame(bundle, obs: dict, path: np.ndarray, max_depth_m: float) -> np.ndarray:
    rgb = obs["rgb"][0]
    h = rgb.shape[0]
    panels = [rgb, depth_image(obs["depth"][0], max_depth_m), semantic_image(obs["semantic"][0])]
    panels.append(fit_height(top_down(bundle, path[-1], path), h))
    return np.concatenate(panels, 1)
