"""The safety filter's detour rule (agents/detour.py) against numbers worked out by hand.

One robot, the load at the origin, the robot 0.25 + 0.98 = 1.23 m ahead of it facing away (``placed_env``),
so its attachment point is 0.98 m straight behind it: ray 32 of 64 (180 degrees). A thin bar 0.72-0.76 m
from the load's centre, |y| <= 0.3 m, crosses the cable 1.23 - 0.76 = 0.47 m behind the robot: rays
32 +- k for k <= 5 see it at 0.47 / cos(k 5.625 deg) (their y = 0.47 tan(28.125 deg) = 0.251 m <= 0.3;
k = 6: 0.47 tan(33.75 deg) = 0.314 m > 0.3, clear to the LiDAR's 6 m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.detour import SHORT, DetourGeometry, blocked_cables, detour_actions, detour_direction
from agents.shield import Shield, ShieldedPolicy, make_detour
from cabletow_env.policy import Policy, make_policy
from placed import box, placed_env

RAYS = 64
STEP = 2 * math.pi / RAYS


def _bar_env(x=0.74, y=(-0.3, 0.3), n=1):
    yc, h = 0.5 * (y[0] + y[1]), y[1] - y[0]
    env = placed_env(n, lidar=True, obstacles=[box((x, yc), (0.04, h))])
    obs, _ = env.reset(seed=0)
    return env, obs


def _row(raw, attach=(-0.98, 0.0), load=(-1.23, 0.0), ranges=None, mates=(), heading=0.0):
    """An observation row of ``raw``'s layout with the entries the rule reads set by hand (``heading``: the
    load's heading minus the robot's)."""
    L = raw.layout
    o = np.zeros(L.size)
    o[L.index("attach_dx")], o[L.index("attach_dy")] = attach
    o[L.index("load_dx")], o[L.index("load_dy")] = load
    o[L.index("load_cos")], o[L.index("load_sin")] = math.cos(heading), math.sin(heading)
    rng = float(raw.config["lidar"]["range"])
    o[L.lidar_slice] = (np.full(RAYS, rng) if ranges is None else np.asarray(ranges)) / rng
    for j, (mx, my) in enumerate(mates):
        o[L.index(f"mate{j}_dx")], o[L.index(f"mate{j}_dy")], o[L.index(f"mate{j}_mask")] = mx, my, 1.0
    return o[None]


def _segment_ranges(x_face, y_lo, y_hi, far=6.0):
    """Ranges of the 64 rays from the origin to a vertical face at x = x_face (< 0, behind) spanning y_lo..y_hi:
    the wall of :func:`_wall_ranges` seen along -x (its lateral offset, anticlockwise of -x, is -y)."""
    return _wall_ranges(math.pi, -x_face, -y_hi, -y_lo, far)


def test_a_bar_across_the_cable_blocks_it_and_the_env_agrees():
    env, obs = _bar_env()
    raw = env.unwrapped
    g = DetourGeometry(raw)
    o = obs["robot_0"][None]
    assert raw.cable_crossings().tolist() == [True]
    np.testing.assert_allclose(o[0, g.attach], [-0.98, 0.0], atol=1e-6)
    r = o[0, g.slice] * g.max_range
    for k in range(6):  # rays 32 +- k see the bar's face 0.47 m behind the robot
        np.testing.assert_allclose([r[32 + k], r[32 - k]], 0.47 / math.cos(k * STEP), rtol=1e-4)
    assert r[26] == r[38] == pytest.approx(6.0)
    assert blocked_cables(o, g).tolist() == [True]
    # the same world without the bar: nothing blocks
    env2 = placed_env(1, lidar=True)
    obs2, _ = env2.reset(seed=0)
    assert blocked_cables(obs2["robot_0"][None], DetourGeometry(env2.unwrapped)).tolist() == [False]


def _wall_ranges(theta, dist, lat_lo, lat_hi, far=6.0):
    """Ranges of the 64 rays to a wall perpendicular to the direction ``theta``, ``dist`` ahead along it,
    spanning lateral offsets lat_lo..lat_hi (anticlockwise positive): ray j at delta = j STEP - theta meets
    it at dist / cos(delta), dist tan(delta) to the side."""
    r = np.full(RAYS, far)
    for j in range(RAYS):
        delta = j * STEP - theta
        if math.cos(delta) > 0 and lat_lo <= dist * math.tan(delta) <= lat_hi:
            r[j] = dist / math.cos(delta)
    return r


def test_a_cable_between_two_rays_is_checked_with_the_rays_either_side_of_it():
    """Cable at 37 deg, between rays 6 (33.75 deg) and 7 (39.375 deg). A wall across it 0.47 m ahead,
    |lateral| <= 0.3 m: rays 6 and 7 hit it at 0.47 / cos(3.25 deg) = 0.4708 m and 0.47 / cos(2.375 deg) =
    0.4704 m, 0.0267 m clockwise and 0.0195 m anticlockwise of the line: blocked. The wall's part
    anticlockwise of the line only (lateral 0.05-0.3 m: ray 7 at 0.0195 m misses it, rays 8 on hit it), or
    its part clockwise of it: not crossed."""
    env, _ = _bar_env()
    raw = env.unwrapped
    g = DetourGeometry(raw)
    th = math.radians(37.0)
    u = (math.cos(th), math.sin(th))
    row = dict(attach=(0.98 * u[0], 0.98 * u[1]), load=(1.23 * u[0], 1.23 * u[1]), heading=th)
    r = _wall_ranges(th, 0.47, -0.3, 0.3)
    np.testing.assert_allclose(r[6:8], [0.47 / math.cos(math.radians(3.25)), 0.47 / math.cos(math.radians(2.375))])
    assert blocked_cables(_row(raw, ranges=r, **row), g).tolist() == [True]
    one_side = _wall_ranges(th, 0.47, 0.05, 0.3)
    assert one_side[6] == one_side[7] == 6.0 and (one_side[8:11] < 1).all()
    assert blocked_cables(_row(raw, ranges=one_side, **row), g).tolist() == [False]
    # a wall ending just clockwise of the line (lateral -0.3..-0.01 m): rays 5 and 6 hit it at -0.0735 and
    # -0.0267 m, ray 7 (+0.0195 m) misses it; both hits on one side, so the cable passes beside it
    short = _wall_ranges(th, 0.47, -0.3, -0.01)
    assert (short[5:7] < 1).all() and short[7] == 6.0
    assert blocked_cables(_row(raw, ranges=short, **row), g).tolist() == [False]


def test_the_detour_goes_round_the_near_end_one_ray_beyond_the_first_clear_one():
    """Symmetric bar: rays 27-37 blocked, 26 and 38 clear at k = 6; anticlockwise is searched first, so
    ray 32 + 6 + 1 = 39 (219.375 deg). Ray 32 + k points to 180 + 5.625 k degrees, so at x = -0.47 it is
    0.47 tan(5.625 k) below the cable line (ray 32 - k as far above)."""
    env, obs = _bar_env()
    g = DetourGeometry(env.unwrapped)
    o = obs["robot_0"]
    r = o[g.slice] * g.max_range
    assert detour_direction(r, o[g.attach], RAYS) == 39
    # a face spanning y in [-0.1, 0.3] blocks rays 32 + k for 0.47 tan(5.625 k) <= 0.1, k <= 2
    # (k = 2: 0.0935; k = 3: 0.1427), and 32 - k up to k = 5: the clear side is k = 3 anticlockwise: 32 + 4 = 36
    r2 = _segment_ranges(-0.47, -0.1, 0.3)
    assert [j for j in range(26, 39) if r2[j] < 6.0] == list(range(27, 35))
    assert detour_direction(r2, np.array([-0.98, 0.0]), RAYS) == 36
    # mirrored (y in [-0.3, 0.1]): anticlockwise blocked to k = 5, clockwise clear at k = 3: 32 - 4 = 28
    r3 = _segment_ranges(-0.47, -0.3, 0.1)
    assert detour_direction(r3, np.array([-0.98, 0.0]), RAYS) == 28
    # nothing reaches 0.98 m in any direction: no detour
    assert detour_direction(np.full(RAYS, 0.5), np.array([-0.98, 0.0]), RAYS) is None


def test_the_detour_command_is_the_slower_axis_limit_along_the_chosen_ray():
    """Command limits (1.0, 0.5) m/s: speed 0.5 m/s along 219.375 deg = (-0.3866, -0.3170) m/s, i.e. the
    normalized action (-0.3866, -0.6339); the yaw rate is the policy's; an unblocked robot is untouched."""
    env, obs = _bar_env()
    raw = env.unwrapped
    g = DetourGeometry(raw)
    np.testing.assert_allclose(g.scale, [1.0, 0.5])
    blocked = obs["robot_0"]
    free = _row(raw)  # same attachment, nothing seen
    acts = np.array([[0.9, 0.1, 0.3], [0.9, 0.1, 0.3]])
    out, done = detour_actions(acts, np.stack([blocked, free[0]]), g)
    a = math.radians(219.375)
    np.testing.assert_allclose(out[0], [0.5 * math.cos(a) / 1.0, 0.5 * math.sin(a) / 0.5, 0.3], atol=1e-9)
    np.testing.assert_allclose(out[1], acts[1])
    assert done.tolist() == [True, False]


