"""The report's statistics and verdicts: which of the thesis's findings hold on mjnav's runs,
decided from paired intervals (the same windows or episodes on both sides), never typed.

A finding holds (or fails) only when the 95 % interval of its paired difference excludes 0;
fewer samples than :data:`mjnav.stats.MIN_SAMPLES` leave it not determined. The functions take
the evaluations' own outputs: a mapper's ``eval.json`` dict (with its per-window confusions
under ``confusion``) and a navigation row's per-episode records (``results.jsonl``).
:mod:`policy.report` writes them into docs/results.md.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from mapping.metrics import grouped_metric
from mjnav.stats import (
    MIN_SAMPLES,
    NOT_DETERMINED,
    cluster_group_difference,
    describe,
    paired_difference,
    resampled_difference,
)
from mjnav.task.episode import load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.metrics import METRICS
from mjnav.task.report import STOP_MODES, by_stop_mode, read_results, result_key

# thesis, table 4.2 (percent): occupancy and semantic prediction, mean over classes
THESIS_MAPS = {
    "L2M": {"occupancy": (65.2, 45.5, 61.9), "semantic": (31.2, 20.1, 30.5)},
    "L2M+FocalLoss+LSTM": {"occupancy": (66.0, 46.5, 63.0), "semantic": (29.0, 21.1, 31.7)},
}

# thesis 4.2.3 (figure 4.5): the pairs the agent completes most often
THESIS_EASIEST_PAIRS = ("chair+table", "cabinet+table")

AUROC_TARGET = 0.65  # σ "predicts its errors" from here (issue 17's bar)

MIN_GROUP_EPISODES = 5  # fewer episodes on a side of a group comparison: not decided

# thesis, table 4.3 (percent): Success, Progress, SPL, PPL over 680 MP3D val episodes
THESIS_NAV = {
    "Multi-obj-L2M (oracle_stop=false)": (2.35, 11.98, 2.46, 9.27),
    "Multi-obj-L2M-OS (oracle_stop=true)": (17.60, 41.53, 15.98, 35.30),
}


def arrow(verdict: str) -> str:
    """`` ↑`` / `` ↓`` after a difference whose interval excludes 0 (``higher`` / ``lower``)."""
    return {"higher": " ↑", "lower": " ↓"}.get(verdict, "")


def pct(x: float) -> str:
    return f"{100 * x:.1f}"


def auroc_all(ev: dict) -> str:
    x = ev.get("uncertainty_auroc_all_classes")
    return "—" if x is None else f"{x:.3f}"


def verdict_word(v: str, claim: str = "holds") -> str:
    return {
        "higher": claim,
        "lower": "does not hold (the opposite is measured)",
        NOT_DETERMINED: "not determined (too few samples for an interval)",
    }.get(v, "not distinguishable")


def diff_text(d: dict, unit: str) -> str:
    if d["n"] < MIN_SAMPLES:
        return f"difference {describe(d['mean'], None, None, d['n'], unit, 100, 1)} points"
    if d["mean"] == d["lo"] == d["hi"] == 0:
        return f"identical on all n = {d['n']} {unit}"
    return (
        f"difference {100 * d['mean']:+.1f} points, 95 % [{100 * d['lo']:+.1f}, {100 * d['hi']:+.1f}], "
        f"n = {d['n']} {unit}"
    )


def paired_maps(a: dict, b: dict, key: str, metric: str = "f1") -> dict | None:
    """Paired cluster bootstrap (over houses) of L2M-definition ``metric``: a − b."""
    ca, cb = a.get("confusion"), b.get("confusion")
    if not ca or not cb or key not in ca or key not in cb:
        return None
    if not np.array_equal(ca["window"], cb["window"]):
        return None  # not the same windows: no pairing
    sa, sb = (
        grouped_metric(ca[key], ca["house"], metric),
        grouped_metric(cb[key], cb["house"], metric),
    )
    return resampled_difference(lambda idx: sa(idx) - sb(idx), sa.num_units)


def map_findings(maps: dict, baseline: str, best: str, more_pairs: dict | None = None) -> list[str]:
    """The mapper findings: ``best`` (and each of ``more_pairs``' best → baseline) against its
    baseline, every other ensemble against ``baseline``, and each one's prediction beyond the
    field of view against copying the projection; ``maps``: name → eval.json."""
    b = maps.get(baseline)
    pairs = {best: baseline} | dict(more_pairs or {})
    out = []
    paired = {baseline, *pairs}  # (an extra pair's baseline is compared as an extra)
    extras = [n for n in maps if n not in paired] if b else []
    for name in extras:  # the extra ensembles against the baseline, on the same windows
        ev, parts = maps[name], []
        for part in ("semantic", "occupancy"):
            d = paired_maps(ev, b, part)
            parts.append(f"{part} F1 " + (diff_text(d, "houses") if d else "not paired"))
        out.append(f"- {name} against {baseline} (L2M's definition): {'; '.join(parts)}.")
    for best_name, base_name in pairs.items():
        bb, s = maps.get(base_name), maps.get(best_name)
        if not (bb and s):
            continue
        which = "" if best_name == best else f" ({best_name} against {base_name})"
        for part in ("occupancy", "semantic"):
            fb, fs = (m[part].get("l2m", m[part]["mean"])["f1"] for m in (bb, s))
            d = paired_maps(s, bb, part)
            tail = (
                f"{diff_text(d, 'houses')} ({s['windows']:,} windows): **{verdict_word(d['verdict'])}**"
                if d
                else "no per-window confusions saved (re-run tools/eval_mapper.py): **not decided**"
            )
            out.append(
                f"- Focal loss + loss weights + LSTM improve the {part} F1 (L2M's definition) over the L2M baseline{which} "
                f"(thesis {THESIS_MAPS['L2M'][part][2]} → {THESIS_MAPS['L2M+FocalLoss+LSTM'][part][2]} %): here "
                f"{pct(fb)} → {pct(fs)} %, {tail}."
            )
    return out + [beyond_view_finding(name, ev) for name, ev in maps.items()]


def beyond_view_finding(name: str, ev: dict) -> str:
    """An ensemble's prediction beyond the field of view against copying the projection (paired
    over houses), and whether its σ predicts its errors."""
    u = ev["unobserved_semantic_f1"]
    conf = ev.get("confusion", {})
    if "semantic_unobserved" in conf and "copy_unobserved" in conf:
        se = grouped_metric(conf["semantic_unobserved"], conf["house"], "f1", "mjnav")
        sc = grouped_metric(conf["copy_unobserved"], conf["house"], "f1", "mjnav")
        d = resampled_difference(lambda idx, se=se, sc=sc: se(idx) - sc(idx), se.num_units)
        tail = f"{diff_text(d, 'houses')}: **{verdict_word(d['verdict'], 'beats it')}**"
    else:
        tail = "no per-window confusions saved: **not decided**"
    return (
        f"- {name}: prediction beyond the field of view against copying the projection on unobserved "
        f"cells (mjnav's class mean F1 {pct(u['ensemble'])} vs {pct(u['copy_projection'])} %), {tail}; "
        f"the ensemble's σ {'predicts' if ev['uncertainty_auroc'] >= AUROC_TARGET else 'does not reliably predict'} "
        f"its errors (AUROC {ev['uncertainty_auroc']:.2f} for the predicted class's σ, {auroc_all(ev)} "
        f"for the spread over all classes; target ≥ {AUROC_TARGET} (issue 17); point estimates over every cell)."
    )


def paired_episodes(a: list[dict], b: list[dict], metric: str) -> dict:
    """Paired bootstrap of ``metric`` over the episodes both record lists share: a − b."""
    ka, kb = ({r["episode_id"]: r[metric] for r in rs} for rs in (a, b))
    shared = sorted(set(ka) & set(kb))
    return paired_difference([ka[k] for k in shared], [kb[k] for k in shared])


def by_mode(records: list[dict]) -> dict[str, list[dict]]:
    return {STOP_MODES[m]: rs for m, rs in by_stop_mode(records).items()}


def nav_findings(
    runs: dict, main: str = "", stop_rows: list | None = None, thesis_policy: str = ""
) -> list[str]:
    """The navigation findings on ``runs`` (name → (summary, folder, records)): the stop
    bottleneck for ``main`` and each of ``stop_rows``, ``main`` against ``thesis_policy`` (the
    thesis's own policy), against every other row, and the pair and co-occurrence findings."""
    main = main or next(iter(runs), "")
    if main not in runs:
        return []
    out, modes = [], by_mode(runs[main][2])
    for row in [main, *(r for r in (stop_rows or []) if r in runs and r != main)]:
        row_modes = by_mode(runs[row][2])
        own, orc = row_modes.get("oracle_stop=false"), row_modes.get("oracle_stop=true")
        if own and orc:
            word, detail = all_metrics(orc, own)
            out.append(
                "- The stop decision is the bottleneck (thesis, oracle stop: success 2.4 → 17.6 %, "
                "progress 12.0 → 41.5 %, SPL 2.5 → 16.0 %, PPL 9.3 → 35.3 %): in mjnav "
                f"({row}), oracle minus own stop, {detail}: **{word}**."
            )
    policy = thesis_policy
    if policy in runs and policy != main:
        theirs = by_mode(runs[policy][2])
        for mode, mine in modes.items():
            if mode in theirs:
                word, detail = all_metrics(mine, theirs[mode])
                out.append(
                    f"- mjnav's policy changes (geodesic legs, the evidence stop, frontiers when no "
                    f"candidate is worth it; docs/policy.md) improve on the thesis's policy with the same "
                    f"ensemble ({mode}): {main} minus {policy}, {detail}: **{word}**."
                )
    for other, (_, _, records) in runs.items():
        if other in (main, policy):
            continue
        theirs = by_mode(records)
        for mode, mine in modes.items():
            if mode not in theirs:
                continue
            d = paired_episodes(mine, theirs[mode], "success")
            verdict = {"higher": f"{main} higher", "lower": f"{other} higher"}.get(
                d["verdict"], "not distinguishable"
            )
            out.append(
                f"- {main} vs {other} ({mode}), success: {diff_text(d, 'paired episodes')}: {verdict}."
            )
    return out + pair_findings(main, modes) + cooccurrence_findings(main, runs[main][1], modes)


def all_metrics(a: list[dict], b: list[dict]) -> tuple[str, str]:
    """The verdict on "a beats b" over the four metrics (paired by episode) and its detail."""
    diffs = {m: paired_episodes(a, b, m) for m in METRICS}
    verdicts = {m: d["verdict"] for m, d in diffs.items()}
    if set(verdicts.values()) == {"higher"}:
        word = "holds"
    elif "lower" in verdicts.values():
        word = verdict_word("lower")
    elif "higher" in verdicts.values():
        word = "holds for " + ", ".join(m for m, v in verdicts.items() if v == "higher")
        word += "; not distinguishable for the rest"
    else:
        word = "not distinguishable"
    return word, "; ".join(f"{m} {diff_text(d, 'paired episodes')}" for m, d in diffs.items())


def _combo(r: dict) -> str:
    return "+".join(sorted(r["categories"]))


def _group_word(verdicts: list[str]) -> str:
    if "too few" in verdicts:
        return "not decided"
    if verdicts and all(v == "higher" for v in verdicts):
        return "holds"
    if "lower" in verdicts:
        return verdict_word("lower")
    return "not distinguishable"


def pair_findings(main: str, modes: dict[str, list[dict]]) -> list[str]:
    """The thesis's easiest pairs against the other episodes of the same run, per stop mode
    (different episodes on the two sides: compared within each house, then over houses —
    :func:`~mjnav.stats.cluster_group_difference`)."""
    out = []
    for mode, rs in modes.items():
        if not rs:
            continue
        combos = sorted({_combo(r) for r in rs})
        rate = {c: float(np.mean([r["success"] for r in rs if _combo(r) == c])) for c in combos}
        top = sorted(combos, key=lambda c: -rate[c])[:2]
        parts, verdicts = [], []
        for pair in THESIS_EASIEST_PAIRS:
            n = sum(_combo(r) == pair for r in rs)
            if n < MIN_GROUP_EPISODES:
                parts.append(f"{pair}: {n} episodes (too few to compare)")
                verdicts.append("too few")
                continue
            d = cluster_group_difference(
                [r["success"] for r in rs],
                [_combo(r) == pair for r in rs],
                [r["scene_id"] for r in rs],
            )
            verdicts.append(d["verdict"])
            parts.append(
                f"{pair} {pct(rate[pair])} %, against the other pairs of the same houses: {diff_text(d, 'houses')}"
            )
        out.append(
            f"- Chair+table and cabinet+table are the easiest pairs (thesis figure 4.5; {main}, {mode}): "
            f"{'; '.join(parts)}; the two most often completed here: "
            f"{', '.join(f'{c} ({pct(rate[c])} %)' for c in top)}: **{_group_word(verdicts)}**."
        )
    return out


def target_separation(folder: Path) -> dict[str, float] | None:
    """episode_id → the distance (m, in the plane) between the nearest instances of its target
    categories (the mean over category pairs for N > 2), from the run's episodes file; None
    when that file is not on disk."""
    conf_path = folder / "config.json"
    if not conf_path.exists():
        return None
    conf = json.loads(conf_path.read_text())
    if conf.get("episodes"):
        path = Path(conf["episodes"])
    else:  # the generated file of the run's settings (fields of older configs dropped)
        known = {f.name for f in fields(EpisodesConfig)}
        gen = {k: v for k, v in conf.get("generate", {}).items() if k in known}
        path = EpisodesConfig(**gen).merged_path()
    if not path.exists():
        return None
    out = {}
    for e in load_episodes(path):
        cats = e.object_categories
        seps = []
        for i, a in enumerate(cats):
            for b in cats[i + 1 :]:
                pa = np.array([g["position"][:2] for g in e.goals[a]])
                pb = np.array([g["position"][:2] for g in e.goals[b]])
                seps.append(float(np.linalg.norm(pa[:, None] - pb[None], axis=-1).min()))
        out[e.episode_id] = float(np.mean(seps)) if seps else 0.0
    return out


def cooccurrence_findings(main: str, folder: Path, modes: dict[str, list[dict]]) -> list[str]:
    """Co-occurrence: episodes whose target categories lie close together (nearest instances
    at most the median distance apart) against the others, per stop mode."""
    sep = target_separation(folder)
    if sep is None:
        return [
            f"- Co-occurrence of the targets matters (thesis 4.2.3; {main}): the run's episodes "
            "file is not on disk: **not decided**."
        ]
    out = []
    for mode, rs in modes.items():
        rs = [r for r in rs if r["episode_id"] in sep]
        if not rs:
            continue
        dist = np.array([sep[r["episode_id"]] for r in rs])
        med = float(np.median(dist))
        close = dist <= med
        if min(close.sum(), (~close).sum()) < MIN_GROUP_EPISODES:
            out.append(
                f"- Co-occurrence ({main}, {mode}): {len(rs)} episodes, too few: **not decided**."
            )
            continue
        success = np.array([r["success"] for r in rs])
        d = cluster_group_difference(success, close, [r["scene_id"] for r in rs])
        sc, sf = float(success[close].mean()), float(success[~close].mean())
        out.append(
            f"- Co-occurrence of the targets matters (thesis 4.2.3: pairs found together succeed "
            f"more; {main}, {mode}): episodes whose targets' nearest instances are ≤ {med:.1f} m apart "
            f"(the median; {int(close.sum())} episodes) succeed in {pct(sc)} %, the others "
            f"({int((~close).sum())}) in {pct(sf)} %; within the same houses {diff_text(d, 'houses')}: "
            f"**{verdict_word(d['verdict'])}**."
        )
    return out


def shared_records(names: list[str], rows: dict) -> tuple[dict, int, dict]:
    """Each row's records on the (episode, stop mode) keys all of ``names`` hold (rows without
    records are left out), the number of keys and each row's own record count."""
    recs = {n: read_results(Path(rows[n]) / "results.jsonl") for n in names}
    recs = {n: r for n, r in recs.items() if r}
    if not recs:
        return {}, 0, {}
    keys = set.intersection(*({result_key(r) for r in v} for v in recs.values()))
    shared = {n: [r for r in v if result_key(r) in keys] for n, v in recs.items()}
    return shared, len(keys), {n: len(v) for n, v in recs.items()}


def paired_rows(recs: dict, pairs: list[tuple[str, str]]) -> list[str]:
    """A table of a − b, Success and SPL per stop mode, paired by episode, and in how many of
    those episodes the two rows took the same number of steps with the same outcome (the same
    trajectory, as far as the records tell)."""
    out = [
        "| difference | stop | n | Success (points) | SPL (points) | same steps and outcome |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in pairs:
        ma, mb = by_mode(recs[a]), by_mode(recs[b])
        for mode in ma:
            if mode not in mb:
                continue
            cells = []
            for metric in ("success", "spl"):
                d = paired_episodes(ma[mode], mb[mode], metric)
                text = describe(d["mean"], d["lo"], d["hi"], d["n"], "paired episodes", 100, 1)
                cells.append(text + arrow(d["verdict"]))
            same, n = _same_trajectories(ma[mode], mb[mode])
            out.append(
                f"| {a} − {b} | {mode.split('=')[1]} | {len(ma[mode])} | {cells[0]} | {cells[1]} "
                f"| {same} of {n} |"
            )
    return out


def _same_trajectories(a: list[dict], b: list[dict]) -> tuple[int, int]:
    """Of the episodes both hold, how many ended alike: the same steps, outcome and SPL."""
    key = lambda r: (r.get("steps"), r.get("failure"), r.get("success"), r.get("spl"))  # noqa: E731
    kb = {r["episode_id"]: key(r) for r in b}
    shared = [r for r in a if r["episode_id"] in kb]
    return sum(key(r) == kb[r["episode_id"]] for r in shared), len(shared)
