"""Runs that cannot collide: an output belongs to one run at a time, a killed run's output is
taken over, and results files never count a key twice (mjnav.files)."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from mjnav.files import (
    DuplicateRecords,
    OutputInUse,
    OutputLock,
    read_jsonl,
    write_atomic,
    write_jsonl,
)
from mjnav.task.report import read_results

ROOT = Path(__file__).resolve().parents[1]


def _holder(target: Path, tmp_path: Path, beside=None) -> subprocess.Popen:
    """A process that takes ``target``'s lock and sleeps; returns once it holds it."""
    ready = tmp_path / "ready"
    ready.unlink(missing_ok=True)
    code = textwrap.dedent(
        f"""
        import time, pathlib
        from mjnav.files import OutputLock
        lock = OutputLock({str(target)!r}, "holder", beside={beside!r}).acquire()
        pathlib.Path({str(ready)!r}).write_text("x")
        time.sleep(600)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT)
    for _ in range(200):
        if ready.exists():
            return proc
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the holder did not take the lock")


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_a_held_output_is_refused_by_name_and_a_killed_holders_is_taken_over(tmp_path, kind):
    target = tmp_path / ("out" if kind == "folder" else "data.h5")
    holder = _holder(target, tmp_path)
    try:
        with pytest.raises(OutputInUse) as e:
            OutputLock(target, "second").acquire()
        msg = str(e.value)
        assert f"process {holder.pid}" in msg and "output= elsewhere" in msg and str(target) in msg
        assert "\n" not in msg
    finally:
        holder.send_signal(signal.SIGKILL)  # no clean-up: the lock file stays behind
        holder.wait()
    lock = OutputLock(target, "third")
    assert lock.path.exists()  # the stale lock file of the killed run
    with lock:  # taken over
        held = json.loads(lock.path.read_text())
        assert held["pid"] == os.getpid() and held["what"] == "third"
        with OutputLock(target, "nested"):  # re-entrant in one process
            pass
        assert lock.path.exists()
    assert not lock.path.exists()  # released: gone


def test_results_files_holding_a_key_twice_are_refused(tmp_path):
    rec = {"episode_id": "e1", "oracle_stop": False, "success": 1.0}
    write_jsonl(tmp_path / "results.jsonl", [rec, {**rec, "oracle_stop": True}])
    assert len(read_results(tmp_path / "results.jsonl")) == 2
    write_jsonl(tmp_path / "results.jsonl", [rec, {**rec, "oracle_stop": True}, rec])
    with pytest.raises(
        DuplicateRecords,
        match=r"results.jsonl: 1 \(episode, stop mode\) results appear twice.*'e1'",
    ):
        read_results(tmp_path / "results.jsonl")
    # the evaluation's own log, and the merge of shards, refuse it the same way
    from policy.protocol import ResultsLog

    with pytest.raises(DuplicateRecords):
        ResultsLog(tmp_path).records()


def test_torn_lines_are_skipped_and_atomic_writes_leave_no_temp(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text('{"a": 1}\n{"a": 2}\n{"a": ')
    records, clean = read_jsonl(p)
    assert records == [{"a": 1}, {"a": 2}] and not clean
    write_atomic(tmp_path / "x.txt", "hello")
    assert (tmp_path / "x.txt").read_text() == "hello"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r.jsonl", "x.txt"]


def test_two_evaluations_on_one_output_one_refuses_at_once_the_other_finishes(bundle, tmp_path):
    """Two ``tools/evaluate.py`` started on one ``output=``: the second refuses with one line
    naming the first, which finishes with every record once; a later run resumes the folder."""
    from mjnav.task.episode import save_episodes
    from mjnav.task.generate import EpisodesConfig, scene_episodes
    from mjnav.task.goals import SceneGoals

    goals = SceneGoals.from_bundle(bundle)
    eps, _ = scene_episodes(goals, EpisodesConfig(episodes_per_scene=30), np.random.default_rng(0))
    eps = sorted(eps, key=lambda e: e.info["geodesic_distance"])[:4]
    path = save_episodes(eps, tmp_path / "episodes.json.gz")
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        str(ROOT / "tools" / "evaluate.py"),
        "method=frontier",  # slow enough for the second run to start while it runs
        "segmentation=gt",
        "task.max_steps_per_target=60",
        f"episodes={path}",
        f"scenes_dir={bundle.path.parent}",
        "per_combination=0",
        "videos=0",
        "progress=false",
        f"output={out}",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    first = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for _ in range(600):  # until the first run holds the folder
        if (out / ".lock").exists() or first.poll() is not None:
            break
        time.sleep(0.05)
    second = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    still_running = first.poll() is None
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err.decode()[-2000:]
    assert still_running  # the second one gave up while the first was running
    assert second.returncode == 1
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use by process" in lines[0] and "output= elsewhere" in lines[0]
    records = read_results(out / "results.jsonl")  # refuses duplicates
    assert len(records) == 2 * len(eps)
    assert not (out / ".lock").exists()
    rerun = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert len(read_results(out / "results.jsonl")) == 2 * len(eps)


def test_collection_training_and_conversion_refuse_an_output_in_use(tmp_path, bundle):
    """The other jobs a user may start twice: each refuses before it does any work."""
    from mapping.segmenter import SegmenterConfig
    from mapping.segmenter import run as train_segmenter
    from mapping.train import TrainConfig
    from mapping.train import run as train_mapper
    from mjnav.datagen import CollectConfig
    from mjnav.datagen import run as collect
    from mjnav.importers.convert import ConvertConfig
    from mjnav.importers.convert import run as convert

    data = tmp_path / "data.h5"
    cases = [
        (data, None, lambda: collect(CollectConfig(scenes=[str(bundle.path)], output=str(data)))),
        (
            data.with_name("data.h5.shard1"),  # a shard's own lock: other shards may run
            True,
            lambda: collect(
                CollectConfig(scenes=[str(bundle.path)], output=str(data), shard=1, num_shards=2)
            ),
        ),
        (
            tmp_path / "ens" / "member1.pt",  # members of one output are held one by one
            None,
            lambda: train_mapper(TrainConfig(data="missing.h5", output=str(tmp_path / "ens"))),
        ),
        (
            tmp_path / "seg",
            None,
            lambda: train_segmenter(
                SegmenterConfig(data="missing.h5", output=str(tmp_path / "seg"))
            ),
        ),
        (
            tmp_path / "bundle",  # renamed into place whole: its lock lies beside it
            True,
            lambda: convert(
                ConvertConfig(input=str(tmp_path / "chair.obj"), output=str(tmp_path / "bundle"))
            ),
        ),
    ]
    for target, beside, start in cases:
        holder = _holder(target, tmp_path, beside)
        try:
            with pytest.raises(OutputInUse, match=f"process {holder.pid}"):
                start()
        finally:
            holder.kill()
            holder.wait()
    assert not data.exists() and not (tmp_path / "bundle").exists()  # nothing was written


ABSOLUTE = re.compile(
    r"(?<![\w.<>~-])/(?:work|root|home|tmp|Users|mnt|scratch|data|opt|var)/[\w.-]"
)


def test_committed_records_and_docs_name_no_machines_folders():
    """docs/, runs/ and weights/ (and the README) hold no absolute path of the machine that
    wrote them: records name paths relative to the repository (mjnav.files.portable)."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "README.md", "docs", "runs", "weights"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        files = [ROOT / f for f in listed]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: the folders
        files = [p for d in ("docs", "runs", "weights") for p in (ROOT / d).rglob("*")]
        files.append(ROOT / "README.md")
    text_suffixes = {".md", ".json", ".jsonl", ".txt", ".tsv", ".yaml", ".csv", ".sh"}
    found = []
    for f in files:
        if f.suffix not in text_suffixes or not f.is_file():
            continue
        for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
            if ABSOLUTE.search(line):
                found.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:120]}")
    assert len(files) > 20 and not found, "\n".join(found[:20])


def test_records_are_written_with_paths_relative_to_the_repository(tmp_path, monkeypatch):
    from mjnav.files import portable

    monkeypatch.chdir(tmp_path)
    rec = {
        "data": str(tmp_path / "runs" / "x.h5"),
        "cmd": f"python tools/a.py output={tmp_path}/out data=rel.h5",
        "list": [str(tmp_path / "a"), "/elsewhere/b", 3],
    }
    assert portable(rec) == {
        "data": "runs/x.h5",
        "cmd": "python tools/a.py output=out data=rel.h5",
        "list": ["a", "/elsewhere/b", 3],
    }
