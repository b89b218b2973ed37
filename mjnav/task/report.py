"""Navigation results for people: the thesis's table of section 4.2.3 (Success, Progress, SPL,
PPL with 95 % intervals — Wilson for Success, bootstrap for the rest — and n, per stop mode)
and the per-combination bar plots of figures 4.5 / 4.6."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from mjnav.files import read_jsonl, unique_records
from mjnav.task.metrics import METRICS, aggregate

STOP_MODES = {False: "oracle_stop=false", True: "oracle_stop=true"}


def result_key(r: dict) -> tuple[str, bool]:
    """A result's key: one record per episode and stop mode."""
    return r["episode_id"], bool(r["oracle_stop"])


def unique_results(records: list[dict], source: str) -> list[dict]:
    """``records`` if no (episode, stop mode) appears twice, else a
    :class:`mjnav.files.DuplicateRecords` error naming ``source`` (never averaged twice)."""
    return unique_records(records, result_key, source, "(episode, stop mode) result")


def read_results(path: str | Path) -> list[dict]:
    """Per-episode records of a results.jsonl (a torn last line from an interruption is
    skipped); one (episode, stop mode) twice is refused (:func:`unique_results`)."""
    records, _ = read_jsonl(path)
    return unique_results(records, str(path))


def by_stop_mode(results: list[dict]) -> dict[bool, list[dict]]:
    groups: dict[bool, list[dict]] = defaultdict(list)
    for r in results:
        groups[bool(r["oracle_stop"])].append(r)
    return dict(sorted(groups.items()))


def summary(results: list[dict]) -> dict:
    """``aggregate`` per stop mode, keyed by the mode's name, plus failure reasons."""
    out = {}
    for mode, rs in by_stop_mode(results).items():
        agg = aggregate(rs)
        reasons: dict[str, int] = defaultdict(int)
        for r in rs:
            reasons[r["failure"] or "success"] += 1
        agg["outcomes"] = dict(sorted(reasons.items()))
        out[STOP_MODES[mode]] = agg
    return out


def fmt(mean: float, lo: float, hi: float, percent: bool = False) -> str:
    """``mean [lo, hi]`` (as fractions, or as percentages with ``percent``)."""
    if not np.isfinite(mean):
        return "—"
    k, d = (100, 1) if percent else (1, 3)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return f"{k * mean:.{d}f}"
    return f"{k * mean:.{d}f} [{k * lo:.{d}f}, {k * hi:.{d}f}]"


def table(rows: dict[str, dict]) -> str:
    """Markdown table: one row per (name, stop mode) of ``rows`` = {name: summary(...)}: means
    with 95 % intervals [lo, hi]."""
    lines = [
        "| method | stop | n | Success | Progress | SPL | PPL |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, summ in rows.items():
        for mode, agg in summ.items():
            cells = [fmt(*agg["overall"][m]) for m in METRICS]
            lines.append(
                f"| {name} | {mode.split('=')[1]} | {agg['episodes']} | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines)


def combination_plots(results: list[dict], out_dir: str | Path, title: str = "") -> list[Path]:
    """Figures 4.5 (success) and 4.6 (progress): one bar per target combination, a bar colour per
    stop mode. Returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    modes = by_stop_mode(results)
    combos = sorted({"+".join(sorted(r["categories"])) for r in results})
    paths = []
    for metric, fig_no in (("success", "4.5"), ("progress", "4.6")):
        fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(combos) + 2), 4))
        width = 0.8 / max(len(modes), 1)
        for k, (mode, rs) in enumerate(modes.items()):
            per = aggregate(rs)["per_combination"]
            vals = np.array([per.get(c, {}).get(metric, np.nan) for c in combos])
            err = None
            if metric == "success":  # Wilson intervals as error bars
                ci = np.array(
                    [per.get(c, {}).get("success_interval", [np.nan] * 2) for c in combos]
                )
                err = np.clip(np.stack([vals - ci[:, 0], ci[:, 1] - vals]), 0, 1)
            ax.bar(
                np.arange(len(combos)) + k * width,
                vals,
                width,
                yerr=err,
                capsize=2,
                label=f"{STOP_MODES[mode]} (n={len(rs)})",
            )
        ax.set_xticks(np.arange(len(combos)) + width * (len(modes) - 1) / 2)
        ax.set_xticklabels(combos, rotation=45, ha="right", fontsize=8)
        ax.set_ylim(0, 1.18)  # room for the legend above the bars
        ax.set_ylabel(metric)
        ax.set_title(f"{title} {metric} per target combination (thesis fig. {fig_no})".strip())
        ax.legend(fontsize=8, loc="upper center", ncol=2)
        fig.tight_layout()
        path = out_dir / f"{metric}_per_combination.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write_report(out: Path, method: str, results: list[dict], timing: dict | None = None) -> None:
    """An evaluation's report into ``out``: summary.json, table.md (the thesis's table), the
    per-combination plots (figures 4.5, 4.6) and, when given, timing.json."""
    from mjnav.files import write_json

    summ = summary(results)
    write_json(out / "summary.json", summ)
    (out / "table.md").write_text(table({method: summ}) + "\n")
    combination_plots(results, out, title=method)
    if timing:
        write_json(out / "timing.json", timing)
