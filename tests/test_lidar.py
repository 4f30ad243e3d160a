"""The vectorized LiDAR against pymunk's own segment queries and hand-placed geometry."""

import math

import numpy as np
import pymunk
import pytest

from cabletow_env import cabletow_v0
from cabletow_env.geometry import box_polygon


@pytest.mark.parametrize("rays", [64, 5])  # even: each line serves a ray and its opposite; odd: one ray per line
def test_lidar_matches_pymunk_segment_queries(rays):
    env = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3, lidar=rays)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    w, st = env.world, env._state
    ranges = env._lidar_ranges
    rmax = env.config["lidar"]["range"]
    for i, robot in enumerate(w.robots):
        own = pymunk.ShapeFilter(group=1)
        w.robot_shapes[i].filter = pymunk.ShapeFilter(group=1, categories=w.robot_shapes[i].filter.categories)
        for j in range(rays):
            ang = st[i + 1, 2] + 2 * math.pi * j / rays
            o = st[i + 1, :2]
            end = o + rmax * np.array([math.cos(ang), math.sin(ang)])
            hit = w.space.segment_query_first(tuple(o), tuple(end), 0.0, own)
            expected = rmax if hit is None else hit.alpha * rmax
            assert abs(ranges[i, j] - expected) < 1e-4, (i, j, ranges[i, j], expected)  # float32 arithmetic
        w.robot_shapes[i].filter = pymunk.ShapeFilter(categories=w.robot_shapes[i].filter.categories)


def test_lidar_range_to_a_hand_placed_box():
    sc = {"name": "t", "bounds": [-10, -10, 10, 10], "start": {"x": 0, "y": 0, "theta": 0},
          "goal": {"x": 5, "y": -5}, "start_noise": {"xy": 0, "theta": 0, "cable": [0.98, 0.98]}, "obstacles": [{"box": {"center": [4.0, 0.0], "size": [1.0, 4.0]}}]}
    env = cabletow_v0.parallel_env(scenario=sc, n_robots=1, lidar=4)
    obs, _ = env.reset(seed=0)
    # robot 0 faces +x from x = 0.25 + 0.98 = 1.23; the box's near face is at x = 3.5
    rays = obs["robot_0"][env.layout.lidar_slice] * env.config["lidar"]["range"]
    assert abs(rays[0] - (3.5 - 1.23)) < 1e-5
    # ray 2 points backwards: it meets the load's front face at x = 0.25
    assert abs(rays[2] - (1.23 - 0.25)) < 1e-5


def test_lidar_opposite_rays_by_hand():
    """A ray and the ray opposite it (ray k + rays/2) share one line in the scan: each must see its own side.
    Robot 0 faces +x at x = 1.23; a box spans x in [3.5, 4.5] (ahead) and one [-3.5, -2.5] (behind, past the
    load, whose near face is at x = 0.25).  Ray 1 of 4 (+y) and ray 3 (-y) meet the boxes above and below."""
    sc = {"name": "t", "bounds": [-10, -10, 10, 10], "start": {"x": 0, "y": 0, "theta": 0},
          "goal": {"x": 5, "y": -5}, "start_noise": {"xy": 0, "theta": 0, "cable": [0.98, 0.98]},
          "obstacles": [{"box": {"center": [4.0, 0.0], "size": [1.0, 4.0]}},
                        {"box": {"center": [1.23, 2.0], "size": [1.0, 1.0]}},
                        {"box": {"center": [1.23, -3.0], "size": [1.0, 1.0]}}]}
    for rays, expect in ((4, {0: 3.5 - 1.23, 1: 1.5, 2: 1.23 - 0.25, 3: 2.5}),
                         (3, {0: 3.5 - 1.23})):
        env = cabletow_v0.parallel_env(scenario=sc, n_robots=1, lidar=rays)
        obs, _ = env.reset(seed=0)
        r = obs["robot_0"][env.layout.lidar_slice] * env.config["lidar"]["range"]
        for j, v in expect.items():
            assert abs(r[j] - v) < 1e-5, (rays, j, r[j], v)


