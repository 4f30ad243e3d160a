"""A* global planner: collision-free load paths (checked independently with SAT), path queries."""

import numpy as np
import pytest

from baselines.global_planner import GlobalPlanner, NoPathError, lookahead_point, path_waypoints
from cabletow_env.geometry import box_polygon, convex_hull, polygons_overlap
from cabletow_env.params import LoadParams, PhysicalParams
from cabletow_env.snapshot import BodyState, Snapshot


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def make_snap(obstacles, start=(0.0, 0.0, 0.0), goal=(9.0, 0.0), bounds=(-2, -5, 12, 5), params=None):
    return Snapshot(
        time=0.0, step=0, load=BodyState(*start, 0.0, 0.0, 0.0), robots=(), cables=(),
        obstacles=tuple(obstacles), goal=goal, goal_tolerance=0.3, bounds=bounds,
        params=params or PhysicalParams(), scenario="test",
    )


def assert_collision_free(path, obstacles, params, bounds, samples_per_m=40):
    lw, lh = params.load.width, params.load.height
    for a, b in zip(path[:-1], path[1:]):
        n = max(2, int(np.linalg.norm(b[:2] - a[:2]) * samples_per_m))
        dth = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
        for f in np.linspace(0, 1, n):
            x, y = a[:2] + f * (b[:2] - a[:2])
            foot = box_polygon(x, y, a[2] + f * dth, lw, lh)
            for o in obstacles:
                assert not polygons_overlap(foot, o), f"load at ({x:.2f},{y:.2f}) overlaps obstacle {o.tolist()}"
            assert foot[:, 0].min() >= bounds[0] - 1e-9 and foot[:, 0].max() <= bounds[2] + 1e-9
            assert foot[:, 1].min() >= bounds[1] - 1e-9 and foot[:, 1].max() <= bounds[3] + 1e-9


def test_polygon_helpers_hand_cases():
    a = rect(0, 0, 1, 1)
    assert polygons_overlap(a, rect(0.5, 0.5, 2, 2))
    assert not polygons_overlap(a, rect(1.01, 0, 2, 1))
    # a unit square rotated 45 deg at (1.6, 0.5): its left corner is at 1.6 - 0.707 = 0.893 < 1 -> overlaps
    assert polygons_overlap(a, box_polygon(1.6, 0.5, np.pi / 4, 1, 1))
    assert not polygons_overlap(a, box_polygon(1.75, 0.5, np.pi / 4, 1, 1))  # 1.75 - 0.707 = 1.043
    hull = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]))
    assert len(hull) == 4


def test_detour_through_offset_gap_is_collision_free():
    # a wall at x in [4, 5] with a 1.4 m gap at y in [2, 3.4]: the straight line is blocked
    obstacles = [rect(4, -5, 5, 2.0), rect(4, 3.4, 5, 5)]
    snap = make_snap(obstacles)
    gp = GlobalPlanner(resolution=0.1, theta_bins=16, margin=0.3)
    path = gp.plan(snap)
    assert path.shape[1] == 3 and len(path) >= 3
    np.testing.assert_allclose(path[0], [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(path[-1, :2], [9, 0], atol=1e-9)
    assert_collision_free(path, obstacles, snap.params, snap.bounds)
    # it must pass through the gap
    crossing = [p for p in path if 4 <= p[0] <= 5]
    seg_y = np.interp(4.5, path[:, 0], path[:, 1])
    assert 2.0 + 0.25 <= seg_y <= 3.4 - 0.25, (seg_y, crossing)
    # shortest possible ~ |(0,0)->(4.5,2.7)| + |(4.5,2.7)->(9,0)| = 2 * 5.25; pruned path is near that
    length = np.sum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))
    assert length < 2 * np.hypot(4.5, 2.7) + 1.0


def test_rotated_obstacle_and_long_load_needs_heading():
    # a 2 m x 0.3 m load cannot pass a 1.0 m gap sideways; heading bins let it go through lengthwise
    params = PhysicalParams(load=LoadParams(width=2.0, height=0.3))
    obstacles = [rect(4, -5, 4.4, -0.5), rect(4, 0.5, 4.4, 5)]
    snap = make_snap(obstacles, start=(0.0, 0.0, np.pi / 2), params=params)
    gp = GlobalPlanner(resolution=0.1, theta_bins=16, margin=0.0)
    path = gp.plan(snap)
    assert_collision_free(path, obstacles, params, snap.bounds)


def test_no_path_raises_clear_error():
    obstacles = [rect(4, -5, 5, 5)]  # a full wall
    with pytest.raises(NoPathError, match="no collision-free path"):
        GlobalPlanner().plan(make_snap(obstacles))


