"""Write docs/results.md from the runs' output files: mjnav's numbers beside the thesis's tables
4.2 and 4.3, with the configs, seeds, scene hashes and commit that produced them, and a reading
of which findings hold (decided from the numbers, not typed).

    python tools/make_report.py [output=docs/results.md]

Inputs (conf/make_report.yaml): the ``eval.json`` of each mapper (tools/eval_mapper.py) and the
output folder of each navigation run (tools/evaluate.py: summary.json, config.json,
results.jsonl). Missing inputs are listed in the report, not invented.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.scene.bundle import content_hash
from mjnav.task.metrics import METRICS
from mjnav.task.report import read_results

# thesis, table 4.2 (percent): occupancy and semantic prediction, mean over classes
THESIS_MAPS = {
    "L2M": {"occupancy": (65.2, 45.5, 61.9), "semantic": (31.2, 20.1, 30.5)},
    "L2M+FocalLoss+LSTM": {"occupancy": (66.0, 46.5, 63.0), "semantic": (29.0, 21.1, 31.7)},
}
# thesis, table 4.3 (percent): Success, Progress, SPL, PPL over 680 MP3D val episodes
THESIS_NAV = {
    "Multi-obj-L2M (oracle_stop=false)": (2.35, 11.98, 2.46, 9.27),
    "Multi-obj-L2M-OS (oracle_stop=true)": (17.60, 41.53, 15.98, 35.30),
}


@dataclass
class ReportConfig:
    """Schema of ``conf/make_report.yaml``."""

    mappers: dict = field(default_factory=dict)  # row name → eval.json
    navigation: dict = field(default_factory=dict)  # row name → tools/evaluate.py output folder
    baseline_mapper: str = "L2M baseline"
    best_mapper: str = "focal + λ + LSTM"
    main_navigation: str = ""  # the row the reading compares with the thesis (empty: the first)
    command: str = ""  # how the inputs were made (a line of text for the report)
    output: str = "docs/results.md"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _maps_section(cfg: ReportConfig, missing: list[str]) -> tuple[list[str], dict]:
    rows = {}
    for name, path in cfg.mappers.items():
        if Path(path).exists():
            rows[name] = json.loads(Path(path).read_text())
        else:
            missing.append(f"mapper `{name}`: {path}")
    out = ["## Semantic map prediction (thesis table 4.2)", ""]
    for part in ("occupancy", "semantic"):
        out += [f"**{part.capitalize()} prediction** (mean over classes, %)", ""]
        out += ["| method | Acc | IoU | F1 |", "|---|---|---|---|"]
        for name, vals in THESIS_MAPS.items():
            out.append(f"| thesis: {name} | " + " | ".join(f"{v:.1f}" for v in vals[part]) + " |")
        for name, ev in rows.items():
            m = ev[part]["mean"]
            out.append(
                f"| mjnav: {name} | {_pct(m['accuracy'])} | {_pct(m['iou'])} | {_pct(m['f1'])} |"
            )
        out.append("")
    if rows:
        out += [
            "**Beyond the field of view and uncertainty** (mjnav only)",
            "",
            "| method | windows | semantic F1 on unobserved cells | copying the projection | AUROC of σ for errors (predicted class) | (all classes) |",
            "|---|---|---|---|---|---|",
        ]
        for name, ev in rows.items():
            u = ev["unobserved_semantic_f1"]
            out.append(
                f"| {name} | {ev['windows']} | {_pct(u['ensemble'])} | {_pct(u['copy_projection'])} | {ev['uncertainty_auroc']:.3f} | {_auroc_all(ev)} |"
            )
        out.append("")
    return out, rows


def _auroc_all(ev: dict) -> str:
    x = ev.get("uncertainty_auroc_all_classes")
    return "—" if x is None else f"{x:.3f}"


def _nav_section(cfg: ReportConfig, missing: list[str]) -> tuple[list[str], dict, list[str]]:
    runs, provenance = {}, []
    for name, folder in cfg.navigation.items():
        f = Path(folder)
        if not (f / "summary.json").exists():
            missing.append(f"navigation `{name}`: {folder}/summary.json")
            continue
        runs[name] = (json.loads((f / "summary.json").read_text()), f)
    out = [
        "## Multi-object navigation (thesis table 4.3)",
        "",
        "Means over episodes (%) with 95 % confidence intervals (normal approximation).",
        "",
        "| method | stop | episodes | Success | Progress | SPL | PPL |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, vals in THESIS_NAV.items():
        out.append(f"| thesis: {name} | | 680 | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    for name, (summ, _) in runs.items():
        for mode, agg in summ.items():
            cells = []
            for m in METRICS:
                mean, half = agg["overall"][m]
                cells.append(
                    f"{100 * mean:.1f} ± {100 * half:.1f}" if half == half else f"{100 * mean:.1f}"
                )
            out.append(
                f"| mjnav: {name} | {mode.split('=')[1]} | {agg['episodes']} | "
                + " | ".join(cells)
                + " |"
            )
    out += ["", "**Outcomes** (episodes per way they ended)", ""]
    for name, (summ, _) in runs.items():
        for mode, agg in summ.items():
            outcomes = ", ".join(f"{k} {v}" for k, v in agg["outcomes"].items())
            out.append(f"- {name}, {mode}: {outcomes}")
    out += [
        "",
        "**Per target pair** (success %, oracle_stop=false / true; figures 4.5, 4.6 are the PNGs in each run folder)",
        "",
    ]
    combos = sorted({c for s, _ in runs.values() for a in s.values() for c in a["per_combination"]})
    if combos:
        out += ["| pair | " + " | ".join(runs) + " |", "|---|" + "---|" * len(runs)]
        for c in combos:
            cells = []
            for summ, _ in runs.values():
                vals = [
                    _pct(a["per_combination"][c]["success"]) if c in a["per_combination"] else "—"
                    for a in summ.values()
                ]
                cells.append(" / ".join(vals))
            out.append(f"| {c} | " + " | ".join(cells) + " |")
        out.append("")
    for name, (_, folder) in runs.items():
        conf = (
            json.loads((folder / "config.json").read_text())
            if (folder / "config.json").exists()
            else {}
        )
        scenes = sorted({r["scene_id"] for r in read_results(folder / "results.jsonl")})
        scene_dir = Path(
            conf.get("scenes_dir") or f"scenes/{conf.get('generate', {}).get('split', 'val')}"
        )
        hashes = []
        for s in scenes:
            if (scene_dir / s / "manifest.json").exists():
                hashes.append(f"{s} {content_hash(scene_dir / s)[:12]}")
            else:
                hashes.append(f"{s} (not on disk)")
        provenance.append(
            f"- **{name}**: `{folder}`; method {conf.get('method')}, checkpoints `{conf.get('checkpoints')}`, "
            f"segmentation {conf.get('segmentation')}, per_combination {conf.get('per_combination')}, "
            f"episode seed {conf.get('generate', {}).get('seed')}, step budget {conf.get('task', {}).get('max_steps_per_target')} per target; "
            f"scenes: {', '.join(hashes)}"
        )
    return out, runs, provenance


def _reading(cfg: ReportConfig, maps: dict, runs: dict) -> list[str]:
    out = ["## Reading: which of the thesis's findings hold here", ""]
    b, s = maps.get(cfg.baseline_mapper), maps.get(cfg.best_mapper)
    if b and s:
        for part in ("occupancy", "semantic"):
            fb, fs = b[part]["mean"]["f1"], s[part]["mean"]["f1"]
            holds = fs > fb
            out.append(
                f"- Focal loss + loss weights + LSTM {'improve' if holds else 'do not improve'} the {part} "
                f"mean F1 over the L2M baseline ({_pct(fb)} → {_pct(fs)} %; thesis: "
                f"{THESIS_MAPS['L2M'][part][2]} → {THESIS_MAPS['L2M+FocalLoss+LSTM'][part][2]}): "
                f"{'holds' if holds else 'does not hold'}."
            )
        for name, ev in ((cfg.baseline_mapper, b), (cfg.best_mapper, s)):
            u = ev["unobserved_semantic_f1"]
            beat = u["ensemble"] > u["copy_projection"]
            out.append(
                f"- {name}: prediction beyond the field of view {'beats' if beat else 'does not beat'} copying the "
                f"projection on unobserved cells (F1 {_pct(u['ensemble'])} vs {_pct(u['copy_projection'])} %); "
                f"the ensemble's σ {'predicts' if ev['uncertainty_auroc'] > 0.6 else 'does not reliably predict'} its errors "
                f"(AUROC {ev['uncertainty_auroc']:.2f} for the predicted class's σ, {_auroc_all(ev)} for the spread "
                f"over all classes; target > 0.6)."
            )
    main = cfg.main_navigation or next(iter(runs), "")
    if main in runs:
        summ = runs[main][0]
        own, orc = summ.get("oracle_stop=false"), summ.get("oracle_stop=true")
        if own and orc:
            so, sr = own["overall"]["success"][0], orc["overall"]["success"][0]
            po, pr = own["overall"]["progress"][0], orc["overall"]["progress"][0]
            out.append(
                f"- The stop decision is the bottleneck (thesis: success 2.4 → 17.6 %, progress 12.0 → 41.5 % with the oracle stop): "
                f"in mjnav ({main}) success {_pct(so)} → {_pct(sr)} %, progress {_pct(po)} → {_pct(pr)} % — "
                f"{'holds' if sr > so and pr > po else 'does not hold'}."
            )
    for other in runs:
        if other == main or main not in runs:
            continue
        a, o = runs[main][0], runs[other][0]
        for mode in a:
            if mode in o:
                sa, so_ = a[mode]["overall"]["success"][0], o[mode]["overall"]["success"][0]
                out.append(f"- {main} vs {other} ({mode}): success {_pct(sa)} vs {_pct(so_)} %.")
    out += [
        "",
        "Differences of setting that limit the comparison: mjnav's procedural houses are smaller than MP3D's "
        "(shortest routes of a few metres), the mapper is a narrow CPU-sized ensemble trained on a small "
        "dataset (see docs/mapping.md), and the local policy is an FMM planner on the predicted occupancy, not DD-PPO.",
        "",
    ]
    return out


def run(cfg: ReportConfig) -> Path:
    missing: list[str] = []
    maps_md, maps = _maps_section(cfg, missing)
    nav_md, runs, provenance = _nav_section(cfg, missing)
    lines = [
        "# mjnav results beside the thesis",
        "",
        f"Generated by `python tools/make_report.py` from the runs' output files (commit {_git_commit()}); "
        "do not edit by hand.",
        "",
    ]
    if cfg.command:
        lines += [f"Made with: {cfg.command}", ""]
    lines += maps_md + nav_md + _reading(cfg, maps, runs)
    lines += ["## Provenance", ""] + provenance
    for name, path in cfg.mappers.items():
        ck = Path(path).parent / "config.json"
        if ck.exists():
            c = json.loads(ck.read_text())
            lines.append(
                f"- mapper **{name}**: `{Path(path).parent}`; data `{c.get('data')}`, model {c.get('model')}, "
                f"loss {c.get('loss')}, epochs {c.get('epochs')}"
                + (
                    f" on top of the weights in `{c['init']}` (init=; its command.txt lists the whole chain)"
                    if c.get("init")
                    else ""
                )
                + f", seed {c.get('seed')}, segmentation {c.get('segmentation')}"
            )
    if missing:
        lines += ["", "## Missing inputs", ""] + [f"- {m}" for m in missing]
    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out)
    return out


ConfigStore.instance().store(name="make_report_schema", node=ReportConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="make_report")
def main(cfg: DictConfig) -> None:
    print(run_tool(run, cfg))


if __name__ == "__main__":
    main()
