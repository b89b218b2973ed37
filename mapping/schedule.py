"""The learning-rate schedule both trainers share (the mapper's and the segmenter's)."""

from __future__ import annotations

import math


def cosine_factor(step: int, total: int, warmup: int = 0) -> float:
    """The share of the base learning rate at optimiser ``step`` of ``total``: a linear warm-up
    over ``warmup`` steps ((step + 1) / warmup), then a cosine from 1 down to 0 at ``total``
    (held at 0 after it)."""
    if step < warmup:
        return (step + 1) / warmup
    return 0.5 * (1 + math.cos(math.pi * min((step - warmup) / max(total - warmup, 1), 1.0)))
