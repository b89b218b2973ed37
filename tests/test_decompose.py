"""CoACD decomposition: fidelity by Monte-Carlo symmetric difference, cache, failures."""

import time

import numpy as np
import pytest
import trimesh

from mjnav.errors import DecompositionError
from mjnav.scene.decompose import (
    CoacdConfig,
    decompose,
    points_inside_mesh,
    symmetric_difference_fraction,
)


def _u_shape() -> trimesh.Trimesh:
    base = trimesh.creation.box([1.2, 0.3, 0.4])
    base.apply_translation([0, -0.45, 0.2])
    left = trimesh.creation.box([0.3, 1.2, 0.4])
    left.apply_translation([-0.45, 0, 0.2])
    right = trimesh.creation.box([0.3, 1.2, 0.4])
    right.apply_translation([0.45, 0, 0.2])
    return base.union(left).union(right)


def test_u_shape_decomposes_into_parts_whose_union_matches_the_mesh(coacd_cache):
    mesh = _u_shape()
    assert mesh.is_watertight
    parts = decompose(mesh, coacd_cache, "u-shape")
    assert len(parts) > 1
    assert symmetric_difference_fraction(mesh, parts, samples=30000) < 0.15
    # its convex hull alone would not: the measure sees the filled-in gap
    assert symmetric_difference_fraction(mesh, [mesh.convex_hull.vertices], samples=30000) > 0.3


def test_winding_number_inside_test_agrees_with_a_box():
    box = trimesh.creation.box([1.0, 2.0, 3.0])
    pts = np.random.default_rng(0).uniform(-2, 2, size=(2000, 3))
    expected = np.all(np.abs(pts) <= [0.5, 1.0, 1.5], axis=1)
    assert np.array_equal(points_inside_mesh(box, pts), expected)


def test_second_decomposition_comes_from_the_cache(tmp_path):
    cfg = CoacdConfig(cache_dir=str(tmp_path))
    mesh = _u_shape()
    t0 = time.perf_counter()
    first = decompose(mesh, cfg)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    second = decompose(mesh, cfg)
    warm = time.perf_counter() - t0
    assert len(list(tmp_path.glob("*.npz"))) == 1
    assert len(first) == len(second) and all(
        np.allclose(a, b) for a, b in zip(first, second, strict=False)
    )
    assert warm < cold / 5
    # other settings are another cache entry
    decompose(mesh, CoacdConfig(cache_dir=str(tmp_path), threshold=0.2))
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_a_hang_fails_that_mesh_with_a_clear_message(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5)
    ring = trimesh.creation.annulus(r_min=0.5, r_max=1.0, height=0.3, sections=256)
    mesh = trimesh.util.concatenate([sphere, ring])
    cfg = CoacdConfig(cache_dir=str(tmp_path), timeout_s=0.2, resolution=4000, mcts_iterations=300)
    with pytest.raises(DecompositionError, match="weird.obj.*did not finish.*timeout_s"):
        decompose(mesh, cfg, "weird.obj")
    assert not list(tmp_path.glob("*.npz"))  # nothing cached from a failed run
