"""L2M mapping: projection, registration, losses, models, ensemble, training."""

import copy

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from mapping.global_map import GlobalMaps, global_to_ego, register
from mapping.losses import LossConfig, focal_loss, mapping_loss
from mapping.metrics import (
    L2M_SEMANTIC_CLASSES,
    class_metrics,
    confusion,
    confusion_per_window,
    grouped_metric,
    l2m_metrics,
)
from mapping.models import Ensemble, HierarchicalMapper, UNet, UNetConfig, count_parameters
from mapping.projection import FREE, OCCUPIED, ProjectionConfig, accumulated_projection, project

CFG = ProjectionConfig()


def _K(w=128, h=128, hfov=79.0):
    f = (w / 2) / np.tan(np.deg2rad(hfov) / 2)
    return torch.tensor([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]], dtype=torch.float32)


def test_a_wall_at_a_known_distance_fills_the_expected_cells():
    K = _K()
    for dist in (0.85, 1.55, 2.95):
        depth = torch.full((1, 128, 128), dist)
        spatial, _ = project(depth, K, None, CFG)
        occupied = spatial[0, OCCUPIED] > 0
        rows = torch.nonzero(occupied)[:, 0].unique()
        assert rows.tolist() == [CFG.size // 2 - 1 - int(np.floor(dist / CFG.cell_m))]
        cols = torch.nonzero(occupied)[:, 1]
        half_width = dist * np.tan(np.deg2rad(79.0) / 2)
        assert (cols.max() - cols.min() + 1) * CFG.cell_m == pytest.approx(
            2 * half_width, abs=2 * CFG.cell_m
        )


def _rot(yaw: float) -> np.ndarray:
    return np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])


def test_a_wall_seen_from_one_pose_lands_where_it_is_in_another_pose_frame():
    """Property over random pose pairs: frame 0 (pose A) sees a flat wall at distance d, frame 1
    (pose B) sees nothing; at step 1 the occupied cells are the wall segment, computed here in
    the world frame by hand, expressed in B's egocentric grid."""
    K, half_fov = _K(), np.deg2rad(79.0) / 2
    rng = np.random.default_rng(7)
    for _ in range(25):
        a = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)])
        b = np.array([*(a[:2] + rng.uniform(-1.0, 1.0, 2)), rng.uniform(-np.pi, np.pi)])
        d = rng.uniform(0.9, 2.5)
        depth = torch.zeros(1, 2, 128, 128)  # frame 1: no valid depth
        depth[0, 0] = d
        poses = torch.tensor(np.stack([a, b]), dtype=torch.float32).unsqueeze(0)
        spatial, _ = accumulated_projection(depth, K, None, poses, CFG)
        got = {tuple(c) for c in torch.nonzero(spatial[0, 1, OCCUPIED]).tolist()}
        # the wall in A's frame (x forward, y left), to the world, to B's frame, to B's cells
        lateral = np.linspace(-d * np.tan(half_fov), d * np.tan(half_fov), 400)
        wall_a = np.stack([np.full_like(lateral, d), lateral], 1)
        world = wall_a @ _rot(a[2]).T + a[:2]
        in_b = (world - b[:2]) @ _rot(b[2])
        rows = CFG.size // 2 - 1 - np.floor(in_b[:, 0] / CFG.cell_m).astype(int)
        cols = CFG.size // 2 - 1 - np.floor(in_b[:, 1] / CFG.cell_m).astype(int)
        ok = (rows >= 0) & (rows < CFG.size) & (cols >= 0) & (cols < CFG.size)
        want = set(zip(rows[ok].tolist(), cols[ok].tolist(), strict=True))
        assert len(want) > 10 and got

        def near(c, cells):
            return any(abs(c[0] - r) <= 1 and abs(c[1] - q) <= 1 for r, q in cells)

        assert all(near(c, want) for c in got), (a, b, d)
        assert sum(near(c, got) for c in want) >= 0.95 * len(want), (a, b, d)


