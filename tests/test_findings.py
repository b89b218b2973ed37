"""policy.findings: a finding is worded from its paired interval (the same episodes or windows
on both sides), never from point estimates, and rows are compared only where they overlap."""

import json

import numpy as np

from policy import findings


def _rec(eid, stop, success, spl=None, progress=None, scene="val_00000"):
    return {
        "episode_id": eid,
        "scene_id": scene,
        "categories": ["bed", "chair"],
        "oracle_stop": stop,
        "failure": None if success else "step_budget",
        "success": float(success),
        "progress": float(success if progress is None else progress),
        "spl": float(0.8 * success if spl is None else spl),
        "ppl": float(0.8 * success if spl is None else spl),
    }


def test_all_metrics_holds_only_when_every_metric_is_separated():
    better = [_rec(f"e{i}", False, i % 10 < 8) for i in range(60)]
    worse = [_rec(f"e{i}", False, i % 10 < 2) for i in range(60)]
    word, detail = findings.all_metrics(better, worse)
    assert word == "holds" and detail.count("paired episodes") == 4
    assert findings.all_metrics(worse, better)[0] == "does not hold (the opposite is measured)"
    assert findings.all_metrics(better, better)[0] == "not distinguishable"
    # better on success only (the same SPL / progress / PPL on both sides): a partial finding
    mixed = [r | {"spl": 0.1, "ppl": 0.1, "progress": 0.5} for r in better]
    same = [r | {"spl": 0.1, "ppl": 0.1, "progress": 0.5} for r in worse]
    word, _ = findings.all_metrics(mixed, same)
    assert word == "holds for success; not distinguishable for the rest"


def test_paired_episodes_uses_only_the_episodes_both_sides_hold():
    a = [_rec(f"e{i}", False, 1) for i in range(30)]
    b = [_rec(f"e{i}", False, 0) for i in range(10, 50)]  # 20 shared
    d = findings.paired_episodes(a, b, "success")
    assert d["n"] == 20 and d["mean"] == 1.0 and d["verdict"] == "higher"


def test_diff_text_says_not_determined_below_two_samples_and_identical_when_equal():
    one = findings.paired_episodes([_rec("e", False, 1)], [_rec("e", False, 0)], "success")
    assert "n.d." in findings.diff_text(one, "paired episodes")
    assert findings.verdict_word(one["verdict"]).startswith("not determined")
    same = findings.paired_episodes(
        [_rec(f"e{i}", False, 1) for i in range(5)],
        [_rec(f"e{i}", False, 1) for i in range(5)],
        "success",
    )
    assert findings.diff_text(same, "episodes") == "identical on all n = 5 episodes"


def test_shared_records_keep_the_episode_and_stop_keys_every_row_holds(tmp_path):
    rows = {}
    for name, eps in (("a", range(10)), ("b", range(4, 12)), ("c", [])):
        folder = tmp_path / name
        folder.mkdir()
        recs = [_rec(f"e{i}", s, 1) for i in eps for s in (False, True)]
        (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
        rows[name] = str(folder)
    recs, n_keys, own = findings.shared_records(["a", "b", "c"], rows)
    assert n_keys == 12 and own == {"a": 20, "b": 16}  # the row without records is left out
    assert {r["episode_id"] for r in recs["a"]} == {f"e{i}" for i in range(4, 10)}
    table = findings.paired_rows(recs, [("a", "b")])
    assert [x.split(" | ")[:3] for x in table[2:]] == [
        ["| a − b", "false", "6"],
        ["| a − b", "true", "6"],
    ]


def test_the_stop_bottleneck_is_read_per_row_from_its_own_two_stop_modes(tmp_path):
    own = [_rec(f"e{i}", False, i % 10 < 2) for i in range(50)]
    orc = [_rec(f"e{i}", True, i % 10 < 7) for i in range(50)]
    other = [_rec(f"e{i}", s, i % 10 < 2) for i in range(50) for s in (False, True)]
    runs = {"main": ({}, tmp_path, own + orc), "other": ({}, tmp_path, other)}
    lines = findings.nav_findings(runs, "main")
    stop = [x for x in lines if "stop decision is the bottleneck" in x]
    assert len(stop) == 1 and "(main)" in stop[0] and stop[0].endswith("**holds**.")
    vs = [x for x in lines if x.startswith("- main vs other")]
    assert len(vs) == 2 and vs[0].endswith("not distinguishable.")  # own stop: 20 % both
    assert vs[1].endswith("main higher.")  # oracle stop: 70 % against 20 %
    # the co-occurrence finding needs the run's episodes file: not on disk, not decided
    assert any("**not decided**" in x for x in lines if "Co-occurrence" in x)


def test_map_findings_pair_only_the_same_windows():
    conf = {
        "semantic": np.tile(np.eye(27, dtype=np.int64)[None] * 5, (8, 1, 1)),
        "occupancy": np.tile(np.eye(3, dtype=np.int64)[None] * 5, (8, 1, 1)),
        "house": np.arange(8) // 2,
        "window": np.arange(8),
    }
    ev = {
        "windows": 8,
        "occupancy": {"mean": {"f1": 0.5}, "l2m": {"f1": 0.5}},
        "semantic": {"mean": {"f1": 0.3}, "l2m": {"f1": 0.3}},
        "unobserved_semantic_f1": {"ensemble": 0.1, "copy_projection": 0.05},
        "uncertainty_auroc": 0.7,
    }
    shifted = conf | {"window": np.arange(8) + 100}
    maps = {"base": ev | {"confusion": conf}, "best": ev | {"confusion": shifted}}
    lines = findings.map_findings(maps, "base", "best")
    improve = [x for x in lines if "improve the" in x]
    assert len(improve) == 2 and all(x.endswith("**not decided**.") for x in improve)
    maps["best"]["confusion"] = conf
    improve = [x for x in findings.map_findings(maps, "base", "best") if "improve the" in x]
    assert all("identical on all n = 4 houses" in x for x in improve), improve
    assert all("σ predicts its errors (AUROC 0.70" in x for x in lines if "beyond the field" in x)


def test_paired_rows_count_the_episodes_two_rows_ended_alike():
    a = [_rec(f"e{i}", False, 1) | {"steps": 100 + i} for i in range(6)]
    same = [dict(r) for r in a]
    other = [r | {"steps": r["steps"] + (i % 2)} for i, r in enumerate(a)]
    rows = findings.paired_rows({"a": a, "b": same, "c": other}, [("a", "b"), ("a", "c")])
    assert rows[2].endswith("| 6 of 6 |") and "+0.0 [+0.0, +0.0]" in rows[2]
    assert rows[3].endswith("| 3 of 6 |")
