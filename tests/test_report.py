"""docs/results.md is made from run outputs: the report tool reads them, never invents them."""

import json
import sys
from pathlib import Path

from mjnav.task.report import summary, table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import make_report  # noqa: E402


def _record(eid, stop, success, progress, combo=("bed", "chair")):
    return {
        "episode_id": eid,
        "scene_id": "val_00000",
        "categories": list(combo),
        "reached": [],
        "oracle_stop": stop,
        "failure": None if success else "step_budget",
        "success": success,
        "progress": progress,
        "spl": 0.5 * success,
        "ppl": 0.5 * progress,
    }


def _mapper_eval(sem_f1, unobs, copy, auroc):
    mean = {"accuracy": 0.5, "iou": 0.3, "f1": 0.4}
    return {
        "windows": 10,
        "occupancy": {"mean": mean},
        "semantic": {"mean": {"accuracy": 0.2, "iou": 0.1, "f1": sem_f1}},
        "unobserved_semantic_f1": {"ensemble": unobs, "copy_projection": copy},
        "uncertainty_auroc": auroc,
    }


def test_report_puts_runs_beside_the_thesis_and_reads_them(tmp_path):
    (tmp_path / "base.json").write_text(json.dumps(_mapper_eval(0.10, 0.05, 0.02, 0.55)))
    best = {**_mapper_eval(0.12, 0.07, 0.02, 0.58), "uncertainty_auroc_all_classes": 0.625}
    (tmp_path / "best.json").write_text(json.dumps(best))
    nav = tmp_path / "nav"
    nav.mkdir()
    results = [
        _record("a", False, 0.0, 0.5),
        _record("b", False, 0.0, 0.0),
        _record("a", True, 1.0, 1.0),
        _record("b", True, 0.0, 0.5, ("sofa", "table")),
    ]
    (nav / "results.jsonl").write_text("\n".join(json.dumps(r) for r in results) + "\n")
    (nav / "summary.json").write_text(json.dumps(summary(results)))
    (nav / "config.json").write_text(json.dumps({"method": "l2m", "scenes_dir": str(tmp_path)}))
    out = make_report.run(
        make_report.ReportConfig(
            mappers={
                "L2M baseline": str(tmp_path / "base.json"),
                "focal + λ + LSTM": str(tmp_path / "best.json"),
            },
            navigation={"mine": str(nav), "absent": str(tmp_path / "none")},
            output=str(tmp_path / "results.md"),
        )
    )
    text = out.read_text()
    assert "| thesis: L2M | 31.2 | 20.1 | 30.5 |" in text  # table 4.2 as printed in the thesis
    assert "17.60" in text and "41.53" in text  # table 4.3
    assert "| mjnav: focal + λ + LSTM |" in text and "12.0" in text
    assert "improve the semantic mean F1" in text and "holds" in text
    # σ's AUROC: the predicted class's decides the reading; the all-class figure is shown
    assert "| focal + λ + LSTM | 10 | 7.0 | 2.0 | 0.580 | 0.625 |" in text
    assert "| L2M baseline | 10 | 5.0 | 2.0 | 0.550 | — |" in text
    assert text.count("does not reliably predict its errors") == 2
    assert "success 0.0 → 50.0 %" in text  # the stop-decision finding, from the results
    assert "absent" in text.split("## Missing inputs")[1]  # listed, not invented
    assert "val_00000 (not on disk)" in text
    assert "| mine | true | 2 |" in table({"mine": summary(results)})
