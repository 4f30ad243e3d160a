"""Hostile input to the env: every case was silently accepted or gave a misleading error before its fix."""

import gc
import os
import pickle
import weakref

import numpy as np
import pytest
import yaml

from cabletow_env import cabletow_v0
from cabletow_env.config import ConfigError


@pytest.fixture
def env():
    e = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    e.reset(seed=0)
    return e


def zeros(env):
    return {a: np.zeros(3, dtype=np.float32) for a in env.agents}


@pytest.mark.parametrize("bad,match", [
    (np.array([0.5 + 1j, 0.0, 0.0]), "complex"),
    ([0.5, 1j, 0.0], "complex"),
    (np.array(["0.5", "0", "0"]), "string"),
    (["0.5", "0", "0"], "str"),
    ("0.5 0 0", "string"),
    (np.array([True, False, True]), "bool"),
    ([True, 0.0, 0.0], "bool"),
    (np.ma.masked_array([0.5, 0.0, 0.0], mask=[True, False, False]), "masked"),
    (None, "is None"),
    ([[0.0, 0.0], [0.0]], "ragged|shape"),
    (np.array([0.0, 0.0, 0.0], dtype=object), "object"),
    ({"x": 1.0}, "object|dtype"),
])
def test_non_real_actions_are_rejected_naming_the_agent(env, bad, match):
    before = env.state().copy()
    acts = zeros(env)
    acts["robot_2"] = bad
    with pytest.raises(ValueError, match=match) as ei:
        env.step(acts)
    assert "robot_2" in str(ei.value)
    assert "NaN or inf" not in str(ei.value)
    np.testing.assert_array_equal(env.state(), before)
    assert env.episode_metrics()["steps"] == 0


def test_integer_and_list_actions_are_accepted(env):
    acts = {"robot_0": [1, 0, 0], "robot_1": (0, 0, 0), "robot_2": np.array([0, 0, 0], dtype=np.int64)}
    env.step(acts)
    assert env.episode_metrics()["steps"] == 1


def test_aec_recovers_after_a_rejected_action():
    aec = cabletow_v0.env(scenario="open_field")
    aec.reset(seed=0)
    s0 = aec.state().copy()
    first = aec.agent_selection
    with pytest.raises(ValueError, match="robot_0.*NaN"):
        aec.step(np.array([np.nan, 0.0, 0.0], dtype=np.float32))
    assert aec.agent_selection == first  # the turn did not advance
    np.testing.assert_array_equal(aec.state(), s0)
    for _ in range(3):  # a full round of valid actions now steps the world
        aec.step(np.zeros(3, dtype=np.float32))
    assert aec.unwrapped.episode_metrics()["steps"] == 1
    # a bad action by the last agent of a round is refused the same way
    aec.step(np.zeros(3, dtype=np.float32))
    aec.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="robot_2"):
        aec.step("fast")
    aec.step(np.zeros(3, dtype=np.float32))
    assert aec.unwrapped.episode_metrics()["steps"] == 2


def test_space_queries_do_not_keep_envs_alive():
    refs = []
    for _ in range(5):
        e = cabletow_v0.parallel_env(scenario="open_field")
        e.observation_space("robot_0")
        e.action_space("robot_1")
        refs.append(weakref.ref(e))
        del e
    gc.collect()
    assert [r() for r in refs] == [None] * 5


def test_space_of_unknown_agent_names_the_agents():
    e = cabletow_v0.parallel_env(scenario="open_field")
    assert e.action_space("robot_0") is e.action_space("robot_0")
    with pytest.raises(ValueError, match="unknown agent 'robot_9'; agents: robot_0, robot_1, robot_2"):
        e.action_space("robot_9")


@pytest.mark.parametrize("call", ["episode_metrics", "lidar_points", "state", "snapshot"])
def test_calls_before_reset_say_call_reset_first(call):
    e = cabletow_v0.parallel_env(scenario="open_field")
    with pytest.raises(RuntimeError, match=r"before the first reset\(\); call reset\(\) first"):
        getattr(e, call)()


def test_step_before_reset_is_not_called_a_finished_episode():
    e = cabletow_v0.parallel_env(scenario="open_field")
    with pytest.raises(RuntimeError, match="before the first reset") as ei:
        e.step({"robot_0": np.zeros(3)})
    assert "finished" not in str(ei.value)


def test_lidar_mapping_points_to_lidar_config():
    with pytest.raises(ValueError, match=r"lidar_config=\{'rays': 32\}"):
        cabletow_v0.parallel_env(lidar={"rays": 32})


def test_mistyped_keyword_gets_a_suggestion():
    with pytest.raises(TypeError, match=r"unknown keyword argument 'n_robot' \(did you mean 'n_robots'\?\)"):
        cabletow_v0.parallel_env(n_robot=3)
    with pytest.raises(ConfigError, match=r"'lidar_cfg' \(did you mean 'lidar_config'\?\)"):
        cabletow_v0.parallel_env(lidar_cfg={"rays": 8})


SCEN = {"name": "mine", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 6, "y": 0}, "obstacles": [{"box": {"center": [3, 1.5], "size": [0.5, 0.5]}}]}


def test_pickle_keeps_the_scenario_by_content(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with open("mine.yaml", "w") as f:
        yaml.safe_dump(SCEN, f)
    e = cabletow_v0.parallel_env(scenario="mine.yaml")  # a relative path
    e.reset(seed=3)
    for _ in range(4):
        e.step(zeros(e))
    blob = pickle.dumps(e)
    # the file is edited (obstacle moved) and the process is elsewhere: the copy keeps the original world
    with open("mine.yaml", "w") as f:
        yaml.safe_dump(dict(SCEN, obstacles=[{"box": {"center": [3, -1.5], "size": [0.5, 0.5]}}]), f)
    other = tmp_path / "elsewhere"
    other.mkdir()
    os.chdir(other)
    e2 = pickle.loads(blob)
    np.testing.assert_array_equal(e2.snapshot().obstacles[0], e.snapshot().obstacles[0])
    assert e2.snapshot().obstacles[0][:, 1].min() == pytest.approx(1.25)  # the box spans y 1.25..1.75
    np.testing.assert_array_equal(e2.state(), e.state())
