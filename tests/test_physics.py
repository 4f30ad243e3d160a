"""Physics against numbers derived by hand (see cabletow_env/params.py for the arithmetic)."""

import math

import numpy as np
import pytest

from cabletow_env import cabletow_v0
from cabletow_env.params import G, PhysicalParams, LoadParams
from cabletow_env.physics import World
from baselines.scripted import ScriptedPolicy


def _load_only_world(mass: float) -> World:
    params = PhysicalParams(load=LoadParams(mass=mass), n_robots=1)
    w = World(params, (-20, -20, 20, 20), [], (0.0, 0.0, 0.0), np.array([[5.0, 0.0, 0.0]]))
    w.space.remove(w.cables[0])  # the load alone on the ground
    return w


@pytest.mark.parametrize("mass", [1.0, 5.0])
def test_tangential_friction_threshold(mass):
    mu = LoadParams().mu_tan
    f_slide = mu * mass * G
    for factor, moves in ((0.9, False), (1.2, True)):
        w = _load_only_world(mass)
        t_end = 1.0
        steps = int(round(t_end / w.dt))
        for _ in range(steps):
            w.load.apply_force_at_local_point((factor * f_slide, 0.0), (0.0, 0.0))
            w.space.step(w.dt)
        x = w.load.position.x
        if not moves:
            assert abs(x) < 1e-6
        else:
            a = (factor * f_slide - f_slide) / mass  # Newton with kinetic friction mu m g
            assert x == pytest.approx(0.5 * a * t_end**2, rel=0.03)


def test_torsional_friction_threshold():
    lp = LoadParams(mass=5.0)
    tau = lp.mu_tor * lp.mass * G
    for factor, spins in ((0.9, False), (1.5, True)):
        w = _load_only_world(5.0)
        for _ in range(200):
            w.load.torque = factor * tau
            w.space.step(w.dt)
        ang = w.load.angle
        if not spins:
            assert abs(ang) < 1e-6
        else:
            alpha = (factor - 1.0) * tau / lp.moment
            assert ang == pytest.approx(0.5 * alpha * (200 * w.dt) ** 2, rel=0.03)


def _run(env, policy_or_action, steps):
    obs, _ = env.reset(seed=0)
    if hasattr(policy_or_action, "act"):
        policy_or_action.reset(env, 0)
    for _ in range(steps):
        if hasattr(policy_or_action, "act"):
            a = policy_or_action.act(obs)
        else:
            a = {ag: np.asarray(policy_or_action, dtype=np.float32) for ag in env.agents}
        obs, *_ = env.step(a)
    return env.snapshot()


def test_stall_tension_equals_traction_limit():
    # One robot pulls the heavy load, which cannot move (14 N < 24.5 N): the robot stalls and the
    # cable carries exactly the stall traction f_stall = 14 N; after the cable has snapped taut
    # (which may jolt the load by a few centimetres) the load stays put.
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=1, load="heavy", lidar=False)
    _run(env, [1.0, 0.0, 0.0], 30)
    moved = env.episode_metrics()["load_path_length_m"]
    for _ in range(30):
        env.step({"robot_0": np.array([1.0, 0.0, 0.0], dtype=np.float32)})
    snap = env.snapshot()
    assert snap.cables[0].taut
    assert snap.cables[0].tension == pytest.approx(snap.params.robot.f_stall, rel=0.01)
    assert env.episode_metrics()["load_path_length_m"] - moved < 1e-6


def test_zero_tension_when_slack():
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, lidar=False)
    snap = _run(env, [0.0, 0.0, 0.0], 20)  # robots start at 0.92..0.98 l0 and stand still
    for c in snap.cables:
        assert not c.taut
        assert c.tension == 0.0
        assert 0.92 * snap.params.cable.length - 1e-6 <= c.length <= 0.98 * snap.params.cable.length + 1e-6


def test_premise_one_robot_cannot_move_heavy_load():
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=1, load="heavy", lidar=False)
    policy = ScriptedPolicy()
    _run(env, policy, 40)  # the cable is taut after 2 s
    moved = env.episode_metrics()["load_path_length_m"]
    for _ in range(160):  # 8 more seconds of full pulling
        env.step(policy.act({"robot_0": None}))
    assert env.episode_metrics()["load_path_length_m"] - moved < 1e-3


