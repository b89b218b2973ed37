"""The evaluation loop end to end: real houses, real physics and rendering, real (tiny) ensembles."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mapping.models import Ensemble, UNetConfig
from mapping.online import OnlineMapper
from mapping.projection import ProjectionConfig
from mjnav.task.episode import save_episodes
from mjnav.task.generate import EpisodesConfig, scene_episodes
from mjnav.task.goals import SceneGoals
from policy.evaluation import pose_from_gps

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import evaluate as evaluate_tool  # noqa: E402


@pytest.fixture(scope="module")
def episodes_file(bundle, tmp_path_factory):
    goals = SceneGoals.from_bundle(bundle)
    eps, _ = scene_episodes(goals, EpisodesConfig(episodes_per_scene=30), np.random.default_rng(0))
    easy = sorted(eps, key=lambda e: e.info["geodesic_distance"])[:3]
    return save_episodes(easy, tmp_path_factory.mktemp("eps") / "episodes.json.gz"), easy


def _cfg(bundle, episodes_file, tmp_path, **kw):
    path, _ = episodes_file
    base = dict(
        episodes=str(path),
        scenes_dir=str(bundle.path.parent),
        per_combination=0,
        output=str(tmp_path / "out"),
        progress=False,
    )
    return evaluate_tool.EvaluateConfig(**{**base, **kw})


def test_oracle_map_agent_succeeds_and_the_run_resumes(bundle, episodes_file, tmp_path):
    cfg = _cfg(bundle, episodes_file, tmp_path, method="oracle", videos=1)
    out = evaluate_tool.run(cfg)
    lines = (out / "results.jsonl").read_text().splitlines()
    results = [json.loads(s) for s in lines]
    assert len(results) == 6  # 3 episodes × 2 stop modes
    assert {r["oracle_stop"] for r in results} == {False, True}
    assert sum(r["success"] for r in results if r["oracle_stop"]) >= 2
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
    # resumed: nothing is run twice, and a video left half-written by a killed run is swept
    (out / ".video_val_00000:0001_ownstop.mp4.123.tmp.mp4").write_bytes(b"torn")
    evaluate_tool.run(cfg)
    assert not list(out.glob(".video_*.tmp.mp4"))
    assert (out / "results.jsonl").read_text().splitlines() == lines
    # a record made on another version of its episode (another shortest route) is run again
    stale = {**results[0], "geodesic_distance_m": results[0]["geodesic_distance_m"] * 0.8}
    (out / "results.jsonl").write_text("\n".join([json.dumps(stale), *lines[1:]]) + "\n")
    evaluate_tool.run(cfg)
    again = [json.loads(s) for s in (out / "results.jsonl").read_text().splitlines()]
    assert len(again) == 6 and stale not in again
    assert sorted(r["geodesic_distance_m"] for r in again) == sorted(
        r["geodesic_distance_m"] for r in results
    )


def test_l2m_and_frontier_agents_run_with_real_maps(bundle, episodes_file, tmp_path):
    torch.manual_seed(0)
    ens = Ensemble(2, cfg=UNetConfig(width=4, lstm=True))
    folder = tmp_path / "ens"
    folder.mkdir()
    for i, m in enumerate(ens.members):
        torch.save(
            {
                "config": {"model": {"width": 4, "lstm": True, "squeeze_semantic": 8}},
                "model": m.state_dict(),
            },
            folder / f"member{i}.pt",
        )
    for method in ("l2m", "frontier"):
        cfg = _cfg(
            bundle,
            episodes_file,
            tmp_path / method,
            method=method,
            checkpoints=str(folder),
            segmentation="gt",
            num_episodes=1,
            oracle_stop=[False],
            videos=0,
        )
        cfg.task.max_steps_per_target = 15
        out = evaluate_tool.run(cfg)
        (r,) = [json.loads(s) for s in (out / "results.jsonl").read_text().splitlines()]
        assert r["method"] == method and r["steps"] <= 30
        timing = json.loads((out / "timing.json").read_text())
        assert timing["share"]["mapping"] > 0 and timing["env_steps"] == r["steps"]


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
    from mjnav.errors import ConfigError
    from policy.goals import PolicyConfigError

    with pytest.raises(ConfigError, match="not in"):
        evaluate_tool.run(_cfg(bundle, episodes_file, tmp_path, scenes_dir=str(tmp_path)))
    cfg = _cfg(bundle, episodes_file, tmp_path, method="oracle")
    cfg.agent.goals.alpha0 = 1.0
    with pytest.raises(PolicyConfigError, match="alpha0"):
        evaluate_tool.run(cfg)
    with pytest.raises(ConfigError, match="method"):
        evaluate_tool.run(_cfg(bundle, episodes_file, tmp_path, method="random"))


def test_episode_selection_spans_houses_and_grows_by_extension():
    from mjnav.task.episode import Episode

    pairs = [("bed", "chair"), ("chair", "sofa"), ("bed", "sofa")]
    eps = [
        Episode(f"s{s}:{k}", f"s{s}", [0, 0, 0], [1, 0, 0, 0], list(p), {}, {"start_yaw": 0.0})
        for s in range(4)
        for k, p in enumerate(pairs * 2)
    ]
    one = evaluate_tool.select_episodes(eps, 1, 0)
    two = evaluate_tool.select_episodes(eps, 2, 0)
    assert len(one) == 3 and len(two) == 6
    assert {e.episode_id for e in one} <= {e.episode_id for e in two}
    assert len({e.scene_id for e in one}) == 3  # one house per pair, not all from the first
    for p in pairs:
        assert sum(sorted(e.object_categories) == sorted(p) for e in two) == 2
    assert len(evaluate_tool.select_episodes(eps, 2, 4)) == 4


def test_the_users_agent_settings_reach_the_agent(bundle, episodes_file, tmp_path, monkeypatch):
    import policy.evaluation as loop
    from policy.agent import AgentConfig

    seen = []

    class Recording(loop.MultiObjectAgent):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen.append(self.cfg)

    monkeypatch.setattr(loop, "MultiObjectAgent", Recording)
    cfg = _cfg(bundle, episodes_file, tmp_path, method="oracle", videos=0, num_episodes=1)
    cfg.agent = AgentConfig(approach_m=0.33, explore_m=0.55, stop_distance_m=0.8)
    evaluate_tool.run(cfg)
    assert seen and all(
        (c.approach_m, c.explore_m, c.stop_distance_m) == (0.33, 0.55, 0.8) for c in seen
    )