def test_a_bar_at_the_attachment_end_or_beside_the_line_does_not_block():
    env, _ = _bar_env()
    raw = env.unwrapped
    g = DetourGeometry(raw)
    # the face 0.90 m behind: it crosses the line at 0.90 > 0.98 - SHORT = 0.83 m (the load's own face region)
    assert 0.98 - SHORT == pytest.approx(0.83)
    assert blocked_cables(_row(raw, ranges=_segment_ranges(-0.90, -0.3, 0.3)), g).tolist() == [False]
    assert blocked_cables(_row(raw, ranges=_segment_ranges(-0.80, -0.3, 0.3)), g).tolist() == [True]
    # a face beside the line, y in [0.12, 0.5] (rays 32 - 3 .. 32 - 8 hit it, all on one side): not crossed
    r = _segment_ranges(-0.47, 0.12, 0.5)
    assert (r < 6).sum() > 0
    assert blocked_cables(_row(raw, ranges=r), g).tolist() == [False]


def test_the_load_and_a_teammate_across_the_line_do_not_count():
    env, _ = _bar_env()
    raw = env.unwrapped
    g = DetourGeometry(raw)
    # the load's box (0.5 m x 0.5 m) centred 0.75 m behind the robot: its near face 0.5 m behind spans
    # |y| <= 0.25, the attachment on its far face (a cable over the load): rays hit the load, not an obstacle
    r = _segment_ranges(-0.5, -0.25, 0.25)
    assert blocked_cables(_row(raw, load=(-0.75, 0.0), ranges=r), g).tolist() == [False]
    # the load turned 90 deg against the robot: the robot sits at (0, -0.75) in the load's frame (not at
    # (0.75, 0)), its backward rays point along the load's +y and still meet the same face 0.5 m away
    assert blocked_cables(_row(raw, load=(-0.75, 0.0), ranges=r, heading=math.pi / 2), g).tolist() == [False]
    # turned 45 deg, the load is a diamond whose near corner is 0.75 - 0.25 sqrt(2) = 0.3964 m behind the
    # robot; its near faces x = -0.3964 - |y| meet the ray 32 +- k at 0.3964 / (cos(k STEP) - sin(k STEP))
    # (0.4418 m for k = 1). Those hits are on the load, though 0.31-0.35 m behind its centre along the robot's
    # x axis (outside the box as the robot is turned, inside it as the load is turned)
    near = 0.75 - 0.25 * math.sqrt(2)
    r = np.full(RAYS, 6.0)
    for k in range(-4, 5):
        rk = near / (math.cos(abs(k) * STEP) - math.sin(abs(k) * STEP))
        if rk * math.sin(abs(k) * STEP) <= 0.25 * math.sqrt(2):
            r[32 + k] = rk
    assert r[33] == pytest.approx(0.4418, abs=1e-4)
    assert blocked_cables(_row(raw, load=(-0.75, 0.0), ranges=r, heading=math.pi / 4), g).tolist() == [False]
    # the same hits with the load where placed_env has it (1.23 m behind): an obstacle
    assert blocked_cables(_row(raw, ranges=r), g).tolist() == [True]
    # a teammate centred 0.6 m behind: hits within its circumradius (0.2915 m) + 0.05 m of it do not count
    assert g.mate_radius == pytest.approx(0.5 * math.hypot(0.5, 0.3))
    r = _segment_ranges(-0.45, -0.15, 0.15)
    assert blocked_cables(_row(raw, ranges=r, mates=[(-0.6, 0.0)]), g).tolist() == [False]
    assert blocked_cables(_row(raw, ranges=r, mates=[(-0.6, 2.0)]), g).tolist() == [True]


