"""A small RGB → 27-class segmentation network (the thesis and L2M segment RGB with a trained
network rather than reading the simulator's labels): ``segmentation=learned`` uses it,
``segmentation=gt`` the simulator's labels (the upper bound).

Trained on mjnav renders stored with ``rgb=true`` by ``tools/collect_map_data.py``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.nn import functional as F

from mapping.checkpoint import load_model, save_checkpoint
from mapping.metrics import class_metrics, confusion
from mapping.models import UNet, UNetConfig, prepare_for_inference
from mapping.schedule import cosine_factor
from mjnav.categories import CATEGORIES, VOID
from mjnav.files import OutputLock


@dataclass
class SegmenterConfig:
    """Schema of ``conf/train_segmenter.yaml``."""

    data: str = "outputs/map_data/train_rgb.h5"
    val_data: str = ""  # frames of houses never trained on; empty: hold out val_fraction
    val_fraction: float = 0.1
    val_frames: int = 3000  # at most this many validation frames (whole windows, seeded)
    max_frames: int = 0  # train on the frames of random windows up to this many (0: all)
    model: UNetConfig = field(default_factory=lambda: UNetConfig(width=8))
    input_size: int = 0  # the network sees RGB resized to this (0: as rendered); logits come
    #                      back at the rendered size (bilinear), so callers see no difference
    epochs: int = 10
    batch_size: int = 16
    lr: float = 5e-4
    schedule: str = "cosine"  # cosine (with warm-up) | constant
    warmup_steps: int = 200
    augment: bool = True  # horizontal flips, brightness / contrast / colour-gain jitter
    class_weights: str = "sqrt_inverse"  # sqrt_inverse (of the training pixel share) | none
    max_minutes: float = 0.0  # stop (checkpointed, resumable) after this long; 0: no limit
    # a segmenter checkpoint (e.g. weights/segmenter_paths.pt) to start from, of this model
    # config and input size; the schedule (warm-up, cosine) starts again. A run resumed from
    # its last.pt ignores it.
    init: str = ""
    num_threads: int = 0
    seed: int = 0
    num_classes: int = 27
    progress: bool = True
    device: str = "auto"
    output: str = "outputs/segmenter"


class Segmenter(torch.nn.Module):
    """(B, H, W, 3) uint8 RGB → (B, C, H, W) logits (computed at ``input_size`` when set).
    ``min_confidence`` > 0: :meth:`labels` leaves a pixel ``void`` where the softmax's largest
    probability is below it (the segmenter is unsure what it sees)."""

    def __init__(
        self,
        num_classes: int = 27,
        cfg: UNetConfig | None = None,
        input_size: int = 0,
        min_confidence: float = 0.0,
    ):
        super().__init__()
        self.net = UNet(3, num_classes, cfg or UNetConfig(width=8))
        self.input_size = input_size
        self.min_confidence = check_confidence(min_confidence)

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        # contiguous: this torch build crashed in backward on the permuted (channels-last) view
        x = rgb.permute(0, 3, 1, 2).contiguous().float().div(255.0)
        size = x.shape[-2:]
        if self.input_size and tuple(size) != (self.input_size, self.input_size):
            x = F.interpolate(x, size=(self.input_size,) * 2, mode="area")
        # (B, 1, 3, H, W) in, one time step; float32 out (also under bf16 autocast)
        logits = self.net(x.unsqueeze(1))[:, 0].float()
        if logits.shape[-2:] != size:
            logits = F.interpolate(logits, size=size, mode="bilinear", align_corners=False)
        return logits

    @torch.no_grad()
    def labels(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, H, W) category ids: the most likely class of each pixel, ``void`` where its
        probability is below ``min_confidence``."""
        logits = self.eval()(rgb)
        # max's indices: the first maximum, as argmax gives, 1.7–3× faster over the channels here
        top = logits.max(1)
        if not self.min_confidence:
            return top.indices
        # softmax's largest value is 1 / Σ exp(l − max): below τ where that sum exceeds 1 / τ
        unsure = (logits - top.values.unsqueeze(1)).exp().sum(1) > 1.0 / self.min_confidence
        return top.indices.masked_fill(unsure, VOID)

    def for_inference(self) -> Segmenter:
        """In place, for online use: eval mode, BatchNorm folded into the convolutions,
        channels-last weights (see :meth:`mapping.models.Ensemble.for_inference`). The state
        dict changes, and with it the input cache's key: keep the loaded module for caches."""
        return prepare_for_inference(self)