def _one_robot_state(x):
    """Body rows [load, robot_0] (x, y, theta, vx, vy, omega): the load 6 m behind, the robot at (x, 0) facing +x."""
    return np.array([[x - 6.0, 0.0, 0.0, 0, 0, 0], [x, 0.0, 0.0, 0, 0, 0]], dtype=float)


def test_lidar_reused_near_set_still_sees_an_edge_that_came_into_range():
    """Range 4 m, a wall whose face is at x = 4.5.  From x = 0 the face is 4.5 m away (beyond the range: 4.0).
    The robot moves 0.8 m (less than the 1 m reuse margin, so the near set gathered at x = 0 is reused): the
    face is now 4.5 - 0.8 = 3.7 m ahead, which the reused set must hold (it was gathered for range + margin)."""
    from cabletow_env.lidar import Lidar

    lid = Lidar(1, 4, 4.0, [box_polygon(5.0, 0.0, 0.0, 1.0, 6.0)], (0.25, 0.15), (0.5, 0.3))
    assert lid.scan(_one_robot_state(0.0))[0, 0] == pytest.approx(4.0)
    assert lid.scan(_one_robot_state(0.8))[0, 0] == pytest.approx(3.7, abs=1e-5)


def test_lidar_gathers_again_after_the_team_moved_beyond_the_reuse_margin():
    """Range 4 m, face at x = 4.5.  From x = -2 it is 6.5 m away, beyond range + margin (5 m): not gathered.
    After a 3 m move (beyond the 1 m reuse margin) the robot at x = 1 sees it 3.5 m ahead."""
    from cabletow_env.lidar import Lidar

    lid = Lidar(1, 4, 4.0, [box_polygon(5.0, 0.0, 0.0, 1.0, 6.0)], (0.25, 0.15), (0.5, 0.3))
    assert lid.scan(_one_robot_state(-2.0))[0, 0] == pytest.approx(4.0)
    assert lid.scan(_one_robot_state(1.0))[0, 0] == pytest.approx(3.5, abs=1e-5)


def test_lidar_hit_points_turn_with_the_robot_heading():
    """Robot at (1, 2) heading 90 degrees, 4 rays with ranges 1, 2, 3, 4: ray 0 points +y -> (1, 3), ray 1 -x ->
    (-1, 2), ray 2 -y -> (1, -1), ray 3 +x -> (5, 2)."""
    from cabletow_env.lidar import Lidar

    lid = Lidar(1, 4, 4.0, [], (0.25, 0.15), (0.5, 0.3))
    state = np.array([[-5.0, 0.0, 0.0, 0, 0, 0], [1.0, 2.0, math.pi / 2, 0, 0, 0]])
    pts = lid.hit_points(state, np.array([[1.0, 2.0, 3.0, 4.0]]))
    np.testing.assert_allclose(pts[0], [[1, 3], [-1, 2], [1, -1], [5, 2]], atol=1e-12)


def test_batched_lidar_scans_each_world_against_its_own_edges():
    """Two worlds scanned in one batched call (padded static edges): range 4 m, 4 rays, the robot at (1, 0)
    facing +x, the load 6 m behind it.  World 0 has one box whose face is at x = 3.5: ray 0 reads 2.5, ray 1
    (+y) sees nothing (4.0, the range).  World 1 has a box with its face at x = 4.5 and a second one above
    the robot whose lower face is at y = 1.5: ray 0 reads 3.5, ray 1 1.5.  Ray 2 (-x) meets the load's front
    face at x = -4.5, 5.5 m away: clipped to 4.0 in both; ray 3 (-y) sees nothing."""
    from cabletow_env.lidar import BatchLidar, Lidar

    size = ((0.25, 0.15), (0.5, 0.3))
    worlds = [Lidar(1, 4, 4.0, [box_polygon(4.0, 0.0, 0.0, 1.0, 4.0)], *size),
              Lidar(1, 4, 4.0, [box_polygon(5.0, 0.0, 0.0, 1.0, 4.0), box_polygon(1.0, 2.0, 0.0, 1.0, 1.0)], *size)]
    ranges = BatchLidar(worlds).scan(np.stack([_one_robot_state(1.0)] * 2))
    np.testing.assert_allclose(ranges[:, 0], [[2.5, 4.0, 4.0, 4.0], [3.5, 1.5, 4.0, 4.0]], atol=1e-5)