class Forward(Policy):
    name = "forward"

    def act(self, observations):
        return {a: np.array([1.0, 0.0, 0.0], dtype=np.float32) for a in observations}


def test_detour_specs_keep_the_recorded_filter_and_count_the_detoured_steps(tmp_path):
    p = make_policy("detour:scripted")
    assert isinstance(p, ShieldedPolicy) and p.name == "detour:scripted"
    assert p.shield.settings["detour"] is True and p.shield.settings["margin"] == 0.03
    safe = make_policy("detour:safe:scripted")
    assert safe.shield.settings == {"margin": 0.03, "horizon": 0.3, "activation": 0.3, "brake": 0.7,
                                    "rotation": True, "detour": True}
    assert make_policy("detour:scripted", margin=0.05).shield.settings["margin"] == 0.05
    with pytest.raises(ValueError, match="detour must be true or false"):
        Shield(detour="yes")
    with pytest.raises(ValueError, match="detour:SPEC"):
        make_policy("detour")
    env, obs = _bar_env()
    policy = ShieldedPolicy(Forward(), detour=True)
    policy.reset(env, seed=0)
    out = policy.act(obs)
    a = math.radians(219.375)
    np.testing.assert_allclose(out["robot_0"][:2], [0.5 * math.cos(a), math.sin(a)], atol=1e-6)
    assert policy.shield.detoured == 1 and policy.metrics()["detour_rate"] == 1.0
    assert "detour_rate" not in ShieldedPolicy(Forward()).metrics()


