"""Scenario geometry: the documented gaps, the random generator's guarantees."""

import numpy as np
import pytest

from cabletow_env import cabletow_v0
from cabletow_env.scenarios import _corridor_exists, load_scenario_spec


def test_narrow_gap_is_2_2_m_and_narrower_than_the_taut_team():
    spec = load_scenario_spec("narrow_gap")
    upper, lower = spec.obstacles
    gap = upper[:, 1].min() - lower[:, 1].max()
    assert gap == pytest.approx(2.2)
    env = cabletow_v0.parallel_env(scenario="narrow_gap")
    env.reset(seed=0)
    p = env.params
    # taut team with side cables normal to the load: 2 * (half load + l0 + half robot length)
    width = 2 * (p.load.height / 2 + p.cable.length + p.robot.length / 2)
    assert width == pytest.approx(3.0) and width > gap


def test_scaling_gap_works_for_every_team_size():
    for n in range(1, 13):
        env = cabletow_v0.parallel_env(scenario="scaling_gap", n_robots=n)
        obs, _ = env.reset(seed=0)
        assert len(obs) == n


def _corridor_spec():
    """Start (0, 0), goal (6, 0) in a 10 x 6 m world; the obstacles are given to _corridor_exists."""
    return load_scenario_spec({"name": "t", "bounds": [-2, -3, 8, 3], "start": {"x": 0, "y": 0},
                               "goal": {"x": 6, "y": 0}})


def test_corridor_check_blocks_a_closed_wall_and_passes_a_load_wide_gap():
    spec = _corridor_spec()
    wall = [np.array([[3.0, -3.0], [3.4, -3.0], [3.4, 3.0], [3.0, 3.0]])]
    assert not _corridor_exists(wall, spec, clearance=0.3)
    # a gap of 1.0 m between y = -0.5 and 0.5: a disc of radius 0.3 passes, one of 0.6 does not
    gap = [np.array([[3.0, -3.0], [3.4, -3.0], [3.4, -0.5], [3.0, -0.5]]),
           np.array([[3.0, 0.5], [3.4, 0.5], [3.4, 3.0], [3.0, 3.0]])]
    assert _corridor_exists(gap, spec, clearance=0.3)
    assert not _corridor_exists(gap, spec, clearance=0.6)


def test_random_obstacles_keep_their_distance_from_the_start_and_the_goal():
    """The generator's guarantee, over 100 draws with obstacles drawn close to both: no obstacle within 1.9 m of
    the start's centre (the start formation reaches about 1.6 m out: attachment 0.25 m, cable 0.98 m, robot
    0.5 m long and 0.3 m wide; plus 0.3 m), none within the load's half-diagonal + 0.5 m of the goal."""
    import math

    from cabletow_env.scenarios import _point_polygon_distance, load_scenario_spec

    from cabletow_env.config import config_path, load_yaml

    data = load_yaml(config_path("scenarios", "random.yaml"))
    # obstacle centres drawn from 1-4 m ahead of the start and from 4.5-6.5 m (the goal is at 9 m in the shipped
    # file; put here at 5.5 m), so both bounds are tested often
    data["random"]["region"] = [1.0, -2.5, 6.5, 2.5]
    data["goal"]["x"] = 5.5
    spec = load_scenario_spec(data)
    half = 0.5 * math.hypot(0.5, 0.5)
    start, goal = np.array(spec.start[:2]), np.array(spec.goal)
    near_start, near_goal = [], []
    for seed in range(100):
        obstacles = spec.build(np.random.default_rng(seed), half).obstacles
        near_start.append(min(_point_polygon_distance(start, o) for o in obstacles))
        near_goal.append(min(_point_polygon_distance(goal, o) for o in obstacles))
    assert min(near_start) > 1.9 and min(near_goal) > half + 0.5
    # the bounds are reached: obstacles are drawn up to them, not far from them
    assert min(near_start) < 2.0 and min(near_goal) < half + 0.6


