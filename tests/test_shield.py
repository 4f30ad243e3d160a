"""The LiDAR safety filter (agents/shield.py) against numbers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.shield import ShieldedPolicy, filter_velocity, own_extent
from cabletow_env.policy import Policy, make_policy
from placed import box, placed_env

VMAX = np.array([1.0, 0.5])


def test_own_extent_of_the_robot_box():
    """0.5 m x 0.3 m robot: 0.25 m ahead, 0.15 m to the side, min(0.25, 0.15) / cos 45 = 0.212 m diagonally."""
    got = own_extent(np.array([0.0, math.pi / 2, math.pi / 4, math.pi]), 0.25, 0.15)
    np.testing.assert_allclose(got, [0.25, 0.15, 0.15 / math.cos(math.pi / 4), 0.25], rtol=1e-12)


def test_a_wall_ahead_caps_the_approach_speed_and_leaves_the_side_speed():
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    far = np.full(4, 5.0)
    # gap 0.28 m ahead, margin 0.08, horizon 0.4 s: at most (0.28 - 0.08) / 0.4 = 0.5 m/s towards it
    v = filter_velocity(np.array([1.0, 0.3]), dirs, np.array([0.28, 5, 5, 5]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [0.5, 0.3])
    # inside the margin (0.04 m): back away at (0.04 - 0.08) / 0.4 = -0.1 m/s
    v = filter_velocity(np.array([1.0, 0.3]), dirs, np.array([0.04, 5, 5, 5]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [-0.1, 0.3])
    # moving away from the wall is not touched; nothing within the activation distance: unchanged
    np.testing.assert_allclose(filter_velocity(np.array([-0.7, 0.2]), dirs, np.array([0.1, 5, 5, 5]), VMAX,
                                               0.08, 0.4, 0.6), [-0.7, 0.2])
    np.testing.assert_allclose(filter_velocity(np.array([1.0, 0.5]), dirs, far, VMAX, 0.08, 0.4, 0.6), [1.0, 0.5])


def test_a_corner_caps_both_components():
    """Gaps of 0.16 m ahead and to the left: (0.16 - 0.08) / 0.4 = 0.2 m/s on each axis."""
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    v = filter_velocity(np.array([1.0, 0.5]), dirs, np.array([0.16, 0.16]), VMAX, 0.08, 0.4, 0.6)
    np.testing.assert_allclose(v, [0.2, 0.2], atol=1e-12)
    # a diagonal obstacle at 45 degrees, gap 0.28: v . (1, 1)/sqrt 2 <= 0.5; (1, 0.5) projects to
    # (1, 0.5) - ((1.5 / sqrt 2) - 0.5) (1, 1) / sqrt 2 = (0.6036, 0.1036)
    d = np.array([[1.0, 1.0]]) / math.sqrt(2)
    v = filter_velocity(np.array([1.0, 0.5]), d, np.array([0.28]), VMAX, 0.08, 0.4, 0.6)
    excess = 1.5 / math.sqrt(2) - 0.5
    np.testing.assert_allclose(v, [1.0 - excess / math.sqrt(2), 0.5 - excess / math.sqrt(2)], rtol=1e-12)


class Forward(Policy):
    """Full speed ahead, every robot."""

    name = "forward"

    def act(self, observations):
        return {a: np.array([1.0, 0.0, 0.0], dtype=np.float32) for a in observations}


def _drive_at_wall(policy, steps=120):
    # one robot 0.98 m in front of the load's attachment (x = 0.25 + 0.98 = 1.23 m), facing +x;
    # a 0.4 m thick wall whose face is at x = 2.3: the robot's nose (x + 0.25) starts 0.82 m away
    env = placed_env(n=1, obstacles=[box((2.5, 0.0), (0.4, 3.0))], lidar=True)
    obs, _ = env.reset(seed=0)
    policy.reset(env, 0)
    x0 = env.unwrapped.world.robots[0].position.x
    for _ in range(steps):
        obs, *_ = env.step(policy.act(obs))
    x = env.unwrapped.world.robots[0].position.x
    kinds = env.unwrapped.metrics.as_dict()["collisions_by_kind"]
    env.close()
    return x0, x, dict(kinds)


def test_the_filter_holds_a_robot_driving_at_a_wall_off_it():
    x0, x, kinds = _drive_at_wall(Forward())
    assert x0 == pytest.approx(1.23, abs=0.01)
    assert kinds["robot_obstacle"] >= 1  # unfiltered, it drives into the wall
    x0, x, kinds = _drive_at_wall(ShieldedPolicy(Forward()))
    assert kinds["robot_obstacle"] == 0
    gap = 2.3 - (x + 0.25)
    assert 0.02 < gap < 0.2, gap  # held near the 0.08 m margin, short of the wall


def test_shield_specs_and_bad_settings():
    pol = make_policy("shield:scripted", margin=0.1)
    assert isinstance(pol, ShieldedPolicy) and pol.name == "shield:scripted" and pol.margin == 0.1
    with pytest.raises(ValueError, match="needs the policy to filter: shield:SPEC"):
        make_policy("shield")
    safe = make_policy("safe:scripted")
    assert safe.name == "safe:scripted" and safe.shield.settings == {
        "margin": 0.03, "horizon": 0.3, "activation": 0.3, "brake": 0.7, "rotation": True, "detour": False}
    assert make_policy("safe:scripted", brake=0.5).shield.settings["brake"] == 0.5
    with pytest.raises(ValueError, match="needs the policy to filter: safe:SPEC"):
        make_policy("safe")
    with pytest.raises(ValueError, match="horizon > 0 and activation > margin"):
        ShieldedPolicy(Forward(), margin=0.5, activation=0.4)
    with pytest.raises(ValueError, match="shield margin must be a finite number >= 0, got nan"):
        ShieldedPolicy(Forward(), margin=float("nan"))
    env = placed_env(n=1, lidar=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="LiDAR, which this env has switched off"):
        ShieldedPolicy(Forward()).reset(env, 0)
    env.close()


def test_each_robot_gets_only_its_own_active_rays():
    """Margin 0.08 m, horizon 1 s, activation 0.6 m.  The first robot has a wall 0.16 m ahead and one 0.62 m to
    its left, the second the same turned by 90 degrees.  Each is capped at 0.16 - 0.08 = 0.08 m/s towards its
    near wall; the far wall is beyond the activation distance, so its bound (0.62 - 0.08 = 0.54 m/s, which
    would cut the second robot's 1.0 m/s ahead) does not count."""
    dirs = np.array([[1.0, 0.0], [0.0, 1.0]])
    gaps = np.array([[0.16, 0.62], [0.62, 0.16]])
    v = filter_velocity(np.array([[1.0, 0.5], [1.0, 0.5]]), dirs, gaps, VMAX, 0.08, 1.0, 0.6)
    np.testing.assert_allclose(v, [[0.08, 0.5], [1.0, 0.08]], atol=1e-12)


def test_stopping_distance_by_hand():
    """Traction F(u) = 14 (1 - u / 1.2) N down to 0.2 x 14 N at 0.96 m/s, mass 12 kg.  Braking with all of it:
    d(v) = (m / 14) (-1.2 v - 1.44 ln(1 - v / 1.2)); d(0.6) = (12 / 14) (-0.72 + 1.44 ln 2) = 0.23839 m.
    From 1.0 m/s the last 0.04 m/s are at the floor force 2.8 N: d(0.96) + 12 (1.0^2 - 0.96^2) / (2 x 2.8)
    = 0.99907 + 0.168 = 1.16707 m.  Half the traction doubles the integral; 0.05 s of latency adds 0.05 v."""
    from agents.shield import stopping_distance
    from cabletow_env.params import RobotParams

    rp = RobotParams()
    d06 = 12 / 14 * (-0.72 + 1.44 * math.log(2))
    np.testing.assert_allclose(stopping_distance(np.array([0.0, 0.6, 1.0]), rp, 1.0, 0.0),
                               [0.0, d06, 0.999072 + 0.168], rtol=2e-4)
    np.testing.assert_allclose(stopping_distance(np.array([0.6]), rp, 0.5, 0.05), [2 * d06 + 0.03], rtol=2e-4)


def _ray_gaps(g, gaps):
    """The normalized LiDAR observation whose rays see ``gaps`` (m) beyond the robot's own box."""
    return ((np.asarray(gaps, dtype=float) + g.own) / g.max_range)[None, :]


def test_the_braking_bound_by_hand():
    """With brake = 1 and the 0.05 s policy period, the robot can stop from 0.6 m/s in 0.23839 + 0.03 m.
    So a gap of 0.03 + 0.26839 m ahead allows a closing speed of 0.6 m/s (the linear rule alone allows
    (0.29839 - 0.03) / 0.3 = 0.895), and a robot already closing at 0.8 m/s is told 0.6 - 0.2 = 0.4 m/s."""
    from agents.shield import ShieldGeometry, shield_actions

    env = placed_env(n=1, lidar=True)
    env.reset(seed=0)
    g = ShieldGeometry(env.unwrapped)
    env.close()
    gap = 0.03 + 12 / 14 * (-0.72 + 1.44 * math.log(2)) + 0.6 * 0.05
    gaps = np.full(len(g.dirs), 5.0)
    gaps[0] = gap
    lidar = _ray_gaps(g, gaps)
    forward = np.array([[1.0, 0.0, 0.0]])
    cut = {}
    for brake, vel in ((0.0, [0.0, 0.0]), (1.0, [0.0, 0.0]), (1.0, [0.8, 0.0])):
        out, changed = shield_actions(forward, lidar, g, 0.03, 0.3, 0.3, brake=brake, velocity=np.array([vel]))
        assert changed[0]
        cut[(brake, vel[0])] = out[0, 0] * g.scale[0]
        assert out[0, 1] == 0.0 and out[0, 2] == 0.0
    assert cut[(0.0, 0.0)] == pytest.approx((gap - 0.03) / 0.3, abs=1e-9)
    assert cut[(1.0, 0.0)] == pytest.approx(0.6, abs=2e-3)
    assert cut[(1.0, 0.8)] == pytest.approx(0.4, abs=4e-3)
    # moving away from the wall at 0.8 m/s does not tighten the bound
    out, _ = shield_actions(forward, lidar, g, 0.03, 0.3, 0.3, brake=1.0, velocity=np.array([[-0.8, 0.0]]))
    assert out[0, 0] * g.scale[0] == pytest.approx(0.6, abs=2e-3)
    with pytest.raises(ValueError, match="needs the robots' own velocities"):
        shield_actions(forward, lidar, g, 0.03, 0.3, 0.3, brake=1.0)


def _fast_at_wall(brake):
    # a slack cable (robot 0.3 l0 from its attachment, nose at x = 0.8) and a wall 0.4 m ahead of the nose;
    # the robot starts at 0.6 m/s towards it and is told full speed ahead
    from placed import teleport

    env = placed_env(n=1, cable=0.3, obstacles=[box((0.55 + 0.25 + 0.4 + 0.2, 0.0), (0.4, 3.0))], lidar=True)
    obs, _ = env.reset(seed=0)
    teleport(env, 0, vx=0.6)
    policy = ShieldedPolicy(Forward(), brake=brake)
    policy.reset(env, 0)
    for _ in range(60):
        obs, *_ = env.step(policy.act(obs))
    gap = 1.2 - (env.unwrapped.world.robots[0].position.x + 0.25)
    kinds = env.unwrapped.metrics.as_dict()["collisions_by_kind"]
    env.close()
    return gap, kinds["robot_obstacle"]


def test_the_braking_bound_stops_a_fast_robot_that_the_linear_rule_lets_hit():
    """At 0.6 m/s the robot's traction (4.9 N at that speed, 0.4 m/s^2) needs 0.24 m to stop: the linear rule
    starts cutting at 0.3 m and too little, so the robot hits the wall; the braking bound starts in time."""
    gap, hits = _fast_at_wall(0.0)
    assert hits >= 1
    gap, hits = _fast_at_wall(0.5)
    assert hits == 0 and 0.0 < gap < 0.1, gap


def test_brake_setting_is_checked():
    with pytest.raises(ValueError, match="brake is the fraction of the traction envelope.*0 \\(off\\) to 1, got 1.5"):
        ShieldedPolicy(Forward(), brake=1.5)
    with pytest.raises(ValueError, match="shield brake must be a finite number >= 0, got -0.1"):
        ShieldedPolicy(Forward(), brake=-0.1)


def test_own_extent_slope_by_hand():
    """0.5 x 0.3 m box.  Front face r = 0.25 / |cos|: r' = 0.25 sin / (|cos| cos), 0.25 sin 20 / cos^2 20 = 0.0968
    at 20 degrees, the same at 200 (the back face widens the same way), -0.0968 at -20.  Side face
    r = 0.15 / |sin|: r' = -0.15 cos / (|sin| sin), -0.15 cos 45 / sin^2 45 = -0.2121 at 45 degrees, 0 at 90."""
    from agents.shield import own_extent_slope

    deg = np.radians([20.0, 200.0, -20.0, 45.0, 90.0, 0.0])
    got = own_extent_slope(deg, 0.25, 0.15)
    a = 0.25 * math.sin(math.radians(20)) / math.cos(math.radians(20)) ** 2
    np.testing.assert_allclose(got, [a, a, -a, -0.15 * math.cos(math.pi / 4) / 0.5, 0.0, 0.0], atol=1e-12)


def test_the_rotation_rule_by_hand():
    """A point 0.1 + margin ahead on the ray at 20 degrees (front face, r' = 0.0968), margin 0.03, horizon 2 s:
    bound 0.1 / 2 = 0.05 on v . u - r' omega.  Spinning clockwise at 1.5 rad/s turns the face into the point at
    r' x 1.5 = 0.1452 m/s: the excess 0.0952 comes off along (u, -r') / (1 + r'^2), so v = -0.0943 u and
    omega = -1.5 + 0.0943 x 0.0968.  Spinning counter-clockwise turns the face away: unchanged."""
    th = math.radians(20.0)
    r1 = 0.25 * math.sin(th) / math.cos(th) ** 2
    dirs = np.array([[math.cos(th), math.sin(th), -r1]])
    box3 = np.array([1.0, 0.5, 1.5])
    gaps = np.array([[0.13]])
    got = filter_velocity(np.array([0.0, 0.0, -1.5]), dirs, gaps, box3, 0.03, 2.0, 0.3)
    e = (1.5 * r1 - 0.05) / (1 + r1 * r1)
    np.testing.assert_allclose(got, [-e * math.cos(th), -e * math.sin(th), -1.5 + e * r1], rtol=1e-12)
    assert got @ dirs[0] == pytest.approx(0.05, abs=1e-12)
    np.testing.assert_allclose(filter_velocity(np.array([0.0, 0.0, 1.5]), dirs, gaps, box3, 0.03, 2.0, 0.3),
                               [0.0, 0.0, 1.5])


class Spin(Policy):
    """Turn on the spot at full yaw rate, every robot."""

    name = "spin"

    def act(self, observations):
        return {a: np.array([0.0, 0.0, 1.0], dtype=np.float32) for a in observations}


def _spin_by_wall(policy):
    # the robot (centre (0.55, 0), side faces at y = +-0.15, corners 0.29 m from the centre) beside a wall whose
    # face is at y = 0.2: turning on the spot swings its corners through the wall
    env = placed_env(n=1, cable=0.3, obstacles=[box((0.9, 0.4), (1.2, 0.4))], lidar=True)
    obs, _ = env.reset(seed=0)
    policy.reset(env, 0)
    for _ in range(60):
        obs, *_ = env.step(policy.act(obs))
    hits = env.unwrapped.metrics.as_dict()["collisions_by_kind"]["robot_obstacle"]
    env.close()
    return hits


def test_the_rotation_rule_through_the_env_geometry():
    """The env's rays: ray 4 at 22.5 degrees, front face, r' = 0.25 sin 22.5 / cos^2 22.5 = 0.1121.  A point
    0.06 m beyond the edge on it, margin 0.03, horizon 0.3 s: bound 0.1.  A clockwise turn at 1.5 rad/s
    (action -1) closes it at 0.168 m/s and is cut; a counter-clockwise one opens it and passes."""
    from agents.shield import ShieldGeometry, shield_actions

    env = placed_env(n=1, lidar=True)
    env.reset(seed=0)
    g = ShieldGeometry(env.unwrapped)
    env.close()
    th = 2 * math.pi * 4 / len(g.dirs)
    r1 = 0.25 * math.sin(th) / math.cos(th) ** 2
    assert g.dirs3[4, 2] == pytest.approx(-r1, rel=1e-12)
    gaps = np.full(len(g.dirs), 5.0)
    gaps[4] = 0.06
    turns = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    out, changed = shield_actions(turns, np.repeat(_ray_gaps(g, gaps), 2, axis=0), g, 0.03, 0.3, 0.3, rotation=True)
    e = (1.5 * r1 - 0.1) / (1 + r1 * r1)
    np.testing.assert_allclose(out[0] * g.scale3, [-e * math.cos(th), -e * math.sin(th), -1.5 + e * r1], rtol=1e-9)
    assert changed.tolist() == [True, False]
    np.testing.assert_array_equal(out[1], turns[1])


def test_the_rotation_rule_keeps_a_turning_robot_off_a_wall_beside_it():
    assert _spin_by_wall(Spin()) >= 1
    assert _spin_by_wall(ShieldedPolicy(Spin())) >= 1  # the planar rule does not see the turn
    assert _spin_by_wall(ShieldedPolicy(Spin(), rotation=True)) == 0
    with pytest.raises(ValueError, match="shield rotation must be true or false, got 1"):
        ShieldedPolicy(Spin(), rotation=1)


def test_activation_equal_to_the_margin_is_refused():
    """activation = margin = 0.3 m leaves no band in which a ray is watched before the robot is inside the
    margin: refused like activation < margin; 0.31 > 0.3 is accepted."""
    with pytest.raises(ValueError, match="horizon > 0 and activation > margin"):
        ShieldedPolicy(Forward(), margin=0.3, activation=0.3)
    assert ShieldedPolicy(Forward(), margin=0.3, activation=0.31).activation == 0.31


def test_the_command_box_clips_each_axis_with_its_own_limit():
    """A ray to the robot's right (direction (0, -1)) with the robot 0.01 m from it, margin 0.08, horizon 0.1 s:
    bound (0.01 - 0.08) / 0.1 = -0.7, i.e. v_y >= 0.7 m/s away from it.  The lateral limit is 0.5 m/s (VMAX),
    so the box leaves v_y = 0.5 (not the sagittal 1.0's 0.7) and v_x = 0.2 untouched."""
    v = filter_velocity(np.array([0.2, 0.0]), np.array([[0.0, -1.0]]), np.array([0.01]), VMAX, 0.08, 0.1, 0.3)
    np.testing.assert_allclose(v, [0.2, 0.5], atol=1e-12)


def test_the_braking_reach_is_the_margin_plus_the_stopping_distance_of_the_fastest_command():
    """Fastest command hypot(1.0, 0.5) = 1.1180 m/s.  Brake 1, latency 0.05 s: stopping from it takes
    d(0.96) = (12/14)(-1.2 x 0.96 - 1.44 ln 0.2) = 0.99906 m on the sloped envelope, then the last
    0.158 m/s at the 2.8 N floor, 12 (1.25 - 0.9216) / (2 x 2.8) = 0.70371 m, plus 1.1180 x 0.05 = 0.05590 m of
    latency: 1.75867 m.  So the bound starts at 0.03 + 1.75867 = 1.78867 m with margin 0.03 and 0.1 + 1.75867
    with margin 0.1."""
    from agents.shield import ShieldGeometry

    env = placed_env(n=1, lidar=True)
    env.reset(seed=0)
    g = ShieldGeometry(env.unwrapped)
    env.close()
    d = 12 / 14 * (-1.2 * 0.96 - 1.44 * math.log(0.2)) + 12 * (1.25 - 0.96 ** 2) / 5.6 + math.hypot(1.0, 0.5) * 0.05
    assert g.braking(np.array([1.0]), 0.03, 1.0)[1] == pytest.approx(0.03 + d, rel=2e-3)
    assert g.braking(np.array([1.0]), 0.1, 1.0)[1] == pytest.approx(0.1 + d, rel=2e-3)


def test_the_shield_reads_the_own_velocity_from_the_observation_vx_vy_entries():
    """Shield.__call__ on a full observation: the braking-bound case of test_the_braking_bound_by_hand (ray 0 at
    0.03 + 0.26839 m, brake 1) with the robot's own vx = 0.8 m/s, vy = 0 in the observation: told 0.6 - 0.2
    = 0.4 m/s.  Read with vx and vy swapped it would see no closing speed and allow 0.6."""
    from agents.shield import Shield

    env = placed_env(n=1, lidar=True)
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped
    shield = Shield(brake=1.0)
    shield.reset(raw)
    g = shield.geometry
    env.close()
    gaps = np.full(len(g.dirs), 5.0)
    gaps[0] = 0.03 + 12 / 14 * (-0.72 + 1.44 * math.log(2)) + 0.6 * 0.05
    row = np.zeros(raw.layout.size)
    row[g.slice] = _ray_gaps(g, gaps)[0]
    row[raw.layout.index("vx")] = 0.8
    out = shield(np.array([[1.0, 0.0, 0.0]]), row[None, :])
    assert out[0, 0] * g.scale[0] == pytest.approx(0.4, abs=4e-3)
    assert shield.steps == 1 and shield.filtered == 1


def test_the_filtered_rate_restarts_with_each_episode():
    """Episode 1 drives at the wall (the filter cuts many steps); after reset the robot is 0.82 m from the wall,
    beyond the 0.3 m activation, so one step of episode 2 is filtered 0 times of 1: rate 0.0, not episode 1's
    count carried over."""
    policy = ShieldedPolicy(Forward())
    env = placed_env(n=1, obstacles=[box((2.5, 0.0), (0.4, 3.0))], lidar=True)
    obs, _ = env.reset(seed=0)
    policy.reset(env, 0)
    for _ in range(120):
        obs, *_ = env.step(policy.act(obs))
    assert policy.metrics()["shield_filtered_rate"] > 0
    obs, _ = env.reset(seed=1)
    policy.reset(env, 1)
    policy.act(obs)
    env.close()
    assert policy.shield.steps == 1
    assert policy.metrics()["shield_filtered_rate"] == 0.0


def test_filter_dict_passes_only_the_agents_that_acted():
    """Observations for robot_0 and robot_1, an action for robot_0 only (robot_1 is done): the result holds
    robot_0's action (far from everything, unchanged) and no action for robot_1."""
    from agents.shield import Shield

    env = placed_env(n=2, lidar=True)
    obs, _ = env.reset(seed=0)
    shield = Shield()
    shield.reset(env.unwrapped)
    env.close()
    out = shield.filter_dict({"robot_0": np.array([0.0, 0.0, 0.0])}, obs)
    assert list(out) == ["robot_0"]
    np.testing.assert_array_equal(out["robot_0"], [0.0, 0.0, 0.0])


def test_each_sweep_of_the_sequential_projection_halves_the_excess_of_two_rays_at_135_degrees():
    """Rays 0 (u = (1, 0)) and 1 (u = (-1, 1) / sqrt 2), both at the margin (bound 0): v_x <= 0 and v_y <= v_x.
    From v = (0, 1) a sweep leaves ray 0 alone (v_x = 0) and projects onto ray 1: v . u = 1 / sqrt 2, so v =
    (0, 1) - (1 / sqrt 2) u = (0.5, 0.5), which breaks ray 0 again; each later sweep maps (a, a) to (0, a)
    and then to (a / 2, a / 2). After the filter's 4 sweeps v = (0.0625, 0.0625) (one sweep would leave
    (0.5, 0.5)); the exact projection onto the intersection, (0, 0), is only approached."""
    dirs = np.array([[1.0, 0.0], [-math.sqrt(0.5), math.sqrt(0.5)]])
    big = np.array([2.0, 2.0])
    v = filter_velocity(np.array([0.0, 1.0]), dirs, np.array([0.03, 0.03]), big, 0.03, 1.0, 0.3)
    np.testing.assert_allclose(v, [0.0625, 0.0625], atol=1e-12)
    v = filter_velocity(np.array([0.0, 1.0]), dirs, np.array([0.03, 0.03]), big, 0.03, 1.0, 0.3, sweeps=1)
    np.testing.assert_allclose(v, [0.5, 0.5], atol=1e-12)


def test_a_command_moved_by_float_noise_is_not_counted_as_filtered():
    """Ray 0 (straight ahead) at 0.03 m - 3e-11 m with margin 0.03 m and horizon 0.3 s: bound -1e-10 m/s.
    A robot commanded to stand still is moved to v_x = -1e-10, below the 1e-9 m/s tolerance: unchanged. One
    commanded forward at 0.5 m/s is cut to -1e-10: changed."""
    from types import SimpleNamespace

    from agents.shield import shield_actions

    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    geometry = SimpleNamespace(max_range=1.0, own=np.zeros(4), dirs=dirs, scale3=np.ones(3))
    lidar = np.array([[0.03 - 3e-11, 1.0, 1.0, 1.0]] * 2)
    out, changed = shield_actions(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]), lidar, geometry, 0.03, 0.3, 0.3)
    np.testing.assert_allclose(out[:, 0], [-1e-10, -1e-10], rtol=1e-5)
    assert changed.tolist() == [False, True]