def test_the_floor_is_free_and_the_ceiling_ignored():
    K = _K()
    h = 128
    v = torch.arange(h) + 0.5
    ray_down = (v - h / 2) / K[1, 1]  # per row: tan of the angle below the optical axis
    depth = torch.where(
        ray_down > 0.05, 1.25 / ray_down.clamp(min=1e-6), torch.full_like(ray_down, 0.0)
    )
    depth = depth.view(1, h, 1).expand(1, h, 128).contiguous()
    depth[0, : h // 2 - 5] = 1.3 / ((h / 2 - v[: h // 2 - 5]) / K[1, 1]).view(
        -1, 1
    )  # a ceiling 1.3 m up
    spatial, _ = project(depth.clamp(max=20.0), K, None, CFG)
    assert spatial[0, FREE].sum() > 0 and spatial[0, OCCUPIED].sum() == 0


def test_accumulated_projection_registers_past_frames_in_the_current_frame():
    K = _K()
    depth = torch.full((1, 2, 128, 128), 2.0)
    labels = torch.full((1, 2, 128, 128), 3, dtype=torch.long)
    for yaw in (0.0, 0.7, -2.0):
        fwd = torch.tensor([np.cos(yaw), np.sin(yaw)], dtype=torch.float32)
        start = torch.tensor([1.0, -2.0, yaw])
        moved = torch.cat([start[:2] + 0.5 * fwd, start[2:]])
        poses = torch.stack([start, moved]).unsqueeze(0)
        # the second frame sees the same wall 0.5 m closer
        depth[0, 1] = 1.5
        spatial, semantic = accumulated_projection(depth, K, labels, poses, CFG)
        rows_now = torch.nonzero(spatial[0, 1, OCCUPIED])[:, 0].unique().tolist()
        assert rows_now == [CFG.size // 2 - 1 - 15]  # both frames' hits land on one row
        assert semantic[0, 1, 3].max() == pytest.approx(1.0)


def test_accumulated_projection_equals_moving_every_pixel_of_every_past_frame():
    """The window projection (visible points kept once, re-binned per step) against L2M's
    formulation written out: at step t every pixel of frames 0..t moved into t's frame and
    projected, invalid ones dropped there — on frames with holes (depth 0), points above the
    agent, and turns."""
    from mapping.projection import backproject, relative_pose, transform_points

    g = torch.Generator().manual_seed(0)
    b, t = 3, 5
    K = _K()
    depth = 0.3 + 6.0 * torch.rand(b, t, 128, 128, generator=g)
    depth[torch.rand(b, t, 128, 128, generator=g) < 0.1] = 0.0  # holes
    depth[:, :, :20] = 9.0  # the top rows: far and high, above the agent
    labels = torch.randint(0, CFG.num_classes, (b, t, 128, 128), generator=g)
    poses = torch.cumsum(0.3 * torch.randn(b, t, 3, generator=g), 1)
    spatial, semantic = accumulated_projection(depth, K, labels, poses, CFG)
    pts = backproject(depth.flatten(0, 1), K).view(b, t, -1, 3)
    for now in range(t):
        moved = torch.cat(
            [
                transform_points(pts[:, k], relative_pose(poses[:, k], poses[:, now]))
                for k in range(now + 1)
            ],
            1,
        )
        counts, hist = project(None, None, labels[:, : now + 1].reshape(b, -1), CFG, moved)
        occupied = counts[:, OCCUPIED] > 0
        free = (counts[:, FREE] > 0) & ~occupied
        want = torch.stack([~(occupied | free), occupied, free], 1).float()
        assert torch.equal(spatial[:, now], want)
        want_sem = hist / hist.sum(1, keepdim=True).clamp(min=1.0)
        torch.testing.assert_close(semantic[:, now], want_sem, rtol=0, atol=1e-6)
        assert occupied.any() and free.any()


def test_ego_to_global_registration_and_back_is_the_identity():
    torch.manual_seed(0)
    yy, xx = torch.meshgrid(torch.arange(32.0), torch.arange(32.0), indexing="ij")
    smooth = torch.stack([torch.sin(xx / 5), torch.cos(yy / 7), torch.sin((xx + yy) / 9)])
    crop = torch.stack([smooth, -smooth])
    pose = torch.tensor([[4.0, 3.0, 0.6], [2.5, 5.0, -1.9]])
    origin = torch.tensor([0.0, 0.0])
    glob, inside = register(crop, pose, 0.1, origin, (90, 80))
    back = global_to_ego(glob, pose, 32, 0.1, origin)
    inner = slice(4, 28)
    err = (back[..., inner, inner] - crop[..., inner, inner]).abs()
    assert err.mean() < 0.02  # bilinear twice: a smooth map comes back unmoved
    # a single hot cell comes back within one cell of where it was
    hot = torch.zeros(1, 1, 32, 32)
    hot[0, 0, 10, 21] = 1.0
    g, _ = register(hot, pose[:1], 0.1, origin, (90, 80))
    b = global_to_ego(g, pose[:1], 32, 0.1, origin)[0, 0]
    r, c = np.unravel_index(int(b.argmax()), b.shape)
    assert abs(r - 10) <= 1 and abs(c - 21) <= 1


def test_focal_loss_is_ce_at_gamma_zero_and_matches_eq_3_2():
    logits = torch.tensor([[2.0, 0.5, -1.0], [0.1, 0.2, 3.0]])
    target = torch.tensor([0, 1])
    assert focal_loss(logits, target, 0.0) == pytest.approx(float(F.cross_entropy(logits, target)))
    p = logits.softmax(1)
    by_hand = (
        -((1 - p[0, 0]) ** 2 * torch.log(p[0, 0]) + (1 - p[1, 1]) ** 2 * torch.log(p[1, 1])) / 2
    )
    assert focal_loss(logits, target, 2.0) == pytest.approx(float(by_hand), rel=1e-6)
    assert focal_loss(logits, target, 2.0) < focal_loss(logits, target, 0.0)


def test_weighted_loss_combines_the_heads():
    occ = torch.randn(2, 3, 3, 8, 8)
    sem = torch.randn(2, 3, 27, 8, 8)
    to = torch.randint(0, 3, (2, 3, 8, 8))
    ts = torch.randint(0, 27, (2, 3, 8, 8))
    out = mapping_loss(occ, sem, to, ts, LossConfig(lambda_occupancy=0.1, lambda_semantic=10.0))
    assert float(out["loss"]) == pytest.approx(
        0.1 * float(out["occupancy"]) + 10 * float(out["semantic"]), rel=1e-5
    )


def test_ensemble_variance_is_zero_for_identical_members():
    ens = Ensemble(n=3, cfg=UNetConfig(width=8))
    for m in ens.members[1:]:
        m.load_state_dict(ens.members[0].state_dict())
    ens.eval()
    out = ens.predict(torch.rand(1, 1, 3, 32, 32), torch.rand(1, 1, 27, 32, 32))
    assert float(out["semantic_var"].max()) < 1e-10
    different = Ensemble(n=3, cfg=UNetConfig(width=8)).eval()
    assert (
        float(
            different.predict(torch.rand(1, 1, 3, 32, 32), torch.rand(1, 1, 27, 32, 32))[
                "semantic_var"
            ].max()
        )
        > 1e-6
    )


@pytest.mark.parametrize("lstm", [False, True])
def test_for_inference_folds_batchnorm_and_keeps_the_outputs(lstm):
    torch.manual_seed(1)
    ens = Ensemble(n=2, cfg=UNetConfig(width=4, lstm=lstm))
    with torch.no_grad():  # non-trivial batch-norm statistics, as after training
        for _ in range(5):
            for m in ens.members:
                m(torch.rand(3, 2, 3, 32, 32), torch.rand(3, 2, 27, 32, 32))
    ens.eval()
    spatial, semantic = torch.rand(3, 2, 3, 32, 32), torch.rand(3, 2, 27, 32, 32)
    plain = ens.predict(spatial, semantic)
    stacked = [m(spatial, semantic) for m in ens.members]
    with torch.no_grad():
        probs = torch.stack([s.softmax(2) for _, s, _ in stacked])
    assert torch.allclose(plain["semantic_var"], probs.var(0, unbiased=False), atol=1e-6)
    assert torch.allclose(plain["semantic"], probs.mean(0), atol=1e-6)
    fast = copy.deepcopy(ens).for_inference()
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fast.modules())
    folded = fast.predict(spatial, semantic)
    for key in plain:
        assert folded[key].shape == plain[key].shape
        assert torch.allclose(folded[key], plain[key], atol=1e-5), key
    one, states = fast.step(spatial[:, 0], semantic[:, 0])  # the online path too
    assert torch.allclose(one["semantic"], plain["semantic"][:, 0], atol=1e-5)
    two, _ = fast.step(spatial[:, 1], semantic[:, 1], states)
    assert torch.allclose(two["occupancy"], plain["occupancy"][:, 1], atol=1e-5)


