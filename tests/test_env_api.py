"""PettingZoo, Gymnasium and SB3 API conformance for every scenario and team size."""

import pickle
import types
import warnings
from functools import partial

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test, seed_test, state_test

from cabletow_env import cabletow_v0
from cabletow_env.scenarios import scenario_names

SCENARIOS = scenario_names()
SIZES = [1, 2, 3, 6, 12]
CASES = [(s, n) for s in SCENARIOS for n in SIZES]


def test_scenarios_are_the_documented_six():
    assert set(SCENARIOS) == {"open_field", "narrow_gap", "diagonal_gap", "cluttered", "scaling_gap", "random"}


@pytest.mark.parametrize("scenario,n", CASES)
def test_pettingzoo_api(scenario, n):
    kw = dict(scenario=scenario, n_robots=n, max_cycles=40)
    parallel_api_test(cabletow_v0.parallel_env(**kw), num_cycles=40)
    api_test(cabletow_v0.env(**kw), num_cycles=40)
    seed_test(partial(cabletow_v0.env, **kw), num_cycles=20)
    state_test(cabletow_v0.env(**kw), cabletow_v0.parallel_env(**kw))


@pytest.mark.parametrize("scenario,n", CASES)
def test_max_cycles(scenario, n):
    mod = types.SimpleNamespace(parallel_env=partial(cabletow_v0.parallel_env, scenario=scenario, n_robots=n),
                                env=partial(cabletow_v0.env, scenario=scenario, n_robots=n))
    max_cycles_test(mod)


@pytest.mark.parametrize("scenario,n", [(s, n) for s in SCENARIOS for n in (1, 3, 12)])
def test_render(scenario, n):
    render_test(partial(cabletow_v0.env, scenario=scenario, n_robots=n, max_cycles=10))


@pytest.mark.parametrize("scenario,n", CASES)
def test_gymnasium_and_sb3_check_env_on_joint_action_view(scenario, n):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    from cabletow_env.joint_action import JointActionEnv

    env = JointActionEnv(scenario=scenario, n_robots=n, max_cycles=30)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check(env, skip_render_check=True)
        sb3_check(env, warn=False)


def test_gymnasium_registry_id():
    import gymnasium

    import cabletow_env  # noqa: F401

    env = gymnasium.make("cabletow/CableTowCentralized-v0", scenario="open_field", n_robots=2)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32


def test_pettingzoo_registry_id():
    import pettingzoo

    import cabletow_env  # noqa: F401

    env = pettingzoo.make("parallel", "cabletow/CableTow-v0", scenario="cluttered", n_robots=3)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"robot_0", "robot_1", "robot_2"}


@pytest.mark.parametrize("scenario,n", CASES)
def test_pickle_round_trip(scenario, n):
    env = cabletow_v0.parallel_env(scenario=scenario, n_robots=n, max_cycles=50)
    fresh = pickle.loads(pickle.dumps(env))  # before reset: same configuration
    assert fresh.possible_agents == env.possible_agents and fresh.world is None
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(7):
        env.step({a: rng.uniform(-1.5, 1.5, 3).astype(np.float32) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))  # mid-episode: the copy continues where the original is
    np.testing.assert_array_equal(clone.state(), env.state())
    assert clone.episode_metrics() == env.episode_metrics()
    for _ in range(5):
        act = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}
        o1, r1, *_ = env.step(act)
        o2, r2, *_ = clone.step(act)
        assert r1 == r2
        for a in env.agents:
            np.testing.assert_array_equal(o1[a], o2[a])


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_spaces_exact_and_observations_inside(scenario):
    env = cabletow_v0.parallel_env(scenario=scenario, n_robots=3, max_cycles=100)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        for a, o in obs.items():
            sp = env.observation_space(a)
            assert sp.dtype == np.float32 and np.all(np.isfinite(sp.low)) and np.all(np.isfinite(sp.high))
            assert o.dtype == np.float32 and sp.contains(o), (a, o)
        if not env.agents:
            break
        obs, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    assert env.observation_space("robot_0") is env.observation_space("robot_0")  # cached per agent
    st = env.state()
    assert env.state_space.contains(st)


