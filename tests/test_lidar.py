"""The vectorized LiDAR against pymunk's own segment queries and hand-placed geometry."""

import math

import numpy as np
import pymunk
import pytest

from cabletow_env import cabletow_v0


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