def read_windows(
    path: str | Path, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The RGB and labels of whole windows of ``path`` (random ones, read in file order, up to
    ``n`` frames; 0: all), as frames; and the windows' indices."""
    if not Path(path).is_file():
        raise FileNotFoundError(
            f"{path} not found: collect it with tools/collect_map_data.py rgb=true output={path}"
        )
    with h5py.File(path, "r") as f:
        if "rgb" not in f:
            raise ValueError(
                f"{path} has no RGB; collect it with tools/collect_map_data.py rgb=true"
            )
        windows, t = f["rgb"].shape[:2]
        k = windows if not n else min(windows, max(1, n // t))
        pick = np.sort(rng.choice(windows, k, replace=False))
        rgb = np.concatenate([f["rgb"][a : a + 1] for a in pick]) if k < windows else f["rgb"][:]
        sem = (
            np.concatenate([f["semantic"][a : a + 1] for a in pick])
            if k < windows
            else f["semantic"][:]
        )
    return rgb.reshape(-1, *rgb.shape[2:]), sem.reshape(-1, *sem.shape[2:]), pick


def _split(cfg: SegmenterConfig, rng: np.random.Generator):
    """(train rgb, train labels, val rgb, val labels): validation on ``val_data``'s houses, or
    on held-out windows of ``data``."""
    if cfg.val_data:
        rgb, sem, _ = read_windows(cfg.data, cfg.max_frames, rng)
        vr, vs, _ = read_windows(cfg.val_data, cfg.val_frames, rng)
        return rgb, sem, vr, vs
    rgb, sem, _ = read_windows(cfg.data, 0, rng)
    order = rng.permutation(len(rgb))
    n_val = min(max(1, int(len(rgb) * cfg.val_fraction)), cfg.val_frames or len(rgb))
    val, train = order[:n_val], order[n_val:]
    if cfg.max_frames:
        train = train[: cfg.max_frames]
    return rgb[train], sem[train], rgb[val], sem[val]


def _augment(rgb: torch.Tensor, sem: torch.Tensor, g: torch.Generator):
    """Random horizontal flips, and per-image brightness, contrast and colour gains."""
    b = len(rgb)
    flip = torch.rand(b, generator=g) < 0.5
    rgb, sem = rgb.clone(), sem.clone()
    rgb[flip], sem[flip] = rgb[flip].flip(2), sem[flip].flip(2)
    x = rgb.float()
    mean = x.mean((1, 2, 3), keepdim=True)
    contrast = 0.8 + 0.4 * torch.rand(b, 1, 1, 1, generator=g)
    gain = (0.8 + 0.4 * torch.rand(b, 1, 1, 1, generator=g)) * (
        0.95 + 0.1 * torch.rand(b, 1, 1, 3, generator=g)
    )
    x = ((x - mean) * contrast + mean) * gain
    return x.clamp(0, 255).round().to(torch.uint8), sem


def class_weight_vector(sem: np.ndarray, num_classes: int, kind: str) -> torch.Tensor | None:
    """Cross-entropy weights ∝ 1/√(pixel share), mean 1 over the classes present, capped at 10×
    the smallest (``sqrt_inverse``); None for ``none``."""
    if kind == "none":
        return None
    if kind != "sqrt_inverse":
        raise ValueError(f"class_weights={kind!r}: use sqrt_inverse or none")
    counts = np.bincount(sem.ravel(), minlength=num_classes).astype(float)
    present = counts > 0
    w = np.zeros(num_classes)
    w[present] = 1.0 / np.sqrt(counts[present] / counts.sum())
    w[present] = np.minimum(w[present], 10 * w[present].min())
    w[present] /= w[present].mean()
    return torch.tensor(w, dtype=torch.float32)


def _lr_at(step: int, total: int, cfg: SegmenterConfig) -> float:
    if cfg.schedule == "constant":
        return cfg.lr
    if cfg.schedule != "cosine":
        raise ValueError(f"schedule={cfg.schedule!r}: use cosine or constant")
    return cfg.lr * cosine_factor(step, total, cfg.warmup_steps)


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def run(cfg: SegmenterConfig) -> dict:
    """:func:`train` into ``cfg.output``, which the run holds while it trains (a second run on
    it refuses: mjnav.files.OutputLock)."""
    with OutputLock(cfg.output, "train_segmenter"):
        return train(cfg)


def _train_epoch(
    model: Segmenter,
    opt,
    rgb: np.ndarray,
    sem: np.ndarray,
    weights,
    g: torch.Generator,
    epoch: int,
    step: int,
    total: int,
    cfg: SegmenterConfig,
    device,
) -> tuple[list[float], int]:
    """One epoch over the training frames in a seeded order; (the batches' losses, steps so far)."""
    from tqdm import tqdm

    model.train()
    order = np.random.default_rng([cfg.seed, epoch]).permutation(len(rgb))
    losses = []
    for s in tqdm(
        range(0, len(order), cfg.batch_size),
        desc=f"segmenter epoch {epoch}",
        unit="batch",
        disable=not cfg.progress,
    ):
        idx = np.sort(order[s : s + cfg.batch_size])
        x, y = torch.from_numpy(rgb[idx]), torch.from_numpy(sem[idx].astype(np.int64))
        if cfg.augment:
            x, y = _augment(x, y, g)
        for group in opt.param_groups:
            group["lr"] = _lr_at(step, total, cfg)
        losses.append(_step(model, opt, x.to(device), y.to(device), weights))
        step += 1
    return losses, step


def _write_epoch(
    out: Path, cfg: SegmenterConfig, model: Segmenter, opt, epoch: int, step: int, history: list
) -> None:
    """segmenter.pt when the epoch is the best so far, last.pt and metrics.json."""
    # keep the epoch with the best held-out mean IoU (later epochs can get worse)
    if history[-1]["mean_iou"] >= max(h["mean_iou"] for h in history):
        _save(
            out / "segmenter.pt",
            {"config": asdict(cfg), "model": model.state_dict(), "epoch": epoch},
        )
    _save(
        out / "last.pt",
        {
            "config": asdict(cfg),
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "epoch": epoch,
            "step": step,
            "history": history,
        },
    )
    (out / "metrics.json").write_text(json.dumps(history, indent=1))


def train(cfg: SegmenterConfig) -> dict:
    """Train (or resume) the segmenter; writes segmenter.pt (the best epoch by validation mean
    IoU, with its config), last.pt (to resume: weights, optimiser, epoch, history) and
    metrics.json (per epoch: loss, pixel accuracy, mean IoU / F1, per-class IoU)."""
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    device = _device(cfg.device)
    rng = np.random.default_rng(cfg.seed)
    rgb, sem, val_rgb, val_sem = _split(cfg, rng)
    torch.manual_seed(cfg.seed)
    model = Segmenter(cfg.num_classes, cfg.model, cfg.input_size).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    weights = class_weight_vector(sem, cfg.num_classes, cfg.class_weights)
    weights = None if weights is None else weights.to(device)
    out = Path(cfg.output)
    out.mkdir(parents=True, exist_ok=True)
    history, start, step = _resume(out / "last.pt", cfg, model, opt, device)
    if cfg.init and not history:
        model.load_state_dict(_initial_weights(cfg))
    per_epoch = -(-len(rgb) // cfg.batch_size)
    total = per_epoch * cfg.epochs
    g = torch.Generator().manual_seed(cfg.seed)
    t0 = time.monotonic()
    for epoch in range(start, cfg.epochs):
        losses, step = _train_epoch(
            model, opt, rgb, sem, weights, g, epoch, step, total, cfg, device
        )
        history.append(
            {
                "epoch": epoch,
                "train_loss": float(np.mean(losses)),
                "frames": len(rgb),
                "minutes": (time.monotonic() - t0) / 60,
                **evaluate(model, val_rgb, val_sem, cfg.num_classes, device),
            }
        )
        _write_epoch(out, cfg, model, opt, epoch, step, history)
        if cfg.max_minutes and (time.monotonic() - t0) / 60 >= cfg.max_minutes:
            break
    return max(history, key=lambda h: h["mean_iou"])


def _model_of(config: dict) -> dict:
    """What must match for weights to fit a run: the model config (today's fields, so a
    config stored before a field was added still compares), input size and class count."""
    return {
        "model": asdict(UNetConfig(**config["model"])),
        "input_size": config.get("input_size", 0),
        "num_classes": config["num_classes"],
    }


def _initial_weights(cfg: SegmenterConfig) -> dict:
    """The weights of ``cfg.init``, refused (naming the file and the fix) when its model
    config, input size or class count differs from this run's."""
    init = load_segmenter(cfg.init)
    theirs, ours = _model_of(init.stored_config), _model_of(asdict(cfg))
    if theirs != ours:
        raise ValueError(
            f"init={cfg.init} holds a segmenter of {theirs}, this run {ours}; set model.*, "
            "input_size and num_classes to match, or drop init"
        )
    return init.state_dict()


def _resume(last_path: Path, cfg: SegmenterConfig, model, opt, device) -> tuple[list, int, int]:
    """(history, first epoch, optimiser steps) of a resumed run (``last.pt``), or a new one's;
    refuses a ``last.pt`` of another model config."""
    if not last_path.exists():
        return [], 0, 0
    from mapping.checkpoint import load_checkpoint

    blob = load_checkpoint(last_path, ("config", "model", "optimizer", "epoch"), device)
    if _model_of(blob["config"]) != _model_of(asdict(cfg)):
        raise ValueError(
            f"{last_path} holds a model of config {_model_of(blob['config'])}; use another output"
        )
    model.load_state_dict(blob["model"])
    opt.load_state_dict(blob["optimizer"])
    return blob["history"], blob["epoch"] + 1, blob["step"]


def _step(model, opt, x: torch.Tensor, y: torch.Tensor, weights) -> float:
    """One optimiser step of class-weighted cross-entropy; the batch's loss."""
    loss = F.cross_entropy(model(x), y, weight=weights)
    opt.zero_grad()
    loss.backward()
    opt.step()
    return float(loss.detach())


def _save(path: Path, blob: dict) -> None:
    save_checkpoint(blob, path)


def evaluate(
    model: Segmenter, rgb: np.ndarray, sem: np.ndarray, num_classes: int, device=None
) -> dict:
    """Pixel accuracy, mean IoU / F1 over the classes present, and per-class IoU (by name)."""
    cm = np.zeros((num_classes, num_classes), np.int64)
    device = device or torch.device("cpu")
    for s in range(0, len(rgb), 32):
        pred = model.labels(torch.from_numpy(rgb[s : s + 32]).to(device)).cpu().numpy()
        cm += confusion(pred, sem[s : s + 32].astype(np.int64), num_classes)
    m = class_metrics(cm)
    names = CATEGORIES if num_classes == len(CATEGORIES) else [str(i) for i in range(num_classes)]
    return {
        "pixel_accuracy": m["overall_accuracy"],
        "mean_iou": m["mean"]["iou"],
        "mean_f1": m["mean"]["f1"],
        "per_class_iou": {
            names[i]: v for i, v in enumerate(m["per_class"]["iou"]) if v is not None
        },
        "pixels": {names[i]: int(n) for i, n in enumerate(cm.sum(1)) if n},
    }


def check_confidence(value: float) -> float:
    """A segmenter's ``min_confidence``: a probability in [0, 1) (0: every pixel labelled)."""
    if not 0.0 <= value < 1.0:
        raise ValueError(
            f"segmenter_min_confidence={value}: use a probability in [0, 1) (0: no pixel left "
            "void; 0.9: pixels whose most likely class has less than 90 % are void)"
        )
    return float(value)


def load_segmenter(path: str | Path, min_confidence: float = 0.0) -> Segmenter:
    """The RGB segmenter of ``path`` (labelling ``void`` below ``min_confidence``, see
    :class:`Segmenter`); CheckpointError names the file when it is not one."""
    build = lambda cfg: Segmenter(  # noqa: E731
        cfg["num_classes"], UNetConfig(**cfg["model"]), cfg.get("input_size", 0), min_confidence
    )
    return load_model(path, build, "segmenter")


def resolution_ceiling(labels: np.ndarray, size: int, num_classes: int) -> dict[str, float]:
    """Per-class IoU (by name; classes present) of the labels (N, H, W) seen at ``size``²: the
    majority label of each cell of the coarse grid (area-averaged one-hot), upsampled back
    (nearest) — what a segmenter whose input and output are ``size``² could reach at best with
    per-cell labels (its bilinear logits recover a little more at edges)."""
    cm = np.zeros((num_classes, num_classes), np.int64)
    for s in range(0, len(labels), 32):
        y = torch.from_numpy(labels[s : s + 32].astype(np.int64))
        one_hot = F.one_hot(y, num_classes).permute(0, 3, 1, 2).float()
        coarse = F.interpolate(one_hot, size=(size, size), mode="area").argmax(1, keepdim=True)
        back = F.interpolate(coarse.float(), size=y.shape[-2:], mode="nearest")[:, 0].long()
        cm += confusion(back.numpy(), y.numpy(), num_classes)
    names = CATEGORIES if num_classes == len(CATEGORIES) else [str(i) for i in range(num_classes)]
    iou = class_metrics(cm)["per_class"]["iou"]
    return {names[i]: float(v) for i, v in enumerate(iou) if v is not None}
