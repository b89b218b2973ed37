"""Benchmark the mapping ensemble on this CPU; prints JSON.

    python tools/bench_mapping.py [threads=2]
    python tools/bench_mapping.py '+shipped={old: weights/l2m_baseline, new: weights/l2m_baseline_paths}'

Ensemble inference latency per step (n = 4, 64×64, with and without the LSTM) for one env and
per env with 16 envs batched, of the plain modules and of ``Ensemble.for_inference()`` (what
evaluation runs), training samples/s (windows of 10 steps, batch 12), peak memory,
the time to build one window's inputs (accumulated projections) from depth, and data-collection
frames/s (``tools/collect_map_data.py``'s loop: render, crop the ground truth, write HDF5) with
and without RGB. With ``shipped`` ({label: checkpoint folder}): the same latencies of each shipped
ensemble as loaded for evaluation, and training windows/s of its member architecture under its
stored optimiser settings, all in this one process (so old and new are compared like with like).
"""

from __future__ import annotations

import copy
import json
import resource
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import hydra
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.evaluate import load_ensemble
from mapping.losses import LossConfig, mapping_loss
from mapping.models import Ensemble, HierarchicalMapper, UNetConfig, count_parameters
from mapping.projection import ProjectionConfig, accumulated_projection
from mapping.train import load_member
from mjnav.cli import record_header, run_tool
from mjnav.datagen import CollectConfig
from mjnav.datagen import run as collect
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses


@dataclass
class BenchMappingConfig:
    threads: int = 2
    repeats: int = 20
    collect_houses: int = 1  # data collection: houses × 40 windows × 10 steps (0: skip)
    shipped: dict = field(default_factory=dict)  # {label: checkpoint folder} to compare


def _latency(ens: Ensemble, batch: int, repeats: int) -> float:
    x, y = torch.rand(batch, 1, 3, 64, 64), torch.rand(batch, 1, 27, 64, 64)
    ens.predict(x, y)
    t0 = time.perf_counter()
    for _ in range(repeats):
        ens.predict(x, y)
    return (time.perf_counter() - t0) / repeats


def _collect_rate(houses: int) -> dict:
    scenes = [
        str(p)
        for p in generate_houses(GenerateConfig(split="train", num_houses=houses, progress=False))
    ]
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rgb in (False, True):
            c = CollectConfig(scenes=scenes, windows_per_house=40, rgb=rgb, progress=False)
            c.output = f"{tmp}/rgb_{rgb}.h5"
            t0 = time.perf_counter()
            collect(c)
            frames = houses * c.windows_per_house * c.window
            rates[f"frames_per_s_rgb_{rgb}"] = round(frames / (time.perf_counter() - t0), 1)
    return rates


def _train_rate(model: torch.nn.Module, stored: dict, steps: int = 3) -> float:
    """Training windows/s of one member (batch 12 windows of 10 steps) with its optimiser."""
    lr = float(stored.get("lr", 2e-4))
    betas = tuple(stored.get("betas", (0.9, 0.999)))
    opt = torch.optim.Adam(model.parameters(), lr=lr, betas=betas)
    x, y = torch.rand(12, 10, 3, 64, 64), torch.rand(12, 10, 27, 64, 64)
    to, ts = torch.randint(0, 3, (12, 10, 64, 64)), torch.randint(0, 27, (12, 10, 64, 64))
    loss_cfg = LossConfig(**stored.get("loss", {}))
    model.train()
    t0 = time.perf_counter()
    for _ in range(steps):
        o, s, _ = model(x, y)
        loss = mapping_loss(o, s, to, ts, loss_cfg)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    return 12 * steps / (time.perf_counter() - t0)


def bench_shipped(cfg: BenchMappingConfig) -> dict:
    """Latency and training throughput of each shipped ensemble in ``cfg.shipped``."""
    out = {}
    for label, folder in cfg.shipped.items():
        ens = load_ensemble(folder)
        member = load_member(sorted(Path(folder).glob("member*.pt"))[0])
        stored = member.stored_config
        out[label] = {
            "checkpoints": str(folder),
            "model": stored.get("model", {}),
            "parameters": count_parameters(ens),
            "ms_per_step_1_env": round(_latency(ens, 1, cfg.repeats) * 1e3, 2),
            "ms_per_env_16_batched": round(
                _latency(ens, 16, max(3, cfg.repeats // 4)) / 16 * 1e3, 2
            ),
            "training_windows_per_s": round(_train_rate(member, stored), 2),
        }
    return out


def run(cfg: BenchMappingConfig) -> dict:
    torch.set_num_threads(cfg.threads)
    out: dict = {**record_header(), "threads": cfg.threads}
    if cfg.shipped:
        out["shipped"] = bench_shipped(cfg)
    for lstm in (False, True):
        ens = Ensemble(4, cfg=UNetConfig(lstm=lstm)).eval()
        row = {"parameters": count_parameters(ens)}
        # plain: the trained modules as they are; for_inference: what evaluation runs
        # (BatchNorm folded, channels-last), measured in the same process
        for name, model in (("plain", copy.deepcopy(ens)), ("for_inference", ens.for_inference())):
            one = _latency(model, 1, cfg.repeats)
            sixteen = _latency(model, 16, max(3, cfg.repeats // 4))
            row[name] = {
                "ms_per_step_1_env": round(one * 1e3, 2),
                "ms_per_env_16_batched": round(sixteen / 16 * 1e3, 2),
            }
        out[f"inference_lstm_{lstm}"] = row
    model = HierarchicalMapper(cfg=UNetConfig(lstm=True))
    out["training"] = {  # Adam at the thesis's lr 2e-4, the default losses
        "windows_per_s": round(_train_rate(model, {}), 2),
        "member_parameters": count_parameters(model),
    }
    depth = torch.rand(1, 10, 128, 128) * 4 + 0.5
    K = torch.tensor([[77.7, 0, 64], [0, 77.7, 64], [0, 0, 1.0]])
    labels = torch.randint(0, 27, (1, 10, 128, 128))
    poses = torch.cumsum(torch.rand(1, 10, 3) * 0.1, 1)
    t0 = time.perf_counter()
    accumulated_projection(depth, K, labels, poses, ProjectionConfig())
    out["window_inputs_s"] = round(time.perf_counter() - t0, 3)
    if cfg.collect_houses:
        out["data_collection"] = _collect_rate(cfg.collect_houses)
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


ConfigStore.instance().store(name="bench_mapping_schema", node=BenchMappingConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_mapping")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
