"""Scenario content checks: worlds that cannot hold an episode are refused when the env is made.

Every world here is placed by hand; the comments give the geometry that decides the outcome.  The
load is the default 0.5 x 0.5 m box (half-size 0.25 m)."""

import dataclasses
import math
import time

import numpy as np
import pytest
import yaml

from cabletow_env import cabletow_v0
from cabletow_env.config import YAML_MAX_BYTES, ConfigError, load_yaml
from cabletow_env.feasibility import check_world, free_grid, polygons_overlap, reachable
from cabletow_env.physics import WALL_RADIUS
from cabletow_env.scenarios import convex_polygon, load_scenario_spec, scenario_names

BASE = {"name": "t", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 6, "y": 0}}


def box(cx, cy, w, h):
    return {"box": {"center": [cx, cy], "size": [w, h]}}


def make(**change):
    return cabletow_v0.parallel_env(scenario=dict(BASE, **change))


def test_goal_inside_an_obstacle():
    with pytest.raises(ConfigError, match=r"goal: \(6.0, 0.0\) is inside .*obstacles\[0\]"):
        make(obstacles=[box(6, 0, 1, 1)])


def test_goal_next_to_an_obstacle_closer_than_the_load_half_size():
    # box face at x = 6.2, goal at 6.0: 0.2 m < 0.25 m
    with pytest.raises(ConfigError, match=r"goal.*obstacles\[0\]"):
        make(obstacles=[box(6.7, 0, 1, 1)])
    make(obstacles=[box(6.8, 0, 1, 1)])  # face at 6.3: 0.3 m, the load fits


def test_walled_in_goal_is_named():
    # a closed ring of four boxes around the goal (6, 0): inner square 5..7 x -1..1
    ring = [box(6, 1.2, 2.8, 0.4), box(6, -1.2, 2.8, 0.4), box(4.8, 0, 0.4, 2.0), box(7.2, 0, 0.4, 2.0)]
    with pytest.raises(ConfigError, match=r"goal: \(6.0, 0.0\) cannot be reached.*walled in"):
        make(obstacles=ring)
    make(obstacles=ring[:3])  # one side open: reachable


@pytest.mark.parametrize("gap,ok", [(0.2, False), (0.6, True)])
def test_gap_narrower_than_the_load_blocks_the_path(gap, ok):
    # a wall across the whole width at x = 3 (0.4 m thick) with a gap of `gap` m centred on y = 0
    h = (6 - gap) / 2
    wall = [box(3, gap / 2 + h / 2, 0.4, h), box(3, -gap / 2 - h / 2, 0.4, h)]
    if ok:
        make(obstacles=wall)
    else:
        with pytest.raises(ConfigError, match="cannot be reached"):
            make(obstacles=wall)



def test_a_long_load_is_checked_by_its_short_half_size():
    """A 1.0 x 0.4 m load covers at any heading only the disc of half its short side, 0.2 m, so that is what the
    goal and the path must leave free (a 0.5 m check, half the long side, refuses worlds the load gets through
    side first).  Goal (6, 0) with an obstacle face at x = 6.3 (0.3 m >= 0.2 m): accepted; face at 6.15
    (0.15 m < 0.2 m): refused.  A 0.5 m gap in a wall across the world: the load's 0.4 m side fits, accepted
    (inflated by 0.2 - 0.1 = 0.1 m per side, one grid cell, the grid still has 0.3 m); a 0.15 m gap, narrower than
    2 x 0.1 m, is closed on the grid: refused."""
    long_load = {"load": {"width": 1.0, "height": 0.4}}

    def build(obstacles):
        return cabletow_v0.parallel_env(scenario=dict(BASE, obstacles=obstacles), physics=long_load)

    build([box(6.8, 0, 1, 1)])
    with pytest.raises(ConfigError, match=r"goal.*within the load's half-size 0.2 m of obstacles\[0\]"):
        build([box(6.65, 0, 1, 1)])
    for gap, ok in ((0.5, True), (0.15, False)):
        h = (6 - gap) / 2
        wall = [box(3, gap / 2 + h / 2, 0.4, h), box(3, -gap / 2 - h / 2, 0.4, h)]
        if ok:
            build(wall)
        else:
            with pytest.raises(ConfigError, match="cannot be reached"):
                build(wall)

def test_load_overlapping_an_obstacle_at_the_start():
    # the load spans x -0.25..0.25; the box spans 0.2..0.4
    with pytest.raises(ConfigError, match=r"start: the load .* overlaps obstacles\[0\]"):
        make(obstacles=[box(0.3, 0, 0.2, 0.2)])


def test_obstacle_outside_the_bounds():
    with pytest.raises(ConfigError, match=r"obstacles\[0\]: spans x 7.5..8.5.*outside the bounds"):
        make(obstacles=[box(8, 2, 1, 0.5)])


def test_obstacle_touching_the_bounds_is_allowed():
    make(obstacles=[box(3, 2.5, 0.4, 1.0)])  # y 2..3, flush with ymax = 3


def test_self_intersecting_polygon():
    # a pentagram: the vertices of a regular pentagon taken every second one (winds twice)
    pts = [[math.cos(2 * math.pi * 2 * k / 5 + math.pi / 2), math.sin(2 * math.pi * 2 * k / 5 + math.pi / 2)]
           for k in range(5)]
    with pytest.raises(ConfigError, match="intersects itself"):
        convex_polygon(pts)
    pent = [[math.cos(2 * math.pi * k / 5), math.sin(2 * math.pi * k / 5)] for k in range(5)]
    assert convex_polygon(pent).shape == (5, 2)


