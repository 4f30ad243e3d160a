"""observation.path_margin: the soft clearance of the A* path the learned agents' waypoints follow."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.observation import WaypointFeatures, WaypointObservation, waypoint_settings
from placed import box, placed_env

# the load (0.5 x 0.5 m) starts at the origin, the goal is 6 m along x; a 1 m box with its lower face at
# y = 0.65 m leaves 0.4 m between the load's side and the box on the straight line
BOX = [box((3.0, 0.25 + 0.4 + 0.5), (1.0, 1.0))]


def _path_y_at(path: np.ndarray, xs: np.ndarray) -> np.ndarray:
    return np.interp(xs, path[:, 0], path[:, 1])


def test_the_path_keeps_the_margin_it_is_given():
    """Margin 0.3 m < 0.4 m: the straight line keeps it, the path stays within a grid cell or so of y = 0 beside
    the box.  Margin 0.5 m: the load's centre must pass at y <= 0.65 - 0.25 - 0.5 = -0.1 m beside the box
    (x from 2.5 to 3.5 m); within half a grid cell (0.05 m)."""
    xs = np.linspace(2.5, 3.5, 11)
    paths = {}
    for m in (0.3, 0.5):
        env = placed_env(1, obstacles=BOX)
        env.reset(seed=0)
        f = WaypointFeatures(path_margin=m, past_goal="extend")
        f.reset(env.unwrapped.snapshot())
        assert f.planner.margin == m
        paths[m] = f.path
    assert np.all(np.abs(_path_y_at(paths[0.3], xs)) <= 0.1)
    assert np.all(_path_y_at(paths[0.5], xs) <= -0.1 + 0.05)


def test_the_margin_reaches_every_path_to_the_features():
    from agents.batched_training import BatchedTrainingEnv
    from agents.ppo_policy import PPOPolicy
    from agents.train import _EnvFactory, resolve_config

    assert waypoint_settings({"k": 4})["path_margin"] == 0.3  # stored before the setting existed
    assert WaypointObservation(placed_env(1), path_margin=0.5).features.planner.margin == 0.5
    cfg = resolve_config(data={"env": {"scenario": "open_field", "max_cycles": 20, "lidar": False},
                               "observation": {"path_margin": 0.45}})
    tr = _EnvFactory(cfg, "open_field")()
    assert tr.inner.features.planner.margin == 0.45
    batch = BatchedTrainingEnv([_EnvFactory(cfg, "open_field")()])
    batch.reset(seed=0)
    assert batch.features.items[0].planner.margin == 0.45
    # a deployed checkpoint plans with the margin its settings record
    src = PPOPolicy.load("agents/checkpoints/generalist.zip")
    pol = PPOPolicy(src.model, {**src.meta, "waypoints": {**src.meta["waypoints"], "path_margin": 0.5}}, path="m")
    env = placed_env(3, obstacles=BOX, lidar=True)
    env.reset(seed=0)
    pol.reset(env)
    assert pol.input.features.items[0].planner.margin == 0.5
    with pytest.raises(ValueError, match="path_margin must be a number >= 0"):
        WaypointFeatures(path_margin=-0.1)


def test_a_checkpoint_copy_with_another_margin_keeps_everything_else(tmp_path):
    from agents.ppo_policy import PPOPolicy
    from agents.with_waypoints import copy_with_waypoints

    src = "agents/checkpoints/generalist_ctde_horizon.zip"
    dst = tmp_path / "m.zip"
    assert copy_with_waypoints(src, dst, 0.5)["path_margin"] == 0.5
    a, b = PPOPolicy.load(src), PPOPolicy.load(dst)
    assert a.waypoint_cfg["path_margin"] == 0.3 and {**a.waypoint_cfg, "path_margin": 0.5} == b.waypoint_cfg
    assert {k: v for k, v in a.meta.items() if k != "waypoints"} == {k: v for k, v in b.meta.items() if k != "waypoints"}
    x = np.random.default_rng(0).normal(size=(5, a.actor_dim)).astype(np.float32)
    np.testing.assert_array_equal(a.actor.mean(x), b.actor.mean(x))
    with pytest.raises(ValueError, match="path_margin must be a number >= 0"):
        copy_with_waypoints(src, tmp_path / "n.zip", -1.0)
    with pytest.raises(ValueError, match="is the source"):
        copy_with_waypoints(dst, dst, 0.4)


def test_fine_tuning_may_change_the_margin_but_not_the_layout():
    from types import SimpleNamespace

    from agents.observation import DEFAULT_WAYPOINTS
    from agents.train import check_init_waypoints
    from cabletow_env.config import ConfigError

    src = SimpleNamespace(waypoint_cfg=dict(DEFAULT_WAYPOINTS))
    check_init_waypoints(src, "src.zip", {**DEFAULT_WAYPOINTS, "path_margin": 0.6})
    with pytest.raises(ConfigError, match="past_goal 'extend' != 'clamp'"):
        check_init_waypoints(src, "src.zip", {**DEFAULT_WAYPOINTS, "path_margin": 0.6, "past_goal": "clamp"})


def test_the_with_waypoints_command_copies_src_to_dst(tmp_path, capsys):
    """python -m agents.with_waypoints SRC DST --path-margin 0.5: DST is written with margin 0.5, SRC keeps its 0.3."""
    from agents.ppo_policy import PPOPolicy
    from agents.with_waypoints import main

    src = tmp_path / "src.zip"
    src.write_bytes(Path("agents/checkpoints/generalist_ctde_horizon.zip").read_bytes())
    dst = tmp_path / "dst.zip"
    assert main([str(src), str(dst), "--path-margin", "0.5"]) == 0
    assert "'path_margin': 0.5" in capsys.readouterr().out
    assert PPOPolicy.load(dst).waypoint_cfg["path_margin"] == 0.5
    assert PPOPolicy.load(src).waypoint_cfg["path_margin"] == 0.3


def test_a_checkpoint_copy_that_replans_sooner_keeps_everything_else(tmp_path):
    """--replan-distance 0.3: the copy's waypoint planner plans again once the load is 0.3 m off its path (1.0 m
    in the source); the margin, the rest of the metadata and the actor's outputs are the source's."""
    from agents.ppo_policy import PPOPolicy
    from agents.with_waypoints import copy_with_waypoints, main

    src = "agents/checkpoints/generalist_ctde_horizon.zip"
    dst = tmp_path / "r.zip"
    assert copy_with_waypoints(src, dst, replan_distance=0.3)["replan_distance"] == 0.3
    a, b = PPOPolicy.load(src), PPOPolicy.load(dst)
    assert a.waypoint_cfg["replan_distance"] == 1.0 and {**a.waypoint_cfg, "replan_distance": 0.3} == b.waypoint_cfg
    assert {k: v for k, v in a.meta.items() if k != "waypoints"} == {k: v for k, v in b.meta.items() if k != "waypoints"}
    x = np.random.default_rng(0).normal(size=(5, a.actor_dim)).astype(np.float32)
    np.testing.assert_array_equal(a.actor.mean(x), b.actor.mean(x))
    env = placed_env(3, obstacles=BOX, lidar=True)
    env.reset(seed=0)
    b.reset(env)
    assert b.input.features.items[0].planner.replan_distance == 0.3
    both = tmp_path / "both.zip"
    assert main([src, str(both), "--replan-distance", "0.5", "--path-margin", "0.4"]) == 0
    assert {k: PPOPolicy.load(both).waypoint_cfg[k] for k in ("replan_distance", "path_margin")} == {
        "replan_distance": 0.5, "path_margin": 0.4}


@pytest.mark.parametrize("bad", [0, -1.0, float("inf"), float("nan"), True, "0.3"])
def test_a_bad_replan_distance_is_refused_and_writes_nothing(tmp_path, bad):
    from agents.with_waypoints import copy_with_waypoints

    dst = tmp_path / "r.zip"
    with pytest.raises(ValueError, match="replan_distance must be a finite number > 0 m, got"):
        copy_with_waypoints("agents/checkpoints/generalist_ctde_horizon.zip", dst, replan_distance=bad)
    assert not dst.exists()


def test_a_copy_with_nothing_to_change_is_refused(tmp_path):
    from agents.with_waypoints import copy_with_waypoints, main

    with pytest.raises(ValueError, match="nothing to change"):
        copy_with_waypoints("agents/checkpoints/generalist_ctde_horizon.zip", tmp_path / "r.zip")
    with pytest.raises(SystemExit):
        main(["agents/checkpoints/generalist_ctde_horizon.zip", str(tmp_path / "r.zip")])
    assert not (tmp_path / "r.zip").exists()


@pytest.mark.parametrize("replan_distance, cached", [(1.0, True), (0.3, False)])
def test_the_path_is_planned_again_once_the_load_is_the_replan_distance_off_it(replan_distance, cached):
    """An open world: the A* path from the load at the origin to the goal at (6, 0) is one straight segment (line
    of sight).  The load moved 0.4 m across it, to (3, 0.4): the path is kept with a replan distance of 1.0 m and
    planned again from the new pose with 0.3 m."""
    import dataclasses

    from baselines.global_planner import GlobalPlanner

    env = placed_env(1)
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    gp = GlobalPlanner(replan_distance=replan_distance)
    path = gp.plan(snap)
    assert len(path) == 2 and not gp.last_info["cached"]
    moved = dataclasses.replace(snap, load=dataclasses.replace(snap.load, x=3.0, y=0.4))
    again = gp.plan(moved)
    assert gp.last_info["cached"] is cached
    assert np.allclose(again[0, :2], [0.0, 0.0] if cached else [3.0, 0.4], atol=0.06)
