"""How much a segmenter's input size alone costs each class (prints JSON): semantic frames of
the default val houses, rendered along random walks at the agent's resolution, each class's
IoU when the labels are seen at ``sizes``² (:func:`mapping.segmenter.resolution_ceiling`).

    MUJOCO_GL=egl python tools/bench_label_resolution.py [frames=600] [sizes=[32,64,96,128]]
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
import numpy as np  # noqa: E402
from hydra.core.config_store import ConfigStore  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from mapping.segmenter import resolution_ceiling  # noqa: E402
from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES, TARGET_CATEGORIES  # noqa: E402
from mjnav.cli import record_header, run_tool  # noqa: E402
from mjnav.scene.generate import GenerateConfig  # noqa: E402
from mjnav.scene.generate import run as generate  # noqa: E402
from mjnav.sim.envs import SimConfig  # noqa: E402
from mjnav.sim.vector import MjNavVectorEnv  # noqa: E402


@dataclass
class BenchLabelResolutionConfig:
    frames: int = 600  # in all, spread over the houses
    houses: int = 10  # the first default val houses
    sizes: list[int] = field(default_factory=lambda: [32, 64, 96, 128])
    every: int = 5  # keep every this many steps of the walk (less alike frames)
    seed: int = 0


def frames(cfg: BenchLabelResolutionConfig) -> np.ndarray:
    """(N, H, W) semantic frames of random walks, one agent per house."""
    scenes = [str(p) for p in generate(GenerateConfig(split="val", num_houses=cfg.houses))]
    env = MjNavVectorEnv(scenes, SimConfig(num_workers=0, modalities=["depth", "semantic"]))
    rng, out = np.random.default_rng(cfg.seed), []
    try:
        obs, info = env.reset(seed=cfg.seed)
        step = 0
        while len(out) * len(scenes) < cfg.frames:
            actions = rng.choice([1, 1, 1, 1, 2, 3], size=len(scenes))
            actions = np.where(info["collided"], rng.choice([2, 3], size=len(scenes)), actions)
            obs, _, _, _, info = env.step(actions)
            step += 1
            if step % cfg.every == 0:
                out.append(np.asarray(obs["semantic"]))
    finally:
        env.close()
    return np.concatenate(out)[: cfg.frames]


def run(cfg: BenchLabelResolutionConfig) -> dict:
    labels = frames(cfg)
    res: dict = {
        **record_header(),
        "frames": int(len(labels)),
        "frame_size": list(labels.shape[1:]),
    }
    counts = np.bincount(labels.ravel(), minlength=NUM_CATEGORIES)
    res["pixels"] = {c: int(counts[CATEGORY_ID[c]]) for c in TARGET_CATEGORIES}
    for size in cfg.sizes:
        iou = resolution_ceiling(labels, size, NUM_CATEGORIES)
        res[f"iou_at_{size}"] = {c: round(iou[c], 3) for c in TARGET_CATEGORIES if c in iou}
        res[f"iou_at_{size}"]["mean_present"] = round(float(np.mean(list(iou.values()))), 3)
    return res


ConfigStore.instance().store(name="bench_label_resolution_schema", node=BenchLabelResolutionConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_label_resolution")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
