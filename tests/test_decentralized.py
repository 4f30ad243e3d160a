"""Decentralized planner: avoids a box on its path (closed loop, kinematic robot), limits, safe fallback."""

import math

import numpy as np
import pytest

from baselines.decentralized import DecentralizedConfig, DecentralizedPlanner, select_obstacles
from baselines.duality import polygon_distance
from baselines.global_planner import lookahead_point
from cabletow_env.geometry import box_polygon
from cabletow_env.params import PhysicalParams


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def step_kinematic(state, cmd, dt):
    """A perfect velocity tracker: the command (robot frame) becomes the world velocity."""
    c, s = math.cos(state[2]), math.sin(state[2])
    v = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]])
    return np.array([state[0] + dt * v[0], state[1] + dt * v[1], state[2] + dt * cmd[2], v[0], v[1], cmd[2]])


@pytest.fixture(scope="module")
def planner():
    return DecentralizedPlanner(PhysicalParams())


def test_avoids_box_on_its_path_and_gets_past(planner):
    """The path (as a centralized plan for a point robot would) passes 0.1 m below a box, but the
    robot's 0.3 m wide body following it exactly would clip the box: the planner must keep clear."""
    params = PhysicalParams()
    planner.reset()
    box = rect(1.4, -0.2, 2.2, 0.6)
    path = np.array([[0, 0, 0], [1.3, -0.3, 0], [2.3, -0.3, 0], [3.6, 0, 0]], float)
    other = [box_polygon(-0.5, 1.0, 0.0, 0.5, 0.3)]  # another robot, off to the side
    state = np.zeros(6)
    min_d, clip_on_path = np.inf, np.inf
    for _ in range(200):
        goal = lookahead_point(path, state[:2], planner.cfg.lookahead)
        res = planner.solve(state, goal, [box], None, other)
        assert np.all(np.abs(res.action) <= 1.0) and res.action.dtype == np.float32
        state = step_kinematic(state, res.command, params.policy_dt)
        foot = box_polygon(state[0], state[1], state[2], params.robot.length, params.robot.width)
        min_d = min(min_d, polygon_distance(foot, box))
        if state[0] > 3.4:
            break
    # sanity: a robot centred on the path with heading 0 would overlap the box
    assert polygon_distance(box_polygon(1.8, -0.3, 0.0, 0.5, 0.3), box) == 0.0
    assert state[0] > 3.4, f"robot stuck at {state[:3]}"
    assert min_d > planner.cfg.safety_distance - 0.02, f"min distance to the box {min_d:.3f} m"
    assert planner.n_failed == 0


def test_velocity_limits_in_robot_frame(planner):
    planner.reset()
    rp = PhysicalParams().robot
    # far goal straight ahead: sagittal speed capped at 1 m/s; goal far to the side, heading kept: lateral <= 0.5
    state = np.array([0, 0, 0.4, math.cos(0.4) * 0.9, math.sin(0.4) * 0.9, 0.0])
    for goal in (np.array([20 * math.cos(0.4), 20 * math.sin(0.4), 0.4]), np.array([-10 * math.sin(0.4), 10 * math.cos(0.4), 0.4])):
        planner.reset()
        res = planner.solve(state, goal)
        assert res.success
        assert abs(res.command[0]) <= rp.v_sagittal_max + 1e-6
        assert abs(res.command[1]) <= rp.v_lateral_max + 1e-6
        assert abs(res.command[2]) <= rp.yaw_rate_max + 1e-6
        np.testing.assert_allclose(res.action, np.clip(res.command / np.array(rp.action_scale), -1, 1), atol=1e-6)
    assert res.command[1] > 0.05  # it does move sideways towards the goal