def test_bad_arguments():
    with pytest.raises(TypeError, match="unknown argument"):
        GlobalPlanner(resolutoin=0.1)
    with pytest.raises(ValueError, match="resolution"):
        GlobalPlanner(resolution=0)
    with pytest.raises(ValueError, match="obstacle 0"):
        GlobalPlanner().plan(make_snap([np.zeros((2, 2))]))


def test_cache_and_replan_on_new_obstacles():
    gp = GlobalPlanner()
    snap = make_snap([rect(4, -1, 5, 1)])
    p1 = gp.plan(snap)
    assert gp.plan(snap) is p1 and gp.last_info["cached"]
    p2 = gp.plan(make_snap([rect(4, -5, 5, 2), rect(4, 3.4, 5, 5)]))
    assert not gp.last_info["cached"] and p2 is not p1
    assert np.interp(4.5, p2[:, 0], p2[:, 1]) > 2.0


def test_lookahead_and_waypoints_hand_numbers():
    path = np.array([[0, 0, 0], [1, 0, 0], [1, 1, np.pi / 2]], float)
    # closest point to (0.5, 0.2) is (0.5, 0); 1 m further is (1, 0.5), heading half-way
    np.testing.assert_allclose(lookahead_point(path, [0.5, 0.2], 1.0), [1, 0.5, np.pi / 4], atol=1e-12)
    np.testing.assert_allclose(lookahead_point(path, [0.5, 0.2], 10.0), [1, 1, np.pi / 2], atol=1e-12)
    wp = path_waypoints(path, [0.0, -0.3], k=4, spacing=0.75)
    np.testing.assert_allclose(wp, [[0.75, 0], [1, 0.5], [1, 1], [1, 1]], atol=1e-12)
    with pytest.raises(ValueError, match="spacing"):
        path_waypoints(path, [0, 0], 3, 0.0)


def test_world_walls_keep_the_load_length_along_its_heading_inside_the_bounds():
    """A 2.0 m x 0.4 m load in bounds (0, 0, 4, 3) at 0.1 m: cell centres are at 0.05 + 0.1 i.

    Heading 0 (one theta bin, centred on 0): the load spans x +- 1.0 and y +- 0.2, so a centre is free iff
    1.0 <= x <= 3.0 (centres 1.05 .. 2.95: i = 10 .. 29) and 0.2 <= y <= 2.8 (0.25 .. 2.75: j = 2 .. 27).
    Heading pi/2 (two bins, centred on -pi/2 and pi/2): it spans x +- 0.2 and y +- 1.0, so 0.2 <= x <= 3.8
    (i = 2 .. 37) and 1.0 <= y <= 2.0 (j = 10 .. 19).  No cell centre sits on a boundary."""
    params = PhysicalParams(load=LoadParams(width=2.0, height=0.4))
    snap = make_snap([], start=(2.0, 1.5, 0.0), goal=(2.5, 1.5), bounds=(0.0, 0.0, 4.0, 3.0), params=params)
    for bins, theta, (i0, i1), (j0, j1) in ((1, 0.0, (10, 29), (2, 27)), (2, np.pi / 2, (2, 37), (10, 19))):
        gp = GlobalPlanner(resolution=0.1, theta_bins=bins, margin=0.0)
        gp.build_grid(snap, [])
        free = ~gp.occupancy(theta)
        want = np.zeros((40, 30), dtype=bool)
        want[i0:i1 + 1, j0:j1 + 1] = True
        np.testing.assert_array_equal(free, want, err_msg=f"heading {theta}")


def test_entering_the_margin_costs_enough_to_detour_around_a_long_wall():
    """One heading bin (theta 0), the 0.5 m x 0.5 m load, margin 0.3 m: a 5 m wall with its lower face at
    y = 0.45 m beside the straight line (0, 0) -> (9, 0).  Keeping the margin needs the load's centre at
    y <= 0.45 - 0.25 - 0.3 = -0.1 m; the cell centres are at y = -4.95 + 0.1 j, so the first row that keeps it
    is y = -0.15 (the row at -0.05 is inside the margin, the wall itself starts at y = 0.45 - 0.25 = 0.2).
    Dropping two rows costs about 0.2 m; riding 6 m in the margin at 4x the step cost costs 18 m more, so
    the raw (unpruned) A* path must pass the whole wall at y <= -0.15, and the pruned one at y <= -0.1."""
    obstacles = [rect(2, 0.45, 7, 1.5)]
    xs = np.linspace(2.0, 7.0, 51)
    raw = GlobalPlanner(resolution=0.1, theta_bins=1, margin=0.3, margin_cost=4.0, prune=False).plan(make_snap(obstacles))
    assert np.interp(xs, raw[:, 0], raw[:, 1]).max() <= -0.15 + 1e-9
    pruned = GlobalPlanner(resolution=0.1, theta_bins=1, margin=0.3, margin_cost=4.0).plan(make_snap(obstacles))
    assert np.interp(xs, pruned[:, 0], pruned[:, 1]).max() <= -0.1 + 1e-9


