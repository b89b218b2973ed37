"""The evaluation engine end to end: real houses, real physics and rendering, real (tiny)
ensembles — the library (policy.engine, policy.maps, policy.protocol) directly, the tool as a
user runs it (tools/evaluate.py on the command line)."""

import functools
import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from mapping.global_map import GlobalMaps, update_many
from mapping.models import Ensemble, UNetConfig
from mapping.online import OnlineMapper
from mapping.projection import (
    ProjectionConfig,
    projection_of_points,
    projection_of_windows,
    visible_points,
)
from mjnav.geometry import GridFrame
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.task.episode import save_episodes
from mjnav.task.generate import EpisodesConfig, scene_episodes
from mjnav.task.goals import SceneGoals
from mjnav.task.tracker import EpisodeTracker, TaskConfig
from policy.agent import THRESHOLDS, AgentConfig, StopConfig
from policy.engine import Engine, Job, LoopConfig, pose_from_gps
from policy.maps import HouseTruth, L2MMaps, PerfectMaps, ProjectionMaps, TrueMaps
from policy.protocol import (
    ResultsLog,
    SittingLog,
    select_episodes,
    sitting_times,
    split_by_house,
)
from policy.stop_calibration import (
    GT_CALIBRATION,
    read_calibration,
    stop_for,
    write_calibration,
)
from policy.stop_replay import episode_log, replay_stop

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def episodes_file(bundle, tmp_path_factory):
    goals = SceneGoals.from_bundle(bundle)
    eps, _ = scene_episodes(goals, EpisodesConfig(episodes_per_scene=30), np.random.default_rng(0))
    easy = sorted(eps, key=lambda e: e.info["geodesic_distance"])[:3]
    return save_episodes(easy, tmp_path_factory.mktemp("eps") / "episodes.json.gz"), easy