def test_with_the_envelope_a_fast_robot_turns_aside_as_slowly_as_its_drive_allows():
    """At 0.9 m/s the drive's force cap is 14 N x max(0.2, 1 - 0.9 / 1.2) = 3.5 N on 12 kg, 0.29 m/s^2, so
    node 1 (0.1 s) gains at most 0.029 m/s of lateral speed towards a goal far to the side."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(traction_envelope=True))
    state = np.array([0, 0, 0.4, math.cos(0.4) * 0.9, math.sin(0.4) * 0.9, 0.0])
    res = p.solve(state, np.array([-10 * math.sin(0.4), 10 * math.cos(0.4), 0.4]))
    assert res.success
    assert 0.015 < res.command[1] <= 0.1 * 3.5 / 12 + 1e-3


def test_failure_returns_decayed_previous_command(planner):
    planner.reset()
    ok = planner.solve(np.zeros(6), np.array([0.3, 0.0, 0.0]))
    assert ok.success and ok.action[0] > 0
    bad = planner.solve(np.array([np.nan, 0, 0, 0, 0, 0]), np.array([0.3, 0.0, 0.0]))
    assert not bad.success
    np.testing.assert_allclose(bad.action, ok.action * planner.cfg.fallback_decay, atol=1e-7)
    assert planner.n_failed == 1
    again = planner.solve(np.zeros(6), np.array([0.3, 0.0, 0.0]))  # recovers
    assert again.success


def test_select_obstacles_nearest_within_radius():
    polys = [rect(5, 0, 6, 1), rect(1, 0, 2, 1), rect(2.5, 0, 3, 1), rect(20, 0, 21, 1)]
    got = select_obstacles(np.array([0.0, 0.5]), polys, n=2, radius=10.0)
    assert [g[0, 0] for g in got] == [1, 2.5]
    assert len(select_obstacles(np.array([0.0, 0.5]), polys, n=5, radius=10.0)) == 3


def test_config_rejects_unknown_key():
    with pytest.raises(ValueError, match="unknown decentralized planner key.*horizn.*allowed: horizon"):
        DecentralizedConfig.from_dict({"horizn": 5})


@pytest.mark.parametrize("key, value, allowed", [("jit", "no", "true or false"), ("shared_duals", 1, "true or false"),
                                                 ("horizon", 2.5, "an integer"), ("n_robots", True, "an integer"),
                                                 ("dt", float("nan"), "a finite number"), ("w_goal", "20", "a finite number")])
def test_config_rejects_a_value_of_the_wrong_type(key, value, allowed):
    with pytest.raises(ValueError, match=rf"{key}=.*must be {allowed}"):
        DecentralizedConfig.from_dict({key: value})


def test_config_takes_whole_floats_as_counts_and_ints_as_numbers():
    cfg = DecentralizedConfig.from_dict({"horizon": 5.0, "dt": 1, "jit": False})
    assert cfg.horizon == 5 and isinstance(cfg.horizon, int) and cfg.dt == 1.0 and isinstance(cfg.dt, float)
    assert cfg.jit is False


def test_swept_box_hand_numbers():
    # robot at (1, 2) heading +90 deg moving at 0.5 m/s along its heading (world +y) for 0.6 s:
    # 0.5 m x 0.3 m footprint stretched 0.3 m forward -> x in [0.85, 1.15], y in [1.75, 2.55]
    from baselines.decentralized import swept_box

    box = swept_box(1.0, 2.0, np.pi / 2, 0.0, 0.5, 0.5, 0.3, 0.6)
    np.testing.assert_allclose(box.min(axis=0), [0.85, 1.75], atol=1e-12)
    np.testing.assert_allclose(box.max(axis=0), [1.15, 2.55], atol=1e-12)
    x, y = box[:, 0], box[:, 1]
    assert 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) > 0  # anticlockwise


@pytest.mark.parametrize("per_node", [True, False])
def test_slack_per_node_restores_the_robot_distance(per_node):
    """A teammate's box 0.02 m beside the robot, inside the 0.1 m robot distance; the goal is where the robot stands.

    Node 1 cannot be moved out (from rest, at most dt^2/2 * 2 m/s^2 = 0.01 m), so its margin needs slack.
    With one slack per node the later nodes must still keep 0.1 m: the plan ends >= 0.1 m away
    (0.08 m sideways costs 20 x 0.08^2 = 0.13 of goal cost against 1e4 x 0.08^2 = 64 of slack).
    With one slack shared by every node, node 1's slack (0.07 m) covers the whole horizon: the plan ends inside 0.1 m.
    """
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=1, slack_per_node=per_node))
    other = box_polygon(0.0, -0.32, 0.0, 0.5, 0.3)  # its top edge at y = -0.17; the robot's bottom edge at -0.15
    state = np.zeros(6)
    assert polygon_distance(box_polygon(0.0, 0.0, 0.0, 0.5, 0.3), other) == pytest.approx(0.02)
    res = p.solve(state, np.zeros(3), [], None, [other])
    assert res.success
    end = res.positions[-1]
    d_end = polygon_distance(box_polygon(end[0], end[1], 0.0, 0.5, 0.3), other)
    if per_node:
        assert d_end >= 0.1, f"plan ends {d_end:.3f} m from the teammate"
        assert res.command[1] > 0.0  # moving away (+y, the robot's left)
    else:
        assert d_end < 0.1


@pytest.mark.parametrize("signed", [False, True])
def test_signed_distance_moves_a_robot_out_of_an_overlap(signed):
    """A teammate's box overlapping the robot by 0.03 m (its top edge at y = -0.12, the robot's bottom edge at
    -0.15); the goal is where the robot stands.

    With ``signed_distance`` the slack of the robot distance is 0.1 m plus the depth of the overlap, so it
    falls as the robot moves away: the plan backs off sideways (+y) and ends at least 0.1 m away (from rest,
    0.13 m in 0.6 s is within the 0.5 m/s lateral limit and the drive's 1.17 m/s^2 at rest). Without it, lam = 0 makes every
    overlapping position cost the same slack of 0.1 m: nothing pulls the robot out, and it stands still (IPOPT
    stops at its iteration limit on the flat cost, and the planner falls back to the decayed last command, zero).
    ``slack_per_margin`` and ``traction_envelope`` (both off by default) are off here: with the bound they change
    IPOPT's path over the flat region, and an iterate at the iteration limit may then have wandered out."""
    cfg = DecentralizedConfig(n_robots=1, signed_distance=signed, slack_per_margin=False, traction_envelope=False)
    p = DecentralizedPlanner(PhysicalParams(), cfg)
    other = box_polygon(0.0, -0.27, 0.0, 0.5, 0.3)
    assert polygon_distance(box_polygon(0.0, 0.0, 0.0, 0.5, 0.3), other) == 0.0
    res = p.solve(np.zeros(6), np.zeros(3), [], None, [other])
    end = res.positions[-1]
    d_end = polygon_distance(box_polygon(end[0], end[1], 0.0, 0.5, 0.3), other)
    if signed:
        assert res.success
        assert res.command[1] > 0.1 and abs(res.command[0]) < 0.02, res.command
        assert d_end >= 0.1, f"plan ends {d_end:.3f} m from the teammate"
    else:
        assert np.all(np.abs(res.command) < 0.02) and d_end == 0.0


@pytest.mark.parametrize("moving", [False, True])
def test_moving_slots_let_a_teammate_follow_at_its_distance(moving):
    """The robot drives along +x at 0.4 m/s towards a goal 0.3 m ahead of where constant speed takes it in the
    0.6 s horizon; a teammate follows 0.15 m behind at the same 0.4 m/s (its front edge at x = -0.40, the
    robot's back edge at -0.25).

    With ``moving_slots`` the teammate is at -0.40 + 0.4 t at node time t, as the robot is at -0.25 + 0.4 t:
    the gap stays 0.15 m > 0.1, so no slack is needed. Its box swept over the horizon (without) reaches
    -0.40 + 0.24 = -0.16, inside the robot's footprint now: node 1 cannot keep 0.1 m from it."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=1, moving_slots=moving))
    from baselines.decentralized import swept_box

    state = np.array([0.0, 0.0, 0.0, 0.4, 0.0, 0.0])
    goal = np.array([0.4 * 0.6 + 0.3, 0.0, 0.0])
    sweep = 0.0 if moving else 0.6
    other = swept_box(-0.65, 0.0, 0.0, 0.4, 0.0, 0.5, 0.3, sweep)
    res = p.solve(state, goal, [], None, [other], None, [np.array([0.4, 0.0])])
    assert res.success
    eps = float(np.max(p._x[p._iE:]))
    if moving:
        assert eps < 1e-3, eps
        assert res.command[0] > 0.3 and abs(res.command[1]) < 0.05, res.command  # on along +x
    else:
        assert eps > 0.05, eps


def test_moving_slots_back_off_from_a_teammate_coming_at_the_robot():
    """The robot stands with its goal where it is; a teammate 0.4 m ahead (back edge at x = 0.65, the robot's
    front edge at 0.25) comes at it at 0.8 m/s. At node time 0.6 s its back edge is at 0.65 - 0.48 = 0.17, so
    keeping 0.1 m the robot's centre must be at x <= 0.17 - 0.1 - 0.25 = -0.18 by then (from rest, 2 m/s^2
    allow 0.36 m): the plan backs off along -x."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=1, moving_slots=True))
    other = box_polygon(0.9, 0.0, 0.0, 0.5, 0.3)
    res = p.solve(np.zeros(6), np.zeros(3), [], None, [other], None, [np.array([-0.8, 0.0])])
    assert res.success
    assert res.command[0] < -0.05, res.command
    assert res.positions[-1][0] <= -0.18 + 0.01, res.positions[-1]


