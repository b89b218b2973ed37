"""The episode-level stop calibration: replaying evidence rules along logged episodes."""

import json

import numpy as np
import pytest

from mjnav.errors import ConfigError
from mjnav.geometry import GridFrame
from policy.agent import AgentConfig, MapView, MultiObjectAgent, PolicyConfigError, StopConfig
from policy.stop_calibration import read_calibration, stop_for
from policy.stop_replay import (
    EpisodeCalibrationConfig,
    calibrate_episodes,
    episode_log,
    load_logs,
    replay_stop,
)

CHAIR, TABLE = 1, 6


def _record(steps, failure=None, episode_id="h:0"):
    """A logged record: ``steps`` of (ids stood on, {id: (points, share, mu)})."""
    log = [[on, [[c, *v] for c, v in per.items()]] for on, per in steps]
    return {"episode_id": episode_id, "failure": failure, "stop_log": log}


QUIET = {CHAIR: (0, 0.0, 0.0), TABLE: (0, 0.0, 0.0)}


def _rule(points=100, share=0.2, mu=0.0, persist=1):
    return {"min_points": points, "min_share": share, "min_mu": mu, "persist": persist}


def test_a_rule_firing_away_from_the_targets_is_a_wrong_stop_and_by_them_a_success():
    noise = {CHAIR: (150, 0.5, 0.1), TABLE: (0, 0.0, 0.0)}  # chair evidence with no chair near
    at_chair = {CHAIR: (400, 0.6, 0.9), TABLE: (0, 0.0, 0.0)}
    at_table = {TABLE: (900, 0.8, 0.9)}  # the chair registered: no longer looked for
    steps = [([], QUIET), ([], noise), ([], QUIET), ([CHAIR], at_chair), ([CHAIR], at_chair)]
    steps += [([], QUIET), ([TABLE], at_table)]
    log = episode_log(_record(steps))
    assert replay_stop(log, _rule(100)) == "wrong_stop"  # the noise at step 1
    assert replay_stop(log, _rule(200)) == "success"  # above the noise
    assert replay_stop(log, _rule(200, mu=0.95)) == "missed"  # never fires: the chair's visit left
    # two steps in a row: the single noisy step passes, the chair's two steps fire
    assert replay_stop(log, _rule(100, persist=2)) == "missed"  # the table's visit is one step
    steps[-1:] = [([TABLE], at_table), ([TABLE], at_table)]
    assert replay_stop(episode_log(_record(steps)), _rule(100, persist=2)) == "success"


def test_recovered_visits_give_the_other_bound_and_count_later_wrong_stops():
    faint = {CHAIR: (50, 0.6, 0.9), TABLE: (0, 0.0, 0.0)}  # the chair barely seen at its visit
    noise = {TABLE: (150, 0.5, 0.1)}
    at_table = {TABLE: (900, 0.8, 0.9)}
    steps = [([], QUIET), ([CHAIR], faint), ([], {TABLE: (0, 0.0, 0.0)}), ([TABLE], at_table)]
    log = episode_log(_record(steps + [([], {TABLE: (0, 0.0, 0.0)})]))
    assert replay_stop(log, _rule(100)) == "missed"  # the chair's visit left unstopped
    assert replay_stop(log, _rule(100), recover=True) == "missed"  # the table stopped at
    assert replay_stop(log, _rule(10), recover=True) == "success"
    # a false fire after the missed visit: the rule's wrong stop counts in the upper bound
    noisy = episode_log(_record(steps[:3] + [([], noise)] + steps[3:]))
    assert replay_stop(noisy, _rule(100)) == "missed"
    assert replay_stop(noisy, _rule(100), recover=True) == "wrong_stop"


def test_a_target_the_agent_stands_on_through_the_end_and_the_logs_own_failure():
    at_chair = {CHAIR: (400, 0.6, 0.9), TABLE: (0, 0.0, 0.0)}
    steps = [([], QUIET), ([CHAIR], at_chair)]
    # chair stopped at, the table never seen before the budget ran out
    log = episode_log(_record(steps + [([], {TABLE: (0, 0.0, 0.0)})], failure="step_budget"))
    assert replay_stop(log, _rule(200)) == "ended"
    # two targets on one spot: one stop reaches both
    both = {CHAIR: (400, 0.6, 0.9), TABLE: (300, 0.3, 0.8)}
    log = episode_log(_record([([], QUIET), ([CHAIR, TABLE], both)]))
    assert replay_stop(log, _rule(200)) == "success"


