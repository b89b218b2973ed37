"""tools/reproduce.sh: every command it would run composes under Hydra against the tools'
schemas (a renamed field or a typo fails here, not hours into a run), and table 4.3's rows run
on the same episodes."""

import os
import shlex
import subprocess
from pathlib import Path

import pytest
from conftest import load_tool
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

ROOT = Path(__file__).resolve().parents[1]


def _script(**env) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", "tools/reproduce.sh"],
        cwd=ROOT,
        env={**os.environ, "DRY": "1", **env},
        capture_output=True,
        text=True,
    )


def _dry(**env) -> list[list[str]]:
    proc = _script(**env)
    assert proc.returncode == 0, proc.stderr
    return [shlex.split(line) for line in proc.stdout.splitlines() if line.strip()]


def _compose(argv: list[str]):
    tool = Path(argv[1]).stem
    load_tool(tool)  # registers <tool>_schema in Hydra's config store
    overrides = [a for a in argv[2:] if a != "-m"]
    GlobalHydra.instance().clear()
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        return compose(tool, overrides, return_hydra_config=True)


@pytest.mark.parametrize(
    "env",
    [{}, {"TRAIN": "1", "SWEEPS": "1"}, {"EPISODES": "3", "NUM_SHARDS": "2", "SHARD": "1"}],
    ids=["shipped", "train_sweeps", "sharded"],
)
def test_every_command_of_the_reproduction_script_composes(env):
    commands = _dry(OUT="/tmp/repro", **env)
    tools = [c[1] for c in commands if c[0] != "cp"]
    assert all(t.startswith("tools/") and (ROOT / t).exists() for t in tools)
    for argv in commands:
        if argv[0] == "cp":
            continue
        cfg = _compose(argv)
        if argv[1] == "tools/evaluate.py" and "report_only=true" not in argv:
            assert cfg.output.startswith("/tmp/repro/eval/") and cfg.videos == 0
    if env.get("TRAIN"):  # the retrained weights are what the later stages use
        evals = [c for c in commands if c[1] == "tools/evaluate.py"]
        assert all("checkpoints=weights/" not in " ".join(c) for c in evals)
        sweeps = [c for c in commands if c[1] == "tools/train_mapper.py" and "-m" in c]
        assert len(sweeps) == 4  # figures 4.2-4.4 and the width comparison
        width = next(c for c in sweeps if "+sweep=width" in c)
        assert "epochs=2" in width and "max_batches_per_epoch=100" in width


def test_table_4_3_rows_run_on_the_same_episodes():
    runs = [
        c for c in _dry(EPISODES="3") if c[1] == "tools/evaluate.py" and "report_only=true" not in c
    ]
    # L2M baseline, best, simulator labels, thesis policy, frontier, oracle, the best mapper
    # under L2M's inputs, perfect prediction, its α1 = 0 ablation; with EXTRAS=1 also the
    # baseline on 30k, its observed-skip ablation, best on 30k, goals by σ alone, and the best
    # mapper and frontier exploration with the fine-tuned segmenter
    assert [c[-1].rsplit("/", 1)[-1] for c in runs] == [
        "l2m_baseline",
        "l2m_best",
        "l2m_baseline_gt",
        "l2m_baseline_thesis_policy",
        "frontier",
        "oracle",
        "l2m_baseline_history",
        "l2m_perfect",
        "l2m_baseline_history_mean",
    ]
    by_row = {c[-1].rsplit("/", 1)[-1]: c for c in runs}
    assert "method=l2m_perfect" in by_row["l2m_perfect"]
    assert "agent.goals.alpha1=0" in by_row["l2m_baseline_history_mean"]
    assert "checkpoints=weights/l2m_baseline_history" in by_row["l2m_baseline_history_mean"]
    runs = [
        c
        for c in _dry(EPISODES="3", EXTRAS="1")
        if c[1] == "tools/evaluate.py" and "report_only=true" not in c
    ]
    assert len(runs) == 22 and runs[-10][-1].endswith("/eval/l2m_baseline_history_sigma")
    assert "agent.goals.objective=sigma" in runs[-10]
    # the episode-calibrated stops: all labels, each its own calibration; frontier under the
    # last, and under the one calibrated on its own log
    episode_rows = [runs.pop() for _ in range(4)][::-1]
    names = ("episodes", "episodes_mean", "episodes_mean", "frontier_episodes_mean")
    for row, name in zip(episode_rows, names, strict=True):
        assert f"stop_calibration=weights/segmenter_paths_more.{name}.stop.json" in row
        assert "segmenter=weights/segmenter_paths_more.pt" in row
        assert not any(a.startswith("segmenter_min_confidence") for a in row)
    assert [r[-1].rsplit("/", 1)[-1] for r in episode_rows] == [
        "l2m_baseline_history_segmore_episodes",
        "l2m_baseline_history_segmore_episodes_mean",
        "frontier_segmore_episodes_mean",
        "frontier_segmore_episodes_frontier",
    ]
    assert all("method=frontier" in r for r in episode_rows[-2:])
    assert [c[-1].rsplit("/", 1)[-1] for c in runs[-5:]] == [
        "l2m_baseline_history_segmore",
        "frontier_segmore",
        "l2m_perfect_segmore",
        "l2m_baseline_history_segmore_conf0.9",
        "l2m_baseline_history_segmore_conf0.9_p90",
    ]
    # the confident labels' rows: the same segmenter, its pixels void below 90 %
    for c in runs[-2:]:
        assert (
            "segmenter_min_confidence=0.9" in c and "segmenter=weights/segmenter_paths_more.pt" in c
        )
    assert {"agent.stop.min_points=100", "agent.stop.min_share=0.05"} <= set(runs[-1])
    assert all("segmenter=weights/segmenter_paths_more.pt" in c for c in runs[-2:])
    keys = ("per_combination", "num_episodes", "episodes", "generate.seed")
    selection = [[a for a in c if a.split("=")[0] in keys] for c in runs]
    assert all(sel == ["per_combination=3", "num_episodes=0"] for sel in selection)
    assert len({c[-1] for c in runs + episode_rows}) == 22  # each row its own folder
    named = _dry(EPISODES="3", STAGES="nav", ROWS="l2m_best_30k", OUT="/tmp/r")  # named: runs
    assert [c[-1] for c in named] == ["output=/tmp/r/eval/l2m_best_30k"]
    only = _dry(EPISODES="3", STAGES="nav", ROWS="oracle l2m_baseline", OUT="/tmp/r")
    assert [c[-1] for c in only] == ["output=/tmp/r/eval/l2m_baseline", "output=/tmp/r/eval/oracle"]
    report = _dry(STAGES="report", OUT="/tmp/r")[-1]
    assert report[1] == "tools/make_report.py" and "runs=/tmp/r" in report