def test_premise_two_robots_move_heavy_load_slowly():
    # The paper's narrow gap: with one cable slack the other two keep the heavy load moving.
    # 2 * 14 * (1 - v/1.2) = 0.5 * 5 * 9.81  ->  v = 1.2 * (1 - 24.525/28) = 0.149 m/s
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=2, load="heavy", lidar=False, max_cycles=1000)
    snap = _run(env, ScriptedPolicy(fan_deg=0.0), 300)  # both cables parallel, pulling at the goal
    assert snap.load.x > 1.0
    assert snap.load.vx == pytest.approx(0.149, rel=0.1)
    total = sum(c.tension for c in snap.cables)
    assert total == pytest.approx(0.5 * 5 * G, rel=0.1)


def test_premise_three_robots_move_heavy_load_at_derived_speed():
    # 3 * 14 * (1 - v/1.2) = 0.5 * 5 * 9.81  ->  v = 0.499 m/s, each cable carrying 24.525/3 = 8.18 N
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, load="heavy", lidar=False, max_cycles=1000)
    snap = _run(env, ScriptedPolicy(fan_deg=0.0), 200)  # all cables parallel
    assert snap.load.x > 1.0
    assert snap.load.vx == pytest.approx(0.499, rel=0.12)
    total = sum(c.tension for c in snap.cables)
    assert total == pytest.approx(0.5 * 5 * G, rel=0.1)


def test_premise_one_robot_moves_nominal_load_slowly():
    # 14 * (1 - v/1.2) = 0.5 * 1 * 9.81  ->  v = 0.780 m/s, below the 1 m/s command and below the
    # three-robot team, which tows the nominal load at the full commanded speed
    one = cabletow_v0.parallel_env(scenario="open_field", n_robots=1, load="nominal", lidar=False)
    # the approach is exponential with time constant (12 + 1) kg * 1.2 m/s / 14 N = 1.11 s: after 8 s
    # the speed is at its steady value
    s1 = _run(one, [1.0, 0.0, 0.0], 160)
    assert s1.load.vx == pytest.approx(0.780, rel=0.04)
    three = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, load="nominal", lidar=False)
    # the side cables swing forward and go taut only after a few seconds, and near the command the surplus
    # force is small (42 * (1 - 0.9/1.2) - 4.9 = 5.6 N on 37 kg), so this takes 6.5 s (the goal is at 6.5 m)
    s3 = _run(three, ScriptedPolicy(pull_margin=1.0, slow_radius=1e-3, fan_deg=0.0), 130)
    assert s3.load.vx > 0.9


def test_cable_never_overstretched_under_random_and_snapping_motion():
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, load="heavy", lidar=False, max_cycles=400)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    worst = 0.0
    while env.agents:
        # full-speed reversals snap the cables taut again and again
        a = {ag: (np.sign(rng.uniform(-1, 1, 3)) * 1.0).astype(np.float32) for ag in env.agents}
        obs, r, te, tr, infos = env.step(a)
        worst = max(worst, max(i["cable_length"] for i in infos.values()) - 1.0)
    tol = env.params.cable.overstretch_tolerance
    assert worst <= tol
    assert env.episode_metrics()["max_overstretch_m"] <= tol


def test_clearance_against_hand_geometry():
    from cabletow_env.geometry import Clearance

    box = np.array([[3.0, -1.0], [4.0, -1.0], [4.0, 1.0], [3.0, 1.0]])
    cl = Clearance([box], [(0.25, 0.25)])
    # an axis-aligned 0.5 m box centred at x = 2: its right face at 2.25 is 0.75 m from the obstacle
    assert cl.team(np.array([[2.0, 0.0, 0.0]])) == pytest.approx(0.75)
    # rotated 45 degrees: its corner reaches 2 + 0.25*sqrt(2)
    assert cl.team(np.array([[2.0, 0.0, np.pi / 4]])) == pytest.approx(1.0 - 0.25 * np.sqrt(2))
    # diagonal to the obstacle's corner (3, 1) from the box corner (2.25, 1.75 - ...) : pure corner-corner
    assert cl.team(np.array([[2.0, 2.0, 0.0]])) == pytest.approx(np.hypot(0.75, 0.75))
