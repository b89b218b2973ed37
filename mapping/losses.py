"""Losses of L2M and the thesis: cross-entropy (eq. 3.1), focal loss (eq. 3.2, γ = 0 is CE) and
their weighted sum L = λ^o L^o + λ^s L^s."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.nn import functional as F


@dataclass
class LossConfig:
    """Schema of ``loss:`` in ``conf/mapping/default.yaml``: ``ce`` or ``focal`` for each head, γ, λ."""

    occupancy: str = "ce"
    semantic: str = "focal"
    gamma: float = 2.0
    lambda_occupancy: float = 0.1
    lambda_semantic: float = 10.0


def focal_loss(logits: torch.Tensor, target: torch.Tensor, gamma: float) -> torch.Tensor:
    """Mean over cells of −Σ_i y_i (1 − p_i)^γ log p_i (eq. 3.2); logits (N, C, …), target
    (N, …) class ids. γ = 0 gives the cross-entropy."""
    logp = F.log_softmax(logits, dim=1)
    logp_t = logp.gather(1, target.unsqueeze(1)).squeeze(1)
    p_t = logp_t.exp()
    return (-((1 - p_t) ** gamma) * logp_t).mean()


def head_loss(kind: str, logits: torch.Tensor, target: torch.Tensor, gamma: float) -> torch.Tensor:
    if kind == "ce":
        return F.cross_entropy(logits, target)
    if kind == "focal":
        return focal_loss(logits, target, gamma)
    raise ValueError(f"loss '{kind}' is not one of ce, focal")


def mapping_loss(
    occ_logits, sem_logits, occ_target, sem_target, cfg: LossConfig
) -> dict[str, torch.Tensor]:
    """L = λ^o L^o + λ^s L^s over (B, T, C, S, S) logits and (B, T, S, S) targets."""
    lo = head_loss(cfg.occupancy, occ_logits.flatten(0, 1), occ_target.flatten(0, 1), cfg.gamma)
    ls = head_loss(cfg.semantic, sem_logits.flatten(0, 1), sem_target.flatten(0, 1), cfg.gamma)
    return {
        "loss": cfg.lambda_occupancy * lo + cfg.lambda_semantic * ls,
        "occupancy": lo,
        "semantic": ls,
    }