@pytest.mark.parametrize(
    "env, message",
    [
        ({"EPISODES": "many"}, "EPISODES=many"),
        ({"STAGES": "nav plot"}, "unknown stage 'plot'"),
        ({"ROWS": "oracle orcl"}, "unknown row 'orcl'"),
    ],
)
def test_bad_settings_are_refused_with_the_fix(env, message):
    proc = _script(**env)
    assert proc.returncode == 2 and message in proc.stderr


def test_a_rerun_keeps_map_evaluations_newer_than_their_inputs(tmp_path):
    out = tmp_path / "out"
    shipped = ("baseline_paths", "best_paths", "baseline_30k", "baseline_30k_skip", "best_30k")
    for name in (*shipped, "baseline_30k_more", "best_30k_more", "baseline_history"):
        f = f"weights/l2m_{name}/member0.pt"
        (out / f).parent.mkdir(parents=True, exist_ok=True)
        (out / f).write_bytes(b"")
    (out / "map_data").mkdir()
    (out / "map_data/val_paths.h5").write_bytes(b"")
    (out / "map_data/val_paths_history.h5").write_bytes(b"")
    stub = tmp_path / "python"  # records its call and writes the output= file
    stub.write_text(
        '#!/bin/bash\necho "$*" >> "$CALLS"\n'
        "for a; do case $a in segmentation=*) s=${a#*=};; output=*) f=${a#output=};; esac; done\n"
        'mkdir -p "$(dirname "$f")"; echo "{\\"segmentation\\": \\"$s\\"}" > "$f"\n'
    )
    stub.chmod(0o755)
    env = {"DRY": "0", "OUT": str(out), "TRAIN": "1", "STAGES": "maps"}
    env |= {"PYTHON": str(stub), "CALLS": str(tmp_path / "calls")}
    calls = lambda: (tmp_path / "calls").read_text().splitlines()  # noqa: E731
    for _ in range(2):  # the second run keeps both evaluations
        proc = _script(**env)
        assert proc.returncode == 0, proc.stderr
    # seven ensembles, three with L2M's inputs (the history file), and the segmenters
    maps = [c for c in calls() if "eval_mapper.py" in c]
    assert len(calls()) == 11 and len(maps) == 10
    assert sum("val_paths_history.h5" in c for c in calls()) == 3
    assert sum("eval_segmenter.py" in c for c in calls()) == 1
    assert (out / "times.tsv").read_text().count("\t") == 11  # each command's wall time
    # a retrained member is newer than its evaluation: that one runs again
    os.utime(out / "weights/l2m_best_paths/member0.pt", (2e9, 2e9))
    assert _script(**env).returncode == 0
    assert len(calls()) == 12 and "l2m_best_paths" in calls()[-1]
    # the segmenter's labels instead of the simulator's: every evaluation is made again
    assert _script(**env, MAP_SEGMENTATION="learned").returncode == 0
    # (the history evaluations use the simulator's labels whatever MAP_SEGMENTATION says, and
    # the segmenters' evaluation does not depend on it: kept)
    assert len(calls()) == 19 and all("segmentation=learned" in c for c in calls()[12:])
    # a retrained segmenter is newer than the segmenters' evaluation: it runs again
    (out / "weights/segmenter_paths_more.pt").write_bytes(b"")
    os.utime(out / "weights/segmenter_paths_more.pt", (2e9, 2e9))
    assert _script(**env, MAP_SEGMENTATION="learned").returncode == 0
    new = calls()[19:]  # (and l2m_best_paths again: its member's time stays in the future)
    assert len(new) == 2 and sum("eval_segmenter.py" in c for c in new) == 1
    assert sum("l2m_best_paths" in c for c in new) == 1


def test_a_long_runs_records_are_committed_and_its_bulk_is_not():
    """runs/ travels with the repository so that a 680-episode row resumes on another clone:
    the records and reports are tracked, the files a rerun regenerates are ignored."""
    kept = [
        "runs/full/eval/l2m_baseline/results.jsonl",
        "runs/full/eval/oracle/results.part1.jsonl",
        "runs/full/eval/oracle/timing.json",
        "runs/full/times.tsv",
        "runs/full/log.txt",
        "runs/full/mapper_eval/l2m_baseline/eval_confusion.npz",
    ]
    dropped = [
        "runs/full/eval/l2m_baseline/video_val_00000:0001_ownstop.mp4",
        "runs/full/map_data/val_paths.h5",
        "runs/full/mapper/baseline/member0.pt",
        "runs/full/eval/oracle/.timing.part0.json",
    ]
    proc = subprocess.run(
        ["git", "check-ignore", "--no-index", *kept, *dropped],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert set(proc.stdout.split()) == set(dropped), proc.stdout
