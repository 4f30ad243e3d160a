"""Episode metrics and events from placed worlds: each collision kind, cable crossings, effort, maximum
tension, the taut/slack hysteresis and the blow-up reasons.

Geometry used throughout (``placed_env`` defaults): the load, 0.5 x 0.5 m, at the origin facing +x; one robot
(0.5 x 0.3 m) on the front cable, whose attachment is (0.25, 0), at 0.25 + f l0 facing +x.
"""

import math

import numpy as np
import pytest
from placed import box, placed_env, teleport, zero

FWD, BACK = np.array([1.0, 0.0, 0.0], np.float32), np.array([-1.0, 0.0, 0.0], np.float32)
LEFT = np.array([0.0, 1.0, 0.0], np.float32)


def _kinds(env):
    return env.episode_metrics()["collisions_by_kind"]


def _only(kinds, kind):
    """``kind`` happened, and no other kind did."""
    assert kinds[kind] >= 1, kinds
    assert all(v == 0 for k, v in kinds.items() if k != kind), kinds


def test_robot_obstacle_collision():
    """Robot centre at 0.95 (cable 0.7 l0, slack), its nose at 1.2; the box starts at x = 1.3."""
    env = placed_env(n=1, cable=0.7, obstacles=[box((1.5, 0.0), (0.4, 2.0))])
    env.reset(seed=0)
    flagged = False
    for _ in range(20):
        flagged |= env.step({"robot_0": FWD})[4]["robot_0"]["collision"]
    _only(_kinds(env), "robot_obstacle")
    assert flagged


def test_load_obstacle_collision():
    """A box 0.1 m above the load (y 0.35 .. 0.75); the load kicked at 2 m/s towards it gets there in about
    0.05 s, with its cable still slack (att (0.25, 0.1) to the robot (1.23, 0) is 0.985 m).  No robot is
    flagged: the contact is the load's."""
    env = placed_env(n=1, cable=0.98, obstacles=[box((0.0, 0.55), (1.0, 0.4))])
    env.reset(seed=0)
    teleport(env, "load", vy=2.0)
    flagged = False
    for _ in range(5):
        flagged |= env.step(zero(env))[4]["robot_0"]["collision"]
    _only(_kinds(env), "load_obstacle")
    assert not flagged


def test_robot_load_collision():
    """The robot backs up from 0.73 m in front of the load's face (cable going slack) into it."""
    env = placed_env(n=1, cable=0.98)
    env.reset(seed=0)
    flagged = False
    for _ in range(40):
        flagged |= env.step({"robot_0": BACK})[4]["robot_0"]["collision"]
    _only(_kinds(env), "robot_load")
    assert flagged


def test_robot_robot_collision():
    """Two robots on a 3 m cable at half length: robot 0 at (0, -1.75) facing -y.  Robot 1 is moved beside it,
    to (0.4, -1.75) facing -y (its cable, from (0, 0.25), is 2.04 m: slack), 0.1 m away; robot 0 steps to its
    left, which is +x."""
    env = placed_env(n=2, cable=0.5, physics={"cable": {"length": 3.0}})
    env.reset(seed=0)
    teleport(env, 1, x=0.4, y=-1.75, theta=-math.pi / 2)
    flags = np.zeros(2, bool)
    for _ in range(20):
        info = env.step({"robot_0": LEFT, "robot_1": zero(env)["robot_1"]})[4]
        flags |= [info["robot_0"]["collision"], info["robot_1"]["collision"]]
    _only(_kinds(env), "robot_robot")
    assert flags.all()  # both robots are flagged
    # one contact begins (robot 0 steps into robot 1 and stays against it): one event per robot it involves
    assert env.episode_metrics()["collisions"] == 2


def test_no_collision_when_nothing_touches():
    env = placed_env(n=3, cable=0.9, obstacles=[box((4.0, 0.0), (0.4, 2.0))])
    env.reset(seed=0)
    for _ in range(10):
        env.step(zero(env))
    assert env.episode_metrics()["collisions"] == 0


def test_cable_crossing_is_counted_when_it_begins():
    """An obstacle x 0.5 .. 0.7, y 0.1 .. 0.5 just above the cable (along y = 0).  The robot moved to 30 deg
    and 0.9 m from the attachment, (1.029, 0.45): the cable passes y = 0.144 at x = 0.5, inside the box."""
    env = placed_env(n=1, cable=0.98, obstacles=[box((0.6, 0.3), (0.2, 0.4))])
    env.reset(seed=0)
    info = env.step(zero(env))[4]
    assert not info["robot_0"]["cable_crosses_obstacle"]
    up = (0.25 + 0.9 * math.cos(math.pi / 6), 0.9 * math.sin(math.pi / 6))
    for k in (1, 2):
        teleport(env, 0, x=up[0], y=up[1])
        info = env.step(zero(env))[4]
        assert info["robot_0"]["cable_crosses_obstacle"]
        env.step(zero(env))  # still crossing: not a new crossing
        assert env.episode_metrics()["cable_crossings"] == k
        teleport(env, 0, x=1.23, y=0.0)
        assert not env.step(zero(env))[4]["robot_0"]["cable_crosses_obstacle"]
    assert env.episode_metrics()["collisions"] == 0  # the cable passes through; the bodies touch nothing


