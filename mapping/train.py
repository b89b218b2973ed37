"""Training the L2M ensemble (thesis table A.2: Adam, lr 2e-4 decayed ×0.99 per epoch, batch 12,
windows of 10 steps, 64×64 crops). Members are trained independently (their own seeds); each
epoch ends with validation and a checkpoint that stores the config with the weights, so an
interrupted run resumes where it stopped. Metrics go to ``metrics.jsonl`` per run.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from mapping.checkpoint import load_checkpoint, load_model, save_checkpoint
from mapping.dataset import MapWindows, check_file, input_cache
from mapping.losses import LossConfig, mapping_loss
from mapping.metrics import class_metrics, confusion, l2m_metrics
from mapping.models import HierarchicalMapper, UNetConfig
from mapping.schedule import cosine_factor
from mjnav.files import OutputLock


class TrainingError(ValueError):
    """Training cannot go on: NaN loss, a checkpoint of another config, no data."""


@dataclass
class TrainConfig:
    """Schema of ``conf/train_mapper.yaml``."""

    data: str = "outputs/map_data/train.h5"
    val_data: str = ""  # empty: hold out ``val_fraction`` of the windows
    segmentation: str = "gt"  # gt: the simulator's labels; learned: ``segmenter`` on the RGB
    segmenter: str = "outputs/segmenter/segmenter.pt"
    val_fraction: float = 0.1
    ensemble: int = 4
    members: list[int] = field(default_factory=list)  # train only these members (sweeps)
    model: UNetConfig = field(default_factory=UNetConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    epochs: int = 40
    batch_size: int = 12
    lr: float = 2e-4
    lr_decay: float = 0.99  # schedule=exponential: ×lr_decay per epoch (thesis table A.2)
    betas: list[float] = field(default_factory=lambda: [0.9, 0.999])  # L2M: (0.5, 0.999)
    schedule: str = "exponential"  # exponential | cosine (per step, after warmup_steps)
    warmup_steps: int = 0
    max_minutes: float = 0.0  # time limit for the whole run (split over the members left); 0: none
    # stop each member after this many optimiser steps in all (counted across resumed runs,
    # from its ``init=`` weights on); the schedule still spans epochs × batches, so a capped
    # run takes the learning rates an uncapped one takes at those steps. 0: no limit
    max_steps: int = 0
    amp: bool = True  # bfloat16 autocast on CUDA (ignored on CPU)
    seed: int = 0
    max_batches_per_epoch: int = 0  # 0: the whole dataset
    num_threads: int = 0  # torch threads; 0: leave torch's default
    loader_workers: int = 0
    cache: bool = True  # project each window once into <data>.cache/ (uint8) and train from it
    # accumulate the steps a file stores before each window (collect_map_data history=true,
    # L2M's inputs); false: the window's own views only (an ablation). No effect on other files
    history: bool = True
    # only build the input caches of data and val_data, then stop: several such processes at
    # once share the work (tools/train_gpu.sh starts one per core before training)
    cache_only: bool = False
    progress: bool = True
    device: str = "auto"
    output: str = "outputs/mapper"
    init: str = ""  # a folder of member*.pt (e.g. weights/l2m_best): start from those weights
    # train only the parameters whose names start with one of these (e.g. [occupancy_gain,
    # semantic_gain]: the observed skip on top of frozen ``init`` weights); the rest of the
    # network then runs as at inference (batch-norm statistics fixed). Empty: all.
    trainable: list[str] = field(default_factory=list)


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def segmenter_for(segmentation: str, path: str, min_confidence: float = 0.0):
    """None for ``gt``; the trained segmenter for ``learned`` (``min_confidence``: see
    :class:`mapping.segmenter.Segmenter`)."""
    if segmentation == "gt":
        return None
    if segmentation != "learned":
        raise TrainingError(f"segmentation={segmentation!r}: use gt or learned")
    from mapping.segmenter import load_segmenter

    if not Path(path).exists():
        raise TrainingError(
            f"segmentation=learned needs {path}; train it with tools/train_segmenter.py"
        )
    return load_segmenter(path, min_confidence)


def _split(cfg: TrainConfig) -> tuple[MapWindows, MapWindows]:
    seg = segmenter_for(cfg.segmentation, cfg.segmenter)

    def windows(path: str, indices=None) -> MapWindows:
        cache = input_cache(path, seg, history=cfg.history) if cfg.cache else None
        return MapWindows(path, indices, segmenter=seg, cache=cache, history=cfg.history)

    if cfg.val_data:
        return windows(cfg.data), windows(cfg.val_data)
    n = int(check_file(cfg.data)["windows"])
    if n < 2:
        raise TrainingError(f"{cfg.data} holds {n} windows; collect more (at least 2)")
    order = np.random.default_rng(cfg.seed).permutation(n)
    n_val = max(1, int(round(n * cfg.val_fraction)))
    return windows(cfg.data, order[n_val:]), windows(cfg.data, order[:n_val])


def _identity(cfg: TrainConfig) -> dict:
    """What a checkpoint must agree on to be resumed."""
    return (
        {
            "model": asdict(cfg.model),
            "loss": asdict(cfg.loss),
            "lr": cfg.lr,
            "batch_size": cfg.batch_size,
            "betas": list(cfg.betas),
            "schedule": cfg.schedule,
            "data": str(cfg.data),
        }
        | ({"init": str(cfg.init)} if cfg.init else {})
        | ({"trainable": list(cfg.trainable)} if cfg.trainable else {})
    )


def _trainable(model: HierarchicalMapper, cfg: TrainConfig) -> list[torch.nn.Parameter]:
    """The parameters ``cfg.trainable`` names (all when empty); the others frozen."""
    if not cfg.trainable:
        return list(model.parameters())
    named = dict(model.named_parameters())
    unmatched = [p for p in cfg.trainable if not any(n.startswith(p) for n in named)]
    if unmatched:
        raise TrainingError(
            f"trainable={list(cfg.trainable)}: no parameter of this model starts with "
            f"{', '.join(unmatched)} (the observed skip's gains need model.observed_skip=true)"
        )
    chosen = []
    for n, p in named.items():
        p.requires_grad_(any(n.startswith(prefix) for prefix in cfg.trainable))
        if p.requires_grad:
            chosen.append(p)
    return chosen


def _initial_weights(member: int, cfg: TrainConfig) -> dict:
    """Member ``member``'s weights from ``cfg.init`` (float32), checked against the model config."""
    path = Path(cfg.init) / f"member{member}.pt"
    if not path.exists():
        raise TrainingError(f"init={cfg.init}: no {path.name} there for member {member}")
    model = load_member(path)  # built from the config stored with it
    theirs, ours = asdict(model.cfg), asdict(cfg.model)
    # faithful weights may start an observed-skip model (its gains at 0: the same outputs)
    skip_added = ours["observed_skip"] and not theirs["observed_skip"]
    if (theirs | {"observed_skip": True} if skip_added else theirs) != ours:
        raise TrainingError(
            f"{path} has model config {theirs}, this run {ours}; "
            "set model.* to match (e.g. +experiment=best) or drop init"
        )
    if not skip_added:
        return model.state_dict()
    target = HierarchicalMapper(model.num_classes, cfg.model)  # its gains start at 0
    target.load_state_dict(model.state_dict(), strict=False)  # (only the gains are new)
    return target.state_dict()


