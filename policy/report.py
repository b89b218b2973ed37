"""docs/results.md from the runs' output files: mjnav's numbers beside the thesis's tables 4.2
and 4.3, with the configs, seeds, scene hashes and commit that produced them, and a reading of
which findings hold (:mod:`policy.findings`, decided from the numbers).

Inputs (:class:`ReportConfig`, ``conf/make_report.yaml``): the ``eval.json`` of each mapper
(tools/eval_mapper.py) and the output folder of each navigation run (tools/evaluate.py:
summary.json, config.json, results.jsonl). Missing inputs are listed in the report, not invented.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjnav.cli import git_commit
from mjnav.files import portable, write_atomic
from mjnav.scene.bundle import content_hash
from mjnav.scene.generate import split_dir
from mjnav.stats import describe
from mjnav.task.metrics import METRICS
from mjnav.task.report import combination_plots, fmt, read_results
from mjnav.task.tracker import wrong_stop_distance
from policy.findings import (
    THESIS_MAPS,
    THESIS_NAV,
    arrow,
    auroc_all,
    by_mode,
    map_findings,
    nav_findings,
    paired_rows,
    pct,
    shared_records,
)
from policy.maps import SOURCES


@dataclass
class ReportConfig:
    """Schema of ``conf/make_report.yaml``."""

    runs: str = "outputs/reproduce"  # the folder the rows' paths lie in (conf: ${runs}/…)
    mappers: dict = field(default_factory=dict)  # row name → eval.json
    navigation: dict = field(default_factory=dict)  # row name → tools/evaluate.py output folder
    baseline_mapper: str = "L2M baseline"
    best_mapper: str = "focal + λ + LSTM"
    # more (best configuration → its baseline) pairs trained on the same data for the same steps:
    # the thesis's focal + λ + LSTM finding is read for each, against its own baseline
    mapper_pairs: dict = field(default_factory=dict)
    main_navigation: str = ""  # the row the reading compares with the thesis (empty: the first)
    # the main row's ensemble under the thesis's own policy: all four metrics against the main row
    thesis_policy_navigation: str = ""
    # more rows whose own stop is read against their oracle stop like the main row's (e.g. the
    # main ensemble with the simulator's labels: is the stop still the bottleneck then?)
    stop_navigation: list = field(default_factory=list)
    # rows the default run leaves out (row name → folder, after ``navigation``'s in the tables):
    # when absent, listed as not run, not as missing
    extra_navigation: dict = field(default_factory=dict)
    extra_note: str = ""  # how to run them (a line of text under that list)
    command: str = ""  # how the inputs were made (a line of text for the report)
    # "what the prediction is worth": rows from no prediction to the true map, in order (the
    # first is the reference), compared on the episodes every one of them holds
    worth_ladder: list = field(default_factory=list)
    # the uncertainty ablation: the UCB row first, then the rows that score goals otherwise
    uncertainty_ablation: list = field(default_factory=list)
    # tools/eval_segmenter.py's output: the segmenters' per-class IoU on the same val frames
    segmenter_eval: str = ""
    # more paired tables of navigation rows after "what the prediction is worth": each
    # {lead: the sentence that says what the pairs compare, pairs: [[a, b], …] → a − b}
    pair_tables: list = field(default_factory=list)
    output: str = "docs/results.md"
    # figures 4.5 / 4.6 of the main navigation row are drawn into <figures>/navigation/; the
    # sweeps' figures 4.2-4.4 (tools/plot_sweep.py) are linked from here when present; empty:
    # the folder figures/ beside the report (docs/figures)
    figures: str = ""
    sweep_figures: dict = field(
        default_factory=lambda: {
            "4.2 (loss weights λ)": "loss_weights_paths",
            "4.3 (CE / focal losses)": "losses_paths",
            "4.4 (LSTM)": "lstm_paths",
        }
    )


def _load_mappers(cfg: ReportConfig, missing: list[str]) -> dict:
    """name → eval.json (+ ``confusion``: its eval_confusion.npz arrays when present)."""
    rows = {}
    for name, path in cfg.mappers.items():
        if not Path(path).exists():
            missing.append(f"mapper `{name}`: {path}")
            continue
        rows[name] = json.loads(Path(path).read_text())
        npz = Path(path).with_name(Path(path).stem + "_confusion.npz")
        if npz.exists():
            with np.load(npz) as z:
                rows[name]["confusion"] = {k: z[k] for k in z.files}
    return rows


def _maps_section(rows: dict) -> list[str]:
    out = ["## Semantic map prediction (thesis table 4.2)", ""]
    l2m = next(
        (ev[p]["l2m"] for ev in rows.values() for p in ("semantic",) if "l2m" in ev[p]), None
    )
    classes = (
        ", ".join(l2m["classes"])
        if l2m
        else "void, chair, table, cushion, sofa, bed, counter, structure, free-space"
    )
    out += [
        "Under L2M's definition, the thesis's (L2M's `SemMapTester`): one confusion matrix over all "
        "windows; occupancy Acc is the overall pixel accuracy, IoU / F1 the mean over its 3 classes; "
        f"semantic Acc / IoU / F1 are means over L2M's 9 classes ({classes}), a class absent from "
        "truth and prediction counting 0.",
        "",
    ]
    for part in ("occupancy", "semantic"):
        out += [f"**{part.capitalize()} prediction** (%)", ""]
        out += ["| method | windows (houses) | Acc | IoU | F1 |", "|---|---|---|---|---|"]
        for name, vals in THESIS_MAPS.items():
            out.append(
                f"| thesis: {name} | 17,900 | " + " | ".join(f"{v:.1f}" for v in vals[part]) + " |"
            )
        for name, ev in rows.items():
            m = ev[part].get("l2m")
            cells = [pct(m[k]) for k in ("accuracy", "iou", "f1")] if m else ["—"] * 3
            out.append(f"| mjnav: {name} | {_windows(ev)} | " + " | ".join(cells) + " |")
        out.append("")
    if rows:
        out += [
            "**mjnav's definition** (mean of per-class recall, IoU and F1 over the classes present in "
            "the ground truth; not comparable with the thesis's table)",
            "",
            "| method | head | Acc | IoU | F1 | classes averaged |",
            "|---|---|---|---|---|---|",
        ]
        for name, ev in rows.items():
            for part in ("occupancy", "semantic"):
                m, cls = ev[part]["mean"], ev[part].get("mean_classes", [])
                out.append(
                    f"| {name} | {part} | {pct(m['accuracy'])} | {pct(m['iou'])} | {pct(m['f1'])} | "
                    f"{len(cls) or '?'}{': ' + ', '.join(cls) if cls else ''} |"
                )
        out += ["", *_beyond_view_table(rows)]
    return out


def _windows(ev: dict) -> str:
    return f"{ev['windows']:,}" + (f" ({ev['houses']})" if "houses" in ev else "")


def _beyond_view_table(rows: dict) -> list[str]:
    out = [
        "**Beyond the field of view and uncertainty** (mjnav only; mjnav's class mean)",
        "",
        "| method | windows | semantic F1 on unobserved cells | copying the projection | AUROC of σ for errors (predicted class) | (all classes) |",
        "|---|---|---|---|---|---|",
    ]
    for name, ev in rows.items():
        u = ev["unobserved_semantic_f1"]
        out.append(
            f"| {name} | {ev['windows']:,} | {pct(u['ensemble'])} | {pct(u['copy_projection'])} | {ev['uncertainty_auroc']:.3f} | {auroc_all(ev)} |"
        )
    return [*out, ""]


def _load_runs(cfg: ReportConfig, missing: list[str], not_run: list[str]) -> dict:
    """name → (summary.json, folder, per-episode records); a row with records but no summary
    yet (still running, or stopped to resume) goes to ``not_run`` with its record count, an
    absent optional row there too, any other absent row to ``missing``."""
    runs = {}
    for name, folder in {**cfg.navigation, **cfg.extra_navigation}.items():
        f = Path(folder)
        if not (f / "summary.json").exists():
            records = read_results(f / "results.jsonl") if (f / "results.jsonl").exists() else []
            if records:
                not_run.append(
                    f"navigation `{name}`: running or stopped to resume, {len(records):,} "
                    f"records so far in {folder} (the tables above use them where rows are "
                    "compared on the records all of them hold)"
                )
                continue
            to = not_run if name in cfg.extra_navigation else missing
            to.append(f"navigation `{name}`: {folder}/summary.json")
            continue
        runs[name] = (
            json.loads((f / "summary.json").read_text()),
            f,
            read_results(f / "results.jsonl"),
        )
    return runs


def _nav_section(runs: dict, counterpart: str) -> list[str]:
    out = [
        "## Multi-object navigation (thesis table 4.3)",
        "",
        "Means over episodes (%) with 95 % intervals [lo, hi]: Wilson for Success, percentile bootstrap "
        "for Progress, SPL and PPL; n episodes per row. SPL and PPL use the exact shortest route "
        "(docs/task.md). The thesis's Multi-obj-L2M used L2M's pre-trained model (thesis 4.2.3): its "
        f"counterpart here is **{counterpart or 'the first row'}**; the other rows are extra.",
        "",
        "| method | stop | n | Success | Progress | SPL | PPL |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, vals in THESIS_NAV.items():
        out.append(f"| thesis: {name} | | 680 | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    for name, (summ, _, _) in runs.items():
        label = f"**{name}**" if name == counterpart else name
        for mode, agg in summ.items():
            cells = [_interval_cell(agg["overall"][m]) for m in METRICS]
            out.append(
                f"| mjnav: {label} | {mode.split('=')[1]} | {agg['episodes']} | "
                + " | ".join(cells)
                + " |"
            )
    out += ["", "**Outcomes** (episodes per way they ended)", ""]
    for name, (summ, _, records) in runs.items():
        modes = by_mode(records)
        for mode, agg in summ.items():
            outcomes = ", ".join(f"{k} {v}" for k, v in agg["outcomes"].items())
            out.append(f"- {name}, {mode}: {outcomes}{wrong_stop_text(modes.get(mode, []))}")
    return out + ["", *_pairs_table(runs)]


def wrong_stop_text(records: list[dict]) -> str:
    """Where the wrong stops were (:func:`mjnav.task.tracker.wrong_stop_distance`), as a clause
    for the outcomes line; empty when the records predate the detail."""
    wrong = [r for r in records if r.get("failure") == "wrong_stop"]
    d = [x for x in map(wrong_stop_distance, wrong) if x is not None]
    if not d:
        return ""
    d = np.array(d)
    part = "" if len(d) == len(wrong) else f" ({len(d)} of {len(wrong)} with it recorded)"
    return (
        f"; wrong stops{part}: median {np.median(d):.1f} m (geodesic) from the nearest remaining "
        f"target's view points, {int((d <= 0.5).sum())} within 0.5 m, "
        f"{int((d > 2.0).sum())} beyond 2 m"
    )


def _interval_cell(value: list) -> str:
    if len(value) == 3:
        return fmt(*value, percent=True)
    return f"{100 * value[0]:.1f}"  # a summary written before intervals were [mean, lo, hi]


def _pairs_table(runs: dict) -> list[str]:
    combos = sorted(
        {c for s, _, _ in runs.values() for a in s.values() for c in a["per_combination"]}
    )
    if not combos:
        return []
    out = [
        "**Per target pair** (success %, oracle_stop=false / true; figures 4.5, 4.6: § Figures)",
        "",
        "| pair | " + " | ".join(runs) + " |",
        "|---|" + "---|" * len(runs),
    ]
    for c in combos:
        cells = []
        for summ, _, _ in runs.values():
            vals = [
                pct(a["per_combination"][c]["success"]) if c in a["per_combination"] else "—"
                for a in summ.values()
            ]
            cells.append(" / ".join(vals))
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    return [*out, ""]


def wall_text(t: dict, records: int | None = None) -> str:
    """A row's wall time from its timing.json: the last run's loop, and for a row run over
    several sittings (some stopped before their end, see policy.protocol.SittingLog) their sum
    and the rate over all of them. With ``records`` (the row's), a row whose logged sittings
    made fewer (its earlier sittings predate the log, or were lost) says so: its time is
    then a part's only."""
    text = f"loop {t['wall_s']:.0f} s ({t['env_steps_per_s']:.1f} env-steps/s)"
    sittings = t.get("sittings") or []
    logged = sum(x["records"] for x in sittings)
    if records is not None and logged < records and not t.get("earlier_runs"):
        text += (
            f" for {logged} of its {records} records (the sittings that made the others are "
            "not logged; their time is not in this)"
            if sittings
            else " (an unknown share of its records: no sittings log)"
        )
    if len(sittings) > 1:
        wall = sum(x["wall_s"] for x in sittings)
        steps = sum(x["job_steps"] for x in sittings)
        cut = sum(not x["done"] for x in sittings)
        text += (
            f", {wall:.0f} s over {len(sittings)} sittings ({cut} stopped before their end; "
            f"{steps / wall:.1f} episode steps/s over all)"
        )
    elif t.get("earlier_runs"):
        text += (
            f", {t['total_wall_s']:.0f} s over {len(t['earlier_runs']) + 1} runs "
            "(resumed; the last run's rate)"
        )
    return text


def _provenance(runs: dict) -> list[str]:
    lines = []
    for name, (_, folder, records) in runs.items():
        conf = (
            json.loads((folder / "config.json").read_text())
            if (folder / "config.json").exists()
            else {}
        )
        scenes = sorted({r["scene_id"] for r in records})
        scene_dir = Path(
            conf.get("scenes_dir")
            or split_dir(
                conf.get("generate", {}).get("split", "val"),
                "",
                conf.get("generate", {}).get("house_size", "small"),  # runs made before sizes
            )
        )
        hashes = []
        for s in scenes:
            if (scene_dir / s / "manifest.json").exists():
                hashes.append(f"{s} {content_hash(scene_dir / s)[:12]}")
            else:
                hashes.append(f"{s} (not on disk)")
        wall = ""
        if (folder / "timing.json").exists():
            wall = "; " + wall_text(json.loads((folder / "timing.json").read_text()), len(records))
        source = SOURCES.get(conf.get("method", ""))  # (a record of a method since renamed: None)
        weights = (
            f", checkpoints `{conf.get('checkpoints')}`" if source and source.needs_ensemble else ""
        )
        # the house size preset (runs made before there were sizes used the small houses)
        weights += f", {conf.get('generate', {}).get('house_size', 'small')} houses"
        # (the oracle's maps are the truth: no labels of either kind)
        labels = (
            f"segmentation {conf.get('segmentation')}, " if not source or source.observes else ""
        )
        lines.append(
            f"- **{name}**: `{folder}`; method {conf.get('method')}{weights}, {labels}"
            f"per_combination {conf.get('per_combination')}, "
            f"episode seed {conf.get('generate', {}).get('seed')}, step budget {conf.get('task', {}).get('max_steps_per_target')} per target{wall}; "
            f"scenes: {', '.join(hashes)}"
        )
    return lines


def _reading(cfg: ReportConfig, maps: dict, runs: dict) -> list[str]:
    out = [
        "## Reading: which of the thesis's findings hold here",
        "",
        "A finding holds (or fails) only when the 95 % interval of the paired difference — the same "
        "windows or episodes on both sides, bootstrap over houses or episodes — excludes 0; "
        "otherwise it is not distinguishable at that n. The intervals cover the evaluation sample "
        "only: each row is one trained ensemble, so the spread between training seeds is not in them.",
        "",
    ]
    out += map_findings(
        maps, cfg.baseline_mapper, cfg.best_mapper, cfg.mapper_pairs
    ) + nav_findings(runs, cfg.main_navigation, cfg.stop_navigation, cfg.thesis_policy_navigation)
    return out + [
        "",
        "Differences of setting that limit the comparison: mjnav's houses are procedural ones at MP3D's scale, "
        "not scans (docs/scenes.md; route lengths in docs/task.md); the mapper is a narrow ensemble (width 8 "
        "against ResNet-18's 64) trained for ≈ 1–2 thousand optimiser steps per member on a 2-core CPU against "
        "the thesis's 40 epochs (docs/mapping.md, weights/README.md); and the local policy is an FMM planner "
        "on the predicted occupancy, not DD-PPO.",
        "",
    ]


def _mapper_provenance(maps: dict, cfg: ReportConfig) -> list[str]:
    lines = []
    for name, ev in maps.items():
        folder = Path(ev.get("checkpoints") or Path(cfg.mappers[name]).parent)
        ck = next(
            (folder / f for f in ("config.json", "train_config.json") if (folder / f).exists()),
            None,
        )
        c = json.loads(ck.read_text()) if ck else {}
        lines.append(
            f"- mapper **{name}**: checkpoints `{folder}`, evaluated on `{ev.get('data', '?')}` "
            f"({ev['windows']:,} windows of {ev.get('houses', '?')} houses, segmentation "
            f"{ev.get('segmentation', '?')}); trained on "
            f"`{c.get('data')}`, model {c.get('model')}, loss {c.get('loss')}, epochs {c.get('epochs')}"
            + (
                f" on top of `{c['init']}` (init=; its command.txt lists the chain)"
                if c.get("init")
                else ""
            )
            + f", seed {c.get('seed')}"
        )
    return lines


def _figures_section(cfg: ReportConfig, runs: dict, main: str) -> list[str]:
    """Figures 4.2-4.6 as PNGs under ``cfg.figures``, linked relative to the report."""
    report_dir = Path(cfg.output).resolve().parent
    out_dir = Path(cfg.figures) if cfg.figures else report_dir / "figures"
    rel = lambda p: os.path.relpath(Path(p).resolve(), report_dir)  # noqa: E731
    lines = ["## Figures", ""]
    for caption, stem in cfg.sweep_figures.items():
        png, js = out_dir / f"{stem}.png", out_dir / f"{stem}.json"
        if not png.exists():
            lines.append(f"- Figure {caption}: not made (`tools/reproduce.sh` with SWEEPS=1)")
            continue
        budget = ""
        if js.exists():
            settings = json.loads(js.read_text()).get("settings", {})
            seeds = sorted({v.get("seeds") for v in settings.values() if isinstance(v, dict)})
            budget = f" ({len(settings)} settings, {'/'.join(map(str, seeds))} seeds each)"
        lines.append(f"- Figure {caption}{budget}: [{png.name}]({rel(png)})")
    if main in runs:
        pngs = combination_plots(runs[main][2], out_dir / "navigation", title=main)
        for fig_no, png in zip(("4.5", "4.6"), pngs, strict=True):
            lines.append(f"- Figure {fig_no} ({main}): ![{png.stem}]({rel(png)})")
    return [*lines, ""]


def worth_section(cfg: ReportConfig) -> list[str]:
    """What the prediction is worth: from no prediction (frontier) through the learned and the
    perfect predictor to the true map, on the episodes all rows hold, paired by episode."""
    rows = {**cfg.navigation, **cfg.extra_navigation}
    ladder = [n for n in cfg.worth_ladder if n in rows]
    recs, n_keys, own = shared_records(ladder, rows)
    if len(recs) < 2:
        return []
    names = [n for n in ladder if n in recs]
    out = [
        "## What the prediction is worth",
        "",
        "From no prediction to the true map, on the episode × stop-mode records every row holds "
        f"({n_keys:,}; each row's own count: "
        + ", ".join(f"{n} {k:,}" for n, k in own.items())
        + "). A row still running counts the episodes it has finished, which follow the "
        "protocol's order (house by house), so a partial comparison covers fewer houses. "
        "The perfect predictor puts the ground truth's crop (the training labels) where the "
        "ensemble's prediction goes, with the same windows, registration, fusion, segmenter and "
        "stop: it bounds what any predictor of L2M's crop can add to this agent.",
        "",
        "| row | stop | n | Success % | SPL % |",
        "|---|---|---|---|---|",
    ]
    for n in names:
        for mode, rs in by_mode(recs[n]).items():
            su = 100 * sum(r["success"] for r in rs) / len(rs)
            spl = 100 * sum(r["spl"] for r in rs) / len(rs)
            out.append(f"| {n} | {mode.split('=')[1]} | {len(rs)} | {su:.1f} | {spl:.1f} |")
    pairs = [(b, names[0]) for b in names[1:]] + [
        (b, a) for a, b in zip(names[1:-1], names[2:], strict=True)
    ]
    out += [
        "",
        "Paired differences (95 % bootstrap over episodes; ↑ / ↓: the interval excludes 0):",
        "",
    ]
    out += paired_rows(recs, list(dict.fromkeys(pairs)))
    out += _ablation_rows(cfg, rows)
    return [*out, ""]


def segmenter_section(cfg: ReportConfig, missing: list[str]) -> list[str]:
    """The segmenters' IoU per class (the five target classes, then L2M's other classes, then
    the means), each with its interval over houses, and each minus the baseline, paired."""
    if not cfg.segmenter_eval:
        return []
    path = Path(cfg.segmenter_eval)
    if not path.is_file():
        missing.append(f"segmenter evaluation {portable(str(path))} (tools/eval_segmenter.py)")
        return []
    ev = json.loads(path.read_text())
    names, base = list(ev["segmenters"]), ev["baseline"]
    rows = list(
        dict.fromkeys([*ev["summaries"]["target_classes"], *ev["summaries"]["l2m_classes"]])
    )
    rows += [f"mean_iou_{k}" for k in ev["summaries"]]
    others = [n for n in names if n != base]
    out = [
        "## Segmentation",
        "",
        f"The segmenters' IoU on the same {ev['frames']:,} val frames ({ev['windows']} whole windows "
        f"of `{ev['data']}`, {ev['houses']} houses; `tools/eval_segmenter.py`), run as online "
        "(BatchNorm folded), against the simulator's labels: the confusion pooled over all frames, "
        "95 % cluster-bootstrap intervals over houses, differences paired on the same houses "
        "(↑ / ↓: the interval excludes 0). Target classes first, then L2M's other classes; a "
        "class absent from the frames has no row.",
        "",
        "| class | "
        + " | ".join(f"{n} IoU %" for n in names)
        + "".join(f" | {n} − {base} (points)" for n in others)
        + " |",
        "|---|" + "---|" * (len(names) + len(others)),
    ]
    for r in rows:
        if r not in ev["segmenters"][base]["iou"]:
            continue
        cells = [
            _interval_cell(ev["segmenters"][n]["iou"].get(r, [float("nan")] * 3)) for n in names
        ]
        for n in others:
            d = ev["minus_baseline"][n].get(r)
            if d is None:
                cells.append("—")
                continue
            text = describe(d["mean"], d["lo"], d["hi"], d["n"], "houses", 100, 1)
            cells.append(text + arrow(d["verdict"]))
        label = r.replace("mean_iou_", "mean, ").replace("l2m", "L2M's").replace("_", " ")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out += ["", "Weights: " + ", ".join(f"{n} `{ev['segmenters'][n]['path']}`" for n in names), ""]
    return out


def _ablation_rows(cfg: ReportConfig, rows: dict) -> list[str]:
    """The uncertainty ablation's paired table: the UCB row against each other scoring, each
    pair on the records both of its rows hold (a row still running does not shrink the
    others' comparisons)."""
    abl = [n for n in cfg.uncertainty_ablation if n in rows]
    if len(abl) < 2:
        return []
    table, counts = _pairs_on_shared([(abl[0], other) for other in abl[1:]], rows)
    if not table:
        return []
    return [
        "",
        "**Does σ help goal selection?** The same ensemble scoring goals by the upper confidence "
        "bound μ + α1σ (α1 = 0.1), by the mean alone (α1 = 0) and by σ alone, each against the "
        "first on the records both hold (each row's own count: "
        + ", ".join(f"{n} {k:,}" for n, k in counts.items())
        + "):",
        "",
        *table,
    ]


def _pairs_on_shared(pairs: list[tuple[str, str]], rows: dict) -> tuple[list[str], dict]:
    """One paired table of the pairs (a, b), each on the records both of its rows hold; and
    each row's own record count. Pairs whose rows lack records are left out."""
    table, counts = [], {}
    for a, b in pairs:
        if a not in rows or b not in rows:
            continue
        recs, _, own = shared_records([a, b], rows)
        if len(recs) < 2:
            continue
        counts |= own
        table += paired_rows(recs, [(a, b)])[(2 if table else 0) :]
    return table, counts


def pair_tables(cfg: ReportConfig) -> list[str]:
    """``cfg.pair_tables``: each a lead and a paired table of its pairs of rows, each pair on
    the records both hold (e.g. rows that differ in the segmenter alone)."""
    rows = {**cfg.navigation, **cfg.extra_navigation}
    out = []
    for spec in cfg.pair_tables:
        lead, pairs = spec["lead"], spec["pairs"]
        table, counts = _pairs_on_shared([tuple(p) for p in pairs], rows)
        if table:
            out += [
                lead
                + ", paired on the records both hold (each row's own count: "
                + ", ".join(f"{n} {k:,}" for n, k in counts.items())
                + "; a row stopped early holds the episodes its workers reached, each worker's "
                "houses in the protocol's order):",
                "",
                *table,
                "",
            ]
    return out


def check_row_names(cfg: ReportConfig) -> None:
    """Every row a setting names must be a row of ``navigation`` or ``extra_navigation`` (a
    typo, or a YAML flow list that split a name at its comma, would otherwise drop a finding
    without a word)."""
    rows = {**cfg.navigation, **cfg.extra_navigation}
    named = {
        "main_navigation": [cfg.main_navigation],
        "thesis_policy_navigation": [cfg.thesis_policy_navigation],
        "stop_navigation": cfg.stop_navigation,
        "worth_ladder": cfg.worth_ladder,
        "uncertainty_ablation": cfg.uncertainty_ablation,
    }
    for k, spec in enumerate(cfg.pair_tables):
        if not isinstance(spec, dict) or set(spec) != {"lead", "pairs"}:
            raise ValueError(
                f"make_report: pair_tables[{k}] must hold exactly `lead` (a sentence) and "
                "`pairs` (a list of [a, b] row names)"
            )
        named[f"pair_tables[{k}]"] = [n for pair in spec["pairs"] for n in pair]
    for key, names in named.items():
        unknown = [n for n in names if n and n not in rows]
        if unknown:
            raise ValueError(
                f"make_report: {key} names {unknown}, which are not rows of `navigation` "
                f"({', '.join(rows)}); use the rows' names exactly (in YAML, quote a name "
                "with a comma or write the list one '- name' per line)"
            )


def run(cfg: ReportConfig) -> Path:
    check_row_names(cfg)
    missing: list[str] = []
    not_run: list[str] = []
    maps, runs = _load_mappers(cfg, missing), _load_runs(cfg, missing, not_run)
    counterpart = cfg.main_navigation or next(iter(runs), "")
    lines = [
        "# mjnav results beside the thesis",
        "",
        f"Generated by `python tools/make_report.py` from the runs' output files (commit {git_commit()}); "
        "do not edit by hand.",
        "",
    ]
    if cfg.command:
        lines += [f"Made with: {cfg.command}", ""]
    lines += _maps_section(maps) + segmenter_section(cfg, missing)
    lines += _nav_section(runs, counterpart) + worth_section(cfg) + pair_tables(cfg)
    lines += _reading(cfg, maps, runs)
    lines += _figures_section(cfg, runs, counterpart)
    lines += ["## Provenance", "", *_provenance(runs), *_mapper_provenance(maps, cfg)]
    if missing:
        lines += ["", "## Missing inputs", ""] + [f"- {m}" for m in missing]
    if not_run:
        lines += ["", "## Rows not finished, and optional rows not run", ""]
        lines += [cfg.extra_note, ""] if cfg.extra_note else []
        lines += [f"- {m}" for m in not_run]
    out = Path(cfg.output)
    # (paths relative to the repository: the report names no machine's folders)
    write_atomic(out, portable("\n".join(lines) + "\n"))
    return out
