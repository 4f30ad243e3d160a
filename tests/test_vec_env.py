"""The PettingZoo -> SB3 VecEnv adapter: slots, truncation vs termination, seeding, auto-reset, workers."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from agents.toy_env import ToyPushEnv, make_toy
from agents.vec_env import ParallelVecEnv, make_vec_env


def _push(venv, value: float) -> np.ndarray:
    a = np.zeros((venv.num_envs, 3), np.float32)
    a[:, 0] = value
    return a


def test_slots_are_copy_major_agent_minor():
    venv = make_vec_env(functools.partial(make_toy, n_agents=3), n_copies=2)
    assert venv.num_envs == 6 and venv.n_agents == 3
    assert venv.observation_space.shape == (3,)
    obs = venv.reset()
    assert obs.shape == (6, 3) and obs.dtype == np.float32
    # the three agents of one copy see the same shared point x
    assert np.all(obs[0:3, 0] == obs[0, 0]) and np.all(obs[3:6, 0] == obs[3, 0])
    venv.close()


def test_time_limit_truncation_is_flagged_and_keeps_terminal_observation():
    venv = make_vec_env(functools.partial(make_toy, n_agents=2, max_cycles=4, noise=0.0), n_copies=1)
    venv.seed(0)
    venv.reset()
    for _ in range(3):
        _, _, done, infos = venv.step(_push(venv, 0.0))
        assert not done.any()
        assert all("terminal_observation" not in i for i in infos)
    obs, _, done, infos = venv.step(_push(venv, 0.0))
    assert done.all()
    for i in infos:
        assert i["TimeLimit.truncated"] is True
        # the final observation of the finished episode: t / max_cycles == 4 / 4
        assert i["terminal_observation"][1] == pytest.approx(1.0)
        assert i["episode"]["l"] == 4
    # auto-reset: the returned observation starts the next episode (t == 0)
    assert np.all(obs[:, 1] == 0.0)
    venv.close()


def test_termination_is_not_a_truncation():
    venv = make_vec_env(functools.partial(make_toy, n_agents=2, max_cycles=50, noise=0.0), n_copies=1)
    venv.seed(1)
    venv.reset()
    for step in range(1, 30):
        obs, rew, done, infos = venv.step(_push(venv, 1.0))
        if done.any():
            break
    assert done.all(), "pushing right at 0.1 per step must reach x >= 1 well before the time limit"
    for i in infos:
        assert i["TimeLimit.truncated"] is False
        assert i["terminal_observation"][0] >= 1.0
        assert i["is_success"] is True
        assert i["episode"]["l"] == step
    # the reward of the last step includes the success bonus
    assert np.all(rew > 1.0)
    assert np.all(obs[:, 1] == 0.0)
    venv.close()


def _rollout(venv, steps: int, seed: int) -> np.ndarray:
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(123)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (venv.num_envs, 3)).astype(np.float32)
        obs, _, _, _ = venv.step(a)
        out.append(obs)
    return np.stack(out)


def test_seeding_is_reproducible_and_seed_dependent():
    fn = functools.partial(make_toy, n_agents=2, max_cycles=5)
    a = _rollout(make_vec_env(fn, n_copies=2), 12, seed=7)  # spans auto-resets
    b = _rollout(make_vec_env(fn, n_copies=2), 12, seed=7)
    c = _rollout(make_vec_env(fn, n_copies=2), 12, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # copies get different seeds (seed + slot index), so they differ
    assert not np.array_equal(a[:, 0], a[:, 2])


def test_seed_applies_only_to_the_next_reset():
    venv = make_vec_env(functools.partial(make_toy, n_agents=2), n_copies=1)
    venv.seed(3)
    first = venv.reset()
    second = venv.reset()  # no seed: the env's generator continues
    venv.seed(3)
    third = venv.reset()
    np.testing.assert_array_equal(first, third)
    assert not np.array_equal(first, second)


@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_worker_processes_match_in_process_results(start_method):
    fn = functools.partial(make_toy, n_agents=2, max_cycles=5)
    local = _rollout(make_vec_env(fn, n_copies=3), 8, seed=11)
    venv = make_vec_env(fn, n_copies=3, n_processes=2, start_method=start_method)
    try:
        remote = _rollout(venv, 8, seed=11)
        assert venv.get_attr("max_cycles") == [5] * 6
        venv.set_attr("max_cycles", 9, indices=[4])  # slot 4 belongs to copy 2
        assert venv.get_attr("max_cycles") == [5, 5, 5, 5, 9, 9]
        assert venv.env_method("observation_space", "robot_0", indices=[0])[0].shape == (3,)
    finally:
        venv.close()
    np.testing.assert_array_equal(local, remote)


def test_agents_ending_at_different_times_raise():
    class Uneven(ToyPushEnv):
        def step(self, actions):
            obs, rew, term, trunc, infos = super().step(actions)
            term["robot_0"] = True
            return obs, rew, term, trunc, infos

    venv = ParallelVecEnv([lambda: Uneven(n_agents=2)])
    venv.reset()
    with pytest.raises(RuntimeError, match="before the others"):
        venv.step(_push(venv, 0.0))


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError, match="env_fns"):
        ParallelVecEnv([])
    with pytest.raises(ValueError, match="n_processes"):
        ParallelVecEnv([make_toy], n_processes=2)
    with pytest.raises(ValueError, match="n_copies"):
        make_vec_env(make_toy, n_copies=0)
    with pytest.raises(ValueError, match="start_method"):
        ParallelVecEnv([make_toy, make_toy], n_processes=2, start_method="teleport")


def test_sb3_ppo_with_seed_runs_on_the_adapter():
    from stable_baselines3 import PPO

    venv = make_vec_env(functools.partial(make_toy, n_agents=2, max_cycles=20), n_copies=2)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256
    venv.close()


@pytest.mark.parametrize("n_processes", [1, 2])
def test_copies_of_several_team_sizes_own_consecutive_slots(n_processes):
    """Teams of 1, 2 and 3 agents: 6 slots, copy 0 owns slot 0, copy 1 slots 1-2, copy 2 slots 3-5.  With no
    noise each point moves by 0.1 x the mean push of its own slots, so the routing is checked by hand."""
    fns = [functools.partial(make_toy, n_agents=k, noise=0.0, max_cycles=3) for k in (1, 2, 3)]
    venv = ParallelVecEnv(fns, n_processes=n_processes, start_method="fork" if n_processes > 1 else None)
    try:
        assert venv.num_envs == 6 and venv.n_agents is None and venv.sizes == [1, 2, 3]
        venv.seed(10)  # slot i gets 10 + i; copy c resets with its first slot's seed: 10, 11, 13
        obs = venv.reset()
        x0 = obs[[0, 1, 3], 0].astype(np.float64)
        for c, seed in enumerate((10, 11, 13)):
            assert x0[c] == pytest.approx(np.random.default_rng(seed).uniform(-0.2, 0.2), abs=1e-6)
        a = np.zeros((6, 3), np.float32)
        a[:, 0] = [0.5, 1.0, -1.0, 0.3, 0.3, 0.9]  # means: 0.5, 0.0, 0.5
        obs, rew, done, infos = venv.step(a)
        assert obs[:, 0] == pytest.approx(np.repeat(x0 + 0.1 * np.array([0.5, 0.0, 0.5]), [1, 2, 3]), abs=1e-6)
        assert rew == pytest.approx(np.repeat([0.05, 0.0, 0.05], [1, 2, 3]), abs=1e-6)
        assert venv.get_attr("possible_agents", [0, 2, 5]) == [["robot_0"], ["robot_0", "robot_1"],
                                                              ["robot_0", "robot_1", "robot_2"]]
        venv.step(a)
        obs, rew, done, infos = venv.step(a)  # the third step truncates every copy
        assert done.all() and [i["episode"]["l"] for i in infos] == [3] * 6
        assert infos[0]["episode"]["r"] == pytest.approx(0.15, abs=1e-6)
        assert infos[5]["episode"]["r"] == pytest.approx(0.15, abs=1e-6) and infos[1]["episode"]["r"] == pytest.approx(0.0, abs=1e-6)
    finally:
        venv.close()


def test_copies_with_other_observation_spaces_are_refused():
    from agents.toy_env import ToyPushEnv

    class Wide(ToyPushEnv):
        def observation_space(self, agent):
            from gymnasium import spaces
            return spaces.Box(-np.inf, np.inf, (4,), np.float32)

    with pytest.raises(ValueError, match=r"parameter sharing needs one observation/action space .* env copy 1"):
        ParallelVecEnv([functools.partial(make_toy, n_agents=2), lambda: Wide(n_agents=3)])
