"""Env ids and creators that work in a fresh process (Gymnasium, PettingZoo, RLlib-style creators)."""

import pickle
import subprocess
import sys

import pytest

from cabletow_env import rllib


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_gymnasium_make_with_module_prefix_in_a_fresh_process():
    out = _fresh("import sys, gymnasium\n"
                 "assert 'cabletow_env' not in sys.modules\n"
                 "env = gymnasium.make('cabletow_env:cabletow/CableTowCentralized-v0', scenario='open_field',"
                 " n_robots=2, lidar=False)\n"
                 "obs, _ = env.reset(seed=0)\n"
                 "print(obs.shape[0], env.action_space.shape[0])\n")
    # lidar off: 22 own/load/cable/goal values + 4 teammates x 3 = 34 per robot, 2 robots; 3 action values each
    assert out == "68 6"


def test_pettingzoo_ids_after_importing_the_package_in_a_fresh_process():
    out = _fresh("import cabletow_env, pettingzoo\n"
                 "p = pettingzoo.make('parallel', 'cabletow/CableTow-v0', n_robots=2)\n"
                 "p.reset(seed=0)\n"
                 "a = pettingzoo.make('aec', 'cabletow/CableTow-v0', n_robots=3)\n"
                 "a.reset(seed=0)\n"
                 "print(p.agents, a.agents)\n")
    assert out == "['robot_0', 'robot_1'] ['robot_0', 'robot_1', 'robot_2']"


def test_a_pickled_creator_builds_the_env_in_a_fresh_process():
    """What a remote RLlib env runner does with a registered creator: unpickle it, call it with the env config."""
    blob = pickle.dumps(rllib.parallel_env_creator)
    out = _fresh("import pickle, sys\n"
                 f"make = pickle.loads({blob!r})\n"
                 "env = make({'scenario': 'cluttered', 'n_robots': 2})\n"
                 "env.reset(seed=0)\n"
                 "print(env.scenario.name, env.agents)\n")
    assert out == "cluttered ['robot_0', 'robot_1']"


def test_creators_check_the_config():
    env = rllib.joint_action_creator({"scenario": "open_field", "n_robots": 4, "lidar": False})
    assert env.action_space.shape == (12,)
    with pytest.raises(ValueError, match="unknown key 'n_robot' \\(did you mean 'n_robots'\\?\\); allowed: scenario"):
        rllib.parallel_env_creator({"n_robot": 2})
    with pytest.raises(ValueError, match="must be a mapping"):
        rllib.parallel_env_creator(["open_field"])


def test_rllib_creator_wraps_for_rllib_or_names_the_missing_extra():
    try:
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    except ImportError:
        with pytest.raises(ImportError, match=r"needs ray\[rllib\]"):
            rllib.env_creator({"n_robots": 2})
    else:
        assert isinstance(rllib.env_creator({"n_robots": 2}), ParallelPettingZooEnv)


def test_rllib_creator_builds_the_env_its_config_names():
    """env_config {'scenario': 'cluttered', 'n_robots': 2} must reach the wrapped env: the cluttered scene with
    robots robot_0 and robot_1 (the defaults would be open_field with another team)."""
    pytest.importorskip("ray.rllib.env.wrappers.pettingzoo_env")
    env = rllib.env_creator({"scenario": "cluttered", "n_robots": 2})
    inner = env.par_env
    inner.reset(seed=0)
    assert inner.scenario.name == "cluttered"
    assert list(inner.agents) == ["robot_0", "robot_1"]


def test_creators_check_every_key_of_the_config_not_only_the_first():
    with pytest.raises(ValueError, match="unknown key 'n_robot'"):
        rllib.parallel_env_creator({"scenario": "open_field", "n_robot": 2})
