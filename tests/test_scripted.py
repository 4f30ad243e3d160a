"""The scripted towing rule (baselines.scripted.ScriptedPolicy) on a hand-placed world, by hand."""

from __future__ import annotations

import numpy as np

from baselines.scripted import ScriptedPolicy
from placed import placed_env


def test_scripted_commands_by_hand_for_three_robots_facing_out():
    """Load at the origin, goal (6, 0): pull direction u = (1, 0), heading 0, speed scale min(1, 6 / 1) = 1.
    Three robots 0.98 m out from attachments (0, -0.25), (0.25, 0), (0, 0.25), facing away from the load:
    at (0, -1.23) heading -pi/2, (1.23, 0) heading 0, (0, 1.23) heading pi/2.  Action scale (1, 0.5, 1.5);
    gain 0.25, yaw gain 0.5, pull margin 0.5, fan 25 deg.

    robot 1: side 0, target (0.25 + 1.5, 0) = (1.75, 0): v_world = 0.25 (0.52, 0) = (0.13, 0), command (0.13, 0, 0).
    robot 0: side (att . (0, 1)) / 0.25 = -1, direction -25 deg: target (1.5 cos 25, -0.25 - 1.5 sin 25)
    = (1.359462, -0.883927); v_world = 0.25 (1.359462, 0.346073) = (0.339866, 0.086518); in its frame
    (heading -pi/2: x_r = -v_y, y_r = v_x) (-0.086518, 0.339866); yaw 0.5 (0 + pi/2) = 0.785398;
    command (-0.086518, 0.339866 / 0.5, 0.785398 / 1.5) = (-0.086518, 0.679731, 0.523599).
    robot 2 mirrors it: (-0.086518, -0.679731, -0.523599)."""
    env = placed_env(3)
    obs, _ = env.reset(seed=0)
    pol = ScriptedPolicy(gain=0.25, yaw_gain=0.5, pull_margin=0.5, fan_deg=25.0)
    pol.reset(env, seed=0)
    cmd = pol.act(obs)
    np.testing.assert_allclose(cmd["robot_1"], [0.13, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(cmd["robot_0"], [-0.086518, 0.679731, 0.523599], atol=1e-6)
    np.testing.assert_allclose(cmd["robot_2"], [-0.086518, -0.679731, -0.523599], atol=1e-6)


def test_near_the_goal_the_walk_slows_but_the_turn_does_not():
    """The same world with the goal 0.5 m ahead, (0.5, 0): the pull direction is still (1, 0), so the targets
    are those above, but the speed scale is min(1, 0.5 / slow_radius 1) = 0.5 on the walking components only:
    robot 0 commands (-0.086518 / 2, 0.679731 / 2, 0.523599) = (-0.043259, 0.339866, 0.523599)."""
    env = placed_env(3, goal=(0.5, 0.0), tolerance=0.1)
    obs, _ = env.reset(seed=0)
    pol = ScriptedPolicy(gain=0.25, yaw_gain=0.5, pull_margin=0.5, fan_deg=25.0, slow_radius=1.0)
    pol.reset(env, seed=0)
    cmd = pol.act(obs)
    np.testing.assert_allclose(cmd["robot_0"], [-0.043259, 0.339866, 0.523599], atol=1e-6)
    np.testing.assert_allclose(cmd["robot_1"], [0.065, 0.0, 0.0], atol=1e-6)


def test_random_actions_are_reproduced_by_their_seed():
    """RandomPolicy draws from a generator seeded at reset: the same seed gives the same actions step after
    step (an episode is reproducible from its seed), another seed other ones; all lie in [-1, 1]."""
    from baselines.scripted import RandomPolicy

    env = placed_env(3)
    obs, _ = env.reset(seed=0)

    def actions(seed):
        pol = RandomPolicy()
        pol.reset(env, seed=seed)
        return np.stack([np.stack(list(pol.act(obs).values())) for _ in range(3)])

    a, b, c = actions(7), actions(7), actions(8)
    assert a.shape == (3, 3, 3) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