def test_the_train_config_takes_shield_detour():
    from agents.train import resolve_config, shield_settings

    cfg = resolve_config(sets=["shield.enabled=true", "shield.detour=true"])
    assert shield_settings(cfg)["detour"] is True
    assert shield_settings(resolve_config(sets=["shield.enabled=true"]))["detour"] is False
    with pytest.raises(ValueError, match="shield.detour: expected true or false, got 2"):
        resolve_config(sets=["shield.enabled=true", "shield.detour=2"])
    with pytest.raises(ValueError, match="config.shield.detour: expected true or false, got 'yes'"):
        resolve_config(data={"shield": {"enabled": True, "detour": "yes"}})


def test_both_training_paths_apply_the_detour_rule_alike(tmp_path):
    """A wall across robot 0's cable at the start (the scene of test_crossing_input): with shield.detour the
    one-by-one training env and the batched worlds both send robot 0 round it in every step; without it neither
    does."""
    import yaml

    from agents.batched_training import BatchedTrainingEnv
    from agents.train import _EnvFactory, resolve_config
    from test_crossing_input import WALL

    scene = tmp_path / "wall.yaml"
    scene.write_text(yaml.safe_dump({
        "name": "wall", "bounds": [-5.0, -5.0, 10.0, 5.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": 6.0, "y": 0.0, "tolerance": 0.3}, "max_cycles": 40, "obstacles": WALL}))
    counts = {}
    for detour in (True, False):
        cfg = resolve_config(data={"shield": {"enabled": True, "detour": detour},
                                   "env": {"scenario": str(scene), "n_robots": 3, "max_cycles": 40, "lidar": True}})
        one = _EnvFactory(cfg, str(scene))()
        obs, _ = one.reset(seed=0)
        batch = BatchedTrainingEnv([_EnvFactory(cfg, str(scene))()])
        batch.reset(seed=0)
        forward = np.tile([0.5, 0.0, 0.0], (3, 1)).astype(np.float32)
        for _ in range(10):
            one.step({a: forward[i] for i, a in enumerate(one.agents)})
            batch.step(forward[None])
        assert one.shield.settings["detour"] is detour and batch.shield.settings["detour"] is detour
        counts[detour] = (one.shield.detoured, batch.shield.detoured)
        first = blocked_cables(np.stack([obs[a] for a in one.possible_agents]), DetourGeometry(one.unwrapped))
        assert first.tolist() == [True, False, False]
    # 10 policy steps of 0.05 s at the detour speed (the slower axis limit, 0.5 m/s) walk robot 0 at most
    # 0.25 m along the 1.2 m wall: its cable stays blocked, so the rule acts in every step of both paths
    assert counts[True] == (10, 10)
    assert counts[False] == (0, 0)
