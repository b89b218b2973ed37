"""Map data from the real simulator in HDF5, and training on it."""

import json
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from mapping import dataset
from mapping.dataset import DatasetError, MapWindows, check_file, input_cache
from mapping.metrics import l2m_metrics
from mapping.models import HierarchicalMapper, UNetConfig
from mapping.train import TrainConfig, TrainingError, load_member, run
from mjnav.datagen import CollectConfig, GoalPaths, bytes_per_step, collect_house
from mjnav.datagen import run as collect
from mjnav.geometry import MOVE_FORWARD
from mjnav.sim.agent import AgentConfig
from mjnav.sim.envs import SimConfig


def test_hdf5_round_trip_and_resume(map_data, bundle):
    path, cfg = map_data
    attrs = check_file(path)
    assert attrs["windows"] == 6 and json.loads(attrs["scenes_done"]) == [bundle.path.name]
    again = collect_house(
        bundle.path, cfg, np.random.default_rng([cfg.seed, 0])
    )  # same seed → same data
    with h5py.File(path, "r") as f:
        assert f["depth"].dtype == np.float16 and f["gt_semantic"].dtype == np.uint8
        for k in ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy"):
            np.testing.assert_array_equal(f[k][:], again[k])
        assert f["depth"].compression == "gzip"
    collect(cfg)  # resuming: the house is done, nothing is appended
    assert check_file(path)["windows"] == 6
    assert 0 < bytes_per_step(path) < 20_000


def test_items_hold_projections_and_targets(map_data):
    path, _ = map_data
    item = MapWindows(path)[1]
    assert item["spatial"].shape == (4, 3, 32, 32) and item["semantic"].shape == (4, 27, 32, 32)
    seen = 1 - item["spatial"][:, 0].mean((1, 2))  # share of non-unknown cells per step
    assert torch.all(seen[1:] >= seen[:-1] - 0.05)  # accumulation grows (the agent may turn)
    assert set(item["occupancy_target"].unique().tolist()) <= {0, 1, 2}
    assert (item["semantic_target"] == 17).any()  # free-space on the ground truth


def test_input_cache_matches_the_projection_and_follows_the_file(map_data, tmp_path):
    path, _ = map_data
    folder = input_cache(path, root=tmp_path / "cache", progress=False)
    assert input_cache(path, root=tmp_path / "cache", progress=False) == folder  # reused
    direct, cached = MapWindows(path), MapWindows(path, cache=folder)
    for i in range(len(direct)):
        a, b = direct[i], cached[i]
        assert torch.equal(a["spatial"], b["spatial"])
        assert (a["semantic"] - b["semantic"]).abs().max() <= 0.5 / 255 + 1e-6
        assert torch.equal(a["semantic_target"], b["semantic_target"])
    assert not list((tmp_path / "cache").glob(".*.tmp"))  # built then renamed
    n, t, s = len(direct), *direct[0]["semantic"].shape[:1], direct[0]["semantic"].shape[-1]
    sparse = sum(f.stat().st_size for f in folder.glob("semantic_*"))
    assert sparse < n * t * 27 * s * s / 5  # the dense uint8 histograms it replaces
    # another segmenter (labels) or a changed file gets its own cache
    seg = torch.nn.Module()
    seg.register_buffer("w", torch.ones(1))
    seg.labels = lambda rgb: torch.zeros(rgb.shape[:3], dtype=torch.long)
    copy = tmp_path / "copy.h5"
    copy.write_bytes(path.read_bytes())
    assert input_cache(copy, root=tmp_path / "cache", progress=False) != folder
    with pytest.raises(DatasetError, match="no RGB"):
        input_cache(path, seg, root=tmp_path / "cache", progress=False)


def _same_cache(a, b) -> bool:
    names = sorted(p.name for p in a.iterdir())
    return names == sorted(p.name for p in b.iterdir()) and all(
        (a / n).read_bytes() == (b / n).read_bytes() for n in names
    )


def test_an_interrupted_cache_build_goes_on_where_it_stopped(map_data, tmp_path, monkeypatch):
    path, _ = map_data
    whole = input_cache(path, root=tmp_path / "whole", progress=False)
    real, calls = dataset._window_inputs, []

    def failing(f, k, *args):
        if len(calls) == 2:
            raise KeyboardInterrupt  # the third piece's windows: the build stops there
        calls.append(k)
        return real(f, k, *args)

    monkeypatch.setattr(dataset, "_window_inputs", failing)
    with pytest.raises(KeyboardInterrupt):
        input_cache(path, root=tmp_path / "part", progress=False, chunk_windows=2)
    assert not list((tmp_path / "part").glob("*/key.json"))  # no cache until it is whole
    monkeypatch.setattr(
        dataset, "_window_inputs", lambda f, k, *a: calls.append(k) or real(f, k, *a)
    )
    calls.clear()
    folder = input_cache(path, root=tmp_path / "part", progress=False, chunk_windows=2)
    assert calls == [slice(4, 6)]  # only the piece that was not written
    assert folder.name == whole.name and _same_cache(folder, whole)  # as if built at once
    assert [p.name for p in (tmp_path / "part").iterdir()] == [folder.name]  # build folder gone


# a process building a cache slowly (each window's inputs 0.3 s, the first only once both
# processes are at it): prints the folder and the number of pieces it projected itself
_SLOW_BUILD = """
import os, pathlib, sys, time
from mapping import dataset
real, built = dataset._window_inputs, []
def slow(f, k, *args):
    if not built:
        pathlib.Path(sys.argv[2], f"started.{os.getpid()}").touch()
        t = time.monotonic()
        while len(list(pathlib.Path(sys.argv[2]).glob("started.*"))) < 2 and time.monotonic() - t < 120:
            time.sleep(0.05)
    built.append(k)
    time.sleep(0.3)
    return real(f, k, *args)
dataset._window_inputs = slow
folder = dataset.input_cache(sys.argv[1], root=sys.argv[2], progress=False, chunk_windows=1)
print(folder, len(built))
"""