def test_effort_and_max_tension_of_a_stalled_robot():
    """The robot starts at l0 (taut) and pulls the heavy load (14 N < 24.5 N): it stalls at zero speed, its drive
    at the full stall traction 14 N, so every step adds 14 N x 0.05 s = 0.7 N s, and the cable carries 14 N."""
    env = placed_env(n=1, cable=1.0, load="heavy")
    env.reset(seed=0)
    for _ in range(10):
        env.step({"robot_0": FWD})
    m = env.episode_metrics()
    assert m["effort_ns"] == pytest.approx(10 * 0.7, rel=0.01)
    assert m["max_tension_n"] == pytest.approx(14.0, rel=0.02)
    assert m["load_path_length_m"] < 1e-4  # solver jitter only


def test_no_effort_and_no_tension_at_rest():
    env = placed_env(n=3, cable=0.9)
    env.reset(seed=0)
    for _ in range(10):
        env.step(zero(env))
    m = env.episode_metrics()
    assert m["effort_ns"] == 0.0 and m["max_tension_n"] == 0.0 and m["max_overstretch_m"] == 0.0


def test_path_length_of_a_kicked_load():
    """Kicked at 2 m/s it slides 2^2 / (2 x 0.5 x 9.81) = 0.408 m before friction stops it."""
    env = placed_env(n=1, cable=0.5, goal=(0.0, 4.0))
    env.reset(seed=0)
    teleport(env, "load", vy=2.0)
    for _ in range(10):
        env.step(zero(env))
    assert env.episode_metrics()["load_path_length_m"] == pytest.approx(0.408, rel=0.03)


def test_taut_flag_hysteresis():
    """taut_on 0.995, slack_off 0.98 (configs/defaults.yaml).  A cable at 0.985 l0, between the two, keeps the
    flag it had: slack when it came from 0.99 (never taut), taut when it came from l0."""
    env = placed_env(n=1, cable=0.99)
    obs, infos = env.reset(seed=0)
    taut_idx = env.layout.index("taut")

    def at(length):
        teleport(env, 0, x=0.25 + length, y=0.0)
        o, _, _, _, info = env.step(zero(env))
        assert bool(o["robot_0"][taut_idx]) == info["robot_0"]["taut"]
        return info["robot_0"]["taut"], env.episode_metrics()["slack_taut_switches"]

    assert not infos["robot_0"]["taut"]  # 0.99 < taut_on at reset
    assert at(0.99) == (False, 0)
    assert at(0.985) == (False, 0)  # between the thresholds, coming from slack: stays slack
    assert at(1.0) == (True, 1)
    assert at(0.985) == (True, 1)  # between the thresholds, coming from taut: stays taut
    assert at(0.99) == (True, 1)
    assert at(0.97) == (False, 2)
    assert at(0.99) == (False, 2)


def test_blow_up_on_speed():
    env = placed_env(n=1, cable=0.5, physics={"cable": {"length": 3.0}})
    env.reset(seed=0)
    teleport(env, "load", vx=-25.0)  # 24.75 m/s after one step of friction
    _, _, term, trunc, info = env.step(zero(env))
    assert term["robot_0"] and not trunc["robot_0"]
    assert info["robot_0"]["end_reason"] == "blowup: body speed above 20.0 m/s"


def test_no_blow_up_below_the_speed_limit():
    """5 m/s, or 25 m/s with the limit raised to 30 m/s: no blow-up."""
    for v, limit in ((-5.0, 20.0), (-25.0, 30.0)):
        env = placed_env(n=1, cable=0.5, physics={"cable": {"length": 3.0}}, termination={"max_speed": limit})
        env.reset(seed=0)
        teleport(env, "load", vx=v)
        assert not env.step(zero(env))[2]["robot_0"]


def test_blow_up_on_non_finite_state():
    env = placed_env(n=1)
    env.reset(seed=0)
    teleport(env, "load", vx=float("nan"))
    obs, _, term, _, info = env.step(zero(env))
    assert term["robot_0"] and info["robot_0"]["end_reason"] == "blowup: non-finite body state"
    assert np.isfinite(obs["robot_0"]).all()  # the last observation is sanitized


