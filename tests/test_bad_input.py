"""Every bad input gets a clear ValueError that names what is wrong, and loses nothing."""

import numpy as np
import pytest

from cabletow_env import cabletow_v0
from cabletow_env.config import ConfigError
from cabletow_env.policy import make_policy


@pytest.fixture
def env():
    e = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
    e.reset(seed=0)
    return e


def good(env):
    return {a: np.zeros(3, dtype=np.float32) for a in env.agents}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_agent_and_loses_nothing(env, bad):
    before = env.state().copy()
    acts = good(env)
    acts["robot_1"] = np.array([0.0, bad, 0.0], dtype=np.float32)
    with pytest.raises(ValueError, match="robot_1.*NaN or inf"):
        env.step(acts)
    np.testing.assert_array_equal(env.state(), before)
    assert env.episode_metrics()["steps"] == 0
    env.step(good(env))  # the env goes on
    assert env.episode_metrics()["steps"] == 1


def test_unknown_agent(env):
    acts = good(env)
    acts["robot_7"] = np.zeros(3, dtype=np.float32)
    with pytest.raises(ValueError, match="unknown agent.*robot_7"):
        env.step(acts)


def test_missing_agent(env):
    acts = good(env)
    del acts["robot_2"]
    with pytest.raises(ValueError, match="missing action.*robot_2"):
        env.step(acts)


@pytest.mark.parametrize("shape", [(2,), (3, 1), (4,), ()])
def test_wrong_shape(env, shape):
    acts = good(env)
    acts["robot_0"] = np.zeros(shape, dtype=np.float32)
    with pytest.raises(ValueError, match=r"robot_0 must have shape \(3,\)"):
        env.step(acts)


def test_out_of_range_actions_are_clipped(env):
    big = {a: np.array([50.0, 0.0, 0.0], dtype=np.float32) for a in env.agents}
    one = {a: np.array([1.0, 0.0, 0.0], dtype=np.float32) for a in env.agents}
    o1, *_ = env.step(big)
    e2 = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
    e2.reset(seed=0)
    o2, *_ = e2.step(one)
    for a in o1:
        np.testing.assert_array_equal(o1[a], o2[a])


def test_misspelled_config_key_is_named_with_suggestion():
    with pytest.raises(ConfigError, match=r"unknown key 'cabel'.*did you mean 'cable'"):
        cabletow_v0.parallel_env(physics={"cabel": {"length": 1.2}})
    with pytest.raises(ConfigError, match=r"physics.cable: unknown key 'lenght'"):
        cabletow_v0.parallel_env(physics={"cable": {"lenght": 1.2}})
    with pytest.raises(ConfigError, match=r"reward: unknown key"):
        cabletow_v0.parallel_env(reward={"sucess": 1.0})


def test_unknown_keyword_argument_rejected():
    with pytest.raises(TypeError, match="n_robot"):
        cabletow_v0.parallel_env(n_robot=3)


@pytest.mark.parametrize("physics,match", [
    ({"load_presets": {"nominal": {"mass": 0.0}}}, "mass: must be positive"),
    ({"load_presets": {"nominal": {"mass": -1.0}}}, "mass: must be positive"),
    ({"cable": {"length": 0.0}}, "length: must be positive"),
    ({"cable": {"length": -2.0}}, "length: must be positive"),
    ({"robot": {"mass": 0}}, "robot.mass: must be positive"),
    ({"substeps": 0}, "substeps"),
    ({"cable": {"length": "long"}}, "expected a number"),
])
def test_impossible_physics(physics, match):
    with pytest.raises(ValueError, match=match):
        cabletow_v0.parallel_env(physics=physics)


@pytest.mark.parametrize("n", [0, 13, -1, 2.5, True])
def test_team_size_out_of_range(n):
    with pytest.raises(ValueError, match="n_robots must be an integer from 1 to 12"):
        cabletow_v0.parallel_env(n_robots=n)


def test_unknown_scenario_lists_allowed():
    with pytest.raises(ValueError, match=r"unknown scenario 'narow_gap'; allowed: .*narrow_gap"):
        cabletow_v0.parallel_env(scenario="narow_gap")


