"""Scene bundles: compile and step, render with the right categories, fail cleanly."""

import json
import shutil

import mujoco
import numpy as np
import pytest

from mjnav.categories import CATEGORY_ID
from mjnav.errors import BundleError
from mjnav.scene.bundle import COLLISION_GROUP, VISUAL_GROUP, BundleConfig, write_bundle
from mjnav.scene.house import house_scene
from mjnav.scene.loader import load_bundle
from mjnav.scene.snapshots import SnapshotRenderer, room_poses


def test_mjcf_compiles_and_steps(bundle):
    model = bundle.model
    data = mujoco.MjData(model)
    for _ in range(10):
        mujoco.mj_step(model, data)
    assert model.nbody == 1, "static scene geoms belong in the worldbody"
    assert np.isfinite(data.qacc).all()


def test_visual_geoms_do_not_collide_and_collision_geoms_do_not_render(bundle):
    m = bundle.model
    visual = m.geom_group == VISUAL_GROUP
    collision = m.geom_group == COLLISION_GROUP
    assert visual.sum() > 0 and collision.sum() > visual.sum() / 2
    assert (visual | collision).all()
    assert (m.geom_contype[visual] == 0).all() and (m.geom_conaffinity[visual] == 0).all()
    assert (m.geom_contype[collision] == 1).all()
    assert m.vis.quality.shadowsize == 0 and m.vis.quality.offsamples == 0


def test_every_geom_traces_to_an_object_and_category(bundle):
    objects = bundle.objects
    assert (bundle.geom_object_id > 0).all()
    for g in range(0, bundle.model.ngeom, 7):
        obj = objects[int(bundle.geom_object_id[g])]
        assert bundle.geom_category_id[g] == CATEGORY_ID[obj["category"]]


def test_rendered_segmentation_maps_to_the_categories_rays_hit(bundle):
    poses = room_poses(bundle, per_room=2)[:6]
    with SnapshotRenderer(bundle, poses, 128, 128) as r:
        frames = r.render(rgb=True)
        agree, total, depth_err = 0, 0, []
        for k in range(len(poses)):
            ray_depth, geomid = r.ray_cast(k)
            hit = geomid >= 0
            ray_category = np.where(hit, bundle.geom_category_id[np.maximum(geomid, 0)], 0)
            agree += int((ray_category[hit] == frames.category[k][hit]).sum())
            total += int(hit.sum())
            depth_err.append(np.median(np.abs(ray_depth[hit] - frames.depth[k][hit])))
    assert total > 0.95 * len(poses) * 128 * 128  # the ceiling closes every view
    assert agree / total >= 0.99
    assert max(depth_err) < 0.01
    assert frames.rgb.std() > 10  # not a blank image
    assert len(np.unique(frames.category)) >= 5


def test_existing_output_is_refused_unless_overwrite(house, tmp_path):
    scene = house_scene(house)
    out = write_bundle(scene, tmp_path / "b")
    with pytest.raises(BundleError, match="exists.*overwrite=true"):
        write_bundle(scene, out)
    write_bundle(scene, out, BundleConfig(overwrite=True))
    assert load_bundle(out).manifest["name"] == scene.name
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temp folder left behind"


def test_a_failed_write_leaves_nothing_behind(house, tmp_path, monkeypatch):
    import mjnav.scene.bundle as bundle_module

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(bundle_module, "_grids", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        write_bundle(house_scene(house), tmp_path / "b")
    assert list(tmp_path.iterdir()) == []


def test_missing_or_corrupt_bundles_are_named(bundle, tmp_path):
    with pytest.raises(BundleError, match="does not exist"):
        load_bundle(tmp_path / "nope")
    broken = tmp_path / "broken"
    shutil.copytree(bundle.path, broken)
    (broken / "grids.npz").unlink()
    with pytest.raises(BundleError, match="lacks grids.npz"):
        load_bundle(broken)
    shutil.copy(bundle.path / "grids.npz", broken / "grids.npz")
    (broken / "manifest.json").write_text("{not json")
    with pytest.raises(BundleError, match="corrupt"):
        load_bundle(broken)
    manifest = json.loads((bundle.path / "manifest.json").read_text())
    manifest["format"] = 99
    (broken / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BundleError, match="format 99"):
        load_bundle(broken)


def test_semantic_grid_shows_walls_floors_and_furniture(bundle):
    sem = bundle.semantic
    ids, counts = np.unique(sem, return_counts=True)
    share = dict(zip(ids.tolist(), (counts / counts.sum()).tolist(), strict=False))
    assert share[CATEGORY_ID["free-space"]] > 0.3
    assert share[CATEGORY_ID["structure"]] > 0.02
    assert share[CATEGORY_ID["void"]] > 0.01  # the margin around the house
    for o in bundle.manifest["objects"]:
        if o["category"] in ("bed", "sofa", "table") and o["support_id"] is None:
            centre = (np.array(o["bbox_min"][:2]) + np.array(o["bbox_max"][:2])) / 2
            r, c = bundle.sem_spec.to_cell(centre)
            window = sem[r - 1 : r + 2, c - 1 : c + 2]
            assert (window == CATEGORY_ID[o["category"]]).any() or (
                window == CATEGORY_ID["cushion"]
            ).any()


def test_overwrite_never_deletes_a_folder_that_is_not_a_bundle(house, tmp_path):
    precious = tmp_path / "home"
    precious.mkdir()
    (precious / "thesis.tex").write_text("years of work")
    with pytest.raises(BundleError, match="not a scene bundle"):
        write_bundle(house_scene(house), precious, BundleConfig(overwrite=True))
    assert (precious / "thesis.tex").read_text() == "years of work"