def test_random_obstacles_leave_a_corridor_as_wide_as_the_load_plus_the_configured_margin():
    """``random.corridor_margin`` is honoured: with 10-14 obstacles of 1.0-1.5 m and a 0.4 m margin (dense enough
    that about one draw in twenty has a corridor for the bare load but not for the margin), every world leaves the
    load a corridor with 0.4 m to spare (``_corridor_exists`` is checked by hand in the test above)."""
    import math

    from cabletow_env.config import config_path, load_yaml
    from cabletow_env.scenarios import load_scenario_spec

    data = load_yaml(config_path("scenarios", "random.yaml"))
    data["random"].update(n_obstacles=[10, 14], radius=[1.0, 1.5], corridor_margin=0.4)
    spec = load_scenario_spec(data)
    half = 0.5 * math.hypot(0.5, 0.5)
    for seed in range(60):
        obstacles = list(spec.build(np.random.default_rng(seed), half).obstacles)
        assert _corridor_exists(obstacles, spec, clearance=half + 0.4), seed


def test_random_obstacles_have_the_configured_size_count_and_place():
    """Each obstacle is a polygon inscribed in a circle of radius at most 0.8 m (then squashed, never stretched):
    no two vertices more than 1.6 m apart; 3-7 vertices; every vertex within 0.8 m of the centres' region
    x 2.5 .. 7.5, y -2.5 .. 2.5; 4-7 obstacles (configs/scenarios/random.yaml)."""
    import math

    from cabletow_env.scenarios import load_scenario_spec

    spec = load_scenario_spec("random")
    widest = 0.0
    for seed in range(100):
        obstacles = spec.build(np.random.default_rng(seed), 0.5 * math.hypot(0.5, 0.5)).obstacles
        assert 4 <= len(obstacles) <= 7
        for o in obstacles:
            assert 3 <= len(o) <= 7
            d = np.linalg.norm(o[:, None, :] - o[None, :, :], axis=2).max()
            widest = max(widest, d)
            assert d <= 1.6 + 1e-9
            assert (o[:, 0] >= 1.7 - 1e-9).all() and (o[:, 0] <= 8.3 + 1e-9).all() and (np.abs(o[:, 1]) <= 3.3 + 1e-9).all()
    assert widest > 1.2  # the sizes reach towards the bound


def test_random_scenario_obstacles_are_convex_and_keep_start_and_goal_free():
    from cabletow_env.scenarios import convex_polygon

    env = cabletow_v0.parallel_env(scenario="random")
    for seed in range(10):
        env.reset(seed=seed)  # reset itself rejects a start pose in collision
        snap = env.snapshot()
        assert 4 <= len(snap.obstacles) <= 7
        for o in snap.obstacles:
            np.testing.assert_allclose(convex_polygon(o), o)  # already convex and anticlockwise
        spec = env.spec_
        assert _corridor_exists(list(snap.obstacles), spec, clearance=0.5 * np.hypot(0.5, 0.5))


def test_start_noise_is_seeded_bounded_and_can_be_switched_off():
    env = cabletow_v0.parallel_env(scenario="open_field")
    starts = []
    for seed in (0, 1, 0):
        env.reset(seed=seed)
        snap = env.snapshot()
        starts.append((snap.load.x, snap.load.y, snap.load.theta))
        assert abs(snap.load.x) <= 0.1 and abs(snap.load.y) <= 0.1 and abs(snap.load.theta) <= np.radians(5)
        for c in snap.cables:
            assert 0.92 - 1e-9 <= c.length / snap.params.cable.length <= 0.98 + 1e-9
    assert starts[0] == starts[2] and starts[0] != starts[1]
    fixed = cabletow_v0.parallel_env(scenario={"name": "f", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0},
                                               "goal": {"x": 6, "y": 0},
                                               "start_noise": {"xy": 0, "theta": 0, "cable": [0.98, 0.98]}})
    fixed.reset(seed=4)
    assert fixed.snapshot().load.x == 0.0


def test_bad_start_noise_is_named():
    with pytest.raises(ValueError, match="start_noise.cable"):
        cabletow_v0.parallel_env(scenario={"name": "f", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0},
                                           "goal": {"x": 6, "y": 0}, "start_noise": {"cable": [0.9, 1.2]}})
