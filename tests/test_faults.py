"""The faults a user hits: stale caches, scripts without a __main__ guard, hostile or broken
checkpoints, a kill -9 in the middle of a write, bad simulator input, orphaned children, and the
body's overlap with obstacles. Each test fails on the code before these were fixed."""

import gzip
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from mapping.checkpoint import CheckpointError, load_checkpoint
from mapping.dataset import check_file
from mapping.segmenter import load_segmenter
from mapping.train import load_member
from mjnav.datagen import CollectConfig
from mjnav.datagen import run as collect
from mjnav.errors import BundleError, ConfigError
from mjnav.scene.bundle import write_bundle
from mjnav.scene.decompose import TEMP_PREFIX, remove_stale_temp_dirs
from mjnav.sim.agent import AgentConfig
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv, WorkerError
from mjnav.sim.world import World
from mjnav.task.episode import load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.generate import run as generate_episodes

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(REPO)}


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has exited (a zombie nobody reaped counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return bool(re.search(r"^State:\s+Z", state, re.M))


def _wait_gone(pid: int, timeout_s: float = 5.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if _gone(pid):
            return True
        time.sleep(0.05)
    return _gone(pid)


def _children_matching(pattern: str) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if pattern in cmd and not _gone(int(d.name)):
                out.append(int(d.name))
    return out


# --- 1. generated episodes: the cache follows the settings -------------------------------------


def test_a_rerun_with_other_settings_regenerates_instead_of_relabelling(one_house_episodes):
    cfg = one_house_episodes(episodes_per_scene=8)
    first = load_episodes(generate_episodes(cfg))
    assert len(first) == 8 and all(len(e.object_categories) == 2 for e in first)
    path = generate_episodes(replace(cfg, episodes_per_scene=3, num_targets=3, seed=5))
    second = load_episodes(path)
    assert len(second) == 3 and all(len(e.object_categories) == 3 for e in second)
    with gzip.open(path, "rt") as f:
        header = json.load(f)["config"]
    assert header["num_targets"] == 3 and header["seed"] == 5


def test_default_episode_folders_are_named_by_their_settings():
    a = EpisodesConfig()
    assert a.output_dir() == EpisodesConfig(shard=1, num_shards=2, progress=False).output_dir()
    assert a.output_dir() != EpisodesConfig(seed=1).output_dir()
    assert a.output_dir() != EpisodesConfig(episodes_per_scene=10).output_dir()
    assert a.output_dir().name.startswith("val_n2_")


def test_the_merged_episodes_file_is_not_rewritten_when_nothing_changed(one_house_episodes):
    cfg = one_house_episodes(episodes_per_scene=4)
    path = generate_episodes(cfg)
    stamp = path.stat().st_mtime_ns
    time.sleep(0.01)
    assert generate_episodes(cfg) == path and path.stat().st_mtime_ns == stamp


# --- 2. the README's simulator snippet runs as a script ----------------------------------------


def _readme_snippet() -> str:
    text = (REPO / "README.md").read_text()
    section = text[text.index("## The simulator") :]
    return section[section.index("```python") + len("```python") : section.index("```\n", 10)]


def _run_script(folder, code: str) -> subprocess.CompletedProcess:
    """``code`` saved as demo.py in ``folder`` and run as a script, as a user would."""
    (folder / "demo.py").write_text(code)
    return subprocess.run(
        [sys.executable, "demo.py"],
        cwd=folder,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_readme_simulator_snippet_runs_as_a_script(tmp_path, bundle):
    code = _readme_snippet().replace("scenes/val/val_00000", str(bundle.path))
    assert 'if __name__ == "__main__":' in code
    proc = _run_script(tmp_path, code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(16, 128, 128)" in proc.stdout


def test_without_the_guard_the_error_says_how_to_fix_it(tmp_path, bundle):
    body = _readme_snippet().replace("scenes/val/val_00000", str(bundle.path))
    head, guarded = body.split('if __name__ == "__main__":', 1)
    guarded = guarded.split("\n", 1)[1]  # drop the guard's own comment line
    proc = _run_script(tmp_path, head + textwrap.dedent(guarded))
    assert proc.returncode != 0
    assert 'if __name__ == "__main__":' in proc.stderr and "num_workers=0" in proc.stderr
    assert len(proc.stderr.splitlines()) < 40  # no worker tracebacks on top of the parent's


# --- 3. checkpoints: one line naming the file, never pickled code -------------------------------


class _Marker:
    """Unpickling this would create a file: the proof that code ran."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def test_broken_foreign_and_code_carrying_checkpoints_are_refused_by_name(tmp_path):
    good = REPO / "weights" / "l2m_best" / "member0.pt"
    (tmp_path / "trunc.pt").write_bytes(good.read_bytes()[:4000])
    torch.save({"state": torch.zeros(2)}, tmp_path / "foreign.pt")
    marker = tmp_path / "ran"
    torch.save({"config": {}, "model": _Marker(str(marker))}, tmp_path / "evil.pt")
    for name, match in (
        ("trunc.pt", "is truncated or not a torch file"),
        ("foreign.pt", "is not an mjnav checkpoint: it lacks config, model"),
        ("evil.pt", "holds Python objects beyond tensors"),
        ("none.pt", "does not exist"),
    ):
        for loader in (load_member, load_segmenter, load_checkpoint):
            with pytest.raises(
                CheckpointError, match=re.escape(str(tmp_path / name)) + ".*" + match
            ):
                loader(tmp_path / name)
    assert not marker.exists()
    # wrong weights for the stored config
    blob = load_checkpoint(good)
    blob["model"] = {k: v[:1] if v.dim() else v for k, v in blob["model"].items()}
    torch.save(blob, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="does not hold a mapper its stored config"):
        load_member(tmp_path / "mismatch.pt")


def test_a_tool_given_a_code_carrying_checkpoint_prints_one_line_and_runs_nothing(tmp_path):
    folder = tmp_path / "ens"
    folder.mkdir()
    marker = tmp_path / "ran"
    torch.save({"config": {"model": {}}, "model": _Marker(str(marker))}, folder / "member0.pt")
    proc = subprocess.run(
        [
            sys.executable,
            str(REPO / "tools" / "eval_mapper.py"),
            f"checkpoints={folder}",
            f"data={tmp_path / 'none.h5'}",
        ],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(folder / "member0.pt") in lines[0], proc.stderr
    assert not marker.exists()


# --- 4. a kill -9 during the HDF5 write leaves a file the rerun resumes from -------------------


def test_collection_killed_while_writing_leaves_a_resumable_file(tmp_path, bundle):
    scenes = tmp_path / "scenes"
    for name in ("house_a", "house_b"):  # two houses: the kill lands in the first one's write
        shutil.copytree(bundle.path, scenes / name)
    out = tmp_path / "data.h5"
    partial = tmp_path / ".data.h5.partial"
    cfg = CollectConfig(
        scenes=[str(scenes / "house_a"), str(scenes / "house_b")],
        windows_per_house=6,
        window=4,
        crop_size=32,
        rgb=True,
        output=str(out),
        progress=False,
    )
    script = (
        "from mjnav.datagen import CollectConfig, run\n"
        f"run(CollectConfig(scenes={cfg.scenes!r}, windows_per_house=6, window=4, crop_size=32, "
        f"rgb=True, output={str(out)!r}, progress=False))\n"
    )
    caught = False
    for _ in range(3):  # kill while the copy with the first house is being written
        proc = subprocess.Popen([sys.executable, "-c", script], env=ENV)
        t0 = time.monotonic()
        while not partial.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.002)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        caught = partial.exists() and not out.exists()
        if caught:
            break
        out.unlink(missing_ok=True)
    assert caught, "the kill never landed inside the first write"
    collect(cfg)  # resumes: the half-written copy is discarded, both houses are collected
    attrs = check_file(out)
    assert attrs["windows"] == 12 and json.loads(attrs["scenes_done"]) == ["house_a", "house_b"]
    assert not partial.exists()


def test_an_unreadable_data_file_is_named_with_the_fix(tmp_path, bundle):
    out = tmp_path / "data.h5"
    out.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)  # a torn file of an older version
    cfg = CollectConfig(scenes=[str(bundle.path)], windows_per_house=1, window=2, output=str(out))
    with pytest.raises(ConfigError, match=f"map data {out} is unreadable.*move it away"):
        collect(cfg)


# --- 5. the simulator checks its input ---------------------------------------------------------


def test_bad_velocities_durations_and_poses_name_the_env(bundle):
    envs = MjNavVectorEnv([bundle.path] * 3, SimConfig(num_workers=0))
    try:
        envs.reset(seed=0)
        ok = np.zeros(3)
        with pytest.raises(ValueError, match="v of env 1 is nan"):
            envs.step_velocity(np.array([0.1, np.nan, 0.0]), ok, 0.5)
        with pytest.raises(ValueError, match="omega of env 2 is inf"):
            envs.step_velocity(ok, np.array([0, 0, np.inf]), 0.5)
        for bad in (-1.0, 0.0, float("nan")):
            with pytest.raises(ValueError, match="duration_s=.* must be a finite number > 0"):
                envs.step_velocity(ok, ok, bad)
        pose = envs._info()["pose"][0].copy()
        with pytest.raises(ValueError, match="reset pose of env 2 is .*nan"):
            envs.reset(options={"indices": [2], "poses": [[np.nan, 0.0, 0.0]]})
        with pytest.raises(ValueError, match="reset pose of env 0.*off"):
            envs.reset(options={"indices": [0], "poses": [[-100.0, 0.0, 0.0]]})
        blocked = np.argwhere(~bundle.navigation)
        inside = bundle.nav_spec.to_world(blocked[len(blocked) // 2])
        with pytest.raises(ValueError, match="reset pose of env 1.*is not free"):
            envs.reset(options={"indices": [1], "poses": [[*inside, 0.0]]})
        envs.reset(options={"indices": [0], "poses": [pose]})  # a free pose still works
        assert np.allclose(envs._info()["pose"][0][:2], pose[:2], atol=1e-6)
    finally:
        envs.close()


def test_a_worker_killed_between_steps_is_a_worker_error(bundle):
    envs = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=1))
    try:
        envs.reset(seed=0)
        os.kill(envs.workers[0][0].pid, signal.SIGKILL)
        envs.workers[0][0].join(5)
        with pytest.raises(WorkerError, match="render worker for envs 0..1 died"):
            envs.step(np.ones(2, dtype=int))
    finally:
        envs.close()


# --- 6. no leftovers -----------------------------------------------------------------------------


def test_render_workers_die_with_a_killed_parent(tmp_path, bundle):
    script = (
        "import sys, time\n"
        "from mjnav.sim.envs import SimConfig\nfrom mjnav.sim.vector import MjNavVectorEnv\n"
        "if __name__ == '__main__':\n"
        f"    envs = MjNavVectorEnv([{str(bundle.path)!r}] * 2, SimConfig(num_workers=1))\n"
        "    print(envs.workers[0][0].pid, flush=True)\n"
        "    time.sleep(600)\n"
    )
    (tmp_path / "hold.py").write_text(script)
    proc = subprocess.Popen(
        [sys.executable, "hold.py"], cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, text=True
    )
    worker = int(proc.stdout.readline())
    assert not _gone(worker)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _wait_gone(worker, 5.0), "the render worker outlived its parent"


def test_a_killed_conversion_leaves_no_coacd_worker_and_its_temp_folder_is_swept(tmp_path):
    # an open, finely tessellated surface: CoACD's manifold pre-processing takes a while
    script = (
        "import trimesh\nfrom mjnav.scene.decompose import CoacdConfig, decompose\n"
        "m = trimesh.creation.icosphere(subdivisions=5)\n"
        "m.update_faces(m.face_normals[:, 2] < 0.6)\n"
        f"decompose(m, CoacdConfig(cache_dir={str(tmp_path / 'cache')!r}, resolution=4000, "
        "mcts_iterations=400, timeout_s=300))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], env=ENV)
    t0, workers = time.monotonic(), []
    while not workers and time.monotonic() - t0 < 60 and proc.poll() is None:
        workers = [p for p in _children_matching("mjnav.scene.coacd_worker") if p != os.getpid()]
        time.sleep(0.05)
    assert workers, "no CoACD worker started"
    temp = [p for p in Path("/tmp").glob(f"{TEMP_PREFIX}{proc.pid}-*")]
    assert temp
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert all(_wait_gone(w, 5.0) for w in workers), "the CoACD worker outlived its parent"
    remove_stale_temp_dirs()
    assert not any(p.exists() for p in temp)


def test_bundles_are_readable_by_others_and_a_refused_overwrite_leaves_nothing(tmp_path, house):
    from mjnav.scene.house import house_scene

    out = write_bundle(house_scene(house), tmp_path / "b")
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask
    (tmp_path / "notabundle").mkdir()
    from mjnav.scene.bundle import BundleConfig

    with pytest.raises(BundleError, match="is not a scene bundle"):
        write_bundle(house_scene(house), tmp_path / "notabundle", BundleConfig(overwrite=True))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "notabundle"]


# --- 7. the body never overlaps an obstacle by more than the documented bound -----------------

OVERLAP_BOUND_M = 0.002  # docs/simulator.md


def body_overlap(world: World) -> np.ndarray:
    """(N,) deepest overlap (m) of each agent's body with a static geom at the current state."""
    m, d = world.model, world.data
    mujoco.mj_forward(m, d)
    out = np.zeros(world.num_agents)
    for i in range(d.ncon):
        c = d.contact[i]
        for a, o in ((c.geom[0], c.geom[1]), (c.geom[1], c.geom[0])):
            k = world._geom_agent[a]
            if k >= 0 and m.body_dofnum[m.geom_bodyid[o]] == 0:
                out[k] = max(out[k], -c.dist)
    return out


def _soak(bundle, steps: int, seed: int, agents: int = 8) -> np.ndarray:
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    world = World(bundle, agents, AgentConfig())
    clear = ndimage.distance_transform_edt(bundle.navigation) * bundle.nav_spec.cell_m
    cells = np.argwhere(clear >= SimConfig().start_clearance_m)  # where the envs start agents
    for k in range(agents):
        x, y = bundle.nav_spec.to_world(cells[rng.integers(len(cells))])
        world.set_pose(k, x, y, rng.uniform(-np.pi, np.pi))
    worst = []
    for step in range(steps):
        if step % 10 == 9:
            world.step_velocity(rng.uniform(-0.5, 0.85, agents), rng.uniform(-2, 2, agents), 0.4)
        else:
            world.step_actions(rng.choice([1, 1, 1, 2, 3], agents))  # mostly forward: into walls
        worst.append(body_overlap(world))
    return np.concatenate(worst)


def test_random_driving_never_pushes_the_body_into_an_obstacle(bundle):
    worst = _soak(bundle, steps=150, seed=0)
    assert worst.max() <= OVERLAP_BOUND_M, f"{worst.max() * 1000:.1f} mm"


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_random_driving_never_pushes_the_body_into_an_obstacle_long(bundle, seed):
    worst = _soak(bundle, steps=1500, seed=seed)
    assert worst.max() <= OVERLAP_BOUND_M, f"{worst.max() * 1000:.1f} mm"