def test_no_pygame_without_render_mode():
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from cabletow_env import cabletow_v0\n"
            "e = cabletow_v0.parallel_env(scenario='cluttered')\n"
            "e.reset(seed=0)\n"
            "e.step({a: np.zeros(3, np.float32) for a in e.agents})\n"
            "print('pygame' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_rgb_array_frame():
    env = cabletow_v0.parallel_env(scenario="narrow_gap", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_teammate_block_independent_of_team_size():
    sizes = {cabletow_v0.parallel_env(scenario="open_field", n_robots=n).observation_space("robot_0").shape
             for n in (1, 2, 3, 6, 12)}
    assert len(sizes) == 1


def test_global_state_of_a_placed_world_by_hand():
    """env.state() (the layout of its docstring) of one robot behind a load at (1, 2) turned 90 deg, goal (6, 0):
    the attachment (0.25, 0) of the 0.5 m box is at (1, 2.25), the robot 0.98 m further along +y at (1, 3.23)
    facing +y; the cable is 0.98 l0 long, at angle 0, slack (below taut_on 0.995), tension 0. After 45 of the
    placed scene's steps the elapsed fraction is 45 / max_cycles. Every velocity is set by hand."""
    from placed import placed_env, teleport

    env = placed_env(n=1, start=(1.0, 2.0, 90.0), goal=(6.0, 0.0), max_cycles=90)
    env.reset(seed=0)
    want = np.array([1.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0,      # load: x, y, cos, sin, vx, vy, omega
                     1.0, 3.23, 0.0, 1.0, 0.0, 0.0, 0.0,     # robot_0
                     0.98, 0.0, 0.0, 0.0,                    # cable: l / l0, angle, tension / 200, taut
                     6.0, 0.0, 0.0])                         # goal, elapsed fraction
    np.testing.assert_allclose(env.state(), want, atol=1e-5)
    # the load kicked at 2 m/s towards the robot (its cable goes slacker) slows by the ground friction alone,
    # mu g dt = 0.5 * 9.81 * 0.05 = 0.245 m/s in one policy step, so state() shows vy = 1.755 m/s, vx = 0; the
    # elapsed fraction counts the steps
    zero = {"robot_0": np.zeros(3, np.float32)}
    for _ in range(44):
        env.step(zero)
    teleport(env, "load", x=1.0, y=2.0, theta=np.pi / 2, vx=0.0, vy=2.0)
    env.step(zero)
    st = env.state()
    assert st[-1] == pytest.approx(45 / 90)
    np.testing.assert_allclose(st[18:20], [6.0, 0.0])
    np.testing.assert_allclose(st[4:6], [0.0, 2.0 - 0.5 * 9.81 * 0.05], atol=2e-3)


def test_the_joint_action_goes_to_the_robots_three_values_each_in_agent_order():
    """The single-agent view's action is [robot_0 (sagittal, lateral, yaw), robot_1 (...), ...]: stepped with distinct
    commands per robot, it gives bit for bit the observations and reward of parallel_env stepped with the same
    commands as a dict (a component-major reading would hand robot_0 the sagittal commands of all robots)."""
    from cabletow_env.joint_action import JointActionEnv

    joint = JointActionEnv(scenario="cluttered", n_robots=3)
    par = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
    obs_j, _ = joint.reset(seed=4)
    obs_p, _ = par.reset(seed=4)
    cmds = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.5], [-0.5, 0.5, -1.0]], np.float32)
    for _ in range(10):
        obs_j, r_j, *_ = joint.step(cmds.reshape(-1))
        obs_p, r_p, *_ = par.step({a: cmds[i] for i, a in enumerate(par.possible_agents)})
        np.testing.assert_array_equal(obs_j, np.concatenate([obs_p[a] for a in par.possible_agents]))
        assert r_j == r_p["robot_0"]