def test_segmenter_for_inference_gives_the_same_logits():
    from mapping.segmenter import Segmenter

    torch.manual_seed(2)
    seg = Segmenter(27, UNetConfig(width=4))
    with torch.no_grad():
        for _ in range(3):
            seg.train()(torch.randint(0, 256, (2, 32, 32, 3), dtype=torch.uint8))
    rgb = torch.randint(0, 256, (3, 32, 32, 3), dtype=torch.uint8)
    with torch.no_grad():
        plain = seg.eval()(rgb)
        fast = copy.deepcopy(seg).for_inference()(rgb)
    assert torch.allclose(fast, plain, atol=1e-4)


def test_lstm_keeps_state_across_a_window_and_histories_matter():
    torch.manual_seed(0)
    net = UNet(3, 3, UNetConfig(width=8, lstm=True))
    x = torch.rand(1, 4, 3, 32, 32)
    with torch.no_grad():  # calibrate batch-norm statistics, as training would
        for _ in range(30):
            net(torch.rand(2, 4, 3, 32, 32))
    net.eval()
    with torch.no_grad():
        whole = net(x)
        first, state = net(x[:, :2], return_state=True)
        rest = net(x[:, 2:], state=state)
        other = net(torch.cat([torch.rand(1, 2, 3, 32, 32), x[:, 2:]], 1))
    assert torch.allclose(torch.cat([first, rest], 1), whole, atol=1e-5)  # state carried over
    assert not torch.allclose(
        other[:, 2:], whole[:, 2:], atol=1e-4
    )  # a different past, another map