def test_the_calibration_writes_the_best_rule_the_evaluation_reads(tmp_path):
    noise = {CHAIR: (150, 0.5, 0.1), TABLE: (0, 0.0, 0.0)}
    at_chair = {CHAIR: (400, 0.6, 0.9), TABLE: (0, 0.0, 0.0)}
    at_table = {TABLE: (900, 0.8, 0.9)}
    good = [([], QUIET), ([CHAIR], at_chair), ([], QUIET), ([TABLE], at_table)]
    noisy = [([], noise)] + good
    folder = tmp_path / "log"
    folder.mkdir()
    lines = [_record(good, episode_id="h:0"), _record(noisy, episode_id="h:1")]
    lines.append({"episode_id": "h:2", "failure": None})  # a record without a log: left out
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    (folder / "config.json").write_text(json.dumps({"segmenter": "s.pt", "method": "l2m"}))
    out = tmp_path / "cal.stop.json"
    cfg = EpisodeCalibrationConfig(
        logs=[str(folder)],
        min_points=[100, 200, 1000],
        min_share=[0.0],
        min_mu=[0.0],
        persist=[1, 2],
        objective="lower",
        write=str(out),
        output=str(tmp_path / "record"),
    )
    res = calibrate_episodes(cfg)
    assert res["episodes"] == 2
    # 200 and 1 step: both episodes; persist 2 misses the one-step visits; 1000: never fires
    chosen = res["chosen"]
    assert (chosen["min_points"], chosen["persist"], chosen["success"]) == (200, 1, 2)
    assert chosen["success_if_recovered"] == 2
    by = {(g["min_points"], g["persist"]): g for g in res["grid"]}
    assert by[(100, 1)]["wrong_stop"] == 1 and by[(1000, 1)]["missed"] == 2
    assert read_calibration(out) == {
        "min_points": 200,
        "min_share": 0.0,
        "min_mu": 0.0,
        "persist": 1,
    }
    record = json.loads((tmp_path / "record" / "calibration.json").read_text())
    assert record["runs"][0]["segmenter"] == "s.pt" and record["top"][0]["success"] == 2
    rows = (tmp_path / "record" / "grid.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 2 and rows[0].startswith("min_points,min_share,min_mu,persist")
    # a calibration file's rule replayed beside the grid
    cfg.compare, cfg.write = [str(out)], ""
    assert calibrate_episodes(cfg)["compared"][str(out)]["success"] == 2
    # the upper bound counts the visits a rule leaves unstopped as found again: every rule but
    # 100 / 1 (its wrong stop) reaches both episodes, and the most demanding is chosen
    cfg.objective = "upper"
    upper = calibrate_episodes(cfg)
    assert (upper["chosen"]["min_points"], upper["chosen"]["persist"]) == (1000, 2)
    by = {(g["min_points"], g["persist"]): g for g in upper["grid"]}
    assert by[(100, 1)]["success_if_recovered"] == 1 and by[(1000, 1)]["success"] == 0
    # the midpoint: 200 / 1 has both bounds at 2, the rest at most (0 + 2) / 2 or (1 + 1) / 2
    cfg.objective = "mean"
    assert calibrate_episodes(cfg)["chosen"]["min_points"] == 200
    cfg.objective = "best"
    with pytest.raises(ConfigError, match="objective='best'"):
        calibrate_episodes(cfg)
    # the evaluation's stop takes the file's persist where it leaves its own unset
    out.write_text(json.dumps(json.loads(out.read_text()) | {"persist": 3}))
    assert stop_for(StopConfig(), "learned", "s.pt", out)[0].persist == 3
    assert stop_for(StopConfig(persist=2), "learned", "s.pt", out)[0].persist == 2
    with pytest.raises(ConfigError, match="no record has a stop_log.*loop.stop_log=true"):
        load_logs([str(_empty(tmp_path))])
    with pytest.raises(ConfigError, match="no results.jsonl"):
        load_logs([str(tmp_path / "nowhere")])


def _empty(tmp_path):
    folder = tmp_path / "plain"
    folder.mkdir()
    (folder / "results.jsonl").write_text(json.dumps({"episode_id": "h:0"}) + "\n")
    return folder


def test_persist_needs_the_evidence_on_consecutive_steps():
    frame = GridFrame(origin=(0.0, 0.0), cell_m=0.1, shape=(20, 20))
    stop = StopConfig(min_points=5, min_share=0.5, min_mu=0.0, persist=2)
    agent = MultiObjectAgent([CHAIR], frame, np.ones((20, 20), bool), frame, AgentConfig(stop=stop))
    pose = np.array([1.0, 1.0, 0.0])
    mu = np.zeros((27, 20, 20), np.float32)
    seen, nothing = np.zeros((27, 20, 20), np.float32), np.zeros((27, 20, 20), np.float32)
    seen[CHAIR, 10, 12] = 10  # ten chair points 0.2 m ahead
    view = lambda lab: MapView(mu=mu, sigma=None, labels=lab)  # noqa: E731
    assert not agent.should_stop(pose, view(seen))  # once: not yet
    assert not agent.should_stop(pose, view(nothing))  # the streak broken
    assert not agent.should_stop(pose, view(seen))
    assert agent.should_stop(pose, view(seen))  # twice in a row
    assert not agent.should_stop(pose, view(seen))  # a stop starts the count again
    with pytest.raises(PolicyConfigError, match="persist=0 must be >= 1"):
        StopConfig(persist=0).validate()
