"""Intervals and comparisons that do not claim more than the sample holds.

- A rate (Success: k of n episodes) gets the Wilson score interval: it stays inside [0, 1] and
  is not zero-width at 0 / n or n / n (the normal interval prints "0.0 ± 0.0" for 0 of 10).
- A mean of values in [0, 1] (Progress, SPL, PPL) gets a percentile bootstrap interval,
  clipped to [0, 1] — unless every value is 0 or 1: such a sample is a rate and gets Wilson's
  interval too (a bootstrap of ten zeros would claim [0, 0]).
- Two methods run on the same episodes (or windows) are compared by a paired bootstrap of the
  difference; a difference is a finding only when that interval excludes 0.

Every function is deterministic for a given ``seed``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Z95 = 1.959963984540054
N_BOOT = 10_000


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a rate of ``successes`` out of ``n``; (nan, nan) for n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def bootstrap_interval(
    values: Sequence[float],
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
    bounds: tuple[float, float] = (0.0, 1.0),
) -> tuple[float, float]:
    """Percentile bootstrap interval (lo, hi) of the mean of ``values``, clipped to ``bounds``."""
    a = np.asarray(values, dtype=float)
    if len(a) == 0:
        return float("nan"), float("nan")
    idx = np.random.default_rng(seed).integers(0, len(a), size=(n_boot, len(a)))
    means = a[idx].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(np.clip(lo, *bounds)), float(np.clip(hi, *bounds))


def interval(metric: str, values: Sequence[float], seed: int = 0) -> list[float]:
    """[mean, lo, hi]: Wilson for ``success`` and for any sample of only 0s and 1s, bootstrap
    for the others."""
    a = np.asarray(values, dtype=float)
    if len(a) == 0:
        return [float("nan")] * 3
    if metric == "success" or np.all((a == 0) | (a == 1)):
        lo, hi = wilson_interval(int(round(a.sum())), len(a))
    else:
        lo, hi = bootstrap_interval(a, seed=seed)
    return [float(a.mean()), lo, hi]


def paired_difference(
    a: Sequence[float],
    b: Sequence[float],
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
) -> dict:
    """Mean of a − b over paired samples (the same episode for both) with its percentile
    bootstrap interval; ``verdict`` is ``higher`` / ``lower`` when the interval excludes 0,
    else ``not distinguishable``."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples differ in size: {x.shape} vs {y.shape}")
    return resampled_difference(
        lambda idx: x[idx].mean(axis=-1) - y[idx].mean(axis=-1), len(x), level, n_boot, seed
    )


def resampled_difference(
    statistic: Callable[[np.ndarray], np.ndarray],
    n: int,
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
) -> dict:
    """A paired bootstrap of any difference: ``statistic(idx)`` maps index arrays of shape
    (..., n) (rows of resampled units, shared by both sides) to the difference per row."""
    if n < MIN_SAMPLES:
        return _difference(float(statistic(np.arange(n)[None])[0]) if n else None, None, None, n)
    full = float(statistic(np.arange(n)[None])[0])
    idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
    diffs = np.concatenate(
        [statistic(chunk) for chunk in np.array_split(idx, max(1, n_boot // 500))]
    )
    lo, hi = (float(v) for v in np.quantile(diffs, [(1 - level) / 2, (1 + level) / 2]))
    return _difference(full, lo, hi, n)


# fewer paired samples than this give no interval: a bootstrap (or t-interval) of one sample
# has zero width, which reads as certainty
MIN_SAMPLES = 2
NOT_DETERMINED = "n.d."


def not_determined(n: int, unit: str = "paired samples") -> str:
    """Why a difference has no interval: ``n.d. (needs ≥ 2 <unit>, has n)``."""
    return f"{NOT_DETERMINED} (needs ≥ {MIN_SAMPLES} {unit}, has {n})"


def _difference(mean: float, lo: float, hi: float, n: int) -> dict:
    if n < MIN_SAMPLES:  # no interval, no verdict (lo, hi None: JSON null)
        return {
            "mean": mean if n else None,
            "lo": None,
            "hi": None,
            "n": n,
            "verdict": NOT_DETERMINED,
            "interval": not_determined(n),
        }
    return {"mean": mean, "lo": lo, "hi": hi, "n": n, "verdict": verdict(lo, hi)}


def describe(
    mean, lo, hi, n: int, unit: str = "paired samples", scale: float = 1.0, digits: int = 3
) -> str:
    """A difference for people: ``+m [lo, hi]``, or ``+m, n.d. (needs ≥ 2 …)`` where it has
    fewer samples than an interval needs (or no interval)."""
    if mean is None or not np.isfinite(mean):
        return not_determined(n, unit)
    m = f"{scale * mean:+.{digits}f}"
    if n < MIN_SAMPLES or lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{m}, {not_determined(n, unit)}"
    return f"{m} [{scale * lo:+.{digits}f}, {scale * hi:+.{digits}f}]"


def verdict(lo: float, hi: float) -> str:
    """``higher`` / ``lower`` when the interval of a − b excludes 0, else ``not distinguishable``."""
    if lo > 0:
        return "higher"
    if hi < 0:
        return "lower"
    return "not distinguishable"


def cluster_group_difference(
    values: Sequence[float],
    in_a: Sequence[bool],
    clusters: Sequence,
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
) -> dict:
    """How much higher ``values`` are in group a than in the rest of the same cluster (two
    groups of different episodes, e.g. one target pair against the others, clusters =
    houses): the mean over clusters of (mean of a − mean of the rest) in each cluster that
    holds both groups, weighted by na·nb / (na + nb) (Mantel–Haenszel's weights), with a
    cluster bootstrap interval (whole clusters resampled). Comparing within clusters keeps a
    group that merely lies in easy houses from reading as an effect of the group. ``n`` in
    the result is the number of clusters that hold both groups."""
    v, a = np.asarray(values, dtype=float), np.asarray(in_a, dtype=bool)
    if v.shape != a.shape or len(v) != len(clusters):
        raise ValueError(
            f"values, in_a and clusters differ in size: {len(v)}, {len(a)}, {len(clusters)}"
        )
    _, cid = np.unique(np.asarray(clusters, dtype=str), return_inverse=True)
    k = int(cid.max()) + 1 if len(cid) else 0
    na, nb = np.bincount(cid, a, k), np.bincount(cid, ~a, k)
    both = (na > 0) & (nb > 0)
    if not both.any():
        return _difference(None, None, None, 0)
    na, nb = na[both], nb[both]
    diff = np.bincount(cid, v * a, k)[both] / na - np.bincount(cid, v * ~a, k)[both] / nb
    weight = na * nb / (na + nb)
    return resampled_difference(
        lambda idx: (weight[idx] * diff[idx]).sum(-1) / weight[idx].sum(-1),
        int(both.sum()),
        level,
        n_boot,
        seed,
    )