def test_blow_up_on_deep_penetration():
    """The robot (x 0.5 .. 1.0 at cable 0.5 l0) moved to x = 1.2, 0.35 m into a box that starts at 1.1:
    deeper than the 0.15 m limit.  The cable (0.95 m) stays slack."""
    env = placed_env(n=1, cable=0.5, obstacles=[box((1.6, 0.0), (1.0, 2.0))])
    env.reset(seed=0)
    teleport(env, 0, x=1.2, y=0.0)
    _, _, term, _, info = env.step(zero(env))
    assert term["robot_0"]
    assert info["robot_0"]["end_reason"].startswith("blowup: contact penetration")
    assert info["robot_0"]["end_reason"].endswith("above 0.15 m")


def test_shallow_contact_is_not_a_blow_up():
    """The same box, the robot 0.05 m into it: a collision, not a blow-up."""
    env = placed_env(n=1, cable=0.5, obstacles=[box((1.6, 0.0), (1.0, 2.0))])
    env.reset(seed=0)
    teleport(env, 0, x=0.9, y=0.0)
    _, _, term, _, info = env.step(zero(env))
    assert not term["robot_0"] and info["robot_0"]["collision"]


def test_metrics_at_reset():
    env = placed_env(n=2)
    env.reset(seed=0)
    assert env.episode_metrics() == {
        "success": False, "time_to_goal_s": None, "steps": 0, "end_reason": "running", "collisions": 0,
        "collisions_by_kind": {"robot_obstacle": 0, "load_obstacle": 0, "robot_load": 0, "robot_robot": 0},
        "contact_time_s": 0.0,
        "cable_crossings": 0, "min_clearance_m": None, "slack_taut_switches": 0, "max_overstretch_m": 0.0,
        "max_tension_n": 0.0, "load_path_length_m": 0.0, "effort_ns": 0.0}


def test_min_clearance_to_a_placed_obstacle():
    """The robot's nose at 0.25 + 0.98 + 0.25 = 1.48; the box starts at x = 3: 1.52 m, from reset on."""
    env = placed_env(n=1, cable=0.98, obstacles=[box((3.2, 0.0), (0.4, 2.0))])
    env.reset(seed=0)
    assert env.episode_metrics()["min_clearance_m"] == pytest.approx(1.52)
    for _ in range(3):
        env.step(zero(env))
    assert env.episode_metrics()["min_clearance_m"] == pytest.approx(1.52)


def test_max_tension_is_the_largest_over_every_cable():
    """Robot 0 stands, robot 1 (at (0, 1.23), facing +y) walks away and pulls the load, which pulls on robot 0 in
    turn: cable 1 carries more than cable 0 (robot 0 holds at most its 14 N stall force), and the episode's max
    tension is the largest tension any cable showed in any step, cable 1's."""
    env = placed_env(n=2)
    env.reset(seed=0)
    seen = [0.0, 0.0]
    for _ in range(20):
        info = env.step({"robot_0": np.zeros(3, np.float32), "robot_1": FWD})[4]
        seen = [max(seen[0], info["robot_0"]["tension"]), max(seen[1], info["robot_1"]["tension"])]
    assert seen[1] > seen[0] + 1.0
    assert env.episode_metrics()["max_tension_n"] == seen[1]


def test_the_lateral_command_is_the_robots_left_in_its_own_frame():
    """Robot 1 at (0, 1.23) faces +y, so its left is -x: a full lateral command (0.5 m/s) for 10 steps (0.5 s)
    moves it towards -x (at most 0.25 m, accelerating from rest) and not along y; its cable, 0.98 m, stays slack
    (0.2 m sideways makes it 1.0 m only at the end)."""
    env = placed_env(n=2)
    env.reset(seed=0)
    x0, y0 = env.unwrapped.body_states()[2, :2]
    for _ in range(10):
        env.step({"robot_0": np.zeros(3, np.float32), "robot_1": LEFT})
    x1, y1 = env.unwrapped.body_states()[2, :2]
    assert -0.25 <= x1 - x0 < -0.1
    assert abs(y1 - y0) < 0.02


def test_the_traction_cap_comes_from_each_robots_own_speed():
    """Worlds.command gives robot i the traction envelope at its own speed: a robot moving at 0.6 m/s (the load and
    its teammate at rest) gets 14 N x (1 - 0.6 / 1.2) = 7 N, the one at rest the stall force 14 N."""
    from cabletow_env.stages import Worlds

    env = placed_env(n=2)
    env.reset(seed=0)
    core = Worlds([env.unwrapped])
    core.state[0, 2, 3:5] = (0.36, 0.48)  # robot 1: 0.6 m/s
    *_, caps = core.command(np.zeros((1, 2, 3)))
    np.testing.assert_allclose(caps[0], [14.0, 7.0])
