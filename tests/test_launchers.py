"""Scale beyond one process through Hydra's own launchers: an evaluation sharded over two jobs
by ``hydra/launcher=joblib`` and by ``hydra/launcher=submitit_local`` (the local twin of
``submitit_slurm``, which pickles jobs the same way), merged with ``report_only=true``, gives
the single-process table; a mapper sweep of two jobs writes both runs, and a member that fails
leaves the other's results whole."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjnav.task.episode import save_episodes
from mjnav.task.generate import EpisodesConfig, scene_episodes
from mjnav.task.goals import SceneGoals
from mjnav.task.report import read_results

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "egl"}


def _tool(name: str, *args: str, timeout: int = 900) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "tools" / f"{name}.py"), *args]
    return subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def four_episodes(bundle, tmp_path_factory):
    goals = SceneGoals.from_bundle(bundle)
    eps, _ = scene_episodes(goals, EpisodesConfig(episodes_per_scene=30), np.random.default_rng(1))
    eps = sorted(eps, key=lambda e: e.info["geodesic_distance"])[:4]
    return save_episodes(eps, tmp_path_factory.mktemp("eps") / "episodes.json.gz")


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_a_sharded_evaluation_through_a_launcher_merges_to_the_single_process_table(
    bundle, four_episodes, tmp_path, launcher
):
    common = [
        "method=oracle",
        f"episodes={four_episodes}",
        f"scenes_dir={bundle.path.parent}",
        "per_combination=0",
        "videos=0",
        "progress=false",
    ]
    single = _tool("evaluate", *common, f"output={tmp_path / 'single'}")
    assert single.returncode == 0, single.stderr[-2000:]
    out = tmp_path / "sharded"
    sharded = _tool(
        "evaluate",
        "-m",
        f"hydra/launcher={launcher}",
        *common,
        "shard=0,1",
        "num_shards=2",
        f"output={out}",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
    )
    assert sharded.returncode == 0, (sharded.stdout + sharded.stderr)[-3000:]
    assert sorted(p.name for p in out.glob("shard*")) == ["shard0", "shard1"]
    merged = _tool("evaluate", *common, "report_only=true", f"output={out}")
    assert merged.returncode == 0, merged.stderr[-2000:]
    assert (out / "table.md").read_text() == (tmp_path / "single" / "table.md").read_text()
    a = {
        (r["episode_id"], r["oracle_stop"]): r["success"]
        for r in read_results(tmp_path / "single" / "results.jsonl")
    }
    b = {}
    for shard in ("shard0", "shard1"):
        b |= {
            (r["episode_id"], r["oracle_stop"]): r["success"]
            for r in read_results(out / shard / "results.jsonl")
        }
    assert a == b and len(a) == 8


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_a_mapper_sweep_writes_every_run_and_a_failing_job_leaves_the_others_whole(
    map_data, tmp_path, launcher
):
    """Three jobs through the launcher, one of them with a loss that does not exist:
    the two others train and write their members; the sweep's summary names the failed job,
    its overrides and its error; the sweep exits with 1."""
    sweep = tmp_path / "sweep"
    proc = _tool(
        "train_mapper",
        "-m",
        f"hydra/launcher={launcher}",
        f"data={map_data[0]}",
        "ensemble=1",
        "epochs=1",
        "batch_size=2",
        "val_fraction=0.34",
        "model.width=4",
        "num_threads=1",
        "progress=false",
        "loss.semantic=ce,focal,huber",
        "output=${hydra:sweep.dir}/${hydra:sweep.subdir}",
        f"hydra.sweep.dir={sweep}",
    )
    assert proc.returncode == 1, (proc.stdout + proc.stderr)[-3000:]
    summary = json.loads((sweep / "sweep_summary.json").read_text())
    assert summary["jobs"] == 3 and summary["completed"] == 2
    (failed,) = summary["failed"]
    assert "loss.semantic=huber" in failed["overrides"] and "huber" in failed["error"]
    assert f"job {failed['job']} (" in proc.stderr
    done = sorted(p.parent.name for p in sweep.glob("*/member0.pt"))
    assert len(done) == 2 and str(failed["job"]) not in done
    for job in done:  # each run whole: its metrics and its member
        assert (sweep / job / "metrics.jsonl").read_text().strip()