def test_default_ensemble_is_small_and_a_tiny_training_run_lowers_the_loss():
    ens = Ensemble(n=4)
    assert count_parameters(ens) < 2_000_000
    torch.manual_seed(0)
    model = HierarchicalMapper(cfg=UNetConfig(width=8))
    spatial = torch.zeros(4, 1, 3, 32, 32)
    spatial[:, :, 2, 10:20] = 1
    spatial[:, :, 1, 20:24] = 1
    semantic = torch.zeros(4, 1, 27, 32, 32)
    semantic[:, :, 5, 20:24] = 1
    occ_t = spatial.argmax(2)
    sem_t = torch.where(spatial[:, :, 1] > 0, 5, 17).long()
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    losses = []
    for _ in range(60):
        o, s, _ = model(spatial, semantic)
        loss = mapping_loss(o, s, occ_t, sem_t, LossConfig())["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0]


def test_observed_skip_starts_as_the_faithful_model_and_learns_to_copy_the_projection():
    torch.manual_seed(0)
    faithful = HierarchicalMapper(cfg=UNetConfig(width=4)).eval()
    skip = HierarchicalMapper(cfg=UNetConfig(width=4, observed_skip=True)).eval()
    missing = skip.load_state_dict(faithful.state_dict(), strict=False).missing_keys
    assert sorted(missing) == ["occupancy_gain", "semantic_gain"]
    spatial = torch.rand(2, 1, 3, 32, 32)
    semantic = torch.zeros(2, 1, 27, 32, 32)
    semantic[:, :, 5, 8:16] = 1.0
    with torch.no_grad():
        a, b = faithful(spatial, semantic), skip(spatial, semantic)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])  # gains 0: the same outputs
    with torch.no_grad():
        skip.semantic_gain[5] = 0.3
        skip.occupancy_gain[1] = -0.2
        o, s, _ = skip(spatial, semantic)
    # the gain × the class's projection, added to that class's logit alone (after F^o: F^s
    # sees the skipped occupancy, so the semantic logits of other classes move too)
    assert torch.allclose(
        o - a[0],
        torch.stack([0 * spatial[:, :, 0], -2.0 * spatial[:, :, 1], 0 * spatial[:, :, 2]], 2),
        atol=1e-5,
    )
    with torch.no_grad():
        skip.occupancy_gain.zero_()
        _, s, _ = skip(spatial, semantic)
    assert torch.allclose(s[:, :, 5] - a[1][:, :, 5], 3.0 * semantic[:, :, 5], atol=1e-5)
    assert torch.allclose(s[:, :, 6], a[1][:, :, 6], atol=1e-6)
    # trained on "the label is what the camera saw", the gain of that class grows
    skip.train()
    opt = torch.optim.Adam([skip.semantic_gain], lr=1e-2)
    target = torch.where(semantic[:, :, 5] > 0, 5, 17).long()
    for _ in range(20):
        o, s, _ = skip(spatial, semantic)
        loss = F.cross_entropy(s.flatten(0, 1), target.flatten(0, 1))
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(skip.semantic_gain[5].detach()) > 0.1


