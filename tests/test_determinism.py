"""Same seed, same actions: identical trajectories over 200 steps (PettingZoo's seed test compares one step)."""

import numpy as np
import pytest

from cabletow_env import cabletow_v0


def _trajectory(scenario, n, seed, steps=200):
    env = cabletow_v0.parallel_env(scenario=scenario, n_robots=n, max_cycles=steps)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1234)
    out = [np.stack([obs[a] for a in env.possible_agents])]
    rewards = []
    while env.agents:
        acts = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}
        obs, r, *_ = env.step(acts)
        out.append(np.stack([obs[a] for a in env.possible_agents]))
        rewards.append(r["robot_0"])
    return np.array(out), np.array(rewards), env.snapshot()


@pytest.mark.parametrize("scenario,n", [("random", 3), ("cluttered", 6), ("narrow_gap", 1)])
def test_same_seed_same_trajectory(scenario, n):
    a, ra, sa = _trajectory(scenario, n, seed=7)
    b, rb, sb = _trajectory(scenario, n, seed=7)
    assert len(a) == 201
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra, rb)
    assert sa.load == sb.load and sa.robots == sb.robots


def test_random_scenario_depends_on_seed():
    env = cabletow_v0.parallel_env(scenario="random")
    env.reset(seed=1)
    o1 = [o.copy() for o in env.snapshot().obstacles]
    env.reset(seed=2)
    o2 = env.snapshot().obstacles
    assert len(o1) != len(o2) or any(not np.allclose(x, y) for x, y in zip(o1, o2))
    env.reset(seed=1)
    for x, y in zip(o1, env.snapshot().obstacles):
        np.testing.assert_array_equal(x, y)
