"""docs/results.md is made from run outputs: the report tool reads them, never invents them,
and words a finding as holding only when a paired interval separates it."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import load_tool

from mapping.metrics import l2m_metrics
from mjnav.task.report import summary, table
from policy import report as make_report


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


def _confusions(rng, accuracy: float, windows: int = 40) -> dict:
    """Per-window semantic / occupancy confusions of a predictor right ``accuracy`` of the time."""
    truth = rng.choice([0, 1, 3, 15, 17], size=(windows, 200))
    noise = rng.choice([0, 1, 3, 15, 17], size=truth.shape)
    pred = np.where(rng.random(truth.shape) < accuracy, truth, noise)
    sem = np.stack(
        [
            np.bincount(t * 27 + p, minlength=729).reshape(27, 27)
            for t, p in zip(truth, pred, strict=True)
        ]
    )
    occ = np.stack(
        [
            np.bincount((t % 3) * 3 + p % 3, minlength=9).reshape(3, 3)
            for t, p in zip(truth, pred, strict=True)
        ]
    )
    return {
        "semantic": sem,
        "occupancy": occ,
        "semantic_unobserved": sem,
        "copy_unobserved": sem // 2,
        "house": np.arange(windows) // 4,
        "window": np.arange(windows),
    }


def _mapper(tmp_path, name, conf, auroc):
    sem, occ = conf["semantic"].sum(0), conf["occupancy"].sum(0)
    ev = {
        "windows": len(conf["window"]),
        "houses": 10,
        "occupancy": {"mean": {"accuracy": 0.5, "iou": 0.3, "f1": 0.4}, "l2m": l2m_metrics(occ)},
        "semantic": {
            "mean": {"accuracy": 0.2, "iou": 0.1, "f1": 0.12},
            "mean_classes": ["void", "chair"],
            "l2m": l2m_metrics(sem),
        },
        "unobserved_semantic_f1": {"ensemble": 0.07, "copy_projection": 0.02},
        "uncertainty_auroc": auroc,
    }
    (tmp_path / f"{name}.json").write_text(json.dumps(ev))
    np.savez(tmp_path / f"{name}_confusion.npz", **conf)
    return str(tmp_path / f"{name}.json")


def _nav_run(folder: Path, results: list[dict]) -> str:
    folder.mkdir()
    (folder / "results.jsonl").write_text("\n".join(json.dumps(r) for r in results) + "\n")
    (folder / "summary.json").write_text(json.dumps(summary(results)))
    (folder / "config.json").write_text(json.dumps({"method": "l2m", "scenes_dir": str(folder)}))
    return str(folder)


def test_report_puts_runs_beside_the_thesis_and_reads_them_from_paired_intervals(tmp_path):
    rng = np.random.default_rng(0)
    weak, strong = _confusions(rng, 0.3), _confusions(rng, 0.6)
    mappers = {
        "L2M baseline": _mapper(tmp_path, "base", weak, 0.55),
        "focal + λ + LSTM": _mapper(tmp_path, "best", strong, 0.65),
        "more data": _mapper(tmp_path, "more", strong, 0.6),
    }
    # 40 episodes: the oracle stop succeeds far more often (a finding); a second method that
    # differs from the first on 1 of 4 episodes (not one)
    own = [_record(f"e{k}", False, float(k % 10 == 0), 0.1) for k in range(40)]
    orc = [_record(f"e{k}", True, float(k % 2 == 0), 0.6) for k in range(40)]
    few = [_record(f"e{k}", s, float(k == 0), 0.5) for k in range(4) for s in (False, True)]
    # the same ensemble under the thesis's policy: nothing reached on the same 40 episodes
    thesis = [_record(f"e{k}", s, 0.0, 0.0) for k in range(40) for s in (False, True)]
    # with exact labels the own stop does as well as the oracle stop: no bottleneck there
    exact = [_record(f"e{k}", s, float(k % 2 == 0), 0.6) for k in range(40) for s in (False, True)]
    out = make_report.run(
        make_report.ReportConfig(
            mappers=mappers,
            navigation={
                "baseline": _nav_run(tmp_path / "nav", own + orc),
                "other": _nav_run(tmp_path / "nav2", few),
                "thesis policy": _nav_run(tmp_path / "nav3", thesis),
                "exact labels": _nav_run(tmp_path / "nav4", exact),
                "absent": str(tmp_path / "none"),
            },
            extra_navigation={"extra": str(tmp_path / "none2")},
            extra_note="EXTRAS=1 runs it.",
            main_navigation="baseline",
            thesis_policy_navigation="thesis policy",
            stop_navigation=["exact labels", "absent"],
            output=str(tmp_path / "results.md"),
        )
    )
    text = out.read_text()
    assert "| thesis: L2M | 17,900 | 31.2 | 20.1 | 30.5 |" in text  # table 4.2 as printed
    assert "17.6" in text and "41.5" in text  # table 4.3
    l2m_f1 = 100 * l2m_metrics(strong["semantic"].sum(0))["f1"]
    assert "| mjnav: focal + λ + LSTM | 40 (10) | " in text and f"{l2m_f1:.1f} |" in text
    assert "void, chair, table, cushion, sofa, bed, counter, structure, free-space" in text
    reading = text.split("## Reading")[1]
    semantic_line = next(line for line in reading.splitlines() if "improve the semantic F1" in line)
    assert "n = 10 houses" in semantic_line and semantic_line.endswith("**holds**.")
    extra = next(line for line in reading.splitlines() if line.startswith("- more data against"))
    assert "semantic F1 difference +" in extra and "occupancy F1 difference" in extra
    assert (
        "The stop decision is the bottleneck" in reading
        and "success difference +40.0 points" in reading
    )
    stop_lines = [line for line in reading.splitlines() if "bottleneck" in line]
    assert len(stop_lines) == 2  # the main row and the exact-labels row ("absent" has no runs)
    assert "(baseline)" in stop_lines[0] and stop_lines[0].endswith("**holds**.")
    assert "(exact labels)" in stop_lines[1] and "success identical on all n = 40" in stop_lines[1]
    assert stop_lines[1].endswith("**not distinguishable**.")
    # the policy row: all four metrics per stop mode, in one line each (no success-only line)
    policy = [line for line in reading.splitlines() if "improve on the thesis's policy" in line]
    assert len(policy) == 2 and "vs thesis policy" not in reading
    oracle_line = next(line for line in policy if "oracle_stop=true" in line)
    assert (
        "success difference +50.0 points" in oracle_line and "ppl difference +30.0" in oracle_line
    )
    assert oracle_line.endswith("**holds**.")
    # the 4 shared episodes decide nothing
    assert "baseline vs other (oracle_stop=false), success" in reading
    assert all(
        line.endswith("not distinguishable.") for line in reading.splitlines() if "vs other" in line
    )
    # Wilson: 0 of 4 successes is not "0.0 ± 0.0"
    assert "| mjnav: other | false | 4 | 25.0 [4.6, 69.9] |" in text
    assert "**baseline**" in text  # the thesis row's counterpart is named
    missing, optional = text.split("## Missing inputs")[1].split(
        "## Rows not finished, and optional rows not run"
    )
    assert "absent" in missing and "extra" not in missing  # listed, not invented
    assert "EXTRAS=1 runs it." in optional and "`extra`" in optional


def test_a_small_difference_is_not_read_as_a_finding(tmp_path):
    rng = np.random.default_rng(1)
    a = _confusions(rng, 0.40)
    # another predictor of the same skill, on windows of the same houses: noise only
    b = _confusions(np.random.default_rng(2), 0.40)
    mappers = {
        "L2M baseline": _mapper(tmp_path, "base", a, 0.55),
        "focal + λ + LSTM": _mapper(tmp_path, "best", b, 0.55),
    }
    text = make_report.run(
        make_report.ReportConfig(mappers=mappers, output=str(tmp_path / "r.md"))
    ).read_text()
    line = next(x for x in text.splitlines() if "improve the semantic F1" in x)
    assert line.endswith("**not distinguishable**."), line


def test_a_second_pair_is_read_against_its_own_baseline(tmp_path):
    rng = np.random.default_rng(3)
    weak, mid, strong = (_confusions(rng, a) for a in (0.3, 0.45, 0.7))
    mappers = {
        "L2M baseline": _mapper(tmp_path, "base", mid, 0.55),
        "focal + λ + LSTM": _mapper(tmp_path, "best", mid, 0.55),
        "L2M baseline, more data": _mapper(tmp_path, "base2", strong, 0.6),
        "focal + λ + LSTM, more data": _mapper(tmp_path, "best2", weak, 0.6),
    }
    text = make_report.run(
        make_report.ReportConfig(
            mappers=mappers,
            mapper_pairs={"focal + λ + LSTM, more data": "L2M baseline, more data"},
            output=str(tmp_path / "r.md"),
        )
    ).read_text()
    reading = text.split("## Reading")[1].splitlines()
    second = [
        x for x in reading if "(focal + λ + LSTM, more data against L2M baseline, more data)" in x
    ]
    assert len(second) == 2  # occupancy and semantics, against its own baseline: weaker there
    assert all(x.endswith("**does not hold (the opposite is measured)**.") for x in second)
    first = next(x for x in reading if "improve the semantic F1" in x and "more data" not in x)
    assert first.endswith("**not distinguishable**.")  # the same confusions on both sides
    # the pair's best is not also read as an extra against the first baseline; its baseline is
    extras = [x for x in reading if " against L2M baseline (L2M's definition)" in x]
    assert [x.split(" against ")[0] for x in extras] == ["- L2M baseline, more data"]


def test_table_prints_n_and_intervals():
    results = [_record("a", True, 1.0, 1.0), _record("b", True, 0.0, 0.5)]
    md = table({"mine": summary(results)})
    assert "| mine | true | 2 | 0.500 [0.095, 0.905] |" in md


def test_the_pair_and_co_occurrence_findings_are_read_within_houses(tmp_path):
    from mjnav.task.episode import Episode, save_episodes

    rng = np.random.default_rng(4)
    pairs = [("chair", "table"), ("cabinet", "table"), ("bed", "sofa"), ("bed", "chair")]
    episodes, records = [], []
    for h in range(10):
        for k in range(24):
            a, b = pairs[k % 4]
            gap = float(rng.uniform(0.5, 12.0))  # how far apart the two targets' instances lie
            eid = f"val_{h:05d}:{k:04d}"
            goals = {a: [{"object_id": 1, "position": [0.0, 0.0, 0.5]}]}
            goals[b] = [{"object_id": 2, "position": [gap, 0.0, 0.5]}]
            episodes.append(
                Episode(eid, f"val_{h:05d}", [1.0, 1.0, 0.0], [1, 0, 0, 0], [a, b], goals)
            )
            # success falls with the gap; the thesis's two pairs are no easier otherwise
            p = 0.9 if gap < 6 else 0.3
            for stop in (False, True):
                r = _record(eid, stop, float(rng.random() < p), 0.5, combo=(a, b))
                records.append(r | {"scene_id": f"val_{h:05d}"})
    path = save_episodes(episodes, tmp_path / "episodes.json.gz")
    folder = Path(_nav_run(tmp_path / "nav", records))
    (folder / "config.json").write_text(json.dumps({"method": "l2m", "episodes": str(path)}))
    text = make_report.run(
        make_report.ReportConfig(
            navigation={"baseline": str(folder)}, output=str(tmp_path / "r.md")
        )
    ).read_text()
    lines = text.split("## Reading")[1].splitlines()
    co = [x for x in lines if x.startswith("- Co-occurrence")]
    assert len(co) == 2 and all(x.endswith("**holds**.") for x in co), co
    assert all("n = 10 houses" in x and "120 episodes" in x for x in co)
    easy = [x for x in lines if "easiest pairs" in x]
    assert len(easy) == 2 and all(x.endswith("**not distinguishable**.") for x in easy), easy
    # no episodes file: the co-occurrence finding is not decided, not invented
    (folder / "config.json").write_text(json.dumps({"method": "l2m", "episodes": "/nowhere"}))
    text = make_report.run(
        make_report.ReportConfig(navigation={"b": str(folder)}, output=str(tmp_path / "r2.md"))
    ).read_text()
    assert "episodes file is not on disk: **not decided**" in text
    # figures 4.5 / 4.6 drawn beside the report and linked; absent sweep figures named
    assert (tmp_path / "figures" / "navigation" / "success_per_combination.png").stat().st_size > 0
    assert "![success_per_combination](figures/navigation/success_per_combination.png)" in text
    assert "Figure 4.2 (loss weights λ): not made" in text


def test_a_row_run_over_several_sittings_reports_their_sum():
    t = {"wall_s": 1270.0, "env_steps_per_s": 57.1}
    assert make_report.wall_text(t) == "loop 1270 s (57.1 env-steps/s)"
    # a row whose earlier sittings predate the log: its time is its last sitting's only
    last = {"wall_s": 1270.0, "job_steps": 83_902, "done": True, "records": 235}
    assert make_report.wall_text(t | {"sittings": [last]}, records=1360).endswith(
        "for 235 of its 1360 records (the sittings that made the others are not logged; "
        "their time is not in this)"
    )
    assert make_report.wall_text(t | {"sittings": [last]}, records=235) == (
        "loop 1270 s (57.1 env-steps/s)"
    )
    t |= {
        "sittings": [
            {"wall_s": 2556.0, "job_steps": 220_000, "done": False, "records": 463},
            {"wall_s": 4724.0, "job_steps": 314_320, "done": False, "records": 662},
            {"wall_s": 1270.0, "job_steps": 83_902, "done": True, "records": 235},
        ],
    }
    assert make_report.wall_text(t, records=1360) == (
        "loop 1270 s (57.1 env-steps/s), 8550 s over 3 sittings (2 stopped before their end; "
        "72.3 episode steps/s over all)"
    )


def test_the_outcomes_say_where_the_wrong_stops_were():
    def wrong(detail):
        return {"failure": "wrong_stop", "failure_detail": detail}

    records = [wrong("chair 0.30 m"), wrong("table 1.20 m"), wrong("bed 3.50 m")]
    text = make_report.wrong_stop_text(records + [{"failure": None}, wrong("unreachable")])
    # median of 0.3, 1.2, 3.5, inf; one near miss, two beyond 2 m (the unreachable one counts)
    assert text == (
        "; wrong stops: median 2.4 m (geodesic) from the nearest remaining target's view points, "
        "1 within 0.5 m, 2 beyond 2 m"
    )
    older = make_report.wrong_stop_text(records[:1] + [wrong(None)])
    assert "(1 of 2 with it recorded)" in older and "median 0.3 m" in older
    assert make_report.wrong_stop_text([wrong(None), {"failure": "stuck"}]) == ""


def test_a_setting_that_names_no_row_is_refused_with_the_fix(tmp_path):
    cfg = make_report.ReportConfig(
        navigation={"L2M baseline, simulator labels": str(tmp_path / "gt")},
        # what a YAML flow list makes of a name with a comma: two names, neither a row
        stop_navigation=["L2M baseline", "simulator labels"],
        output=str(tmp_path / "results.md"),
    )
    with pytest.raises(ValueError, match="stop_navigation names .*'L2M baseline'.*quote a name"):
        make_report.run(cfg)
    assert not (tmp_path / "results.md").exists()


def test_the_shipped_report_config_names_only_its_rows():
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    load_tool("make_report")  # registers the schema the config's defaults name
    GlobalHydra.instance().clear()
    with initialize_config_dir(
        str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"
    ):
        conf = compose("make_report")
    cfg = make_report.ReportConfig(**OmegaConf.to_container(conf, resolve=True))
    make_report.check_row_names(cfg)
    assert cfg.stop_navigation == ["L2M baseline, simulator labels"]
    assert len(cfg.extra_navigation) == 13
    assert len(cfg.worth_ladder) == 4 and len(cfg.uncertainty_ablation) == 3
    assert [len(t["pairs"]) for t in cfg.pair_tables] == [2, 2, 2, 2, 1, 2]
    bad = [{"lead": "x", "pairs": [["oracle map", "nope"]]}]
    with pytest.raises(ValueError, match=r"pair_tables\[0\] names \['nope'\]"):
        make_report.check_row_names(replace(cfg, pair_tables=bad))
    with pytest.raises(ValueError, match=r"pair_tables\[0\] must hold exactly `lead`"):
        make_report.check_row_names(replace(cfg, pair_tables=[{"pairs": []}]))


def test_what_the_prediction_is_worth_pairs_the_rows_on_the_episodes_all_of_them_hold(tmp_path):
    """The ladder frontier → learned → perfect → oracle on the records every row holds (a row
    still running has fewer), each rung against the first and the one before, paired."""
    rows = {}
    for name, rate, n in (
        ("front", 0.3, 60),
        ("l2m", 0.4, 60),
        ("perfect", 0.9, 40),
        ("oracle", 1.0, 60),
    ):
        folder = tmp_path / name
        folder.mkdir()
        recs = [
            {
                **_record(f"e{i}", stop, float(i % 10 < 10 * rate), 1.0),
                "spl": float(i % 10 < 10 * rate) * 0.8,
            }
            for i in range(n)
            for stop in (False, True)
        ]
        (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
        rows[name] = str(folder)
    cfg = make_report.ReportConfig(
        navigation=rows,
        worth_ladder=["front", "l2m", "perfect", "oracle"],
        uncertainty_ablation=["l2m", "perfect"],
        output=str(tmp_path / "r.md"),
    )
    text = "\n".join(make_report.worth_section(cfg))
    assert "every row holds (80; each row's own count: front 120, l2m 120, perfect 80" in text
    line = next(x for x in text.splitlines() if x.startswith("| perfect − front | false"))
    assert "| 40 | +60.0 [" in line and line.endswith("↑ | 16 of 40 |")  # 90 % vs 30 %; both
    # succeed (i % 10 < 3) or both fail (i % 10 = 9) in 16 of the 40 episodes
    assert any(x.startswith("| oracle − perfect | true") for x in text.splitlines())
    assert "Does σ help goal selection?" in text
    # each ablation pair on the records both of its rows hold: a shorter row does not shrink
    # the other pair's comparison
    abl = "\n".join(
        make_report.worth_section(replace(cfg, uncertainty_ablation=["l2m", "front", "perfect"]))
    )
    lines = abl.split("Does σ help goal selection?")[1].splitlines()
    assert any(x.startswith("| l2m − front | false | 60 |") for x in lines)
    assert any(x.startswith("| l2m − perfect | false | 40 |") for x in lines)
    # fewer than two rows with records: no section
    assert make_report.worth_section(replace(cfg, worth_ladder=["front", "missing"])) == []
    # more paired tables, each under its lead, each pair on the records both hold
    seg = make_report.pair_tables(
        replace(
            cfg,
            pair_tables=[
                {"lead": "**Seg.** Alone", "pairs": [["perfect", "l2m"], ["oracle", "front"]]},
                {"lead": "**Pay?** Shared", "pairs": [["l2m", "front"]]},
            ],
        )
    )
    assert seg[0].startswith("**Seg.** Alone, paired on the records both hold")
    assert "perfect 80" in seg[0]
    second = next(i for i, x in enumerate(seg) if x.startswith("**Pay?** Shared"))
    assert "l2m 120, front 120" in seg[second]
    assert any(x.startswith("| perfect − l2m | false | 40 |") for x in seg[:second])
    assert any(x.startswith("| oracle − front | true | 60 |") for x in seg[:second])
    assert any(x.startswith("| l2m − front | false | 60 |") for x in seg[second:])
    assert not any(x.startswith("| l2m − front") for x in seg[:second])
    assert make_report.pair_tables(replace(cfg, pair_tables=[])) == []


def test_a_row_still_running_is_listed_with_its_records_not_as_missing(tmp_path):
    folder = tmp_path / "running"
    folder.mkdir()
    recs = [_record(f"e{i}", s, 1.0, 1.0) for i in range(5) for s in (False, True)]
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    text = make_report.run(
        make_report.ReportConfig(navigation={"half": str(folder)}, output=str(tmp_path / "r.md"))
    ).read_text()
    assert "## Missing inputs" not in text
    assert "navigation `half`: running or stopped to resume, 10 records so far" in text


def test_segmenter_section_reads_the_paired_evaluation(tmp_path):
    """tools/eval_segmenter's record (two real segmenters, one file of frames) becomes the
    report's per-class table: each segmenter's IoU and the difference from the baseline."""
    import h5py
    import torch

    from mapping.checkpoint import save_checkpoint
    from mapping.models import UNetConfig
    from mapping.segmenter import Segmenter
    from mapping.segmenter_eval import SegEvalConfig
    from mapping.segmenter_eval import run as eval_segmenters

    rng = np.random.default_rng(0)
    sem = rng.choice([1, 3, 17], size=(6, 2, 16, 16)).astype(np.uint8)  # chair, table, free-space
    rgb = np.stack([sem * 80 % 255] * 3, -1).astype(np.uint8)
    with h5py.File(tmp_path / "frames.h5", "w") as f:  # no attributes: each window its own unit
        f["rgb"], f["semantic"], f["depth"] = rgb, sem, np.zeros(sem.shape, np.float16)
    paths = {}
    for name, seed in (("first", 0), ("second", 1)):
        torch.manual_seed(seed)
        model = Segmenter(27, UNetConfig(width=4))
        cfg = {"num_classes": 27, "model": {"width": 4}, "input_size": 0}
        paths[name] = str(
            save_checkpoint({"config": cfg, "model": model.state_dict()}, tmp_path / f"{name}.pt")
        )
    out = tmp_path / "seg" / "eval.json"
    ev = eval_segmenters(
        SegEvalConfig(segmenters=paths, data=str(tmp_path / "frames.h5"), output=str(out))
    )
    assert ev["houses"] == 6 and ev["frames"] == 12
    missing: list[str] = []
    lines = make_report.segmenter_section(
        make_report.ReportConfig(segmenter_eval=str(out)), missing
    )
    text = "\n".join(lines)
    assert not missing and "## Segmentation" in text and "second − first (points)" in text
    chair = next(line for line in lines if line.startswith("| chair |"))
    iou = ev["segmenters"]["second"]["iou"]["chair"]
    assert f"{100 * iou[0]:.1f} [{100 * iou[1]:.1f}, {100 * iou[2]:.1f}]" in chair
    assert not any(line.startswith("| sofa |") for line in lines)  # absent from the frames
    assert any(line.startswith("| mean, target classes |") for line in lines)
    gone = make_report.segmenter_section(
        make_report.ReportConfig(segmenter_eval=str(tmp_path / "none.json")), missing
    )
    assert gone == [] and "tools/eval_segmenter.py" in missing[0]