def test_checkpoint_round_trip(tmp_path):
    model = HierarchicalMapper(cfg=UNetConfig(width=8, lstm=True)).eval()
    torch.save(
        {"config": {"width": 8, "lstm": True}, "state": model.state_dict()}, tmp_path / "m.pt"
    )
    blob = torch.load(tmp_path / "m.pt")
    again = HierarchicalMapper(cfg=UNetConfig(**blob["config"])).eval()
    again.load_state_dict(blob["state"])
    x, y = torch.rand(1, 2, 3, 32, 32), torch.rand(1, 2, 27, 32, 32)
    with torch.no_grad():
        assert torch.equal(model(x, y)[1], again(x, y)[1])


def test_global_maps_bayes_update_and_zero_uncertainty_where_observed():
    maps = GlobalMaps(1, 3, (40, 40), (0.0, 0.0), 0.1)
    pose = torch.tensor([[2.0, 2.0, 0.0]])
    sem = torch.zeros(1, 3, 16, 16)
    sem[:, 1] = 0.8
    sem[:, 0] = sem[:, 2] = 0.1
    var = torch.full((1, 3, 16, 16), 0.2)
    observed = torch.zeros(1, 16, 16, dtype=torch.bool)
    observed[:, :8] = True
    maps.update(pose, torch.full((1, 3, 16, 16), 1 / 3), sem, var, observed)
    maps.update(pose, torch.full((1, 3, 16, 16), 1 / 3), sem, var, observed)
    r, c = 20, 20
    assert float(maps.semantic[0, 1, r, c]) > 0.9  # 0.8 twice, multiplied in
    assert (
        float(maps.uncertainty[0, :, r + 3, c].max()) == 0.0
        or float(maps.uncertainty[0, :, r - 3, c].max()) == 0.0
    )
    assert float(maps.uncertainty.max()) == pytest.approx(0.2, abs=1e-4)


