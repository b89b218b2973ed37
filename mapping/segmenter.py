"""A small RGB → 27-class segmentation network (the thesis and L2M segment RGB with a trained
network rather than reading the simulator's labels): ``segmentation=learned`` uses it,
``segmentation=gt`` the simulator's labels (the upper bound).

Trained on mjnav renders stored with ``rgb=true`` by ``tools/collect_map_data.py``.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.nn import functional as F

from mapping.checkpoint import load_model
from mapping.metrics import class_metrics, confusion
from mapping.models import UNet, UNetConfig, prepare_for_inference


@dataclass
class SegmenterConfig:
    """Schema of ``conf/train_segmenter.yaml``."""

    data: str = "outputs/map_data/train_rgb.h5"
    val_fraction: float = 0.1
    max_frames: int = 0  # train on this many random frames (0: all); validation is held out first
    model: UNetConfig = field(default_factory=lambda: UNetConfig(width=8))
    epochs: int = 10
    batch_size: int = 16
    lr: float = 5e-4
    seed: int = 0
    num_classes: int = 27
    progress: bool = True
    output: str = "outputs/segmenter"


class Segmenter(torch.nn.Module):
    """(B, H, W, 3) uint8 RGB → (B, C, H, W) logits."""

    def __init__(self, num_classes: int = 27, cfg: UNetConfig | None = None):
        super().__init__()
        self.net = UNet(3, num_classes, cfg or UNetConfig(width=8))

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        # contiguous: this torch build crashed in backward on the permuted (channels-last) view
        x = rgb.permute(0, 3, 1, 2).contiguous().float().div(255.0).unsqueeze(1)  # (B, 1, 3, H, W)
        return self.net(x)[:, 0]

    @torch.no_grad()
    def labels(self, rgb: torch.Tensor) -> torch.Tensor:
        return self.eval()(rgb).argmax(1)

    def for_inference(self) -> Segmenter:
        """In place, for online use: eval mode, BatchNorm folded into the convolutions,
        channels-last weights (see :meth:`mapping.models.Ensemble.for_inference`). The state
        dict changes, and with it the input cache's key: keep the loaded module for caches."""
        return prepare_for_inference(self)


def _frames(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    with h5py.File(path, "r") as f:
        if "rgb" not in f:
            raise ValueError(
                f"{path} has no RGB; collect it with tools/collect_map_data.py rgb=true"
            )
        rgb, sem = f["rgb"][:], f["semantic"][:]
    return rgb.reshape(-1, *rgb.shape[2:]), sem.reshape(-1, *sem.shape[2:])


def run(cfg: SegmenterConfig) -> dict:
    """Train the segmenter; writes segmenter.pt (with its config) and metrics.json."""
    rgb, sem = _frames(cfg.data)
    rng = np.random.default_rng(cfg.seed)
    order = rng.permutation(len(rgb))
    n_val = max(1, int(len(rgb) * cfg.val_fraction))
    val, train = order[:n_val], order[n_val:]
    if cfg.max_frames:
        train = train[: cfg.max_frames]
    torch.manual_seed(cfg.seed)
    model = Segmenter(cfg.num_classes, cfg.model)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    history = []
    out = Path(cfg.output)
    out.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    for epoch in range(cfg.epochs):
        model.train()
        rng.shuffle(train)
        losses = []
        starts = range(0, len(train), cfg.batch_size)
        for s in tqdm(
            starts, desc=f"segmenter epoch {epoch}", unit="batch", disable=not cfg.progress
        ):
            idx = np.sort(train[s : s + cfg.batch_size])
            logits = model(torch.from_numpy(rgb[idx]))
            loss = F.cross_entropy(logits, torch.from_numpy(sem[idx].astype(np.int64)))
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
        history.append(
            {
                "epoch": epoch,
                "train_loss": float(np.mean(losses)),
                **evaluate(model, rgb[val], sem[val], cfg.num_classes),
            }
        )
        # keep the epoch with the best held-out mean IoU (later epochs can get worse)
        if history[-1]["mean_iou"] >= max(h["mean_iou"] for h in history):
            tmp = out / f".segmenter.{os.getpid()}.pt"
            torch.save({"config": asdict(cfg), "model": model.state_dict(), "epoch": epoch}, tmp)
            os.replace(tmp, out / "segmenter.pt")
        (out / "metrics.json").write_text(json.dumps(history, indent=1))
    return max(history, key=lambda h: h["mean_iou"])


def evaluate(model: Segmenter, rgb: np.ndarray, sem: np.ndarray, num_classes: int) -> dict:
    cm = np.zeros((num_classes, num_classes), np.int64)
    for s in range(0, len(rgb), 32):
        pred = model.labels(torch.from_numpy(rgb[s : s + 32])).numpy()
        cm += confusion(pred, sem[s : s + 32].astype(np.int64), num_classes)
    m = class_metrics(cm)
    return {
        "pixel_accuracy": m["overall_accuracy"],
        "mean_iou": m["mean"]["iou"],
        "mean_f1": m["mean"]["f1"],
    }


def load_segmenter(path: str | Path) -> Segmenter:
    """The RGB segmenter of ``path``; CheckpointError names the file when it is not one."""
    build = lambda cfg: Segmenter(cfg["num_classes"], UNetConfig(**cfg["model"]))  # noqa: E731
    return load_model(path, build, "segmenter")
