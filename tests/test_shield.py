"""The LiDAR safety filter (agents/shield.py) against numbers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.shield import ShieldedPolicy, filter_velocity, own_extent
from cabletow_env.policy import Policy, make_policy
from placed import box, placed_env

VMAX = np.array([1.0, 0.5])


def test_own_extent_of_the_robot_box():
    """0.5 m x 0.3 m robot: 0.25 m ahead, 0.15 m to the side, min(0.25, 0.15) / cos 45 = 0.212 m diagonally."""
    got = own_extent(np.array([0.0, math.pi / 2, math.pi / 4, math.pi]), 0.25, 0.15)
    np.testing.assert_allclose(got, [0.25, 0.15, 0.15 / math.cos(math.pi / 4), 0.25], rtol=1e-12)


def test_a_wall_ahead_caps_the_approach_speed_and_leaves_the_side_speed():
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    far = np.full(4, 5.0)
    # gap 0.28 m ahead, margin 0.08, horizon 0.4 s: at most (0.28 - 0.08) / 0.4 = 0.5 m/s towards it
    v = filter_velocity(np.array([1.0, 0.3]), dirs, np.array([0.28, 5, 5, 5]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [0.5, 0.3])
    # inside the margin (0.04 m): back away at (0.04 - 0.08) / 0.4 = -0.1 m/s
    v = filter_velocity(np.array([1.0, 0.3]), dirs, np.array([0.04, 5, 5, 5]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [-0.1, 0.3])
    # moving away from the wall is not touched; nothing within the activation distance: unchanged
    np.testing.assert_allclose(filter_velocity(np.array([-0.7, 0.2]), dirs, np.array([0.1, 5, 5, 5]), VMAX,
                                               0.08, 0.4, 0.6), [-0.7, 0.2])
    np.testing.assert_allclose(filter_velocity(np.array([1.0, 0.5]), dirs, far, VMAX, 0.08, 0.4, 0.6), [1.0, 0.5])


def test_a_corner_caps_both_components():
    """Gaps of 0.16 m ahead and to the left: (0.16 - 0.08) / 0.4 = 0.2 m/s on each axis."""
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    v = filter_velocity(np.array([1.0, 0.5]), dirs, np.array([0.16, 0.16]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [0.2, 0.2], atol=1e-12)
    # a diagonal obstacle at 45 degrees, gap 0.28: v . (1, 1)/sqrt 2 <= 0.5; (1, 0.5) projects to
    # (1, 0.5) - ((1.5 / sqrt 2) - 0.5) (1, 1) / sqrt 2 = (0.6036, 0.1036)
    d = np.array([[1.0, 1.0]]) / math.sqrt(2)
    v = filter_velocity(np.array([1.0, 0.5]), d, np.array([0.28]), VMAX, 0.08, 0.4, 0.6)
    excess = 1.5 / math.sqrt(2) - 0.5
    np.testing.assert_allclose(v, [1.0 - excess / math.sqrt(2), 0.5 - excess / math.sqrt(2)], rtol=1e-12)


class Forward(Policy):
    """Full speed ahead, every robot."""

    name = "forward"

    def act(self, observations):
        return {a: np.array([1.0, 0.0, 0.0], dtype=np.float32) for a in observations}


def _drive_at_wall(policy, steps=120):
    # one robot 0.98 m in front of the load's attachment (x = 0.25 + 0.98 = 1.23 m), facing +x;
    # a 0.4 m thick wall whose face is at x = 2.3: the robot's nose (x + 0.25) starts 0.82 m away
    env = placed_env(n=1, obstacles=[box((2.5, 0.0), (0.4, 3.0))], lidar=True)
    obs, _ = env.reset(seed=0)
    policy.reset(env, 0)
    x0 = env.unwrapped.world.robots[0].position.x
    for _ in range(steps):
        obs, *_ = env.step(policy.act(obs))
    x = env.unwrapped.world.robots[0].position.x
    kinds = env.unwrapped.metrics.as_dict()["collisions_by_kind"]
    env.close()
    return x0, x, dict(kinds)


def test_the_filter_holds_a_robot_driving_at_a_wall_off_it():
    x0, x, kinds = _drive_at_wall(Forward())
    assert x0 == pytest.approx(1.23, abs=0.01)
    assert kinds["robot_obstacle"] >= 1  # unfiltered, it drives into the wall
    x0, x, kinds = _drive_at_wall(ShieldedPolicy(Forward()))
    assert kinds["robot_obstacle"] == 0
    gap = 2.3 - (x + 0.25)
    assert 0.02 < gap < 0.2, gap  # held near the 0.08 m margin, short of the wall


def test_shield_specs_and_bad_settings():
    pol = make_policy("shield:scripted", margin=0.1)
    assert isinstance(pol, ShieldedPolicy) and pol.name == "shield:scripted" and pol.margin == 0.1
    with pytest.raises(ValueError, match="needs the policy to filter: shield:SPEC"):
        make_policy("shield")
    with pytest.raises(ValueError, match="horizon > 0 and activation > margin"):
        ShieldedPolicy(Forward(), margin=0.5, activation=0.4)
    with pytest.raises(ValueError, match="shield margin must be a finite number >= 0, got nan"):
        ShieldedPolicy(Forward(), margin=float("nan"))
    env = placed_env(n=1, lidar=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="LiDAR, which this env has switched off"):
        ShieldedPolicy(Forward()).reset(env, 0)
    env.close()