def test_map_metrics_by_hand():
    pred = np.array([0, 1, 1, 2, 2, 2])
    truth = np.array([0, 1, 2, 2, 2, 1])
    m = class_metrics(confusion(pred, truth, 4))
    assert m["per_class"]["iou"][1] == pytest.approx(1 / 3)  # tp 1, fn 1, fp 1
    assert m["per_class"]["f1"][2] == pytest.approx(2 * 2 / (3 + 3))
    assert m["per_class"]["iou"][3] is None  # absent from the ground truth: not averaged
    assert m["mean"]["accuracy"] == pytest.approx((1 + 0.5 + 2 / 3) / 3)
    assert m["mean_classes"] == ["0", "1", "2"]


def test_l2m_definition_overall_accuracy_for_occupancy_and_nine_fixed_classes_for_semantics():
    # occupancy: Acc is the overall pixel accuracy, IoU / F1 the mean over the 3 classes
    occ = l2m_metrics(confusion(np.array([0, 1, 1, 2, 2, 2]), np.array([0, 1, 2, 2, 2, 1]), 3))
    assert occ["accuracy"] == pytest.approx(4 / 6)
    assert occ["f1"] == pytest.approx((1 + 0.5 + 2 / 3) / 3)
    assert occ["classes"] == ["unknown", "occupied", "free"]
    # semantics: 27 classes; only chair (1) and sofa (5) seen, and a plant (7) L2M does not average
    truth = np.array([1, 1, 5, 5, 7, 7])
    pred = np.array([1, 5, 5, 5, 7, 7])
    sem = l2m_metrics(confusion(pred, truth, 27))
    f1_chair, f1_sofa = 2 * 1 / (2 + 1), 2 * 2 / (2 + 3)
    # the 7 other classes of L2M's nine are absent from truth and prediction: 0 each, not skipped
    assert sem["f1"] == pytest.approx((f1_chair + f1_sofa) / 9)
    assert sem["accuracy"] == pytest.approx((0.5 + 1.0) / 9)
    assert sem["classes"] == list(L2M_SEMANTIC_CLASSES) and "plant" not in sem["classes"]
    ours = class_metrics(confusion(pred, truth, 27))  # mjnav's: the 3 classes present, plant too
    assert ours["mean"]["f1"] == pytest.approx((f1_chair + f1_sofa + 1.0) / 3)
    assert ours["mean_classes"] == ["chair", "sofa", "plant"]


def test_global_update_touches_only_the_crops_reach_and_equals_a_full_map_update():
    torch.manual_seed(0)
    shape, origin = (120, 150), (-2.0, -1.0)
    gm = GlobalMaps(1, 5, shape, origin, cell_m=0.1)
    pose = torch.tensor([[4.0, 3.0, 0.7]])
    sem = torch.softmax(torch.randn(1, 5, 32, 32), 1)
    occ = torch.softmax(torch.randn(1, 3, 32, 32), 1)
    var = torch.rand(1, 5, 32, 32) * 0.1
    observed = torch.rand(1, 32, 32) > 0.7
    gm.update(pose, occ, sem, var, observed)
    # reference: the same registration over the whole map
    o = torch.tensor(origin)
    s_full, inside = register(sem, pose, 0.1, o, shape)
    prior = torch.full((1, 5, *shape), 0.2)
    post = prior * s_full.clamp(min=1e-4)
    post = post / post.sum(1, keepdim=True)
    ref = torch.where(inside.unsqueeze(1), post, prior)
    torch.testing.assert_close(gm.semantic, ref, atol=2e-5, rtol=1e-4)  # float sampling grids
    assert torch.equal(gm.seen, inside)
    assert gm.observed.sum() > 0 and not gm.observed[~inside].any()
    # a pose off the map changes nothing
    before = gm.semantic.clone()
    gm.update(torch.tensor([[100.0, 100.0, 0.0]]), occ, sem, var, observed)
    assert torch.equal(gm.semantic, before)