@pytest.mark.parametrize("goal_x, max_cycles, terminated, truncated", [(0.1, 50, True, False), (6.0, 3, False, True)])
def test_the_joint_action_env_reports_success_as_termination_and_the_time_limit_as_truncation(
        goal_x, max_cycles, terminated, truncated):
    """The load starts 0.1 m from the goal (tolerance 0.3 m): the first step ends the episode at the goal,
    terminated and not truncated.  With the goal 6 m away and max_cycles 3, the third step is truncated, not
    terminated."""
    from cabletow_env.joint_action import JointActionEnv

    sc = {"name": "t", "bounds": [-5, -5, 10, 5], "start": {"x": 0, "y": 0, "theta": 0},
          "goal": {"x": goal_x, "y": 0.0, "tolerance": 0.3}, "start_noise": {"xy": 0, "theta": 0, "cable": [0.98, 0.98]},
          "obstacles": []}
    joint = JointActionEnv(scenario=sc, n_robots=2, max_cycles=max_cycles)
    joint.reset(seed=0)
    steps = 1 if terminated else max_cycles
    for k in range(steps):
        _, _, term, trunc, info = joint.step(np.zeros(6, np.float32))
        assert (term, trunc) == ((terminated, truncated) if k == steps - 1 else (False, False))
    assert info["episode_metrics"]["success"] is terminated


def test_reset_with_a_seed_seeds_robot_i_spaces_with_the_seed_plus_i():
    """reset(seed=7) seeds robot_i's action and observation spaces with 7 + i: a sampled action of robot_i is
    the first sample of a fresh Box(-1, 1, (3,)) seeded with 7 + i, so robots sampling their own spaces do not
    all draw the same action (with one seed for every space, robot_0 and robot_1 would sample equal actions),
    and a second reset(seed=7) draws the same actions again."""
    from gymnasium import spaces

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, lidar=False)
    for _ in range(2):
        env.reset(seed=7)
        drawn = [env.action_space(a).sample() for a in env.possible_agents]
        for i, a in enumerate(env.possible_agents):
            ref = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
            ref.seed(7 + i)
            np.testing.assert_array_equal(drawn[i], ref.sample(), err_msg=a)
            obs_ref = spaces.Box(env.observation_space(a).low, env.observation_space(a).high, dtype=np.float32)
            obs_ref.seed(7 + i)
            np.testing.assert_array_equal(env.observation_space(a).sample(), obs_ref.sample(), err_msg=a)
        assert not np.array_equal(drawn[0], drawn[1])


def test_the_snapshot_time_counts_policy_steps():
    """The planners' clock: after 7 policy steps of 0.05 s (10 physics substeps of 0.005 s each) the snapshot says
    step 7 and time 7 x 0.05 = 0.35 s, not 7 x 0.005 = 0.035 s; with policy_dt = 0.1 it says 0.7 s.  At reset: 0."""
    for dt, t7 in ((0.05, 0.35), (0.1, 0.7)):
        env = cabletow_v0.parallel_env(scenario="open_field", n_robots=2, lidar=False, physics={"policy_dt": dt})
        env.reset(seed=0)
        snap = env.unwrapped.snapshot()
        assert (snap.step, snap.time) == (0, 0.0)
        for _ in range(7):
            env.step({a: np.zeros(3, np.float32) for a in env.agents})
        snap = env.unwrapped.snapshot()
        assert snap.step == 7 and snap.time == pytest.approx(t7, abs=1e-12)


def test_lidar_points_are_the_hits_inside_the_range_in_the_world_frame():
    """One robot at (1.23, 0) facing +x (placed world: load at the origin, bounds x -5 .. 10, y -5 .. 5, walls'
    inner faces 0.05 m inside them), four rays at 0, 90, 180 and 270 degrees: ahead the wall is 9.95 - 1.23 = 8.72 m
    away, beyond the 6 m range, so that ray hits nothing and gives no point; left and right the walls at
    y = +-4.95 give (1.23, 4.95) and (1.23, -4.95); behind, the load's front face x = 0.25 gives (0.25, 0)."""
    from placed import placed_env

    env = placed_env(n=1, lidar=4)
    env.reset(seed=0)
    np.testing.assert_allclose(env.unwrapped._lidar_ranges, [[6.0, 4.95, 0.98, 4.95]], atol=1e-6)
    (pts,) = env.unwrapped.lidar_points()
    np.testing.assert_allclose(pts, [[1.23, 4.95], [0.25, 0.0], [1.23, -4.95]], atol=1e-6)