def _save(path: Path, blob: dict) -> None:
    save_checkpoint(blob, path)


def evaluate(
    model: HierarchicalMapper, loader: DataLoader, cfg: TrainConfig, device: torch.device
) -> dict:
    """Validation loss and map metrics (occupancy, semantics)."""
    model.eval()
    n_cls = model.num_classes
    cm_o, cm_s = np.zeros((3, 3), np.int64), np.zeros((n_cls, n_cls), np.int64)
    losses = []
    with torch.no_grad():
        for batch in loader:
            b = {k: v.to(device) for k, v in batch.items()}
            occ, sem, _ = model(b["spatial"], b["semantic"])
            losses.append(
                float(
                    mapping_loss(occ, sem, b["occupancy_target"], b["semantic_target"], cfg.loss)[
                        "loss"
                    ]
                )
            )
            cm_o += confusion(occ.argmax(2).cpu().numpy(), b["occupancy_target"].cpu().numpy(), 3)
            cm_s += confusion(
                sem.argmax(2).cpu().numpy(), b["semantic_target"].cpu().numpy(), n_cls
            )
    return {
        "val_loss": float(np.mean(losses)),
        "occupancy": class_metrics(cm_o)["mean"],  # mjnav's means over the classes present
        "semantic": class_metrics(cm_s)["mean"],
        # L2M's definition (thesis table 4.2; mapping.metrics)
        "occupancy_l2m": _l2m_means(cm_o),
        "semantic_l2m": _l2m_means(cm_s),
    }


