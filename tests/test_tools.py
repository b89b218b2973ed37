"""The tools' Hydra configs compose into their schemas, and their run() does the job."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from mjnav.errors import ConfigError
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate
from mjnav.scene.loader import load_bundle
from mjnav.scene.stats_report import HouseStatsConfig
from mjnav.scene.stats_report import run as house_stats

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")


def _compose(name: str, schema, overrides: list[str]):
    ConfigStore.instance().store(name=f"{name}_schema", node=schema)
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name=name, overrides=overrides)
    return OmegaConf.to_object(cfg)


def test_generate_houses_composes_resumes_and_keeps_finished_bundles(tmp_path, coacd_cache):
    out = tmp_path / "val"
    cfg = _compose(
        "generate_houses",
        GenerateConfig,
        [
            "split=val",
            "num_houses=2",
            f"output={out}",
            "progress=false",
            "house.size=small",
            "house.num_rooms_max=4",
        ],
    )
    assert isinstance(cfg, GenerateConfig) and cfg.house.num_rooms_max == 4
    cfg.coacd = coacd_cache
    first = generate(cfg)
    stamp = (first[0] / "manifest.json").stat().st_mtime_ns
    cfg.num_houses = 3
    second = generate(cfg)
    assert [p.name for p in second] == ["val_00000", "val_00001", "val_00002"]
    assert (first[0] / "manifest.json").stat().st_mtime_ns == stamp  # kept, not rewritten
    assert load_bundle(second[2]).manifest["source"]["split"] == "val"
    assert len(load_bundle(second[2]).manifest["rooms"]) <= 4


def test_shards_split_the_work(tmp_path, coacd_cache):
    paths = []
    for shard in (0, 1):
        cfg = GenerateConfig(
            split="test",
            num_houses=3,
            output=str(tmp_path),
            shard=shard,
            num_shards=2,
            progress=False,
            coacd=coacd_cache,
        )
        paths.append([p.name for p in generate(cfg)])
    assert paths == [["test_00000", "test_00002"], ["test_00001"]]
    with pytest.raises(ConfigError, match="shard"):
        generate(GenerateConfig(shard=2, num_shards=2))


def test_house_stats_reads_bundles_and_writes_table_and_plot(tmp_path, coacd_cache):
    generate(
        GenerateConfig(
            split="val", num_houses=3, output=str(tmp_path / "b"), progress=False, coacd=coacd_cache
        )
    )
    cfg = _compose(
        "house_stats",
        HouseStatsConfig,
        [f"input={tmp_path / 'b'}", f"output={tmp_path / 'out'}", "split=val"],
    )
    stats = house_stats(cfg)
    assert stats["source"].startswith("3 bundles")
    assert (tmp_path / "out" / "house_stats.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "out" / "stats.json").read_text())
    assert saved["presence_by_room_type"]["bathroom"]["toilet"] > 0.5
    assert "| room type |" in (tmp_path / "out" / "stats.md").read_text()


def test_generate_houses_cli_reports_bad_input_in_one_line(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "tools" / "generate_houses.py"),
            "split=nope",
            f"output={tmp_path}",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 1
    assert "split='nope' is not one of train, val, test" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []  # no Hydra output folders in the caller's cwd


def test_sim_config_group_composes_into_the_drive_schema():
    from mjnav.sim.drive import DriveConfig

    cfg = _compose("drive", DriveConfig, ["sim=noisy", "steps=3"])
    assert cfg.sim.noise.gps_m == 0.05 and cfg.sim.agent.width == 256
    assert "rgb" in cfg.sim.modalities and cfg.steps == 3


def test_drive_writes_a_video_of_the_requested_actions(bundle, tmp_path):
    import cv2

    from mjnav.sim.drive import DriveConfig
    from mjnav.sim.drive import run as drive

    cfg = _compose(
        "drive",
        DriveConfig,
        [
            f"scene={bundle.path}",
            f"output={tmp_path / 'v.mp4'}",
            "actions=[move_forward,turn_left,move_forward]",
        ],
    )
    cfg.sim.agent.width = cfg.sim.agent.height = 96
    out = drive(cfg)
    cap = cv2.VideoCapture(str(out))
    frames = 0
    while cap.read()[0]:
        frames += 1
    assert frames == 4  # the start and one frame per action
    assert not list(tmp_path.glob("*.partial*"))


@pytest.mark.slow
def test_the_gpu_script_runs_end_to_end_on_a_cpu_in_its_smoke_setting(tmp_path):
    """tools/train_gpu.sh at toy sizes with DEVICE=cpu (≈ 2 min): houses, sharded map data,
    a segmenter, both ensembles under the time limit, evaluation and export."""
    root = Path(__file__).resolve().parents[1]
    env = {
        **__import__("os").environ,
        "HOUSES": "2",
        "WINDOWS": "4",
        "VAL_HOUSES": "1",
        "VAL_WINDOWS": "4",
        "MINUTES": "0.2",
        "WIDTH": "4",
        "EPOCHS": "2",
        "DEVICE": "cpu",
        "JOBS": "2",
        "SEG_MINUTES": "0.05",  # and a segmenter, scored against the shipped one
        "SEG_WIDTH": "4",
        "SEG_INPUT": "32",
        "SEG_EPOCHS": "1",
        "OUT": str(tmp_path),
        "PYTHON": sys.executable,
    }
    proc = subprocess.run(
        ["bash", str(root / "tools" / "train_gpu.sh")], env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for name in ("l2m_baseline", "l2m_best"):
        folder = tmp_path / "weights" / name
        assert sorted(p.name for p in folder.glob("member*.pt")) == [
            f"member{k}.pt" for k in range(4)
        ]
        summary = json.loads((folder / "eval_summary.json").read_text())
        assert summary  # evaluated on the val windows
        assert (folder / "metrics.jsonl").read_text().strip()
    seg = json.loads((tmp_path / "segmenter_eval" / "eval.json").read_text())
    assert list(seg["segmenters"]) == ["segmenter_paths", "trained"] and seg["frames"] == 40
    assert (tmp_path / "weights" / "segmenter.pt").is_file()


def test_bench_scenes_kit_reports_time_and_fidelity_per_mesh(tmp_path):
    import trimesh

    kit = tmp_path / "kit"
    kit.mkdir()
    trimesh.creation.box((0.5, 0.5, 0.9)).export(kit / "crate.obj")
    legs = [trimesh.creation.box((0.05, 0.05, 0.7)) for _ in range(2)]
    for k, leg in enumerate(legs):
        leg.apply_translation([0.6 * k, 0, 0.35])
    trimesh.util.concatenate(legs).export(kit / "stand.stl")
    (kit / "notes.txt").write_text("not a mesh")
    cmd = [sys.executable, "tools/bench_scenes.py", "only=kit", f"kit={kit}", "kit_up_axis=z"]
    cmd += ["kit_unit_scale=1.0", "kit_baseline=false"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300, check=True)
    report = json.loads(out.stdout)["importer_kit"]
    assert sorted(report["meshes"]) == ["crate.obj", "stand.stl"]
    stand = report["meshes"]["stand.stl"]["components"]
    assert stand["pieces"]["components"] == 2 and stand["pieces"]["hulls"] == 2
    assert stand["footprint"]["iou"] == 1.0 and stand["symmetric_difference"] < 0.05
    assert report["summary"]["components"]["meshes"] == 2


def test_log_progress_prints_a_line_per_step_with_the_time_left():
    import io

    from mjnav.cli import LogProgress

    now = [0.0]
    out = io.StringIO()
    p = LogProgress(40, "evaluate l2m [0]", every=0.25, file=out, clock=lambda: now[0])
    for _ in range(40):
        now[0] += 6.0  # 6 s per episode
        p.update()
    lines = out.getvalue().splitlines()
    assert len(lines) == 4  # at 10, 20, 30 and 40 of 40
    assert lines[0] == "evaluate l2m [0]: 10/40 (25 %), 1.0 min, ≈ 3 min left"
    assert lines[-1].startswith("evaluate l2m [0]: 40/40 (100 %), 4.0 min, ≈ 0 min left")
    odd = io.StringIO()
    q = LogProgress(3, "x", every=0.5, file=odd, clock=lambda: now[0])
    for _ in range(3):
        q.update()
    assert [ln.split(":")[1].split()[0] for ln in odd.getvalue().splitlines()] == ["2/3", "3/3"]


def test_log_progress_goes_to_stderr_so_a_tools_stdout_stays_its_json(capsys):
    from mjnav.cli import LogProgress

    p = LogProgress(2, "evaluate l2m", every=0.5)
    p.update(2)
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("evaluate l2m: 2/2 (100 %)")


def test_one_body_the_house_and_its_bundle_share(tmp_path):
    """``bundle.body.*`` sets the body of the generated house too (conf/generate_houses.yaml
    interpolates it), and a house made for another body than its bundle is refused."""
    cfg = _compose("generate_houses", GenerateConfig, ["bundle.body.radius_m=0.25"])
    assert cfg.house.rules.body.radius_m == cfg.bundle.body.radius_m == 0.25
    cfg.validate()
    cfg.house.rules.body.radius_m = 0.18
    with pytest.raises(ConfigError, match="set bundle.body"):
        cfg.validate()


def test_houses_made_before_the_body_was_one_record_are_kept_not_refused(tmp_path, coacd_cache):
    """Bundles whose manifest names the body flat in ``rules`` (agent_radius_m, …) are the same
    config as today's ``rules.body`` with the same values; other values are still refused."""
    cfg = GenerateConfig(
        split="val", num_houses=1, output=str(tmp_path), progress=False, coacd=coacd_cache
    )
    cfg.house.size = "small"
    (path,) = generate(cfg)
    manifest_path = path / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    rules = manifest["source"]["house_config"]["rules"]
    body = rules.pop("body")
    rules |= {
        "agent_radius_m": body["radius_m"],
        "body_height_m": body["height_m"],
        "success_distance_m": body["success_distance_m"],
    }
    manifest_path.write_text(json.dumps(manifest))
    stamp = manifest_path.stat().st_mtime_ns
    assert generate(cfg) == [path] and manifest_path.stat().st_mtime_ns == stamp
    rules["agent_radius_m"] = 0.25
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(ConfigError, match="another house config"):
        generate(cfg)
