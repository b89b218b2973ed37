"""Habitat scene datasets → bundles: habitat-sim's own test dataset through its
scene_dataset_config.json (positions compared with its instance file), and a dataset written here
whose rotations, scales, both translation origins and lexicon categories are checked against
placements worked out by hand."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from mjnav.errors import ConfigError
from mjnav.importers.convert import ConvertConfig, resolve_mode, run
from mjnav.importers.core import import_coacd_config
from mjnav.importers.habitat import HABITAT_TO_MJNAV, Dataset, quaternion_matrix
from mjnav.scene.grids import main_component
from mjnav.scene.loader import load_bundle

# a clean dataset converts without warnings (no glTF axis or open-stage noise)
pytestmark = pytest.mark.filterwarnings("error::UserWarning")

ROOT = Path(__file__).resolve().parents[1]
HAB = ROOT / "tests" / "data" / "habitat_dataset_0"
DATASET = HAB / "test_dataset_0.scene_dataset_config.json"


def _coacd(session_cache):
    """The importer's CoACD settings with this test session's cache."""
    return replace(import_coacd_config(), cache_dir=session_cache.cache_dir)


def _objects(bundle_dir: Path) -> dict[str, dict]:
    manifest = json.loads((bundle_dir / "manifest.json").read_text())
    return {
        o["info"]["template"]: o for o in manifest["objects"] if "template" in o.get("info", {})
    }


def test_habitat_sims_test_dataset_resolves_its_templates_as_habitat_sim_does():
    d = Dataset(DATASET)
    stages, objects = d.templates["stage"], d.templates["object"]
    # habitat-sim's MetadataMediatorTest: 6 stages besides NONE (3 of them bare .glb files) and
    # 6 file-based object templates, the derived ones under their template_handle
    assert len(stages) == 6 and len(objects) == 6
    assert sum(h.endswith(".glb") for h in stages) == 3
    modified = d.template("object", "modified_test_object1_1_slick_heavy")
    assert modified.attrs["mass"] == 3.5 and modified.attrs["friction_coefficient"] == 0.2
    assert modified.attrs["restitution_coefficient"] == 0.2  # the original's, not overridden
    assert modified.asset() == HAB / "objects" / "dataset_test_object1.glb"
    new = d.template("object", "new_test_object3")  # no original file: the dataset's folder
    assert new.asset() == HAB / "objects" / "dataset_test_object3.glb"
    assert new.attrs["inertia"] == [3, 2, 1]  # from default_attributes
    # a name resolves to the first sorted handle containing it (not the derived "…object1_1…")
    assert d.template("object", "dataset_test_object1").handle == (
        "objects/dataset_test_object1.object_config.json"
    )
    new_stage = d.template("stage", "new_test_stage")
    assert np.allclose(new_stage.frame(), np.diag([-1.0, -1.0, 1.0]))  # up −Y, front −Z
    with pytest.raises(ConfigError, match="no object template matches 'sofa'"):
        d.template("object", "sofa")
    assert list(d.scenes) == ["dataset_test_scene"]


def test_habitat_sims_test_scene_converts_its_objects_placed_as_its_instance_file_says(
    tmp_path, coacd_cache
):
    mapping = tmp_path / "mapping.json"
    mapping.write_text(
        json.dumps({"dataset_test_object1": "chair", "dataset_test_object2": "table"})
    )
    cfg = ConvertConfig(input=str(DATASET), output=str(tmp_path / "b"), categories=str(mapping))
    cfg.coacd = _coacd(coacd_cache)
    assert resolve_mode(cfg) == "habitat"
    out = run(cfg)
    instance = json.loads((HAB / "scenes" / "dataset_test_scene.scene_instance.json").read_text())
    objects = _objects(out)
    manifest = json.loads((out / "manifest.json").read_text())
    shift = manifest["source"]["floor_shift_m"]
    assert len(objects) == len(instance["object_instances"]) == 2
    for entry in instance["object_instances"]:
        o = next(o for o in objects.values() if entry["template_name"] in o["info"]["template"])
        # asset_local: the asset's origin is the translation, in mjnav's axes (x, −z, y)
        want = HABITAT_TO_MJNAV @ np.array(entry["translation"]) + [0, 0, shift]
        assert np.allclose(o["info"]["asset_origin"], want, atol=1e-4)
        assert o["category"] == {"dataset_test_object1": "chair"}.get(
            entry["template_name"], "table"
        )
        # the placed mesh: the glb's own vertices, moved there, give the object's box
        mesh = trimesh.load(HAB / "objects" / f"{entry['template_name']}.glb", force="mesh")
        pts = (HABITAT_TO_MJNAV @ (mesh.vertices + entry["translation"]).T).T + [0, 0, shift]
        assert np.allclose(o["bbox_min"], pts.min(0), atol=0.03), (o["bbox_min"], pts.min(0))
        assert np.allclose(o["bbox_max"], pts.max(0), atol=0.03), (o["bbox_max"], pts.max(0))
    # the stage is the room: one navigable component of most of its 20 × 20 m floor
    b = load_bundle(out)
    cell = b.nav_spec.cell_m
    assert main_component(b.navigation).sum() * cell**2 > 200
    assert manifest["source"]["mode"] == "habitat" and manifest["source"]["scene"] == (
        "dataset_test_scene"
    )


def _box_glb(path: Path, lo, hi) -> None:
    box = trimesh.creation.box(bounds=np.array([lo, hi], float))
    trimesh.Scene(box).export(path)


def _room_dataset(folder: Path) -> Path:
    """A Habitat dataset written from the format: an 8 × 6 m walled room (Y-up glb), an
    L-less box whose asset origin is a corner (1 × 0.5 × 0.2 m), placed four ways."""
    (folder / "stages").mkdir(parents=True)
    (folder / "objects").mkdir()
    (folder / "scenes").mkdir()
    (folder / "semantics").mkdir()
    floor = trimesh.creation.box(bounds=[[-4, -0.1, -6], [4, 0, 0]])
    walls = [
        trimesh.creation.box(bounds=b)
        for b in (
            [[-4, 0, -6], [4, 2.5, -5.9]],
            [[-4, 0, -0.1], [4, 2.5, 0]],
            [[-4, 0, -6], [-3.9, 2.5, 0]],
            [[3.9, 0, -6], [4, 2.5, 0]],
        )
    ]
    trimesh.Scene([floor, *walls]).export(folder / "stages" / "room.glb")
    (folder / "stages" / "room.stage_config.json").write_text(
        json.dumps({"render_asset": "room.glb"})
    )
    _box_glb(folder / "objects" / "crate.glb", [0, 0, 0], [1.0, 0.5, 0.2])
    (folder / "objects" / "crate.object_config.json").write_text(
        json.dumps({"render_asset": "crate.glb", "semantic_id": 3})
    )
    (folder / "semantics" / "lexicon.json").write_text(
        json.dumps({"classes": [{"id": 3, "name": "chair"}, {"id": 4, "name": "bed"}]})
    )
    q90 = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]  # +90° about Habitat's up (Y)
    scene = {
        "translation_origin": "asset_local",
        "stage_instance": {"template_name": "room"},
        "object_instances": [
            {"template_name": "crate", "translation": [2.0, 0.0, -3.0], "rotation": q90},
            {
                "template_name": "crate",
                "translation": [-2.0, 0.25, -2.0],
                "rotation": q90,
                "translation_origin": "com",  # the box's centre goes to the translation
            },
            {"template_name": "crate", "translation": [-3.0, 0.0, -5.0], "uniform_scale": 2.0},
            {"template_name": "crate", "translation": [0.0, 0.0, -1.5], "motion_type": "static"},
        ],
    }
    (folder / "scenes" / "room_scene.scene_instance.json").write_text(json.dumps(scene))
    dataset = folder / "mine.scene_dataset_config.json"
    dataset.write_text(
        json.dumps(
            {
                "stages": {"paths": {".json": ["stages"]}},
                "objects": {"paths": {".json": ["objects"]}},
                "scene_instances": {"paths": {".json": ["scenes"]}},
                "semantic_scene_descriptor_instances": {"lexicon": "semantics/lexicon.json"},
            }
        )
    )
    return dataset


def test_rotations_scales_and_both_translation_origins_land_where_worked_out_by_hand(
    tmp_path, coacd_cache
):
    dataset = _room_dataset(tmp_path / "ds")
    # the scene instance alone: its dataset is found in the folder above
    cfg = ConvertConfig(
        input=str(tmp_path / "ds" / "scenes" / "room_scene.scene_instance.json"),
        output=str(tmp_path / "b"),
    )
    cfg.coacd = _coacd(coacd_cache)
    out = run(cfg)
    manifest = json.loads((out / "manifest.json").read_text())
    crates = [o for o in manifest["objects"] if o.get("info", {}).get("template")]
    assert [o["category"] for o in crates] == ["chair"] * 4  # semantic_id 3 in the lexicon
    # Habitat's box x∈[0, 1], y∈[0, 0.5], z∈[0, 0.2]; +90° about Y sends x → −z, z → x; mjnav
    # (x, y, z) = Habitat (x, −z, y); the room's floor (Habitat y = 0) stays at z = 0
    want = [
        ([2.0, 3.0, 0.0], [2.2, 4.0, 0.5]),  # asset_local at (2, 0, −3)
        ([-2.1, 1.5, 0.0], [-1.9, 2.5, 0.5]),  # com: centre (0.1, 0.25, −0.5) to (−2, 0.25, −2)
        ([-3.0, 4.6, 0.0], [-1.0, 5.0, 1.0]),  # unrotated, twice the size, at (−3, 0, −5)
        ([0.0, 1.3, 0.0], [1.0, 1.5, 0.5]),
    ]
    for o, (lo, hi) in zip(crates, want, strict=True):
        assert np.allclose(o["bbox_min"], lo, atol=0.02), (o["info"], o["bbox_min"], lo)
        assert np.allclose(o["bbox_max"], hi, atol=0.02), (o["info"], o["bbox_max"], hi)
    b = load_bundle(out)
    assert main_component(b.navigation).sum() * b.nav_spec.cell_m**2 > 30  # the room's inside
    # the same dataset through its config: two scenes would need scene=; one is taken
    again = run(
        ConvertConfig(input=str(dataset), output=str(tmp_path / "b2"), coacd=_coacd(coacd_cache))
    )
    boxes = [
        [
            (o["category"], o["bbox_min"], o["bbox_max"])
            for o in json.loads((b / "manifest.json").read_text())["objects"]
        ]
        for b in (again, out)
    ]
    assert boxes[0] == boxes[1]


def test_quaternions_are_w_x_y_z():
    assert np.allclose(quaternion_matrix([1, 0, 0, 0]), np.eye(3))
    r = quaternion_matrix([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])  # +90° about y
    assert np.allclose(r @ [1, 0, 0], [0, 0, -1]) and np.allclose(r @ [0, 0, 1], [1, 0, 0])
    assert np.isclose(np.linalg.det(HABITAT_TO_MJNAV), 1.0)  # a turn, not a mirror


def test_bad_habitat_inputs_are_named_with_the_fix(tmp_path):
    dataset = _room_dataset(tmp_path / "ds")
    data = json.loads(dataset.read_text())
    extra = tmp_path / "ds" / "scenes" / "second.scene_instance.json"
    extra.write_text((tmp_path / "ds" / "scenes" / "room_scene.scene_instance.json").read_text())
    with pytest.raises(
        ConfigError, match=r"holds 2 scenes: pick one with scene=<name> \(room_scene, second\)"
    ):
        run(ConvertConfig(input=str(dataset), output=str(tmp_path / "o1")))
    with pytest.raises(ConfigError, match="scene=nope: not a scene"):
        run(ConvertConfig(input=str(dataset), output=str(tmp_path / "o2"), scene="nope"))
    scene = json.loads(extra.read_text())
    scene["object_instances"][0]["template_name"] = "wardrobe"
    extra.write_text(json.dumps(scene))
    with pytest.raises(ConfigError, match="no object template matches 'wardrobe'"):
        run(ConvertConfig(input=str(dataset), output=str(tmp_path / "o3"), scene="second"))
    lone = tmp_path / "lone" / "x.scene_instance.json"
    lone.parent.mkdir()
    lone.write_text("{}")
    with pytest.raises(ConfigError, match="no \\*.scene_dataset_config.json in its folder"):
        run(ConvertConfig(input=str(lone), output=str(tmp_path / "o4")))
    assert not any((tmp_path / f"o{i}").exists() for i in range(1, 5))
    del data


def test_the_convert_tool_takes_a_habitat_dataset_and_says_what_it_made(tmp_path):
    mapping = tmp_path / "m.json"
    mapping.write_text(
        json.dumps({"dataset_test_object1": "chair", "dataset_test_object2": "table"})
    )
    proc = subprocess.run(
        [
            sys.executable,
            "tools/convert.py",
            f"input={DATASET}",
            f"output={tmp_path / 'b'}",
            f"categories={mapping}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "mode habitat" in proc.stdout and "chair×1" in proc.stdout and "table×1" in proc.stdout


def test_a_folder_of_scene_instances_converts_one_bundle_each_named_as_its_scene(
    tmp_path, coacd_cache
):
    _room_dataset(tmp_path / "ds")
    scenes = tmp_path / "ds" / "scenes"
    second = json.loads((scenes / "room_scene.scene_instance.json").read_text())
    second["object_instances"] = second["object_instances"][:1]
    (scenes / "one_crate.scene_instance.json").write_text(json.dumps(second))
    cfg = ConvertConfig(input=str(scenes), output=str(tmp_path / "out"), coacd=_coacd(coacd_cache))
    run(cfg)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["one_crate", "room_scene"]
    assert len(_objects(tmp_path / "out" / "one_crate")) == 1
    stamp = (tmp_path / "out" / "room_scene" / "manifest.json").stat().st_mtime_ns
    run(cfg)  # resumable: finished bundles are kept
    assert (tmp_path / "out" / "room_scene" / "manifest.json").stat().st_mtime_ns == stamp