@pytest.mark.parametrize("per_margin", [False, True])
def test_a_squeezed_robot_gives_way_in_fractions_of_each_margin(per_margin):
    """The robot (0.5 m long) stands between the load (left edge at x = 0.29) and a standing teammate (right
    edge at -0.29), with its goal where it stands: 0.08 m of room, less than the 0.03 + 0.1 m the two margins
    want. At a centre x the load gap is 0.04 - x and the teammate's 0.04 + x, so the slacks are x - 0.01 and
    0.06 - x.

    Plain eps^2 equalizes them: x = 0.035, load gap 0.005 m. Per margin the load's slack costs
    (0.1 / 0.03)^2 = 11.1x as much: 11.1 (x - 0.01) = 0.06 - x gives x = 0.0141, load gap 0.0259 m and
    teammate gap 0.0541 m (the goal's pull, 20 x^2, moves these by under 1 mm)."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=1, slack_per_margin=per_margin))
    load = box_polygon(0.29 + 0.25, 0.0, 0.0, 0.5, 0.5)
    mate = box_polygon(-0.29 - 0.25, 0.0, 0.0, 0.5, 0.3)
    res = p.solve(np.zeros(6), np.zeros(3), [], load, [mate], np.zeros(2), [np.zeros(2)])
    assert res.success
    end = p.planned_states()[-1]
    me = box_polygon(end[0], end[1], end[2], 0.5, 0.3)
    x_hand = 0.0141 if per_margin else 0.035
    assert end[0] == pytest.approx(x_hand, abs=0.002)
    assert polygon_distance(me, load) == pytest.approx(0.04 - x_hand, abs=0.002)
    assert polygon_distance(me, mate) == pytest.approx(0.04 + x_hand, abs=0.002)


@pytest.mark.parametrize("envelope", [False, True])
def test_a_plan_brakes_no_harder_than_the_drive_can(envelope):
    """A robot at 0.5 m/s along +x with its goal where it is brakes as hard as its plan allows.

    The drive's force cap is f_stall (1 - v / v_free) = 14 (1 - v / 1.2) N on 12 kg, so braking follows
    dv/dt = -(7/6)(1 - v/1.2): with u = 1 - v/1.2, u(t) = u0 e^{(7/6) t / 1.2}, u0 = 7/12, so v(0.3 s) =
    1.2 (1 - (7/12) e^{0.2917}) = 0.263 m/s, the robot stops at t = (1.2 / (7/6)) ln(12/7) = 0.554 s after
    1.2 t - 1.2 u0 (1.2 / (7/6)) (1/u0 - 1) = 0.150 m. With only accel_max (2 m/s^2) it could stop in 0.25 s
    after 0.0625 m."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=1, traction_envelope=envelope))
    res = p.solve(np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.0]), np.zeros(3), [], None, [])
    assert res.success
    X = p.planned_states()
    if envelope:
        assert X[3, 3] == pytest.approx(0.263, abs=0.01)
        assert X[:, 0].max() == pytest.approx(0.150, abs=0.005)
    else:
        assert X[3, 3] < 0.05 and X[:, 0].max() < 0.09


def test_moving_slots_keep_each_teammate_with_its_own_velocity():
    """As above, with a second teammate, standing 2 m to the side, given first: the nearest-first slot order is
    not the given one, and the coming teammate's velocity must follow it to its slot."""
    p = DecentralizedPlanner(PhysicalParams(), DecentralizedConfig(n_robots=2, moving_slots=True))
    far, coming = box_polygon(0.0, 2.0, 0.0, 0.5, 0.3), box_polygon(0.9, 0.0, 0.0, 0.5, 0.3)
    res = p.solve(np.zeros(6), np.zeros(3), [], None, [far, coming], None,
                  [np.array([0.0, 0.0]), np.array([-0.8, 0.0])])
    assert res.success
    assert res.positions[-1][0] <= -0.18 + 0.01, res.positions[-1]