def _l2m_means(cm: np.ndarray) -> dict:
    m = l2m_metrics(cm)
    return {k: m[k] for k in ("accuracy", "iou", "f1", "per_class_f1") if k in m}


def _schedule(opt: torch.optim.Optimizer, cfg: TrainConfig, steps_per_epoch: int):
    """The LR schedule, stepped once per optimiser step."""
    if cfg.schedule == "exponential":  # ×lr_decay per epoch, as table A.2
        return torch.optim.lr_scheduler.LambdaLR(
            opt, lambda k: cfg.lr_decay ** (k // max(steps_per_epoch, 1))
        )
    if cfg.schedule == "cosine":
        total = max(steps_per_epoch * cfg.epochs, 1)
        return torch.optim.lr_scheduler.LambdaLR(
            opt, lambda k: cosine_factor(k, total, cfg.warmup_steps)
        )
    raise TrainingError(f"schedule={cfg.schedule!r}: use exponential or cosine")


def _resume(ckpt_path: Path, member: int, cfg: TrainConfig, model, opt, sched, device):
    """The member's state from its checkpoint (a resumed run: the epoch to start at and its last
    record), or its initial weights (``init=``); refuses a checkpoint of another config."""
    if ckpt_path.exists():
        blob = load_checkpoint(
            ckpt_path, ("identity", "model", "optimizer", "scheduler", "epoch"), device
        )
        if blob["identity"] != _identity(cfg):
            raise TrainingError(
                f"{ckpt_path} was trained with another config ({blob['identity']}); use another output folder"
            )
        model.load_state_dict(blob["model"])
        opt.load_state_dict(blob["optimizer"])
        sched.load_state_dict(blob["scheduler"])
        return blob["epoch"] + 1, blob.get("last", {})
    if cfg.init:
        model.load_state_dict(_initial_weights(member, cfg))
    return 0, {}


def _optimiser_step(
    model, opt, sched, batch: dict, cfg: TrainConfig, device, amp: bool, where: str
):
    """One optimiser step on ``batch``; (its loss, its windows). A loss that is not finite stops
    the run with TrainingError naming ``where``."""
    b = {key: v.to(device, non_blocking=True) for key, v in batch.items()}
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=amp):
        occ, sem, _ = model(b["spatial"], b["semantic"])
        loss = mapping_loss(
            occ.float(), sem.float(), b["occupancy_target"], b["semantic_target"], cfg.loss
        )["loss"]
    if not math.isfinite(float(loss.detach())):
        raise TrainingError(
            f"{where}: the loss is {float(loss.detach())}; lower lr or check the data"
        )
    opt.zero_grad()
    loss.backward()
    opt.step()
    sched.step()
    return float(loss.detach()), len(b["spatial"])


def _member_model(
    member: int, cfg: TrainConfig, train: MapWindows, device: torch.device
) -> tuple[HierarchicalMapper, torch.optim.Adam, DataLoader]:
    """The member's seeded model, its optimiser and its shuffling training loader."""
    torch.manual_seed(cfg.seed * 1000 + member)
    # not channels-last: 17 % faster here at width 8, but this CPU build of torch segfaults in
    # its backward at width 4 (inference uses it: Ensemble.for_inference)
    model = HierarchicalMapper(train.cfg.num_classes, cfg.model).to(device)
    opt = torch.optim.Adam(_trainable(model, cfg), lr=cfg.lr, betas=tuple(cfg.betas))
    g = torch.Generator().manual_seed(cfg.seed * 1000 + member)
    loader = DataLoader(
        train, batch_size=cfg.batch_size, shuffle=True, generator=g, num_workers=cfg.loader_workers
    )
    return model, opt, loader


def _capped(cfg: TrainConfig, sched) -> bool:
    """Whether the member has taken its ``max_steps`` optimiser steps (never when 0)."""
    return bool(cfg.max_steps) and sched.last_epoch >= cfg.max_steps