def test_path_heading_turns_the_short_way_across_pi():
    """From theta 3.0 to theta -3.0 the short turn is +(2 pi - 6) = 0.2832 rad through pi, not -6 rad.
    A quarter of the way along: 3.0 + 0.25 * 0.2832 = 3.0708 rad (the long way would give 3.0 - 1.5 = 1.5)."""
    path = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, -3.0]])
    got = lookahead_point(path, [0.0, 0.0], 0.25)
    np.testing.assert_allclose(got, [0.25, 0.0, 3.0 + 0.25 * (2 * np.pi - 6.0)], atol=1e-12)
    # three quarters: 3.0 + 0.75 * 0.2832 = 3.2124 rad, i.e. -3.0708 after wrapping to [-pi, pi)
    np.testing.assert_allclose(lookahead_point(path, [0.0, 0.0], 0.75)[2], 3.0 + 0.75 * (2 * np.pi - 6.0) - 2 * np.pi,
                               atol=1e-12)


def test_a_new_goal_is_planned_for_not_served_from_the_cache():
    """Same obstacles and load pose, the goal moved from (9, 0) to (9, 3): the cached path leads to the old
    goal, so the planner must search again and end exactly at (9, 3); asking for (9, 3) again is then cached."""
    gp = GlobalPlanner()
    obstacles = [rect(4, -1, 5, 1)]
    assert np.allclose(gp.plan(make_snap(obstacles, goal=(9.0, 0.0)))[-1, :2], [9.0, 0.0])
    path = gp.plan(make_snap(obstacles, goal=(9.0, 3.0)))
    assert not gp.last_info["cached"]
    np.testing.assert_allclose(path[-1, :2], [9.0, 3.0], atol=1e-12)
    assert gp.plan(make_snap(obstacles, goal=(9.0, 3.0))) is path and gp.last_info["cached"]


def test_grid_distance_charges_each_step_the_weight_of_the_cell_nearer_the_goal_by_hand():
    """One row of 5 cells (r = 0.1 m), goal in cell 0, weights 1, 1, 4, 1, 1 and cell 4 blocked. The search
    runs from the goal and charges the A* step a -> b as r x weight[b] (b nearer the goal): cell 1 costs
    0.1, cell 2 0.1 + 0.1 = 0.2, cell 3 0.2 + 0.1 x 4 = 0.6, cell 4 inf. In a 3 x 3 free grid of weight 1
    around a goal in its centre the corners cost 0.1 sqrt 2 and the edges 0.1."""
    from baselines.global_planner import _grid_distance

    free = np.array([[True], [True], [True], [True], [False]])
    weight = np.array([[1.0], [1.0], [4.0], [1.0], [1.0]])
    d = _grid_distance(free, 0, 0, 0.1, weight)
    np.testing.assert_allclose(d[:4, 0], [0.0, 0.1, 0.2, 0.6], rtol=1e-12)
    assert d[4, 0] == np.inf
    d = _grid_distance(np.ones((3, 3), bool), 1, 1, 0.1, np.ones((3, 3)))
    s = 0.1 * np.sqrt(2)
    np.testing.assert_allclose(d, [[s, 0.1, s], [0.1, 0.0, 0.1], [s, 0.1, s]], rtol=1e-12)
    # a blocked goal cell is searched from all the same
    d = _grid_distance(np.array([[False, True]]), 0, 0, 0.5, np.ones((1, 2)))
    np.testing.assert_allclose(d, [[0.0, 0.5]])


def test_cell_of_rounds_to_the_nearest_cell_and_clamps_each_axis_to_its_own_size():
    """Bounds x in [0, 3], y in [0, 1] with 0.5 m cells: 6 x 2 cells, the first centred at (0.25, 0.25).
    (1.2, 0.7) lies 1.9 and 0.9 cells from it: cell (2, 1). Points outside clamp to x 0..5 and y 0..1 (a
    clamp of y to the x size would give 5)."""
    gp = GlobalPlanner(resolution=0.5, theta_bins=1, margin=0.0)
    gp.build_grid(make_snap([], bounds=(0.0, 0.0, 3.0, 1.0)), [])
    assert gp.occupancy().shape == (6, 2)
    assert gp.cell_of(np.array([1.2, 0.7])) == (2, 1)
    assert gp.cell_of(np.array([-4.0, 9.0])) == (0, 1)
    assert gp.cell_of(np.array([9.0, -4.0])) == (5, 0)