def test_per_window_confusions_add_up_and_a_grouped_statistic_pools_them():
    rng = np.random.default_rng(0)
    pred, truth = rng.integers(0, 27, (5, 4, 8, 8)), rng.integers(0, 27, (5, 4, 8, 8))
    per = confusion_per_window(pred, truth, 27)
    assert per.shape == (5, 27, 27)
    np.testing.assert_array_equal(per.sum(0), confusion(pred, truth, 27))
    np.testing.assert_array_equal(per[2], confusion(pred[2], truth[2], 27))
    mask = rng.random(truth.shape) < 0.3  # only those cells count
    masked = confusion_per_window(pred, truth, 27, mask)
    assert masked.shape == (5, 27, 27) and masked.sum() == mask.sum()
    np.testing.assert_array_equal(masked[1], confusion(pred[1][mask[1]], truth[1][mask[1]], 27))
    stat = grouped_metric(per, np.array([0, 0, 1, 1, 2]))  # windows of three houses
    assert stat.num_units == 3
    assert stat(np.array([0, 1, 2]))[0] == pytest.approx(l2m_metrics(per.sum(0))["f1"])
    # resampling house 2 twice counts its one window twice
    twice = per[:2].sum(0) + 2 * per[4]
    assert stat(np.array([[0, 2, 2]]))[0] == pytest.approx(l2m_metrics(twice)["f1"])


def test_segmenter_augmentation_flips_image_and_labels_together():
    from mapping.segmenter import _augment

    rgb = torch.zeros(64, 8, 8, 3, dtype=torch.uint8)
    rgb[:, :, :4] = 200  # bright left half
    sem = torch.zeros(64, 8, 8, dtype=torch.long)
    sem[:, :, :4] = 5  # labelled 5 on the left
    out, lab = _augment(rgb, sem, torch.Generator().manual_seed(0))
    flipped = lab[:, 0, 0] == 0
    assert 10 < int(flipped.sum()) < 54  # about half flipped
    bright = out.float().mean(-1) > out.float().mean((1, 2, 3)).view(-1, 1, 1)
    assert torch.equal(bright, lab == 5)  # the labels follow the pixels
    assert not torch.equal(out[~flipped], rgb[~flipped])  # colours jittered


def test_segmenter_class_weights_and_input_size():
    from mapping.segmenter import Segmenter, class_weight_vector

    sem = np.array([0] * 900 + [1] * 100 + [2] * 1)
    w = class_weight_vector(sem, 4, "sqrt_inverse")
    assert w[3] == 0 and w[0] < w[1] < w[2]
    assert float(w[:3].mean()) == pytest.approx(1.0)
    assert float(w[2] / w[0]) <= 10 + 1e-6  # capped
    assert class_weight_vector(sem, 4, "none") is None
    seg = Segmenter(27, UNetConfig(width=4), input_size=32).eval()
    logits = seg(torch.zeros(2, 128, 96, 3, dtype=torch.uint8))
    assert logits.shape == (2, 27, 128, 96)  # back at the rendered size


def _update_reference(maps, pose, occ, sem, var, observed):
    """update_many as the plain formulas (whole maps, torch.where): the fused version must give
    the same bits."""
    for k, m in enumerate(maps):
        p = pose[k : k + 1]
        reg_o, inside = register(occ[k : k + 1], p, m.cell_m, m.origin, m.shape)
        reg_s, _ = register(sem[k : k + 1], p, m.cell_m, m.origin, m.shape)
        reg_v, _ = register(var[k : k + 1], p, m.cell_m, m.origin, m.shape)
        reg_obs, _ = register(observed[k : k + 1, None].float(), p, m.cell_m, m.origin, m.shape)
        msk = inside.unsqueeze(1)

        def bayes(prior, lik):
            post = prior * lik.clamp(min=1e-4)
            return post / post.sum(1, keepdim=True).clamp(min=1e-12)

        m.occupancy = torch.where(msk, bayes(m.occupancy, reg_o), m.occupancy)
        m.semantic = torch.where(msk, bayes(m.semantic, reg_s), m.semantic)
        first = msk & ~m.seen.unsqueeze(1)
        u = torch.where(first, reg_v, torch.where(msk, (m.uncertainty + reg_v) / 2, m.uncertainty))
        m.uncertainty = torch.where(reg_obs > 0.5, torch.zeros_like(u), u)
        m.seen = m.seen | inside
        m.observed = m.observed | (reg_obs[:, 0] > 0.5)