def _train_epoch(
    model,
    opt,
    sched,
    loader: DataLoader,
    member: int,
    epoch: int,
    cfg: TrainConfig,
    device,
    amp: bool,
    per_epoch: int,
    deadline: float,
) -> dict:
    """One epoch's steps (up to ``per_epoch``, the deadline, the step cap); its training record."""
    model.train(not cfg.trainable)  # frozen parts as at inference
    t0, seen, total, batches = time.perf_counter(), 0, 0.0, 0
    bar = tqdm(
        loader,
        desc=f"member {member} epoch {epoch}",
        unit="batch",
        disable=not cfg.progress,
        total=per_epoch,
    )
    for k, batch in enumerate(bar):
        if k >= per_epoch or (k > 0 and time.monotonic() >= deadline) or _capped(cfg, sched):
            break
        where = f"member {member}, epoch {epoch}, batch {k}"
        loss, n = _optimiser_step(model, opt, sched, batch, cfg, device, amp, where)
        batches += 1
        seen += n
        total += loss * n
    return {
        "member": member,
        "epoch": epoch,
        "batches": batches,
        "lr": opt.param_groups[0]["lr"],
        "train_loss": total / max(seen, 1),
        "samples_per_s": seen / (time.perf_counter() - t0),
    }


def _write_epoch(
    out: Path, ckpt_path: Path, cfg: TrainConfig, model, opt, sched, epoch: int, last: dict
) -> None:
    """The epoch's record appended to ``metrics.jsonl``, and the member's checkpoint."""
    with open(out / "metrics.jsonl", "a") as f:
        f.write(json.dumps(last) + "\n")
    _save(
        ckpt_path,
        {
            "identity": _identity(cfg),
            "config": asdict(cfg),
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "epoch": epoch,
            "last": last,
        },
    )


def train_member(
    member: int,
    cfg: TrainConfig,
    train: MapWindows,
    val: MapWindows,
    out: Path,
    deadline: float = math.inf,
) -> dict:
    """Train (or resume) one ensemble member; returns its last validation record. At
    ``deadline`` (time.monotonic()) the epoch in progress ends early (validated and
    checkpointed, its record says how many batches it ran) and training stops; rerunning goes
    on with the next epoch."""
    device = _device(cfg.device)
    ckpt_path = out / f"member{member}.pt"
    model, opt, loader = _member_model(member, cfg, train, device)
    per_epoch = min(len(loader), cfg.max_batches_per_epoch or len(loader))
    sched = _schedule(opt, cfg, per_epoch)
    start, last = _resume(ckpt_path, member, cfg, model, opt, sched, device)
    val_loader = DataLoader(val, batch_size=cfg.batch_size, num_workers=cfg.loader_workers)
    amp = cfg.amp and device.type == "cuda"
    for epoch in range(start, cfg.epochs):
        if (epoch > start and time.monotonic() >= deadline) or _capped(cfg, sched):
            break  # (every member trains at least one batch of one epoch per run)
        last = _train_epoch(
            model, opt, sched, loader, member, epoch, cfg, device, amp, per_epoch, deadline
        ) | evaluate(model, val_loader, cfg, device)
        _write_epoch(out, ckpt_path, cfg, model, opt, sched, epoch, last)
    return last


def run(cfg: TrainConfig) -> dict:
    """Train the ensemble's members (or ``cfg.members``); returns their last records."""
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    if cfg.cache_only:
        if not cfg.cache:
            raise TrainingError("cache_only=true builds the input caches: leave cache=true")
        _split(cfg)
        return {}
    if cfg.max_steps < 0:
        raise TrainingError(
            f"max_steps={cfg.max_steps}: use a number of steps >= 1, or 0 for no cap"
        )
    out = Path(cfg.output)
    members = cfg.members or list(range(cfg.ensemble))
    # one run per member of an output (runs of other members may share the folder)
    with contextlib.ExitStack() as held:
        for m in members:
            held.enter_context(OutputLock(out / f"member{m}.pt", "train_mapper", beside=True))
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(asdict(cfg), indent=1))
        train, val = _split(cfg)
        records, t0 = {}, time.monotonic()
        for i, m in enumerate(members):
            deadline = math.inf
            if cfg.max_minutes:  # the time left, shared by the members left
                left = cfg.max_minutes * 60 - (time.monotonic() - t0)
                deadline = time.monotonic() + left / (len(members) - i)
            records[m] = train_member(m, cfg, train, val, out, deadline)
    return records


def load_member(path: str | Path, num_classes: int = 27, device: str = "cpu") -> HierarchicalMapper:
    """A trained member from its checkpoint, built from the config stored with it.
    CheckpointError names the file when it is not one (mapping.checkpoint)."""
    build = lambda cfg: HierarchicalMapper(num_classes, UNetConfig(**cfg["model"]))  # noqa: E731
    return load_model(path, build, "mapper", device)
