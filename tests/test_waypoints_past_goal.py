"""Waypoints past the goal (observation.past_goal) and re-featuring recorded episodes by replay."""

from __future__ import annotations

import numpy as np
import pytest

from agents.observation import pad_paths, waypoint_features_batch
from agents.ppo_policy import DEFAULT_WAYPOINTS, waypoint_settings

S = 1 / np.sqrt(2)


def _feats(load_xy, past_goal, robot=(0.0, 0.0, 0.0)):
    paths, nseg = pad_paths([np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])])
    state = np.array([[[load_xy[0], load_xy[1], 0.0], list(robot)]])
    return waypoint_features_batch(paths, nseg, state, 4, 0.75, 10.0, past_goal=past_goal)[0, 0].reshape(4, 2)


def test_clamped_waypoints_collapse_on_the_goal_extended_ones_go_on():
    """Straight path (0,0) -> goal (4,0), load at (3.5, 0), robot at the origin facing +x: the next
    waypoints are 0.75 m apart from arc length 3.5, i.e. 4.25, 5.0, 5.75, 6.5 m."""
    np.testing.assert_allclose(_feats((3.5, 0.0), "clamp"), [[4.0, 0.0]] * 4, atol=1e-6)
    np.testing.assert_allclose(_feats((3.5, 0.0), "extend"), [[4.25, 0], [5.0, 0], [5.75, 0], [6.5, 0]], atol=1e-6)
    # mid-path both agree: arc lengths 1.75 .. 4.0 stay on the path
    np.testing.assert_allclose(_feats((1.0, 0.0), "extend"), _feats((1.0, 0.0), "clamp"), atol=1e-6)


def test_extension_follows_the_ray_from_the_load_through_the_goal():
    """Load at (3.5, 0.5): it projects on arc length 3.5; the waypoints past the goal lie 0.25, 1.0, 1.75,
    2.5 m beyond (4, 0) along (0.5, -0.5) / |.|; a robot at (4, 0) facing +y sees them rotated by -90 deg."""
    want = np.array([[4 + b * S, -b * S] for b in (0.25, 1.0, 1.75, 2.5)])
    np.testing.assert_allclose(_feats((3.5, 0.5), "extend"), want, atol=1e-6)
    local = want - [4.0, 0.0]
    rotated = np.column_stack([local[:, 1], -local[:, 0]])  # world -> robot frame for heading +90 deg
    np.testing.assert_allclose(_feats((3.5, 0.5), "extend", robot=(4.0, 0.0, np.pi / 2)), rotated, atol=1e-6)
    # load exactly on the goal: the last segment's direction
    np.testing.assert_allclose(_feats((4.0, 0.0), "extend"), [[4.75, 0], [5.5, 0], [6.25, 0], [7.0, 0]], atol=1e-6)
    with pytest.raises(ValueError, match="past_goal must be one of clamp, extend"):
        _feats((1.0, 0.0), "stretch")


def test_stored_settings_without_past_goal_are_the_clamped_features():
    old = {"k": 4, "spacing": 0.75, "clip": 6.0, "replan_distance": 1.0}
    assert waypoint_settings(old)["past_goal"] == "clamp"
    assert waypoint_settings(None) == DEFAULT_WAYPOINTS and DEFAULT_WAYPOINTS["past_goal"] == "extend"


def test_replayed_features_equal_those_recorded_under_the_other_settings(tmp_path):
    """The same scripted episodes recorded once with each setting: loading the extended file under the
    clamped settings replays its path and gives exactly the clamped file's stored features (and the
    reverse), so a dataset need not be recorded again to train on other waypoint settings."""
    from agents.collect import collect
    from agents.dataset import DatasetError, load_transitions

    clamp = {**DEFAULT_WAYPOINTS, "past_goal": "clamp"}
    a, b = tmp_path / "extend.h5", tmp_path / "clamp.h5"
    collect("scripted", ["cluttered", "open_field"], a, 1, seed=5, max_cycles=150, progress=False)
    collect("scripted", ["cluttered", "open_field"], b, 1, seed=5, max_cycles=150, waypoints=clamp, progress=False)
    ext, clp = load_transitions(a), load_transitions(b)
    assert np.abs(ext["obs"] - clp["obs"]).max() > 0.5  # the two settings do differ on these episodes
    np.testing.assert_allclose(load_transitions(a, waypoints=clamp)["obs"], clp["obs"], atol=1e-4)
    np.testing.assert_allclose(load_transitions(b, waypoints=DEFAULT_WAYPOINTS)["obs"], ext["obs"], atol=1e-4)

    import h5py

    with h5py.File(b, "r+") as f:  # a file whose stored features do not come from its path
        g = f[sorted(k for k in f.keys() if k.startswith("episode"))[0]]
        g["features/waypoints"][5] += 1.0
    with pytest.raises(DatasetError, match="does not reproduce its stored waypoint features"):
        load_transitions(b, waypoints=DEFAULT_WAYPOINTS)


def test_fine_tuning_refuses_a_clone_with_other_waypoint_features(tmp_path):
    from agents import train as T
    from agents.collect import collect
    from agents.imitation import clone_from_files
    from cabletow_env.config import ConfigError

    data = tmp_path / "d.h5"
    collect("scripted", ["open_field"], data, 1, seed=1, max_cycles=30,
            waypoints={**DEFAULT_WAYPOINTS, "past_goal": "clamp"}, progress=False)
    clone = tmp_path / "c.zip"
    clone_from_files([data], clone, {"bc": {"epochs": 1, "successful_only": False}, "ppo": {"net_arch": [16]}},
                     progress=False)
    cfg = T.resolve_config(sets=["env.max_cycles=20", "ppo.n_steps=16", "ppo.batch_size=48", "ppo.net_arch=[16]",
                                 "train.total_timesteps=48", "train.n_copies=1", "train.eval_every=0",
                                 f"train.init_from={clone}"])
    with pytest.raises(ConfigError, match="past_goal 'clamp' != 'extend'"):
        T.train(cfg, tmp_path / "run", progress=False)