def test_unknown_load_preset():
    with pytest.raises(ValueError, match=r"unknown load preset 'medium'; allowed: heavy, nominal"):
        cabletow_v0.parallel_env(load="medium")


def test_bad_render_mode():
    with pytest.raises(ValueError, match="render_mode='video' is not supported"):
        cabletow_v0.parallel_env(render_mode="video")


BASE = {"name": "t", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 6, "y": 0}}


def test_start_pose_in_collision():
    sc = dict(BASE, obstacles=[{"box": {"center": [1.2, 0.0], "size": [0.5, 0.5]}}])
    env = cabletow_v0.parallel_env(scenario=sc)
    with pytest.raises(ValueError, match=r"start pose in collision \(robot_1"):
        env.reset(seed=0)


@pytest.mark.parametrize("change,match", [
    ({"colour": "red"}, r"unknown key\(s\) colour"),
    ({"goal": {"x": 50, "y": 0}}, "outside the bounds"),
    ({"n_robots": 20}, "n_robots: must be an integer from 1 to 12"),
    ({"obstacles": [{"polygon": [[0, 0], [1, 0], [1, 1], [0.9, 0.2]]}]}, "not convex"),
    ({"obstacles": [{"circle": 1}]}, r"expected \{box"),
    ({"obstacles": [{"box": {"center": [4, 0], "size": [0, 1]}}]}, "must be positive"),
    ({"bounds": [0, 0, -1, 5]}, "xmax > xmin"),
    ({"goal": {"x": 4, "y": 0, "tolerance": 0}}, "tolerance: must be positive"),
])
def test_bad_scenario_file(change, match, tmp_path):
    import yaml

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(dict(BASE, **change)))
    with pytest.raises(ValueError, match=match):
        cabletow_v0.parallel_env(scenario=str(p))


def test_scenario_yaml_path_loads(tmp_path):
    import yaml

    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump(dict(BASE, obstacles=[{"box": {"center": [3, 1], "size": [0.5, 0.5], "angle": 30}}])))
    env = cabletow_v0.parallel_env(scenario=str(p))
    env.reset(seed=0)
    assert len(env.snapshot().obstacles) == 1


def test_unknown_policy_name():
    with pytest.raises(ValueError, match="unknown policy 'greedy'; allowed: best, detour:SPEC, expert, expert:PATH, ppo:PATH, random, rllib:PATH, "
                                         "safe:SPEC, scripted, shield:SPEC, "):
        make_policy("greedy")


def test_step_after_end_and_state_before_reset():
    env = cabletow_v0.parallel_env(max_cycles=1)
    with pytest.raises(RuntimeError, match="reset"):
        env.state()
    env.reset(seed=0)
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_physics_blowup_ends_episode_with_reason():
    env = cabletow_v0.parallel_env(scenario="open_field")
    env.reset(seed=0)
    env.world.load.velocity = (float("nan"), 0.0)  # a broken simulation state
    obs, r, term, trunc, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(term.values())
    assert infos["robot_0"]["end_reason"].startswith("blowup: non-finite")
    assert all(np.all(np.isfinite(o)) for o in obs.values())
    assert env.agents == []


def test_deep_penetration_is_a_blowup():
    env = cabletow_v0.parallel_env(scenario="cluttered")
    env.reset(seed=0)
    # teleport robot 0 deep into the first obstacle (centre (3, -1.6), 0.8 m box)
    env.world.robots[0].position = (3.0, -1.55)
    infos = {}
    for _ in range(3):
        if not env.agents:
            break
        _, _, term, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert "blowup: contact penetration" in infos["robot_0"]["end_reason"]


def test_optional_termination_on_collision():
    env = cabletow_v0.parallel_env(scenario="cluttered", termination={"on_collision": True})
    env.reset(seed=0)
    # robot 0 just touching the first obstacle's left face (obstacle spans x 2.6..3.4, y -2.0..-1.2)
    env.world.robots[0].position = (2.6 - 0.24, -1.6)
    env.world.robots[0].angle = 0.0
    _, _, term, trunc, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(term.values()) and not any(trunc.values())
    assert infos["robot_0"]["end_reason"] == "collision"
    assert infos["robot_0"]["episode"]["collisions_by_kind"]["robot_obstacle"] >= 1
