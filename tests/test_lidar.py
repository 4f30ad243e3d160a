"""The vectorized LiDAR against pymunk's own segment queries and hand-placed geometry."""

import math

import numpy as np
import pymunk

from cabletow_env import cabletow_v0


def test_lidar_matches_pymunk_segment_queries():
    env = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3, lidar=64)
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
        for j in range(64):
            ang = st[i + 1, 2] + 2 * math.pi * j / 64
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