def test_processes_asking_for_one_cache_share_its_build(map_data, tmp_path):
    path, _ = map_data
    cmd = [sys.executable, "-c", _SLOW_BUILD, str(path), str(tmp_path / "c")]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    got = [p.communicate(timeout=180)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert got[0][0] == got[1][0]
    built = sorted(int(n) for _, n in got)
    assert sum(built) == 6 and built[0] >= 1  # each window projected once, by one or the other
    alone = input_cache(path, root=tmp_path / "alone", progress=False)
    assert _same_cache(Path(got[0][0]), alone)


def test_cache_only_builds_the_caches_and_trains_nothing(map_data, tmp_path):
    path, _ = map_data
    beside = path.parent / f"{path.stem}.cache"
    shutil.rmtree(beside, ignore_errors=True)  # (other tests' training may have built it)
    cfg = TrainConfig(data=str(path), cache_only=True, output=str(tmp_path / "run"), progress=False)
    assert run(cfg) == {}
    assert not (tmp_path / "run").exists()  # no checkpoints, no run folder
    assert list(beside.glob("*/key.json"))  # what training reads
    with pytest.raises(TrainingError, match="leave cache=true"):
        run(replace(cfg, cache=False))


def test_bad_files_are_named(tmp_path, map_data):
    with pytest.raises(DatasetError, match="does not exist"):
        check_file(tmp_path / "none.h5")
    (tmp_path / "junk.h5").write_bytes(b"\x89HDF garbage")
    with pytest.raises(DatasetError, match="corrupt or truncated"):
        check_file(tmp_path / "junk.h5")
    path, _ = map_data
    bad = tmp_path / "short.h5"
    with h5py.File(path, "r") as src, h5py.File(bad, "w") as dst:
        for k in src:
            dst.create_dataset(k, data=src[k][:] if k != "gt_semantic" else src[k][:3])
        dst.attrs.update(dict(src.attrs))
    with pytest.raises(DatasetError, match="truncated"):
        check_file(bad)
    with pytest.raises(DatasetError, match="classes"):
        check_file(path, num_classes=40)


def _tiny(path: Path, output: Path, **kw) -> TrainConfig:
    """A training run on the tiny map data: width-4 members, a third of the windows held out."""
    common = dict(data=str(path), val_fraction=0.34, model=UNetConfig(width=4), progress=False)
    return TrainConfig(**(common | kw), output=str(output))


def test_training_lowers_the_loss_checkpoints_and_resumes(map_data, tmp_path):
    path, _ = map_data
    cfg = _tiny(path, tmp_path / "run", ensemble=1, epochs=3, batch_size=2, lr=2e-3)
    first = run(cfg)[0]
    records = [
        json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    ]
    assert [r["epoch"] for r in records] == [0, 1, 2]
    assert records[-1]["train_loss"] < records[0]["train_loss"]
    assert 0.0 <= first["occupancy"]["f1"] <= 1.0
    # L2M's definition beside mjnav's: its 9 classes, their mean
    from mapping.metrics import L2M_SEMANTIC_CLASSES

    per = first["semantic_l2m"]["per_class_f1"]
    assert list(per) == list(L2M_SEMANTIC_CLASSES)
    assert first["semantic_l2m"]["f1"] == pytest.approx(np.mean(list(per.values())))
    assert 0.0 <= first["occupancy_l2m"]["f1"] <= 1.0
    cfg.epochs = 4  # an interrupted run resumes at the next epoch
    run(cfg)
    records = [
        json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    ]
    assert [r["epoch"] for r in records] == [0, 1, 2, 3]
    model = load_member(tmp_path / "run" / "member0.pt")
    assert model.occupancy.encoder.channels[0] == 4
    cfg.model = UNetConfig(width=8)
    with pytest.raises(TrainingError, match="another config"):
        run(cfg)


def test_the_recipe_reaches_the_optimiser_and_a_time_limit_stops_a_resumable_run(
    map_data, tmp_path
):
    path, _ = map_data
    cfg = _tiny(
        path,
        tmp_path / "run",
        ensemble=2,
        epochs=200,
        batch_size=2,
        lr=1e-3,
        betas=[0.5, 0.999],
        schedule="cosine",
        warmup_steps=2,
        max_minutes=0.1,
    )
    t0 = time.monotonic()
    run(cfg)
    assert time.monotonic() - t0 < 60  # stopped at the limit (6 s), not after 200 epochs each
    lines = (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    done = {
        m: [json.loads(x)["epoch"] for x in lines if json.loads(x)["member"] == m] for m in (0, 1)
    }
    assert 1 <= len(done[0]) < 200 and 1 <= len(done[1]) < 200  # both members got a share
    blob = torch.load(tmp_path / "run" / "member0.pt", weights_only=True)
    assert tuple(blob["optimizer"]["param_groups"][0]["betas"]) == (0.5, 0.999)
    steps = blob["scheduler"]["last_epoch"]  # optimiser steps so far: warm-up, then cosine
    total = 200 * 2  # epochs × batches per epoch (4 training windows, batch 2)
    if steps < 2:  # (a loaded machine may stop member 0 after its first step: warm-up)
        expect = 1e-3 * (steps + 1) / 2
    else:
        expect = 1e-3 * 0.5 * (1 + np.cos(np.pi * (steps - 2) / (total - 2)))
    assert blob["optimizer"]["param_groups"][0]["lr"] == pytest.approx(expect, rel=1e-6)
    cfg.epochs, cfg.max_minutes = done[0][-1] + 2, 0.0  # resumes at the next epoch
    run(cfg)
    lines = (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    again = [json.loads(x)["epoch"] for x in lines if json.loads(x)["member"] == 0]
    assert again == done[0] + [done[0][-1] + 1]


def test_a_step_cap_stops_each_member_at_that_step_on_the_uncapped_schedule(map_data, tmp_path):
    path, _ = map_data
    # 4 training windows at batch 1: 4 steps per epoch, a cosine over 12 after 1 warm-up step
    base = dict(ensemble=2, epochs=3, batch_size=1, lr=1e-3, schedule="cosine", warmup_steps=1)
    capped = _tiny(path, tmp_path / "capped", **base, max_steps=6)
    run(capped)
    for m in (0, 1):
        blob = torch.load(tmp_path / "capped" / f"member{m}.pt", weights_only=True)
        assert blob["scheduler"]["last_epoch"] == 6  # stopped in the second epoch, at step 6
        lr = blob["optimizer"]["param_groups"][0]["lr"]
        # the uncapped schedule's rate at step 6 (not one re-spread over 6 steps: that is 0)
        assert lr == pytest.approx(1e-3 * 0.5 * (1 + np.cos(np.pi * 5 / 11)), rel=1e-6)
    lines = (tmp_path / "capped" / "metrics.jsonl").read_text().splitlines()
    assert [(json.loads(x)["epoch"], json.loads(x)["batches"]) for x in lines][:2] == [
        (0, 4),
        (1, 2),
    ]
    run(capped)  # resuming a capped run trains no further
    assert (tmp_path / "capped" / "metrics.jsonl").read_text().splitlines() == lines
    blob = torch.load(tmp_path / "capped" / "member0.pt", weights_only=True)
    assert blob["scheduler"]["last_epoch"] == 6
    capped.max_steps = 9  # a higher cap goes on from the checkpoint, in the next epoch
    run(capped)
    blob = torch.load(tmp_path / "capped" / "member0.pt", weights_only=True)
    assert blob["scheduler"]["last_epoch"] == 9 and blob["epoch"] == 2
    with pytest.raises(TrainingError, match="max_steps"):
        run(_tiny(path, tmp_path / "bad", **base, max_steps=-1))


def test_the_command_log_keeps_every_command_that_trained_into_a_folder(map_data, tmp_path):
    """Members trained by several processes (or a run resumed with other settings): command.txt
    lists each command once, in order, so export_weights ships all of them."""
    path, _ = map_data
    out = tmp_path / "run"
    common = [
        sys.executable,
        "tools/train_mapper.py",
        f"data={path}",
        "ensemble=2",
        "epochs=1",
        "batch_size=2",
        "val_fraction=0.34",
        "model.width=4",
        "progress=false",
        f"output={out}",
    ]
    root = Path(__file__).resolve().parents[1]
    for members in ("[0]", "[1]", "[0]"):  # the last: a rerun of the first
        subprocess.run([*common, f"members={members}"], cwd=root, check=True, capture_output=True)
    lines = (out / "command.txt").read_text().splitlines()
    assert [line.split()[-1] for line in lines] == ["members=[0]", "members=[1]"]
    assert all(line.startswith("python tools/train_mapper.py data=") for line in lines)
    assert sorted(p.name for p in out.glob("member*.pt")) == ["member0.pt", "member1.pt"]


def test_training_can_start_from_an_ensemble_and_checks_its_config(map_data, tmp_path):
    path, _ = map_data
    base = dict(data=str(path), ensemble=1, epochs=1, batch_size=2, val_fraction=0.34)
    run(TrainConfig(**base, model=UNetConfig(width=4), output=str(tmp_path / "a")))
    start = load_member(tmp_path / "a" / "member0.pt").state_dict()
    # lr 0: the weights stay where init put them (batch-norm statistics still move)
    run(
        TrainConfig(
            **base,
            lr=0.0,
            model=UNetConfig(width=4),
            init=str(tmp_path / "a"),
            output=str(tmp_path / "b"),
        )
    )
    after = load_member(tmp_path / "b" / "member0.pt").state_dict()
    conv = "semantic.encoder.stem.0.weight"
    assert torch.equal(after[conv], start[conv])
    fresh = HierarchicalMapper(cfg=UNetConfig(width=4)).state_dict()[conv]
    assert not torch.equal(fresh, start[conv])
    # the observed-skip ablation may start from faithful weights: its gains at 0
    run(
        TrainConfig(
            **base,
            lr=0.0,
            model=UNetConfig(width=4, observed_skip=True),
            init=str(tmp_path / "a"),
            output=str(tmp_path / "s"),
        )
    )
    skipped = load_member(tmp_path / "s" / "member0.pt").state_dict()
    assert torch.equal(skipped[conv], start[conv])
    assert not skipped["semantic_gain"].any() and skipped["occupancy_gain"].shape == (3,)
    # … and train the gains alone on top of the frozen weights (batch norm as at inference)
    gains = dict(model=UNetConfig(width=4, observed_skip=True), init=str(tmp_path / "a"))
    run(
        TrainConfig(
            **base,
            **gains,
            lr=0.05,
            trainable=["occupancy_gain", "semantic_gain"],
            output=str(tmp_path / "g"),
        )
    )
    tuned = load_member(tmp_path / "g" / "member0.pt").state_dict()
    frozen = [k for k in start if not k.endswith("num_batches_tracked")]
    assert all(torch.equal(tuned[k], start[k]) for k in frozen)  # weights and BN statistics
    assert tuned["semantic_gain"].abs().sum() > 0 and tuned["occupancy_gain"].abs().sum() > 0
    with pytest.raises(TrainingError, match="no parameter of this model starts with semantic_gain"):
        run(
            TrainConfig(
                **base,
                model=UNetConfig(width=4),
                trainable=["semantic_gain"],
                output=str(tmp_path / "x"),
            )
        )
    with pytest.raises(TrainingError, match="member0.pt has model config"):
        run(
            TrainConfig(
                **base,
                model=UNetConfig(width=4, lstm=True),
                init=str(tmp_path / "a"),
                output=str(tmp_path / "c"),
            )
        )


def test_auroc_by_hand_and_evaluation_reports_every_figure(map_data, tmp_path):
    from mapping.evaluate import EvalConfig, auroc
    from mapping.evaluate import run as evaluate

    assert auroc(
        np.array([0.1, 0.4, 0.35, 0.8]), np.array([False, False, True, True])
    ) == pytest.approx(0.75)
    assert auroc(np.array([1.0, 1.0]), np.array([True, False])) == pytest.approx(0.5)  # ties
    path, _ = map_data
    cfg = TrainConfig(
        data=str(path),
        ensemble=2,
        epochs=1,
        batch_size=2,
        model=UNetConfig(width=4),
        output=str(tmp_path / "ens"),
    )
    run(cfg)
    result = evaluate(EvalConfig(checkpoints=str(tmp_path / "ens"), data=str(path)))
    assert result["windows"] == 6 and result["members"] == 2
    assert (
        0 <= result["semantic"]["mean"]["f1"] <= 1
        and 0 <= result["occupancy"]["overall_accuracy"] <= 1
    )
    assert set(result["unobserved_semantic_f1"]) == {"ensemble", "copy_projection"}
    for key in ("", "_all_classes", "_unobserved", "_max_probability"):
        x = result["uncertainty_auroc" + key]
        assert np.isnan(x) or 0 <= x <= 1, key
    assert (tmp_path / "ens" / "eval.json").exists()
    # both definitions, each naming its classes; per-window confusions that add up to the total
    assert result["semantic"]["l2m"]["classes"][:2] == ["void", "chair"]
    assert result["occupancy"]["l2m"]["accuracy"] == pytest.approx(
        result["occupancy"]["overall_accuracy"]
    )
    assert result["houses"] == 1  # six windows of one house: one bootstrap unit
    saved = np.load(tmp_path / "ens" / "eval_confusion.npz")
    assert saved["semantic"].shape == (6, 27, 27) and list(saved["house"]) == [0] * 6
    pooled = l2m_metrics(saved["semantic"].sum(0))
    assert pooled["f1"] == pytest.approx(result["semantic"]["l2m"]["f1"])
    # copying the projection leaves exactly the unobserved cells unknown: as many cells as the
    # ensemble's unobserved-cell confusion holds, and fewer than all of them
    copy, hidden, total = saved["occupancy_copy"], saved["occupancy_unobserved"], saved["occupancy"]
    assert copy.sum() == total.sum() and 0 < hidden.sum() < total.sum()
    assert copy[:, :, 0].sum() == hidden.sum()
    assert (hidden <= total).all()  # a part of each window's cells, per class pair
    assert result["occupancy_copy_projection"]["l2m"]["f1"] == pytest.approx(
        l2m_metrics(copy.sum(0))["f1"]
    )
    assert len(result["occupancy_unobserved"]["per_class"]["accuracy"]) == 3


def test_sweep_runs_are_grouped_by_setting_and_plotted(tmp_path):
    from mapping.sweeps import paired_by_seed, plot, read_runs, summarise

    for k, (lam, f1, seed) in enumerate(
        [(1.0, 0.2, 0), (1.0, 0.4, 1), (10.0, 0.6, 0), (10.0, 0.5, 1)]
    ):
        job = tmp_path / str(k)
        job.mkdir()
        (job / "config.json").write_text(
            json.dumps(
                {
                    "loss": {
                        "lambda_semantic": lam,
                        "lambda_occupancy": 1.0,
                        "occupancy": "ce",
                        "semantic": "ce",
                    },
                    "model": {"lstm": False},
                    "seed": seed,
                }
            )
        )
        (job / "metrics.jsonl").write_text(
            json.dumps({"epoch": 0, "occupancy": {"f1": 0.0}, "semantic": {"f1": 0.0}})
            + "\n"
            + json.dumps(
                {
                    "epoch": 1,
                    "occupancy": {"f1": f1},
                    "semantic": {"f1": f1 / 2},
                    "occupancy_l2m": {"f1": f1 + 0.1},
                    "semantic_l2m": {"f1": f1 / 4},
                }
            )
            + "\n"
        )
    summary = summarise(read_runs(tmp_path), "loss_weights")  # L2M's definition
    assert (
        summary["λs/λo=1"]["spatial_f1"] == pytest.approx(0.4) and summary["λs/λo=1"]["seeds"] == 2
    )
    assert summary["λs/λo=10"]["object_f1"] == pytest.approx(0.1375)
    mjnav = summarise(read_runs(tmp_path), "loss_weights", "mjnav")
    assert mjnav["λs/λo=1"]["spatial_f1"] == pytest.approx(0.3)
    assert mjnav["λs/λo=10"]["object_f1"] == pytest.approx(0.275)
    # λ10 − λ1 per seed: 0.4 and 0.1 → mean 0.25, t(1) interval ± 12.706 × 0.15
    d = paired_by_seed(read_runs(tmp_path), "loss_weights", "λs/λo=1")["λs/λo=10"]
    assert d["seeds"] == 2
    assert d["spatial_f1"] == pytest.approx([0.25, 0.25 - 1.906, 0.25 + 1.906], abs=1e-3)
    with pytest.raises(ValueError, match="reference setting"):
        paired_by_seed(read_runs(tmp_path), "loss_weights", "λs/λo=3")
    # a run recorded before the L2M metrics existed is named, not averaged in as zero
    (tmp_path / "0" / "metrics.jsonl").write_text(
        json.dumps({"epoch": 1, "occupancy": {"f1": 0.2}, "semantic": {"f1": 0.1}}) + "\n"
    )
    with pytest.raises(ValueError, match="0: its metrics.jsonl has no l2m metrics"):
        summarise(read_runs(tmp_path), "loss_weights")
    summary = mjnav
    plot(summary, "test", tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 5000


def test_a_sweep_with_one_seed_per_setting_prints_no_interval(tmp_path):
    """plot_sweep on one seed per setting: the paired difference, and n.d. for its interval."""
    import subprocess
    import sys

    for k, (lam, f1) in enumerate([(1.0, 0.2), (100.0, 0.3)]):
        job = tmp_path / str(k)
        job.mkdir()
        loss = {
            "lambda_semantic": lam,
            "lambda_occupancy": 1.0,
            "occupancy": "ce",
            "semantic": "ce",
        }
        (job / "config.json").write_text(
            json.dumps({"loss": loss, "model": {"lstm": False}, "seed": 0})
        )
        record = {"occupancy_l2m": {"f1": f1}, "semantic_l2m": {"f1": f1 / 2}}
        (job / "metrics.jsonl").write_text(json.dumps(record) + "\n")
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, str(root / "tools" / "plot_sweep.py"), f"sweep_dir={tmp_path}"],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    line = next(s for s in proc.stdout.splitlines() if "paired by seed" in s)
    assert "spatial +0.100, n.d. (needs ≥ 2 seeds, has 1)" in line, line
    assert "[+0.000, +0.000]" not in proc.stdout
    blob = json.loads((tmp_path / "loss_weights.json").read_text())
    assert blob["minus λs/λo=1"]["λs/λo=100"]["spatial_f1"][1:] == [None, None]


def test_a_width_sweep_orders_its_settings_by_width_and_pairs_them_with_width_8(tmp_path):
    from mapping.sweeps import paired_by_seed, read_runs, summarise

    for k, (width, seed, f1) in enumerate(
        [(16, 0, 0.5), (4, 0, 0.2), (8, 0, 0.3), (16, 1, 0.6), (4, 1, 0.1), (8, 1, 0.4)]
    ):
        job = tmp_path / str(k)
        job.mkdir()
        (job / "config.json").write_text(json.dumps({"model": {"width": width}, "seed": seed}))
        record = {"occupancy_l2m": {"f1": f1}, "semantic_l2m": {"f1": f1 / 2}}
        (job / "metrics.jsonl").write_text(json.dumps(record) + "\n")
    summary = summarise(read_runs(tmp_path), "width")
    assert list(summary) == ["width 4", "width 8", "width 16"]  # by number, not as text
    assert summary["width 16"]["spatial_f1"] == pytest.approx(0.55)
    d = paired_by_seed(read_runs(tmp_path), "width", "width 8")
    assert d["width 16"]["spatial_f1"][0] == pytest.approx(0.2)  # 0.5 − 0.3, 0.6 − 0.4
    assert d["width 4"]["object_f1"][0] == pytest.approx(-0.1)


def test_learned_segmenter_trains_and_feeds_the_projection(bundle, tmp_path):
    from mapping.segmenter import SegmenterConfig, load_segmenter
    from mapping.segmenter import run as train_segmenter

    cfg = CollectConfig(
        scenes=[str(bundle.path)],
        windows_per_house=3,
        window=3,
        crop_size=32,
        rgb=True,
        output=str(tmp_path / "rgb.h5"),
        progress=False,
    )
    path = collect(cfg)
    base = SegmenterConfig(
        data=str(path),
        epochs=4,
        batch_size=4,
        model=UNetConfig(width=4),
        output=str(tmp_path / "seg"),
        val_fraction=0.2,
        progress=False,
    )
    last = train_segmenter(base)
    assert 0 <= last["pixel_accuracy"] <= 1
    history = json.loads((tmp_path / "seg" / "metrics.json").read_text())
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    assert "free-space" in history[-1]["per_class_iou"]  # per-class IoU by name
    train_segmenter(replace(base, epochs=5))  # the same folder, longer: resumes after epoch 3
    resumed = json.loads((tmp_path / "seg" / "metrics.json").read_text())
    assert [h["epoch"] for h in resumed] == [0, 1, 2, 3, 4] and resumed[:4] == history
    seg = load_segmenter(tmp_path / "seg" / "segmenter.pt")
    item = MapWindows(path, segmenter=seg)[0]
    assert item["semantic"].shape == (3, 27, 32, 32)

    # init= starts a new run from those weights: at lr 0 its parameters stay exactly theirs
    fine = replace(
        base,
        epochs=1,
        output=str(tmp_path / "fine"),
        lr=0.0,
        schedule="constant",
        init=str(tmp_path / "seg" / "segmenter.pt"),
    )
    train_segmenter(fine)
    tuned = load_segmenter(tmp_path / "fine" / "segmenter.pt")
    for (name, a), (_, b) in zip(tuned.named_parameters(), seg.named_parameters(), strict=True):
        assert torch.equal(a, b), name
    assert tuned.stored_config["init"] == fine.init
    with pytest.raises(ValueError, match="set model.*, input_size and num_classes to match"):
        train_segmenter(replace(fine, model=UNetConfig(width=8), output=str(tmp_path / "bad")))

    # tools/eval_segmenter: one segmenter twice scores alike, as the training's own metric does
    from mapping.segmenter import evaluate
    from mapping.segmenter_eval import SegEvalConfig, read_frames
    from mapping.segmenter_eval import run as eval_segmenters

    out = eval_segmenters(
        SegEvalConfig(
            segmenters={
                "a": str(tmp_path / "seg" / "segmenter.pt"),
                "b": str(tmp_path / "fine" / "segmenter.pt"),
            },
            data=str(path),
            frames=0,
            output=str(tmp_path / "eval" / "eval.json"),
        )
    )
    assert out["frames"] == 9 and out["houses"] == 1
    rgb, sem, _, _ = read_frames(path, 0, 0)
    direct = evaluate(seg, rgb, sem, 27)["per_class_iou"]
    got = out["segmenters"]["a"]["iou"]
    assert set(direct) == {k for k in got if not k.startswith("mean_iou")}
    for name, value in direct.items():
        assert got[name][0] == pytest.approx(value, abs=0.02), name  # (BatchNorm folded online)
    assert all(d["mean"] == 0 for d in out["minus_baseline"]["b"].values())
    assert json.loads((tmp_path / "eval" / "eval.json").read_text())["baseline"] == "a"
    with np.load(tmp_path / "eval" / "eval_confusion.npz") as z:
        assert (
            z["cm_a"].shape == (1, 27, 27) and z["cm_a"].sum() == rgb.shape[0] * rgb[0, ..., 0].size
        )


def test_segmenter_leaves_unsure_pixels_void():
    import torch

    from mapping.models import UNetConfig
    from mapping.segmenter import Segmenter
    from mjnav.categories import VOID

    torch.manual_seed(0)
    seg = Segmenter(27, UNetConfig(width=4), input_size=16)
    rgb = torch.randint(0, 256, (2, 32, 32, 3), dtype=torch.uint8)
    with torch.no_grad():
        p = torch.softmax(seg.eval()(rgb), 1)
    best, top = p.max(1)
    tau = float(best.median())  # half the pixels fall below it
    plain = seg.labels(rgb)
    assert torch.equal(plain, top)  # 0: every pixel its most likely class
    seg.min_confidence = tau
    gated = seg.labels(rgb)
    sure = best >= tau
    assert 0 < int(sure.sum()) < sure.numel()
    assert torch.equal(gated[sure], top[sure]) and bool((gated[~sure] == VOID).all())
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="segmenter_min_confidence"):
            Segmenter(27, UNetConfig(width=4), min_confidence=bad)


def test_segmenter_comparison_is_paired_over_houses():
    """Per-class IoU from per-house confusions, its interval and the paired difference."""
    from mapping.segmenter_eval import _paired, _statistics

    c = 27
    good, half = np.zeros((4, c, c), np.int64), np.zeros((4, c, c), np.int64)
    chair, table = 1, 3  # (class ids; checked below)
    from mjnav.categories import CATEGORY_ID

    assert CATEGORY_ID["chair"] == chair and CATEGORY_ID["table"] == table
    for h in range(4):
        good[h, chair, chair] = good[h, table, table] = 100 + 10 * h
        half[h, chair, chair] = half[h, chair, table] = 50 + 5 * h  # half its chairs as tables
        half[h, table, table] = 100 + 10 * h
    whole = np.arange(4)[None]
    s_good, s_half = _statistics(good), _statistics(half)
    assert s_good["chair"](whole)[0] == 1.0
    assert s_half["chair"](whole)[0] == pytest.approx(0.5)  # TP 50 / (truth 100 + pred 50 − 50)
    assert s_half["table"](whole)[0] == pytest.approx(100 / 150)
    assert s_half["mean_iou_target_classes"](whole)[0] == pytest.approx((0.5 + 100 / 150) / 2)
    d = _paired(good, half)
    assert d["chair"]["mean"] == pytest.approx(0.5) and d["chair"]["lo"] > 0
    assert d["chair"]["verdict"] == "higher"
    assert "sofa" not in d  # absent from the truth: no IoU, no difference


def test_segmentation_option_is_checked(tmp_path):
    from mapping.train import segmenter_for

    assert segmenter_for("gt", "") is None
    with pytest.raises(TrainingError, match="use gt or learned"):
        segmenter_for("oracle", "")
    with pytest.raises(TrainingError, match="train it with tools/train_segmenter.py"):
        segmenter_for("learned", str(tmp_path / "none.pt"))


def test_ground_truth_crop_follows_the_pose():
    from pathlib import Path

    from mjnav.datagen import occupancy_crop, semantic_crop
    from mjnav.scene.grids import GridSpec
    from mjnav.scene.loader import SceneBundle

    grid = np.zeros((50, 60), dtype=np.uint8)
    grid[30, 40] = 6  # a bed cell at world (4.05, 3.05)
    spec = GridSpec(np.zeros(2), 0.1, grid.shape)
    bundle = SceneBundle(
        Path("x"),
        {},
        np.zeros((1, 1), bool),
        grid,
        spec,
        spec,
        np.zeros(0),
        np.zeros(0),
        np.zeros(1),
    )
    # the agent at (4.0, 2.0) faces +y: the bed is 1.05 m ahead, 0.05 m to its right
    crop = semantic_crop(bundle, np.array([4.0, 2.0, np.pi / 2]), 32, 0.1)
    assert [tuple(x) for x in np.argwhere(crop == 6)] == [(5, 16)]
    assert occupancy_crop(np.array([[17, 0, 6]])).tolist() == [[2, 0, 1]]


def test_exported_weights_keep_the_whole_training_history(map_data, tmp_path):
    from mapping.evaluate import EvalConfig
    from mapping.evaluate import run as evaluate
    from mapping.export import ExportConfig, export

    path, _ = map_data
    base = dict(data=str(path), ensemble=1, epochs=1, batch_size=2, model=UNetConfig(width=4))
    shipped = tmp_path / "weights"
    run(TrainConfig(**base, output=str(tmp_path / "a")))
    (tmp_path / "a" / "command.txt").write_text("train a\n")
    export(ExportConfig(source=str(tmp_path / "a"), output=str(shipped)))
    # fine-tune from the shipped copy, evaluate, and ship over it
    run(TrainConfig(**base, init=str(shipped), output=str(tmp_path / "b")))
    (tmp_path / "b" / "command.txt").write_text("fine-tune b\n")
    evaluate(EvalConfig(checkpoints=str(tmp_path / "b"), data=str(path)))
    copies = []
    for _ in range(2):  # exporting the same run again does not repeat its history
        export(ExportConfig(source=str(tmp_path / "b"), output=str(shipped)))
        copies.append((shipped / "member0.pt").read_bytes())
    assert copies[0] == copies[1]  # and gives the same bytes
    assert (shipped / "command.txt").read_text() == "train a\nfine-tune b\n"
    rows = [json.loads(line) for line in (shipped / "metrics.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and "init" not in rows[0] and rows[1]["init"] == str(shipped)
    blob = torch.load(shipped / "member0.pt")
    assert all(v.dtype == torch.float16 for v in blob["model"].values() if v.is_floating_point())
    assert "optimizer" not in blob
    summary = json.loads((shipped / "eval_summary.json").read_text())
    assert {"uncertainty_auroc", "uncertainty_auroc_all_classes"} <= set(summary)
    hashes = json.loads((shipped / "data_hashes.json").read_text())
    import hashlib

    assert hashes["data"]["sha256"] == hashlib.sha256(Path(path).read_bytes()).hexdigest()
    assert hashes["eval_data"]["path"] == str(path)
    trained = load_member(tmp_path / "b" / "member0.pt").state_dict()
    conv = "semantic.encoder.stem.0.weight"
    assert torch.allclose(
        load_member(shipped / "member0.pt").state_dict()[conv], trained[conv], atol=1e-3
    )


def test_goal_paths_are_the_agents_own_moves_towards_goals(bundle):
    cfg = CollectConfig(sim=SimConfig(agent=AgentConfig(turn_deg=30.0)))
    paths = GoalPaths(bundle, cfg, np.random.default_rng(0))
    nav, spec = paths.nav, bundle.nav_spec
    drawn = [d for d in (paths.path() for _ in range(40)) if d is not None]
    assert len(drawn) >= 20
    ended = 0
    for poses, actions in drawn:
        assert cfg.min_path_steps <= len(actions) <= cfg.max_path_steps
        step = np.diff(poses, axis=0)
        moved = np.hypot(step[:, 0], step[:, 1])
        turned = np.abs((step[:, 2] + np.pi) % (2 * np.pi) - np.pi)
        forward = actions == MOVE_FORWARD
        np.testing.assert_allclose(moved[forward], 0.25, atol=1e-9)
        np.testing.assert_allclose(turned[forward], 0.0, atol=1e-9)
        np.testing.assert_allclose(moved[~forward], 0.0, atol=1e-9)
        np.testing.assert_allclose(turned[~forward], np.deg2rad(30.0), atol=1e-9)
        rc = spec.to_cell(poses[:, :2])
        assert nav[rc[:, 0], rc[:, 1]].all()  # never through an obstacle
        ended += len(actions) < cfg.max_path_steps
    assert ended >= len(drawn) // 2  # most paths reach their goal within the step limit
    first, acts = paths.window()
    assert first.shape == (3,) and len(acts) == cfg.window - 1


def test_sharded_collection_merges_into_the_same_file_as_one_run(bundle, tmp_path):
    scenes = tmp_path / "scenes"
    for name in ("house_a", "house_b"):
        shutil.copytree(bundle.path, scenes / name)
    base = dict(
        scenes=[str(scenes / "house_a"), str(scenes / "house_b")],
        windows_per_house=3,
        window=4,
        crop_size=16,
        progress=False,
    )
    one = collect(CollectConfig(**base, output=str(tmp_path / "one.h5")))
    sharded = tmp_path / "sharded.h5"
    for k in (1, 0):  # the shards finish in either order
        parts = collect(CollectConfig(**base, output=str(sharded), shard=k, num_shards=2))
        assert parts.is_dir() and not sharded.exists()
    assert sorted(p.name for p in parts.iterdir()) == ["house_a.h5", "house_b.h5"]
    collect(CollectConfig(**base, output=str(sharded)))  # merges, collects nothing
    assert not parts.exists()
    with h5py.File(one, "r") as a, h5py.File(sharded, "r") as b:
        assert a.attrs["scenes_done"] == b.attrs["scenes_done"]
        for k in ("depth", "semantic", "pose", "gt_semantic"):
            np.testing.assert_array_equal(a[k][:], b[k][:])


def test_a_subset_holds_the_chosen_windows_and_refuses_impossible_sizes(map_data, tmp_path):
    from mjnav.datagen import subset
    from mjnav.errors import ConfigError

    path, _ = map_data
    out = subset(path, tmp_path / "sub.h5", 3, seed=1)
    pick = np.sort(np.random.default_rng(1).choice(6, 3, replace=False))
    with h5py.File(path, "r") as a, h5py.File(out, "r") as b:
        for k in ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy"):
            np.testing.assert_array_equal(a[k][pick], b[k][:])
        assert b.attrs["crop_size"] == a.attrs["crop_size"]
    assert check_file(out)["windows"] == 3
    with pytest.raises(ConfigError, match="holds 6"):
        subset(path, tmp_path / "big.h5", 7)


def test_learning_curves_read_every_member_and_plot(tmp_path):
    from mapping.curves import plot_curves, read_metrics

    run = tmp_path / "run"
    run.mkdir()
    rows = [
        {
            "member": m,
            "epoch": e,
            "batches": 10,
            "occupancy": {"f1": 0.1 * e},
            "semantic": {"f1": 0.01 * e},
        }
        for m in (0, 1)
        for e in (0, 1, 2)
    ]
    rows.append({**rows[2], "occupancy": {"f1": 0.9}})  # member 0's epoch 2 again (resumed)
    (run / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    metrics = read_metrics(run)
    assert sorted(metrics) == [0, 1] and [r["epoch"] for r in metrics[0]] == [0, 1, 2]
    assert metrics[0][-1]["occupancy"]["f1"] == 0.9  # the last record of an epoch wins
    out = plot_curves({"run": run}, tmp_path / "curves.png")
    assert out.stat().st_size > 5000
    with pytest.raises(FileNotFoundError, match="training run"):
        read_metrics(tmp_path / "missing")
    # an exported fine-tune: its init's epochs 0-2, then its own 0-1 marked with ``init``
    tuned = [{**r, "init": "weights/x", "semantic": {"f1": 0.5 + r["epoch"]}} for r in rows[:2]]
    (run / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows[:3] + tuned) + "\n")
    history = read_metrics(run)[0]
    assert [r["epoch"] for r in history] == [0, 1, 2, 0, 1]  # continued, not overwritten
    assert [r["semantic"]["f1"] for r in history[3:]] == [0.5, 1.5]


def test_learning_curves_follow_the_steps_and_either_f1_definition(tmp_path):
    from mapping.curves import curve, plot_curves

    old = [{"member": 0, "epoch": e, "batches": 290, "semantic": {"f1": 0.1}} for e in (0, 1)]
    new = [
        {**r, "batches": 700, "init": "w", "semantic_l2m": {"f1": 0.3 + 0.01 * r["epoch"]}}
        for r in old
    ]
    x, y = curve(old + new, "semantic", "l2m")
    assert x.tolist() == [290, 580, 1280, 1980]  # steps accumulate across the stages
    assert np.isnan(y[:2]).all() and y[2:].tolist() == [0.3, 0.31]  # older rows: a gap
    assert curve(old, "semantic")[1].tolist() == [0.1, 0.1]
    assert curve([{"semantic": {"f1": 0.2}}], "semantic")[0] is None  # no batches: by epoch
    with pytest.raises(ValueError, match="definition='habitat'"):
        curve(old, "semantic", "habitat")
    (tmp_path / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in old + new))
    assert plot_curves({"r": tmp_path}, tmp_path / "c.png", "l2m").stat().st_size > 5000


def test_binned_auroc_matches_the_exact_one_and_pools_windows():
    from mapping.evaluate import auroc
    from mapping.metrics import binned_auroc, grouped_auroc, sigma_histograms

    rng = np.random.default_rng(0)
    wrong = rng.random((6, 8, 8)) < 0.3
    sigma = np.clip(rng.normal(0.1 + 0.08 * wrong, 0.05), 0, 0.5)  # errors: larger σ
    hist = sigma_histograms(sigma, wrong)
    assert hist.shape == (6, 2, 512) and hist.sum() == sigma.size
    exact = auroc(sigma.ravel(), wrong.ravel())
    assert 0.75 < exact and binned_auroc(hist.sum(0)) == pytest.approx(exact, abs=0.005)
    # a unit's AUROC is its own cells', not an average of windows' AUROCs
    f = grouped_auroc(hist, np.array([0, 0, 0, 1, 1, 1]))
    assert f(np.array([[1, 1]]))[0] == pytest.approx(
        auroc(sigma[3:].ravel(), wrong[3:].ravel()), abs=0.005
    )
    assert binned_auroc(np.array([[5, 0], [0, 5]]))[()] == 1.0  # wrong cells above all right ones
    assert binned_auroc(np.array([[5, 0], [5, 0]]))[()] == 0.5  # one bin: ties


def test_compare_maps_pairs_two_evaluations_of_the_same_windows(map_data, tmp_path):
    from mapping.compare import CompareMapsConfig, compare
    from mapping.evaluate import EvalConfig
    from mapping.evaluate import run as evaluate
    from mjnav.errors import ConfigError

    path, _ = map_data
    cfg = dict(data=str(path), ensemble=2, epochs=1, batch_size=2, model=UNetConfig(width=4))
    run(TrainConfig(**cfg, output=str(tmp_path / "ens")))
    outs = {}
    for name, kw in {
        "fp32": {},
        "bf16": {"precision": "bf16"},
        "short": {"max_windows": 2},
    }.items():
        outs[name] = str(tmp_path / f"{name}.json")
        evaluate(
            EvalConfig(checkpoints=str(tmp_path / "ens"), data=str(path), output=outs[name], **kw)
        )
    same = compare(CompareMapsConfig(a=outs["fp32"], b=outs["fp32"]))
    f1 = same["semantic_f1_l2m"]
    # the tiny data is one house: the difference, and no interval over houses (n.d.)
    assert same["houses"] == 1 and f1["a_minus_b"]["mean"] == 0
    assert f1["a_minus_b"]["verdict"] == "n.d." and f1["a_minus_b"]["lo"] is None
    stored = json.loads(Path(outs["fp32"]).read_text())
    assert f1["a"] == pytest.approx(stored["semantic"]["l2m"]["f1"])
    assert same["occupancy_f1_mjnav"]["a"] == pytest.approx(stored["occupancy"]["mean"]["f1"])
    binned = same["auroc"]["uncertainty_auroc_binned"]  # σ's AUROC, paired over houses
    assert binned["a"] == pytest.approx(stored["uncertainty_auroc"], abs=0.01, nan_ok=True)
    assert np.isnan(binned["a"]) or binned["a_minus_b"]["mean"] == 0
    fast = compare(CompareMapsConfig(a=outs["bf16"], b=outs["fp32"]))
    assert abs(fast["semantic_f1_l2m"]["a_minus_b"]["mean"]) < 0.02  # bf16: nearly the same maps
    with pytest.raises(ConfigError, match="different windows"):
        compare(CompareMapsConfig(a=outs["fp32"], b=outs["short"]))
    # another file of the same windows (as one collected again with history=true) pairs only
    # when asked to, and never with fewer windows
    linked = tmp_path / "linked.h5"  # the same file by another name pairs as it is
    linked.symlink_to(path)
    outs["linked"] = str(tmp_path / "linked.json")
    evaluate(EvalConfig(checkpoints=str(tmp_path / "ens"), data=str(linked), output=outs["linked"]))
    assert "data_b" not in compare(CompareMapsConfig(a=outs["linked"], b=outs["fp32"]))
    copy = tmp_path / "copy.h5"
    shutil.copyfile(path, copy)
    outs["copy"] = str(tmp_path / "copy.json")
    evaluate(EvalConfig(checkpoints=str(tmp_path / "ens"), data=str(copy), output=outs["copy"]))
    with pytest.raises(ConfigError, match="same_windows=true"):
        compare(CompareMapsConfig(a=outs["copy"], b=outs["fp32"]))
    paired = compare(CompareMapsConfig(a=outs["copy"], b=outs["fp32"], same_windows=True))
    assert paired["semantic_f1_l2m"]["a_minus_b"]["mean"] == pytest.approx(0, abs=1e-12)
    assert paired["data_b"] == str(path)
    with pytest.raises(ConfigError, match="different windows"):
        compare(CompareMapsConfig(a=outs["copy"], b=outs["short"], same_windows=True))


def test_history_stores_the_steps_before_each_window_and_adds_their_views(map_data, tmp_path):
    """``history=true`` (L2M's inputs): the path's steps before a window are driven and stored,
    the window itself is the one collected without them, and every step's input then counts
    those views too (a superset of the observed cells)."""
    from mapping.projection import UNKNOWN
    from mjnav.datagen import subset

    path, cfg = map_data
    hist = collect(replace(cfg, history=True, output=str(tmp_path / "hist.h5")))
    with h5py.File(path, "r") as a, h5py.File(hist, "r") as b:
        for k in ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy"):
            np.testing.assert_array_equal(a[k][:], b[k][:])
        n = b["history_len"][:]
        assert b["history_depth"].shape[1] == cfg.max_path_steps + 1 - cfg.window
        assert (n > 0).sum() >= 2 and (n <= b["history_depth"].shape[1]).all()
        turn = np.deg2rad(cfg.sim.agent.turn_deg)
        for r in range(len(n)):
            assert not b["history_depth"][r, n[r] :].any()  # zero padding after the history
            if n[r]:
                assert b["history_depth"][r, : n[r]].reshape(n[r], -1).any(1).all()
                # the history's last step is one move before the window's first pose
                last, first = b["history_pose"][r, n[r] - 1], b["pose"][r, 0]
                assert np.hypot(*(last[:2] - first[:2])) < 0.35
                assert abs((last[2] - first[2] + np.pi) % (2 * np.pi) - np.pi) < turn + 0.1
    plain, with_history = MapWindows(path), MapWindows(hist)
    more = 0
    for i in range(len(n)):
        a, b = plain[i]["spatial"], with_history[i]["spatial"]
        seen_a, seen_b = a[:, UNKNOWN] < 0.5, b[:, UNKNOWN] < 0.5
        if n[i] == 0:
            assert torch.equal(a, b)
        assert (seen_b | ~seen_a).all()  # nothing seen in the window is lost
        more += int(seen_b[0].sum() > seen_a[0].sum())
    assert more >= 1  # the first step of a window with a history sees more than its own view
    cached = MapWindows(hist, cache=input_cache(hist, progress=False))
    for i in range(len(n)):  # the cache (built in slices) holds the same inputs
        assert torch.equal(cached[i]["spatial"], with_history[i]["spatial"])
        assert torch.allclose(cached[i]["semantic"], with_history[i]["semantic"], atol=1 / 255)
    # history=False reads such a file as if it had none (the ablation), from its own cache
    own = MapWindows(hist, history=False)
    assert with_history.has_history and not plain.has_history
    own_cache = input_cache(hist, progress=False, history=False)
    assert own_cache != cached.cache
    for i in range(len(n)):
        assert torch.equal(own[i]["spatial"], plain[i]["spatial"])
        assert torch.equal(own[i]["semantic"], plain[i]["semantic"])
    sub = subset(hist, tmp_path / "sub.h5", 3, seed=1)
    pick = np.sort(np.random.default_rng(1).choice(6, 3, replace=False))
    with h5py.File(sub, "r") as s:
        np.testing.assert_array_equal(s["history_len"][:], n[pick])