def _evaluate(bundle, episodes_file, out, *overrides, check=True):
    """tools/evaluate.py on the command line, as a user runs it (``bundle``: a loaded bundle,
    or the folder of the episodes' scenes)."""
    path, _ = episodes_file
    scenes_dir = bundle if isinstance(bundle, Path) else bundle.path.parent
    cmd = [
        sys.executable,
        str(ROOT / "tools" / "evaluate.py"),
        f"episodes={path}",
        f"scenes_dir={scenes_dir}",
        "per_combination=0",
        f"output={out}",
        "progress=false",
        *overrides,
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if check:
        assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _tiny_ensemble(folder: Path, lstm: bool = True) -> Path:
    torch.manual_seed(0)
    ens = Ensemble(2, cfg=UNetConfig(width=4, lstm=lstm))
    folder.mkdir(parents=True, exist_ok=True)
    for i, m in enumerate(ens.members):
        torch.save(
            {
                "config": {"model": {"width": 4, "lstm": lstm, "squeeze_semantic": 8}},
                "model": m.state_dict(),
            },
            folder / f"member{i}.pt",
        )
    return folder


def _jobs(scene_dirs, episodes, task: TaskConfig, modes=(False, True)) -> list[Job]:
    """Jobs for every episode × stop mode in each of ``scene_dirs`` (copies of one house)."""
    from mjnav.scene.loader import load_bundle

    jobs = []
    for scene in scene_dirs:
        b = load_bundle(scene)
        goals, truth = SceneGoals.from_bundle(b), HouseTruth.from_bundle(b)
        for ep in episodes:
            for stop in modes:
                tracker = EpisodeTracker(ep, goals, replace(task, oracle_stop=stop))
                job = Job.from_episode(ep, stop, str(scene), tracker, truth)
                job.key = (f"{scene.name}/{ep.episode_id}", stop)  # the copies' episodes apart
                jobs.append(job)
    return jobs


def _run(jobs, source, cfg: LoopConfig, agent=None, sim=None):
    """The engine on ``jobs``; the own stop's thresholds those of the simulator's labels (what
    the evaluation takes for ``segmentation=gt``)."""
    sim = sim or SimConfig(num_workers=0)
    agent = agent or AgentConfig(stop=stop_for(StopConfig(), "gt", "")[0])
    engine = Engine(functools.partial(MjNavVectorEnv, cfg=sim), source, agent, cfg)
    return engine.run(jobs), engine


def test_oracle_map_agent_succeeds_and_the_run_resumes(bundle, episodes_file, tmp_path):
    out = tmp_path / "out"
    _evaluate(bundle, episodes_file, out, "method=oracle", "videos=1")
    lines = (out / "results.jsonl").read_text().splitlines()
    results = [json.loads(s) for s in lines]
    assert len(results) == 6  # 3 episodes × 2 stop modes
    assert {r["oracle_stop"] for r in results} == {False, True}
    assert sum(r["success"] for r in results if r["oracle_stop"]) >= 2
    # the true map's own stop fires on the target's cells (it never did while only cells
    # reachable through free space were looked at: every own-stop run ran out of steps)
    assert sum(r["success"] for r in results if not r["oracle_stop"]) >= 2
    for r in results:
        assert r["path_length_m"] > 0  # the path is measured (env buffers are copied)
        assert r["failure"] is None or r["failure"] in {
            "step_budget",
            "stuck",
            "no_path",
            "wrong_stop",
            "no_target_seen",
        }
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"oracle_stop=false", "oracle_stop=true"}
    assert "| oracle | true | 3 |" in (out / "table.md").read_text()
    assert (out / "success_per_combination.png").stat().st_size > 0
    assert list(out.glob("video_*.mp4")) and list(out.glob("video_*.png"))
    timing = json.loads((out / "timing.json").read_text())
    # every step of every episode is counted once per stop mode; the shared prefixes of the
    # two stop modes are simulated once
    assert timing["job_steps"] == sum(r["steps"] for r in results)
    assert timing["env_steps"] < timing["job_steps"]
    assert timing["parted"]["oracle_stop"] + timing["parted"]["own_stop"] >= 1
    # the sittings log: one sitting, at its end, with the run's work and up to its wall time
    (first,) = timing["sittings"]
    assert first["done"] and first["records"] == len(results) == 6
    assert first["job_steps"] == timing["job_steps"] and first["env_steps"] == timing["env_steps"]
    assert 0 < first["wall_s"] <= timing["wall_s"] + 0.1
    # resumed: nothing is run twice, and a video left half-written by a killed run is swept
    (out / ".video_val_00000:0001_ownstop.mp4.123.tmp.mp4").write_bytes(b"torn")
    _evaluate(bundle, episodes_file, out, "method=oracle", "videos=1")
    assert not list(out.glob(".video_*.tmp.mp4"))
    assert (out / "results.jsonl").read_text().splitlines() == lines
    # a record made on another version of its episode (another shortest route) is run again,
    # and a torn last line (a run killed mid-write) is dropped, not glued to the next record
    stale = {**results[0], "geodesic_distance_m": results[0]["geodesic_distance_m"] * 0.8}
    torn = lines[-1][: len(lines[-1]) // 2]
    (out / "results.jsonl").write_text("\n".join([json.dumps(stale), *lines[1:-1], torn]))
    _evaluate(bundle, episodes_file, out, "method=oracle", "videos=0")
    again = [json.loads(s) for s in (out / "results.jsonl").read_text().splitlines()]
    assert len(again) == 6 and stale not in again
    # the resumed run's timing keeps the earlier finished run's: the total wall time is theirs
    t2 = json.loads((out / "timing.json").read_text())
    assert [t["env_steps"] for t in t2["earlier_runs"]] == [timing["env_steps"]]
    assert t2["total_wall_s"] == pytest.approx(t2["wall_s"] + timing["wall_s"])
    # the rerun with nothing to do added no sitting; the one that reran two records did
    assert [x["records"] for x in t2["sittings"]] == [6, 2]
    assert all(x["done"] and x["wall_s"] > 0 for x in t2["sittings"])
    assert sorted(r["geodesic_distance_m"] for r in again) == sorted(
        r["geodesic_distance_m"] for r in results
    )


def test_two_workers_split_the_houses_and_give_one_workers_results(bundle, episodes_file, tmp_path):
    """``workers=2`` on two houses: each process runs one house; every episode runs once and
    gets the result one process gives it (discrete outcomes exactly, the
    path to what agents sharing one MuJoCo world leave: see the batched-engine test)."""
    _, eps = episodes_file
    eps = eps[:2]
    scenes = tmp_path / "scenes"
    shutil.copytree(bundle.path, scenes / "house")
    shutil.copytree(bundle.path, scenes / "house2")
    both = eps + [replace(e, scene_id="house2", episode_id=f"house2:{e.episode_id}") for e in eps]
    path = save_episodes(both, tmp_path / "episodes.json.gz")
    runs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        _evaluate(
            scenes,
            (path, both),
            out,
            "method=oracle",
            f"workers={workers}",
            "videos=0",
            "oracle_stop=[true]",
        )
        records = [json.loads(s) for s in (out / "results.jsonl").read_text().splitlines()]
        assert len(records) == len(both)  # each episode once
        runs[workers] = {r["episode_id"]: r for r in records}
        timing = json.loads((out / "timing.json").read_text())
        assert timing["workers"] == workers and len(timing["workers_wall_s"]) == workers
        (sitting,) = timing["sittings"]  # each worker logged its part of the one sitting
        assert sitting["workers"] == workers and sitting["records"] == len(both)
        assert sitting["wall_s"] == pytest.approx(max(timing["workers_wall_s"]), abs=2.0)
    assert sorted(runs[2]) == sorted(runs[1]) == sorted(e.episode_id for e in both)
    for key, a in runs[2].items():
        b = runs[1][key]
        assert {k: v for k, v in a.items() if not isinstance(v, float)} == {
            k: v for k, v in b.items() if not isinstance(v, float)
        }
        assert a["path_length_m"] == pytest.approx(b["path_length_m"], abs=1e-4)


def test_l2m_and_frontier_agents_run_with_real_maps(bundle, episodes_file, tmp_path):
    folder = _tiny_ensemble(tmp_path / "ens")
    for method in ("l2m", "l2m_perfect", "frontier"):
        out = tmp_path / method
        _evaluate(
            bundle,
            episodes_file,
            out,
            f"method={method}",
            f"checkpoints={folder}",
            "segmentation=gt",
            "num_episodes=1",
            "oracle_stop=[false]",
            "videos=0",
            "task.max_steps_per_target=15",
        )
        (r,) = [json.loads(s) for s in (out / "results.jsonl").read_text().splitlines()]
        assert r["method"] == method and r["steps"] <= 30
        # the own stop ran on the thresholds calibrated for the simulator's labels, recorded
        run_cfg = json.loads((out / "config.json").read_text())
        assert run_cfg["stop_calibration"] == GT_CALIBRATION
        stop = run_cfg["agent"]["stop"]
        assert {k: stop[k] for k in (*THRESHOLDS, "persist")} == read_calibration(GT_CALIBRATION)
        timing = json.loads((out / "timing.json").read_text())
        assert timing["share"]["mapping"] > 0 and timing["env_steps"] == r["steps"]
    # another calibration file, and a threshold given on the command line beside it
    mine = tmp_path / "mine.stop.json"
    write_calibration(mine, {"min_points": 7, "min_share": 0.125, "min_mu": 0.5}, {})
    _evaluate(
        bundle,
        episodes_file,
        tmp_path / "mine",
        "method=frontier",
        "segmentation=gt",
        f"stop_calibration={mine}",
        "agent.stop.min_share=0.25",
        "num_episodes=1",
        "oracle_stop=[false]",
        "videos=0",
        "task.max_steps_per_target=5",
    )
    run_cfg = json.loads((tmp_path / "mine" / "config.json").read_text())
    stop = run_cfg["agent"]["stop"]
    assert (stop["min_points"], stop["min_share"], stop["min_mu"]) == (7, 0.25, 0.5)
    assert run_cfg["stop_calibration"] == str(mine)


def test_batched_engine_gives_the_per_house_loops_results(bundle, episodes_file, tmp_path):
    """Episodes of two houses in flight together, refilled as they end (mixed), give each
    episode exactly the result it gets when run house by house in small chunks (per_house):
    the agents in flight do not influence each other — maps, planning, physics."""
    _, eps = episodes_file
    scenes = [tmp_path / "a" / bundle.path.name, tmp_path / "b" / bundle.path.name]
    for s in scenes:
        shutil.copytree(bundle.path, s)
    task = TaskConfig(max_steps_per_target=25)
    ens = L2MMaps(
        __import__("mapping.evaluate", fromlist=["load_ensemble"]).load_ensemble(
            _tiny_ensemble(tmp_path / "ens")
        ),
        ProjectionConfig(),
    )
    for source in (TrueMaps(), ens):
        per_house, _ = _run(
            _jobs(scenes, eps, task),
            source,
            LoopConfig(schedule="per_house", in_flight=2, share_prefix=False),
        )
        mixed, engine = _run(
            _jobs(scenes, eps, task), source, LoopConfig(in_flight=5, share_prefix=False)
        )
        assert max(engine.timing.in_flight) == 5  # both houses at once, refilled
        assert len(mixed) == 12
        # the same episodes: every discrete outcome exactly (steps, targets reached, failure),
        # the metrics to what MuJoCo's one constraint solve for all bodies of a house leaves
        # (≈ 1e-9 m in the poses where agents touch obstacles at the same step). The learned
        # maps needed 0.26 m here while renderers drew in the last-made GL context (fixed
        # 2026-12-18): one wrong image flipped a cell, hence an action
        tol = 1e-4
        for a, b in zip(mixed, per_house, strict=True):
            assert {k: v for k, v in a.items() if not isinstance(v, float)} == {
                k: v for k, v in b.items() if not isinstance(v, float)
            }, source.name
            assert a["path_length_m"] == pytest.approx(b["path_length_m"], abs=tol)
            assert a["success"] == b["success"] and a["progress"] == b["progress"]


def test_shared_prefixes_give_each_job_the_result_it_gets_alone(bundle, episodes_file, tmp_path):
    """An episode's two stop modes run as one agent until the own stop fires or the oracle
    stop registers a target, then part (env, maps and agent copied): every job's result is the
    one it gets run apart, with fewer env-steps simulated — for each kind of map source (the
    learned one with LSTM states, the projection, the true map)."""
    _, eps = episodes_file
    task = TaskConfig(max_steps_per_target=40)
    ens = L2MMaps(
        __import__("mapping.evaluate", fromlist=["load_ensemble"]).load_ensemble(
            _tiny_ensemble(tmp_path / "ens")
        ),
        ProjectionConfig(),
    )
    parted = {"own_stop": 0, "oracle_stop": 0}
    # an own stop that reaches farther than the success distance stops before the oracle
    # stop registers anything: the other way of parting
    gt = stop_for(StopConfig(), "gt", "")[0]
    early = AgentConfig(stop=replace(gt, distance_m=2.5))
    for source, agent in (
        (TrueMaps(), None),
        (TrueMaps(), early),
        (ens, None),
        (ProjectionMaps(ProjectionConfig()), early),
    ):
        apart, e0 = _run(
            _jobs([bundle.path], eps, task),
            source,
            LoopConfig(in_flight=3, share_prefix=False),
            agent=agent,
        )
        shared, e1 = _run(
            _jobs([bundle.path], eps, task),
            source,
            LoopConfig(in_flight=3, share_prefix=True),
            agent=agent,
        )
        for a, b in zip(shared, apart, strict=True):
            assert {k: v for k, v in a.items() if not isinstance(v, float)} == {
                k: v for k, v in b.items() if not isinstance(v, float)
            }, source.name
            assert a["path_length_m"] == pytest.approx(b["path_length_m"], abs=1e-4)
        steps = sum(r["steps"] for r in apart)
        assert e0.timing.job_steps == e0.timing.env_steps == steps
        assert e1.timing.job_steps == steps and e1.timing.env_steps < steps, source.name
        for k, n in e1.timing.parted.items():
            parted[k] += n
    assert parted["own_stop"] > 0 and parted["oracle_stop"] > 0  # both ways of parting ran


def test_the_stop_log_replays_what_the_own_stop_run_does(bundle, episodes_file):
    """An oracle-stop run registering on departure logs the own stop's evidence at every step;
    replayed along the log, the own stop's rule ends each episode the way the own-stop run of
    the same agent does — wrong stops exactly (the trajectories are one until the first stop)."""
    _, eps = episodes_file
    task = TaskConfig(max_steps_per_target=40)
    late = replace(task, oracle_register="departure")
    source = ProjectionMaps(ProjectionConfig())
    gt = stop_for(StopConfig(), "gt", "")[0]
    outcomes = []
    # the second reaches too far (wrong stops); the third asks the evidence on 3 steps in a
    # row (the agent's count and the replay's must agree)
    for stop in (gt, replace(gt, distance_m=2.5), replace(gt, distance_m=2.5, persist=3)):
        agent = AgentConfig(stop=stop)
        own, _ = _run(
            _jobs([bundle.path], eps, task, modes=(False,)),
            source,
            LoopConfig(in_flight=3),
            agent=agent,
        )
        logged, _ = _run(
            _jobs([bundle.path], eps, late, modes=(True,)),
            source,
            LoopConfig(in_flight=3, stop_log=True),
            agent=agent,
        )
        rule = {k: getattr(stop, k) for k in THRESHOLDS} | {"persist": stop.persist or 1}
        for o, r in zip(own, logged, strict=True):
            assert o["episode_id"] == r["episode_id"] and len(r["stop_log"]) == r["steps"]
            got = replay_stop(episode_log(r), rule)
            if o["failure"] == "wrong_stop" or o["success"]:
                assert got == ("success" if o["success"] else "wrong_stop"), o
            else:
                assert got in ("missed", "ended"), (o, got)
            outcomes.append(got)
    assert "success" in outcomes and "wrong_stop" in outcomes


def test_the_users_agent_settings_reach_the_agent(bundle, episodes_file):
    seen = []

    class Recording(TrueMaps):
        def agent(self, targets, truth, cfg):
            made = super().agent(targets, truth, cfg)
            seen.append(made.cfg)
            return made

    _, eps = episodes_file
    cfg = AgentConfig(
        approach_m=0.33, explore_m=0.55, stop=StopConfig(distance_m=0.8, min_points=7)
    )
    cfg.goals.switch_margin = 0.25
    jobs = _jobs([bundle.path], eps[:1], TaskConfig(max_steps_per_target=5))
    _run(jobs, Recording(), LoopConfig(share_prefix=False), agent=cfg)  # an agent per job
    assert len(seen) == 2 and all(
        (c.approach_m, c.explore_m, c.stop.distance_m, c.stop.min_points, c.goals.switch_margin)
        == (0.33, 0.55, 0.8, 7, 0.25)
        for c in seen
    )
    # the oracle's grid is inflated already: one nav cell for where in its cell the agent is
    assert all(c.planner.agent_radius_m == bundle.nav_spec.cell_m for c in seen)


def test_online_mapper_matches_the_training_windows():
    """Online, step k of a window sees the projection accumulated over the window so far and the
    LSTM state carried from the window start: the same outputs as the model on the whole window."""
    torch.manual_seed(0)
    ens = Ensemble(2, cfg=UNetConfig(width=4, lstm=True)).eval()
    K = torch.tensor([[40.0, 0, 32], [0, 40.0, 32], [0, 0, 1]])
    proj = ProjectionConfig(size=32)
    t = 4
    depth = 1.0 + 2.0 * torch.rand(1, t, 64, 64)
    depth[0, 1, :5] = float("inf")  # no return
    depth[0, 2, 5:8] = float("nan")
    labels = torch.randint(0, 27, (1, t, 64, 64))
    poses = torch.tensor([[[0.1 * k, 0.05 * k, 0.1 * k] for k in range(t)]])
    from mapping.projection import accumulated_projection

    sp, se = accumulated_projection(depth, K, labels, poses, proj)
    whole = ens.predict(sp, se)
    online = OnlineMapper(1, K, proj, ens, window=t)
    online.reset(0, (-5.0, -5.0), (100, 100))
    for k in range(t):
        online.step([0], depth[:, k], labels[:, k], poses[:, k])
        # the inputs exactly (each frame's points kept, re-binned each step), then the outputs
        assert torch.equal(online.last["spatial"][0], sp[0, k])
        torch.testing.assert_close(online.last["semantic_in"][0], se[0, k])
        torch.testing.assert_close(
            online.last["semantic"][0], whole["semantic"][0, k], atol=1e-5, rtol=1e-4
        )
    # the next step starts a new window: its input is the projection of that frame alone
    online.step([0], depth[:, 0], labels[:, 0], poses[:, 0])
    torch.testing.assert_close(
        online.last["semantic"][0], whole["semantic"][0, 0], atol=1e-5, rtol=1e-4
    )
    assert online.maps[0].observed.any()


def test_pose_from_gps_inverts_the_start_frame():
    start = np.array([[1.0, 2.0, np.pi / 2]])
    pose = pose_from_gps(start, np.array([[1.0, 0.5]]), np.array([[0.3]]))
    np.testing.assert_allclose(pose, [[0.5, 3.0, np.pi / 2 + 0.3]], atol=1e-12)


def test_bad_input_is_named(bundle, episodes_file, tmp_path):
    for overrides, message in [
        ([f"scenes_dir={tmp_path}"], "not in"),
        (["method=oracle", "agent.goals.alpha0=1.0"], "alpha0"),
        (["method=random"], "method"),
        (["loop.schedule=fast"], "loop.schedule"),
        (["task.oracle_register=later"], "task.oracle_register='later'"),
        (["method=frontier", "loop.stop_log=true"], "set oracle_stop=[true]"),
        (["checkpoints=" + str(tmp_path)], "member"),
        # a segmenter without a stop calibration: refused with the command that makes one
        (
            ["method=frontier", f"segmenter={tmp_path / 'mine.pt'}"],
            "mine.stop.json does not exist",
        ),
    ]:
        proc = _evaluate(bundle, episodes_file, tmp_path / "out", *overrides, check=False)
        assert proc.returncode == 1, overrides
        assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_episode_selection_spans_houses_and_grows_by_extension():
    from mjnav.task.episode import Episode

    pairs = [("bed", "chair"), ("chair", "sofa"), ("bed", "sofa")]
    eps = [
        Episode(f"s{s}:{k}", f"s{s}", [0, 0, 0], [1, 0, 0, 0], list(p), {}, {"start_yaw": 0.0})
        for s in range(4)
        for k, p in enumerate(pairs * 2)
    ]
    one = select_episodes(eps, 1, 0)
    two = select_episodes(eps, 2, 0)
    assert len(one) == 3 and len(two) == 6
    assert {e.episode_id for e in one} <= {e.episode_id for e in two}
    assert len({e.scene_id for e in one}) == 3  # one house per pair, not all from the first
    for p in pairs:
        assert sum(sorted(e.object_categories) == sorted(p) for e in two) == 2
    assert len(select_episodes(eps, 2, 4)) == 4


def test_batched_projection_and_registration_equal_the_per_agent_ones():
    """The online mapper's batched parts: every agent's window re-binned in one call equals
    its own projection exactly; one registration for all agents equals each map's own."""
    torch.manual_seed(1)
    K = torch.tensor([[40.0, 0, 32], [0, 40.0, 32], [0, 0, 1]])
    proj = ProjectionConfig(size=32)
    windows = []
    for a, t in enumerate((1, 3, 5)):
        depth = 0.5 + 3.0 * torch.rand(t, 64, 64)
        labels = torch.randint(0, 27, (t, 64, 64))
        vis = visible_points(depth, K, labels, proj)
        poses = torch.tensor([[0.2 * k + a, -0.1 * k, 0.3 * k - a] for k in range(t)])
        windows.append([(*vis[k], poses[k]) for k in range(t)])
    sp, se = projection_of_windows(windows, proj)
    for a, w in enumerate(windows):
        one_sp, one_se = projection_of_points(
            [(p, lab) for p, lab, _ in w], torch.stack([pose for *_, pose in w]), proj
        )
        assert torch.equal(sp[a], one_sp) and torch.equal(se[a], one_se)
    # registration: maps of different shapes and origins, one near an edge (clipped window)
    shapes, origins = [(80, 60), (50, 90), (40, 40)], [(-4.0, -3.0), (-2.0, -5.0), (-0.5, -0.5)]
    poses = torch.tensor([[0.0, 0.0, 0.3], [1.0, -1.0, -2.0], [1.5, 1.7, 1.0]])
    occ = torch.rand(3, 3, 32, 32).softmax(1)
    sem = torch.rand(3, 27, 32, 32).softmax(1)
    var = torch.rand(3, 27, 32, 32) * 0.1
    obs = torch.rand(3, 32, 32) > 0.5
    batched = [GlobalMaps(1, 27, s, o) for s, o in zip(shapes, origins, strict=True)]
    single = [GlobalMaps(1, 27, s, o) for s, o in zip(shapes, origins, strict=True)]
    for _ in range(2):  # twice: the second fuses with the first
        update_many(batched, poses, occ, sem, var, obs)
        for k, m in enumerate(single):
            m.update(
                poses[k : k + 1], occ[k : k + 1], sem[k : k + 1], var[k : k + 1], obs[k : k + 1]
            )
    for b, s in zip(batched, single, strict=True):
        for name in ("occupancy", "semantic", "uncertainty"):
            torch.testing.assert_close(getattr(b, name), getattr(s, name), atol=1e-5, rtol=1e-4)
        assert torch.equal(b.seen, s.seen) and torch.equal(b.observed, s.observed)
        assert b.observed.any()


def test_predict_every_predicts_on_the_accumulated_window_every_k_steps():
    torch.manual_seed(0)
    ens = Ensemble(2, cfg=UNetConfig(width=4, lstm=True)).eval()
    K = torch.tensor([[40.0, 0, 32], [0, 40.0, 32], [0, 0, 1]])
    proj = ProjectionConfig(size=32)
    mapper = OnlineMapper(2, K, proj, ens, window=10, predict_every=5)
    every = OnlineMapper(2, K, proj, ens, window=10, predict_every=1)
    predicted = []
    for m in (mapper, every):
        for i in range(2):
            m.reset(i, (-5.0, -5.0), (100, 100))
    for k in range(20):
        depth = 1.0 + 2.0 * torch.rand(2, 64, 64)
        labels = torch.randint(0, 27, (2, 64, 64))
        poses = torch.tensor([[0.1 * k, 0.0, 0.05 * k], [0.0, 0.1 * k, -0.05 * k]])
        before = mapper.maps[0].semantic.clone()
        mapper.step([0, 1], depth, labels, poses)
        every.step([0, 1], depth, labels, poses)
        changed = not torch.equal(before, mapper.maps[0].semantic)
        predicted.append(changed)
        if changed:  # on a prediction step, the input is the whole window so far, as at k = 1
            assert torch.equal(mapper.last["spatial"][0], every.last["spatial"][0])
    # the first step, every 5th step of a window and its last: steps 0, 4, 9, 14, 19
    assert [k for k, c in enumerate(predicted) if c] == [0, 4, 9, 14, 19]
    with pytest.raises(ValueError, match="predict_every"):
        OnlineMapper(1, K, proj, ens, predict_every=0)


def test_workers_get_whole_houses_balanced():
    items = [("h1", k) for k in range(5)] + [("h2", k) for k in range(3)] + [("h3", 0), ("h3", 1)]
    parts = split_by_house(items, 2, scene_of=lambda it: it[0])
    assert sorted(len(p) for p in parts) == [5, 5]
    for p in parts:
        assert p == sorted(p, key=items.index)  # each keeps the order
    houses = [{h for h, _ in p} for p in parts]
    assert not houses[0] & houses[1]  # a house is built by one worker only


def test_results_log_drops_torn_lines_and_stale_records(tmp_path):
    from mjnav.task.episode import Episode

    ep = Episode("s:1", "s", [0, 0, 0], [1, 0, 0, 0], ["bed"], {}, {"geodesic_distance": 3.0})
    log = ResultsLog(tmp_path)
    log.append({"episode_id": "s:1", "oracle_stop": False, "geodesic_distance_m": 3.0})
    part = ResultsLog(tmp_path, part=1)
    part.append({"episode_id": "s:1", "oracle_stop": True, "geodesic_distance_m": 2.0})
    with open(part.path, "a") as f:
        f.write('{"episode_id": "s:1", "oracle_')  # a worker killed mid-write
    assert log.resume([ep]) == {("s:1", False)}  # the True record was made on another route
    part.append({"episode_id": "s:1", "oracle_stop": True, "geodesic_distance_m": 3.0})
    assert len(log.merge_parts()) == 2 and not list(tmp_path.glob("results.part*"))
    assert log.resume([ep]) == {("s:1", False), ("s:1", True)}


def test_sittings_log_gives_the_wall_time_of_runs_stopped_before_their_end(tmp_path):
    now = [0.0]
    clock = lambda: now[0]  # noqa: E731
    # sitting 1: two workers, killed at 150 s (no last lines): up to each one's last line
    a, b = (SittingLog(tmp_path, "s1", k, every_s=60, clock=clock) for k in (0, 1))
    for t, n in ((30, 1), (61, 2), (100, 3), (125, 4), (150, 5)):
        now[0] = t
        a.update(n, 10 * n, 20 * n)
        b.update(n, 5 * n, 5 * n)
    with open(tmp_path / SittingLog.name, "a") as f:
        f.write('{"sitting": "s1", "part": 0, "elap')  # torn by the kill
    # sitting 2: one worker to its end
    now[0] = 1000.0
    c = SittingLog(tmp_path, "s2", None, every_s=60, clock=clock)
    now[0] = 1040.0
    c.update(7, 70, 140, done=True)
    s1, s2 = sitting_times(tmp_path)
    # lines at 61 and 125 s (a minute apart), not at 30, 100 or 150
    assert s1 == {
        "sitting": "s1",
        "workers": 2,
        "wall_s": 125.0,
        "records": 8,
        "env_steps": 60,
        "job_steps": 100,
        "done": False,
    }
    assert s2["wall_s"] == 40.0 and s2["records"] == 7 and s2["done"] and s2["workers"] == 1
    assert sitting_times(tmp_path / "none") == []


def test_a_bundle_made_for_another_body_is_refused(bundle):
    from mjnav.errors import ConfigError

    sim = SimConfig(num_workers=0)
    sim.agent.body.radius_m = 0.25
    with pytest.raises(ConfigError, match="radius"):
        MjNavVectorEnv([bundle.path], sim)


def test_map_sources_say_what_the_agent_sees(bundle):
    truth = HouseTruth.from_bundle(bundle)
    oracle = TrueMaps()
    oracle.open(1, np.eye(3))
    oracle.reset(0, truth)
    view = oracle.view(0, sigma=True)
    assert view.mu is truth.mu and not view.sigma.any() and view.free is None
    frontier = ProjectionMaps(ProjectionConfig())
    frontier.open(1, np.array([[64.0, 0, 64], [0, 64.0, 64], [0, 0, 1]]))
    frontier.reset(0, truth)
    assert frontier.agent([1], truth, AgentConfig()).cfg.strategy == "frontier"
    v = frontier.view(0, sigma=False)
    assert v.sigma is None and v.unknown.all() and v.mu.shape == truth.mu.shape
    with pytest.raises(ValueError, match="ensemble"):
        L2MMaps(None, ProjectionConfig())


def test_l2m_maps_plan_on_what_the_agent_saw(bundle, tmp_path):
    """Cells where the agent observed labelled points: μ revised by the counts
    (``prediction_points``); elsewhere, and with ``prediction_points=None``, the fused map."""
    from mapping.evaluate import load_ensemble
    from mapping.evidence import with_observed_labels

    truth = HouseTruth.from_bundle(bundle)
    ens = load_ensemble(_tiny_ensemble(tmp_path / "ens"))
    K = np.array([[8.0, 0, 8], [0, 8.0, 8], [0, 0, 1]])
    depth = np.full((1, 16, 16), 1.5, np.float32)  # a wall of class 7 filling the view
    obs = {"depth": depth, "semantic": np.full((1, 16, 16), 7, np.uint8)}
    pose = np.array([[truth.frame.world((20, 20))[0], truth.frame.world((20, 20))[1], 0.0]])
    views = {}
    for points in (10.0, None):
        source = L2MMaps(ens, ProjectionConfig(), prediction_points=points)
        source.open(1, K)
        source.reset(0, truth)
        source.step([0], obs, pose)
        views[points] = source.view(0, sigma=True)
        fused = source.mapper.maps[0].semantic[0]
        counts = source.mapper.counts[0]
    labelled = counts.label_counts()[7].numpy() > 0
    assert labelled.sum() >= 2
    np.testing.assert_array_equal(views[None].mu, fused.numpy())
    np.testing.assert_allclose(
        views[10.0].mu, with_observed_labels(fused, counts, 10.0).numpy(), rtol=1e-6
    )
    assert (views[10.0].mu[7][labelled] > views[None].mu[7][labelled]).all()
    np.testing.assert_array_equal(views[10.0].mu[:, ~labelled], views[None].mu[:, ~labelled])
    with pytest.raises(ValueError, match="prediction_points"):
        L2MMaps(ens, ProjectionConfig(), prediction_points=-1.0)


@pytest.mark.parametrize("predict_every", [1, 3])
def test_revised_mu_kept_up_to_date_equals_revising_the_whole_map(bundle, tmp_path, predict_every):
    """The online mapper revises μ only in the cells the latest steps changed (the registered
    window, the frame's labelled cells): at every step it equals revising the whole map anew —
    also when the ensemble predicts only every k-th step and the agent moves and turns."""
    from mapping.evaluate import load_ensemble
    from mapping.evidence import with_observed_labels

    truth = HouseTruth.from_bundle(bundle)
    ens = load_ensemble(_tiny_ensemble(tmp_path / "ens"))
    K = np.array([[8.0, 0, 8], [0, 8.0, 8], [0, 0, 1]])
    source = L2MMaps(ens, ProjectionConfig(), prediction_points=10.0, predict_every=predict_every)
    source.open(2, K)
    rng = np.random.default_rng(0)
    x, y = truth.frame.world((20, 20))
    poses = np.array([[x, y, 0.0], [x + 1.0, y + 0.5, 1.0]])
    for i in range(2):
        source.reset(i, truth)
    changed = 0
    for step in range(14):
        obs = {
            "depth": rng.uniform(0.8, 3.0, (2, 16, 16)).astype(np.float32),
            "semantic": rng.choice([3, 7, 9], (2, 16, 16)).astype(np.uint8),
        }
        before = source.view(1, sigma=False).mu.copy()
        source.step([0, 1], obs, poses)
        for i in range(2):
            full = with_observed_labels(
                source.mapper.maps[i].semantic[0], source.mapper.counts[i], 10.0
            )
            np.testing.assert_array_equal(source.view(i, sigma=False).mu, full.numpy())
        changed += not np.array_equal(before, source.view(1, sigma=False).mu)
        poses[:, 0] += 0.25 * np.cos(poses[:, 2])
        poses[:, 1] += 0.25 * np.sin(poses[:, 2])
        poses[:, 2] += 0.35 * (step % 3 == 0)
    assert changed >= 10  # the maps did change under it


class _FakeEnv:
    """A vector env with no world: poses stay at the start (the engine only moves data)."""

    def __init__(self, scenes, opened):
        opened.append((scenes[0], len(scenes)))
        self.num_envs, self.K = len(scenes), np.eye(3)
        self.obs = {
            "depth": np.zeros((self.num_envs, 4, 4), np.float32),
            "semantic": np.zeros((self.num_envs, 4, 4), np.uint8),
            "gps": np.zeros((self.num_envs, 2)),
            "compass": np.zeros((self.num_envs, 1)),
        }
        self.info = {
            "pose": np.zeros((self.num_envs, 3)),
            "collided": np.zeros(self.num_envs, bool),
        }

    def reset(self, options):
        return self.obs, self.info

    def step(self, actions):
        return self.obs, None, None, None, self.info

    def close(self):
        pass


class _CountingTracker:
    """Ends its episode after ``length`` steps."""

    def __init__(self, key, length):
        self.key, self.length, self.steps, self.reached = key, length, 0, []

    def step(self, action, pose):
        self.steps += 1
        return self.steps >= self.length

    def fail(self, reason):
        pass

    def result(self):
        return {"key": list(self.key), "steps": self.steps}


class _StillAgent:
    will_plan, failure, path = False, None, []

    def act(self, *args):
        return 1

    def target_reached(self, cat):
        pass


class _NoMaps(TrueMaps):
    def agent(self, targets, truth, cfg):
        return _StillAgent()


def test_the_scheduler_keeps_the_room_full_and_runs_every_job_once():
    opened = []
    truth = HouseTruth(GridFrame([0, 0], 0.1, (4, 4)), np.zeros((2, 4, 4)), None, None, None)
    lengths = {"A": [5, 9, 3, 7, 2, 8, 4, 6, 5, 3, 9, 2], "B": [4, 4, 6], "C": [3]}
    jobs = [
        Job((f"{h}{k}", False), h, _CountingTracker((h, k), n), [1], {}, np.zeros(3), True, truth)
        for h, ns in lengths.items()
        for k, n in enumerate(ns)
    ]
    engine = Engine(
        lambda scenes: _FakeEnv(scenes, opened), _NoMaps(), AgentConfig(), LoopConfig(in_flight=4)
    )
    results = engine.run(jobs)
    assert [r["key"] for r in results] == [
        [h, k] for h, ns in lengths.items() for k in range(len(ns))
    ]
    assert [r["steps"] for r in results] == [n for ns in lengths.values() for n in ns]
    flight = engine.timing.in_flight
    assert max(flight) == 4 and engine.timing.env_steps == sum(map(sum, lengths.values()))
    # room is refilled: only the last few steps run below capacity
    assert sum(f < 4 for f in flight) <= 12
    # room freed one agent at a time opened further envs of house B (its episodes were waiting)
    assert [s for s, _ in opened].count("B") >= 2
    assert sorted(engine._free_ids) == list(range(engine.capacity))  # every row given back


def test_compare_runs_pairs_the_same_episodes(tmp_path):
    def rec(i, success, spl, stop=True):
        return {
            "episode_id": f"e{i}",
            "oracle_stop": stop,
            "success": success,
            "progress": success,
            "spl": spl,
            "ppl": spl,
        }

    for name, recs in {
        "a": [rec(i, 0.0, 0.0) for i in range(30)],
        "b": [rec(i, 1.0, 0.5) for i in range(30)] + [rec(99, 1.0, 1.0)],
    }.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    cmd = [sys.executable, str(ROOT / "tools" / "compare_runs.py"), f"a={tmp_path / 'a'}"]
    proc = subprocess.run([*cmd, f"b={tmp_path / 'b'}"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    mode = out["oracle_stop=true"]
    assert mode["n"] == 30 and out["only_b"] == 1  # the unpaired episode is left out
    assert mode["spl"]["b_minus_a"]["verdict"] == "higher"
    assert abs(mode["spl"]["b_minus_a"]["mean"] - 0.5) < 1e-9
    bad = subprocess.run([*cmd, f"b={tmp_path / 'none'}"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 1 and "no results" in bad.stderr
    # one shared episode: the difference, and no interval (not a zero-width one)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "results.jsonl").write_text(json.dumps(rec(0, 1.0, 0.5)) + "\n")
    proc = subprocess.run([*cmd, f"b={tmp_path / 'c'}"], capture_output=True, text=True, cwd=ROOT)
    d = json.loads(proc.stdout)["oracle_stop=true"]["spl"]["b_minus_a"]
    assert d["mean"] == 0.5 and d["lo"] is None and d["verdict"] == "n.d."
    assert d["interval"].startswith("n.d. (needs ≥ 2")


def test_perfect_prediction_is_the_training_labels_crop_at_the_pose(bundle):
    """method=l2m_perfect: at the steps the ensemble would predict, the ground truth's crop
    (mjnav.datagen.semantic_crop, the training labels) takes its place, σ = 0; registered where
    the crop's cells sit on the map's, the fused map holds the house's categories exactly."""
    from mjnav.categories import VOID, occupancy_crop
    from mjnav.datagen import semantic_crop

    truth = HouseTruth.from_bundle(bundle)
    proj = ProjectionConfig()
    source = PerfectMaps(proj, prediction_points=None)
    K = np.array([[8.0, 0, 8], [0, 8.0, 8], [0, 0, 1]])
    source.open(2, K)
    source.reset(0, truth)
    rng = np.random.default_rng(0)
    lo, hi = truth.frame.origin, truth.frame.origin + np.array(truth.frame.shape[::-1]) * 0.1
    for _ in range(5):  # any pose, any yaw: the crop is the training labels'
        pose = np.array([*rng.uniform(lo, hi), rng.uniform(-np.pi, np.pi)])
        np.testing.assert_array_equal(
            source.crop(0, pose, proj), semantic_crop(bundle, pose, 64, 0.1)
        )
    # the predictor's output: one-hot categories and spatial classes of that crop
    pose = np.array([*truth.frame.world((40, 40)), 1.0])
    occ, sem = source.crops([0], torch.tensor(pose[None], dtype=torch.float32), proj)
    crop = semantic_crop(bundle, pose.astype(np.float32), 64, 0.1)
    np.testing.assert_array_equal(sem[0].argmax(0).numpy(), crop)
    np.testing.assert_array_equal(occ[0].argmax(0).numpy(), occupancy_crop(crop))
    assert sem.sum(1).eq(1).all() and occ.sum(1).eq(1).all()
    # one step at a cell corner, yaw 0: crop cells on map cells, the registration exact
    r, c = 30, 30
    corner = truth.frame.origin + np.array([c, r]) * truth.frame.cell_m
    obs = {"depth": np.zeros((1, 16, 16), np.float32), "semantic": np.zeros((1, 16, 16), np.uint8)}
    source.step([0], obs, np.array([[*corner, 0.0]]))
    view = source.view(0, sigma=True)
    assert not view.sigma.any()  # σ = 0
    inner = (slice(r - 28, r + 28), slice(c - 28, c + 28))  # inside the crop and the house
    want = truth.semantic[inner]
    got = view.mu.argmax(0)[inner]
    valid = want != VOID
    assert valid.sum() > 500
    np.testing.assert_array_equal(got[valid], want[valid])
    # a second agent's row copies the first one's maps and its house
    source.copy(0, 1)
    np.testing.assert_array_equal(source.view(1, sigma=False).mu, view.mu)
    assert source.truths[1] is truth


def test_calibrating_the_stop_writes_its_records_and_the_calibration(map_data, tmp_path):
    """tools/calibrate_stop.py's path: window statistics with an ensemble, the calibration, the
    files it writes, and (write=true) the thresholds beside the segmenter that stop_for reads."""
    from policy.stop_calibration import CalibrationConfig, calibrate_and_write

    path, _ = map_data
    cfg = CalibrationConfig(
        data=str(path),
        checkpoints=str(_tiny_ensemble(tmp_path / "ens")),
        segmentation="gt",
        output=str(tmp_path / "calib"),
        progress=False,
    )
    out = calibrate_and_write(cfg, "python tools/calibrate_stop.py segmentation=gt")
    assert out["windows"] == 6 and out["pairs"] == 6 * len(out["classes"])
    for name in ("calibration.json", "statistics.npz", "precision_recall.png"):
        assert (tmp_path / "calib" / name).stat().st_size > 0
    saved = json.loads((tmp_path / "calib" / "calibration.json").read_text())
    assert saved["chosen"] == out["chosen"] and "written" not in saved
