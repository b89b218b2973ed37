"""The shared leaf module: one grid frame, one angle wrap, one FMM convention, one follower."""

import numpy as np

from mjnav.geometry import (
    MOVE_FORWARD,
    TURN_LEFT,
    TURN_RIGHT,
    GridFrame,
    fmm_distance,
    wrap_angle,
)
from mjnav.scene.grids import GridSpec
from mjnav.steer import toward_minimum


def test_grid_frame_round_trips_and_clamps():
    f = GridFrame([1.0, -2.0], 0.1, (30, 50))
    assert GridSpec is GridFrame  # the scene grids and the agents' maps share the type
    xy = np.array([[1.05, -1.95], [3.27, -0.01]])
    rc = f.to_cell(xy)
    np.testing.assert_array_equal(rc, [[0, 0], [19, 22]])
    np.testing.assert_allclose(f.to_world(rc), [[1.05, -1.95], [3.25, -0.05]])
    assert f.cell(np.array([-5.0, 100.0])) == (29, 0)  # clamped into the grid
    assert f.same_as(GridFrame(np.array([1.0, -2.0]), 0.1, (30, 50)))
    assert not f.same_as(GridFrame(np.array([1.0, -2.0]), 0.05, (30, 50)))


def test_wrap_angle_lands_in_minus_pi_to_pi():
    a = np.array([0.0, np.pi, -np.pi, 3 * np.pi, -7.0, 2 * np.pi - 1e-9])
    w = wrap_angle(a)
    assert ((w >= -np.pi) & (w < np.pi)).all()
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)


def test_fmm_distance_is_centre_to_centre_around_walls():
    free = np.ones((20, 20), bool)
    free[5:15, 10] = False  # a wall segment
    src = np.zeros_like(free)
    src[10, 5] = True
    d = fmm_distance(free, src, 0.1)
    assert d[10, 5] == 0.0
    assert abs(d[10, 8] - 0.3) < 0.01  # three cells in a straight line: 0.3 m, not 0.25
    assert d[10, 15] > 1.0  # around the wall (straight: 1.0 m)
    assert np.isinf(d[~free]).all()
    assert np.isinf(fmm_distance(free, np.zeros_like(free), 0.1)).all()


def test_toward_minimum_turns_then_goes():
    rows, cols = np.indices((10, 10))
    field = np.hypot(rows - 5, cols - 9)  # a goal to the right (+col)
    assert toward_minimum(field, np.array([5.0, 5.0]), 0.0, 3, np.deg2rad(12)) == MOVE_FORWARD
    assert toward_minimum(field, np.array([5.0, 5.0]), -np.pi / 2, 3, np.deg2rad(12)) == TURN_LEFT
    assert toward_minimum(field, np.array([5.0, 5.0]), np.pi / 2, 3, np.deg2rad(12)) == TURN_RIGHT
    assert toward_minimum(np.full((10, 10), np.inf), np.array([5.0, 5.0]), 0.0, 3, 0.2) is None


def test_turn_guard_keeps_one_way_after_the_allowed_reversals():
    from mjnav.steer import TurnGuard

    L, R, F = TURN_LEFT, TURN_RIGHT, MOVE_FORWARD
    planner = TurnGuard(max_flips=2)
    assert [planner(a) for a in (L, R, L, R, F, L, R)] == [L, R, R, R, F, L, R]
    paths = TurnGuard(max_flips=1)  # the goal paths never reverse a turn
    assert [paths(a) for a in (L, R, L, F, R)] == [L, L, L, F, R]
    paths.forget()  # a random turn came between: the next turn is free
    assert paths(L) == L
