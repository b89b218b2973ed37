"""Evaluate a trained mapping ensemble on val map data: table 4.2 metrics (per class and mean,
occupancy and semantics), F1 on unobserved cells against copying the projection, and the AUROC of
the ensemble's σ for misclassified cells. Writes JSON and prints a table.

    python tools/eval_mapper.py checkpoints=outputs/mapper data=outputs/map_data/val.h5
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.evaluate import EvalConfig, run
from mapping.metrics import OCCUPANCY_CLASSES
from mjnav.categories import CATEGORIES
from mjnav.cli import run_tool

ConfigStore.instance().store(name="eval_mapper_schema", node=EvalConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval_mapper")
def main(cfg: DictConfig) -> None:
    r = run_tool(run, cfg)
    print(f"{r['members']} members, {r['windows']} windows from {r['houses']} houses")
    print("| head | definition | Acc | IoU | F1 | classes averaged |\n|---|---|---|---|---|---|")
    for head in ("occupancy", "semantic"):
        m, l2m = r[head]["mean"], r[head]["l2m"]
        print(
            f"| {head} | L2M (table 4.2) | {l2m['accuracy']:.3f} | {l2m['iou']:.3f} | {l2m['f1']:.3f} "
            f"| {', '.join(l2m['classes'])} (Acc: {l2m['accuracy_kind']}) |"
        )
        print(
            f"| {head} | mjnav, classes present | {m['accuracy']:.3f} | {m['iou']:.3f} | {m['f1']:.3f} "
            f"| {len(r[head]['mean_classes'])}: {', '.join(r[head]['mean_classes'])} (Acc: mean recall) |"
        )
    f1 = r["semantic"]["per_class"]["f1"]
    print(
        "per class F1: "
        + ", ".join(f"{CATEGORIES[i]} {v:.2f}" for i, v in enumerate(f1) if v is not None)
    )
    c, un = (
        r["occupancy_copy_projection"]["l2m"],
        r["occupancy_unobserved"]["per_class"]["accuracy"],
    )
    print(
        f"occupancy F1 (L2M's) of copying the projection {c['f1']:.3f}; the ensemble's recall on "
        "unobserved cells: "
        + ", ".join(
            f"{n} {'-' if v is None else f'{v:.2f}'}"
            for n, v in zip(OCCUPANCY_CLASSES, un, strict=True)
        )
    )
    u = r["unobserved_semantic_f1"]
    print(
        f"unobserved cells, semantic mean F1: ensemble {u['ensemble']:.3f} vs copying the projection {u['copy_projection']:.3f}"
    )
    print(
        f"AUROC for misclassified cells: sigma of the predicted class {r['uncertainty_auroc']:.3f}, "
        f"over all classes {r['uncertainty_auroc_all_classes']:.3f}, on unobserved cells "
        f"{r['uncertainty_auroc_unobserved']:.3f}; 1 - top probability (reference) "
        f"{r['uncertainty_auroc_max_probability']:.3f}"
    )


if __name__ == "__main__":
    main()