def test_fused_update_of_several_maps_equals_the_plain_formulas():
    from mapping.global_map import update_many

    torch.manual_seed(1)
    shapes = [(90, 110), (120, 80), (100, 100)]
    fused = [GlobalMaps(1, 6, s, (-1.0 + i, -2.0), 0.1) for i, s in enumerate(shapes)]
    plain = [GlobalMaps(1, 6, s, (-1.0 + i, -2.0), 0.1) for i, s in enumerate(shapes)]
    for _ in range(4):  # overlapping updates: cells seen before average their uncertainty
        pose = torch.rand(3, 3) * torch.tensor([6.0, 6.0, 6.28]) + torch.tensor([1.0, 1.0, 0.0])
        occ = torch.softmax(torch.randn(3, 3, 32, 32), 1)
        sem = torch.softmax(torch.randn(3, 6, 32, 32), 1)
        var = torch.rand(3, 6, 32, 32) * 0.1
        observed = torch.rand(3, 32, 32) > 0.6
        update_many(fused, pose, occ, sem, var, observed)
        _update_reference(plain, pose, occ, sem, var, observed)
    for a, b in zip(fused, plain, strict=True):
        torch.testing.assert_close(a.semantic, b.semantic, atol=2e-5, rtol=1e-4)  # float grids
        torch.testing.assert_close(a.uncertainty, b.uncertainty, atol=2e-5, rtol=1e-4)
        assert torch.equal(a.observed, b.observed) and a.observed.any()
        assert torch.equal(a.seen, b.seen)


def test_bf16_inference_keeps_float32_outputs_and_the_shipped_ensembles_predictions():
    from mapping.evaluate import load_ensemble
    from mapping.models import inference_precision

    with pytest.raises(ValueError, match="fp32, bf16"):
        inference_precision("fp16")
    ens = load_ensemble("weights/l2m_baseline_paths")
    torch.manual_seed(0)
    spatial = torch.zeros(4, 3, 64, 64)
    spatial[:, 0] = 1.0
    spatial[:, :, 20:44, 16:48] = torch.eye(3)[torch.randint(1, 3, (24, 32))].permute(2, 0, 1)
    semantic = torch.zeros(4, 27, 64, 64)
    semantic[:, 1, 30:44, 16:48] = 1.0  # floor seen ahead
    exact, _ = ens.step(spatial, semantic)
    with inference_precision("bf16"):
        fast, _ = ens.step(spatial, semantic)
    for k in exact:
        assert fast[k].dtype == torch.float32 and fast[k].shape == exact[k].shape
    assert (fast["semantic"] - exact["semantic"]).abs().max() < 0.05
    agree = (fast["semantic"].argmax(1) == exact["semantic"].argmax(1)).float().mean()
    assert agree > 0.98


def test_resolution_ceiling_loses_thin_classes_first():
    """Seen at a coarser size, a one-pixel line of a class vanishes while a large block stays."""
    from mapping.segmenter import resolution_ceiling
    from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES

    labels = np.full((2, 64, 64), CATEGORY_ID["structure"], np.int64)
    labels[:, 8:40, 8:40] = CATEGORY_ID["bed"]
    labels[:, :, 50] = CATEGORY_ID["chair"]  # a chair leg: one column
    full = resolution_ceiling(labels, 64, NUM_CATEGORIES)
    assert full["bed"] == full["chair"] == 1.0
    coarse = resolution_ceiling(labels, 16, NUM_CATEGORIES)
    assert coarse["bed"] == 1.0 and coarse["chair"] == 0.0  # the block is 4-cell aligned