def test_repeated_vertex_polygon():
    with pytest.raises(ConfigError, match="consecutive vertices coincide"):
        convex_polygon([[0, 0], [1, 0], [1, 0], [0, 1]])


@pytest.mark.parametrize("kw", [{"reward": {"progress": float("nan")}}, {"termination": {"max_speed": float("inf")}},
                                {"physics": {"load_presets": {"nominal": {"mass": float("nan")}}}},
                                {"physics": {"attachments": [[0.25, float("nan")], [0, 0.25], [-0.25, 0]]}}])
def test_non_finite_overrides(kw):
    with pytest.raises(ConfigError, match="finite"):
        cabletow_v0.parallel_env(scenario="open_field", **kw)


def test_non_finite_override_in_a_scenario_file(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(BASE) + "overrides:\n  reward:\n    progress: .nan\n")
    with pytest.raises(ConfigError, match=r"reward.progress: expected a finite number, got nan"):
        cabletow_v0.parallel_env(scenario=str(p))


def test_start_noise_that_pushes_the_team_through_a_wall():
    # n = 3: robot 0 hangs off the load's right face (y = -0.25) at up to 0.98 l0, its far end at
    # y = -0.25 - 0.98 - 0.25 = -1.48; with xy noise 1.0 m it reaches -2.48 (inside y = -3 + wall);
    # with 2.0 m it reaches -3.48, beyond the wall
    make(start_noise={"xy": 1.0})
    with pytest.raises(ConfigError, match="start_noise.*outside the walls"):
        make(start_noise={"xy": 2.0})



def test_team_extent_puts_the_robots_at_the_largest_cable_fraction():
    """Start noise xy 0.1 m, heading 0, cable fractions 0.5 .. 0.9; three robots on the 0.5 m load's right, front and
    left faces.  The farthest a robot gets is at 0.9 l0: the front robot's centre at x = 0.25 + 0.9 = 1.15, its nose
    0.25 m further, 1.40, plus 0.1 m of noise: xmax 1.5; the right and left robots likewise reach y -1.5 and 1.5;
    behind, the load's back face -0.25 - 0.1 = -0.35.  At the smallest fraction (0.5) the box would be 0.4 m
    smaller on three sides."""
    from cabletow_env.feasibility import team_extent
    from cabletow_env.params import PhysicalParams

    spec = load_scenario_spec(dict(BASE, start_noise={"xy": 0.1, "theta": 0.0, "cable": [0.5, 0.9]}))
    assert team_extent(spec, PhysicalParams(n_robots=3)) == pytest.approx((-0.35, -1.5, 1.5, 1.5), abs=1e-12)

def test_flood_fill_on_a_hand_grid():
    free = np.array([[1, 1, 1, 1],
                     [0, 0, 0, 1],
                     [1, 1, 0, 1],
                     [1, 1, 1, 1]], dtype=bool)
    assert reachable(free, (0, 0), (2, 0))  # around the right column and back along the bottom row
    free[3, 3] = False
    assert not reachable(free, (0, 0), (2, 0))
    assert not reachable(free, (1, 0), (0, 0))  # a blocked start


def test_free_grid_marks_the_inflated_box():
    # 0.1 m cells on [0, 1] x [0, 1]; a box 0.4..0.6 inflated by 0.1 covers cell centres 0.35..0.65
    g = free_grid([np.array([[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]])], (0, 0, 1, 1), 0.1, 0.1)
    assert g.shape == (10, 10)
    assert not g[3:7, 3:7].any()
    assert g[2, 5] and g[7, 5] and g[5, 2] and g[5, 7]


def test_polygons_overlap_by_hand():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert polygons_overlap(sq, sq + 0.5)
    assert not polygons_overlap(sq, sq + [1.0, 0.0])  # touching along an edge
    assert not polygons_overlap(sq, sq + [1.5, 1.5])


def test_every_shipped_scenario_passes():
    for name in scenario_names():
        cabletow_v0.parallel_env(scenario=name)
    for n in range(1, 13):
        cabletow_v0.parallel_env(scenario="scaling_gap", n_robots=n)


def test_random_worlds_pass_the_content_check_over_200_seeds():
    env = cabletow_v0.parallel_env(scenario="random")
    spec, params = env.spec_, env.params
    half = 0.5 * math.hypot(params.load.width, params.load.height)
    for seed in range(200):
        world = spec.build(np.random.default_rng(seed), half)
        check_world(dataclasses.replace(spec, obstacles=world.obstacles, random=None), params, WALL_RADIUS)


def _write(tmp_path, text):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_billion_laughs_is_refused_quickly(tmp_path):
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for k in range(1, 10):
        lines.append(f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 10) + "]")
    p = _write(tmp_path, "\n".join(lines) + "\n")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="aliases are expanded"):
        load_yaml(p)
    assert time.perf_counter() - t0 < 5.0  # not a speed target: before the limit this ran 64 s to a MemoryError


def test_deep_nesting_is_refused(tmp_path):
    p = _write(tmp_path, "a: " + "[" * 3000 + "]" * 3000 + "\n")
    with pytest.raises(ConfigError, match="nested deeper than 64"):
        load_yaml(p)


def test_oversized_yaml_is_refused(tmp_path):
    p = _write(tmp_path, "a: '" + "x" * (YAML_MAX_BYTES + 10) + "'\n")
    with pytest.raises(ConfigError, match="larger than the"):
        load_yaml(p)


def test_directory_as_scenario(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        load_scenario_spec(str(tmp_path) + "/")
