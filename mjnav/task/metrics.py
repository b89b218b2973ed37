"""Success, Progress, SPL and PPL (thesis 4.2.2), per episode and aggregated.

SPL = Success · d / max(p, d) and PPL = Progress · d' / max(p, d'), with p the path the agent
travelled, d the shortest route through all the episode's categories and d' the shortest route
through the categories it reached. A ratio 0 / 0 (nothing to walk, nothing walked) counts as 1,
so SPL ≤ Success and PPL ≤ Progress always. Intervals: ``mjnav.stats``.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from mjnav.stats import interval


def episode_metrics(
    num_targets: int, num_reached: int, path_m: float, d_all_m: float, d_reached_m: float
) -> dict[str, float]:
    """The four metrics of one episode (lengths in m)."""
    success = float(num_reached == num_targets)
    progress = num_reached / num_targets
    spl = success * _path_ratio(path_m, d_all_m)
    ppl = progress * _path_ratio(path_m, d_reached_m)
    return {"success": success, "progress": progress, "spl": spl, "ppl": ppl}


def _path_ratio(path_m: float, shortest_m: float) -> float:
    """d / max(p, d) in [0, 1]; 1 when both are 0 (an episode solved where it starts)."""
    longest = max(path_m, shortest_m)
    return shortest_m / longest if longest > 0 else 1.0


METRICS = ("success", "progress", "spl", "ppl")


def aggregate(results: list[dict]) -> dict:
    """Over episodes: ``overall`` {metric: [mean, lo, hi]} with 95 % intervals (Wilson for
    Success, bootstrap for the others), and means per target-category combination. The
    records are taken in the order of their episode ids (and stop modes), so that the intervals
    do not depend on the order episodes finished in (workers, shards)."""
    results = sorted(
        results, key=lambda r: (str(r.get("episode_id", "")), bool(r.get("oracle_stop")))
    )
    overall = {m: interval(m, [r[m] for r in results]) for m in METRICS}
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in results:
        groups["+".join(sorted(r["categories"]))].append(r)
    per_combo = {
        k: {m: float(np.mean([r[m] for r in v])) for m in METRICS}
        | {
            "episodes": len(v),
            "success_interval": list(interval("success", [r["success"] for r in v])[1:]),
        }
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
