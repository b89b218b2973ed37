"""Success, Progress, SPL and PPL (thesis 4.2.2), per episode and aggregated.

SPL = Success · d / max(p, d) and PPL = Progress · d' / max(p, d'), with p the path the agent
travelled, d the shortest route through all the episode's categories and d' the shortest route
through the categories it reached.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def episode_metrics(
    num_targets: int, num_reached: int, path_m: float, d_all_m: float, d_reached_m: float
) -> dict[str, float]:
    """The four metrics of one episode."""
    success = float(num_reached == num_targets)
    progress = num_reached / num_targets
    spl = success * d_all_m / max(path_m, d_all_m) if d_all_m > 0 else success
    ppl = (
        progress * d_reached_m / max(path_m, d_reached_m)
        if num_reached and d_reached_m > 0
        else float(progress > 0)
    )
    return {"success": success, "progress": progress, "spl": spl, "ppl": ppl}


def mean_ci95(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its normal 95 % confidence interval."""
    a = np.asarray(values, dtype=float)
    if len(a) == 0:
        return float("nan"), float("nan")
    half = 1.96 * a.std(ddof=1) / np.sqrt(len(a)) if len(a) > 1 else float("nan")
    return float(a.mean()), float(half)


METRICS = ("success", "progress", "spl", "ppl")


def aggregate(results: list[dict]) -> dict:
    """Means (with 95 % intervals) over episodes, and per target-category combination."""
    overall = {m: mean_ci95([r[m] for r in results]) for m in METRICS}
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in results:
        groups["+".join(sorted(r["categories"]))].append(r)
    per_combo = {
        k: {m: mean_ci95([r[m] for r in v])[0] for m in METRICS} | {"episodes": len(v)}
        for k, v in sorted(groups.items())
    }
    combo_mean = (
        {m: float(np.mean([v[m] for v in per_combo.values()])) for m in METRICS}
        if per_combo
        else {}
    )
    return {
        "episodes": len(results),
        "overall": overall,
        "mean_over_combinations": combo_mean,
        "per_combination": per_combo,
    }
