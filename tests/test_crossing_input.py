"""The cable-crossing input column (observation.crossing) and widening a checkpoint to take it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.observation import DEFAULT_WAYPOINTS, BatchWaypointFeatures, PolicyInput, WaypointObservation
from agents.widen import widen_normalize, widen_state
from placed import box, placed_env, zero

# two robots at (0, -1.23) and (0, +1.23), cables to (0, -0.25) and (0, +0.25) (tests/placed.py): a thin wall
# at y = -0.65 lies across robot 0's cable and nowhere near robot 1's
WALL = [box((0.0, -0.65), (0.6, 0.1))]
ON = {**DEFAULT_WAYPOINTS, "crossing": True}


def test_the_column_is_one_for_the_robot_whose_cable_crosses_the_wall_and_zero_for_the_other():
    w = WaypointObservation(placed_env(2, obstacles=WALL), crossing=True, past_goal="extend")
    obs, _ = w.reset(seed=0)
    space = w.observation_space("robot_0")
    assert space.shape == (22 + 12 + 8 + 1,)  # env observation (4 teammate slots, no LiDAR), 4 waypoints, the flag
    assert (space.low[-1], space.high[-1]) == (0.0, 1.0)
    assert (obs["robot_0"][-1], obs["robot_1"][-1]) == (1.0, 0.0)
    # the deployed path (PolicyInput, body states and the env's flags) gives the same rows, step after step
    raw = placed_env(2, obstacles=WALL)
    raw.reset(seed=0)
    pin = PolicyInput(ON)
    pin.reset(raw, 22 + 12 + 9, "test")
    for _ in range(4):
        o, *_ = w.step(zero(w))
        o2, *_ = raw.step(zero(raw))
        _, rows = pin(o2)
        np.testing.assert_array_equal(rows, np.stack([o["robot_0"], o["robot_1"]]))
        np.testing.assert_array_equal(rows[:, -1], [1.0, 0.0])
    # without the wall, no robot's flag is set, and without the setting the column is not there
    clear = WaypointObservation(placed_env(2), crossing=True, past_goal="extend")
    assert [v[-1] for v in clear.reset(seed=0)[0].values()] == [0.0, 0.0]
    assert WaypointObservation(placed_env(2), past_goal="extend").observation_space("robot_0").shape == (42,)


def test_batch_features_need_the_flags_when_they_carry_the_column():
    f = BatchWaypointFeatures(1, crossing=True)
    assert f.size == 9
    with pytest.raises(ValueError, match="pass crossing"):
        f(np.zeros((1, 3, 6)), lambda b: None)


@pytest.mark.parametrize("ctde", [False, True])
def test_a_widened_network_gives_the_sources_actions_and_values_whatever_the_new_column_holds(ctde):
    """Zero weights in the new column: for random inputs with 0 or 1 in it, the widened policy's action mean and
    value equal the source's (the CTDE network gets the column between the actor's inputs and the global state)."""
    import gymnasium as gym
    from stable_baselines3.common.policies import ActorCriticPolicy

    from agents.ctde import CTDEPolicy

    actor, glob = 6, (4 if ctde else 0)
    act = gym.spaces.Box(-1, 1, (3,), np.float32)

    def make(d):
        space = gym.spaces.Box(-np.inf, np.inf, (d + glob,), np.float32)
        kw = {"net_arch": dict(pi=[16, 16], vf=[16, 16])}
        if ctde:
            return CTDEPolicy(space, act, lambda _: 1e-3, actor_dim=d, **kw)
        return ActorCriticPolicy(space, act, lambda _: 1e-3, **kw)

    torch.manual_seed(0)
    src, dst = make(actor), make(actor + 1)
    with torch.no_grad():  # nonzero biases and weights everywhere, so a misplaced column would show
        for p in src.parameters():
            p.normal_()
    dst.load_state_dict(widen_state(src.state_dict(), actor))
    x = torch.randn(32, actor + glob)
    for flag in (0.0, 1.0):
        xw = torch.cat([x[:, :actor], torch.full((32, 1), flag), x[:, actor:]], dim=1)
        with torch.no_grad():
            torch.testing.assert_close(dst.get_distribution(xw).distribution.mean,
                                       src.get_distribution(x).distribution.mean)
            torch.testing.assert_close(dst.predict_values(xw), src.predict_values(x))
    # the column in the wrong place (first instead of after the actor's inputs) changes both
    bad = make(actor + 1)
    bad.load_state_dict(widen_state(src.state_dict(), 0))
    xw = torch.cat([x[:, :actor], torch.zeros(32, 1), x[:, actor:]], dim=1)
    with torch.no_grad():
        assert not torch.allclose(bad.predict_values(xw), src.predict_values(x))
        assert not torch.allclose(bad.get_distribution(xw).distribution.mean, src.get_distribution(x).distribution.mean)
    with pytest.raises(ValueError, match="cannot widen the input at column 7"):
        widen_state(src.state_dict(), actor + 1)


def test_widened_statistics_pass_the_flag_through_unscaled():
    norm = {"mean": [1.0, 2.0, 3.0], "var": [4.0, 5.0, 6.0], "clip_obs": 10.0, "epsilon": 1e-8}
    out = widen_normalize(norm, 2)
    assert out["mean"] == [1.0, 2.0, 0.0, 3.0] and out["var"] == [4.0, 5.0, 1.0, 6.0]
    assert out["clip_obs"] == 10.0 and widen_normalize(None, 2) is None


def test_fine_tuning_a_checkpoint_without_the_column_starts_from_its_policy(tmp_path):
    """train.init_from a clone trained without the column, into a run with observation.crossing: the run's
    checkpoint takes one more input, records crossing, and with the actor frozen (critic warm-up longer than
    the run) acts exactly as the clone on a world where a cable crosses the wall."""
    from agents import train as T
    from agents.collect import collect
    from agents.imitation import clone_from_files
    from agents.ppo_policy import PPOPolicy

    data = tmp_path / "d.h5"
    collect("scripted", ["open_field"], data, 1, seed=1, max_cycles=30, progress=False)
    clone = tmp_path / "c.zip"
    clone_from_files([data], clone, {"bc": {"epochs": 1, "successful_only": False}, "ppo": {"net_arch": [16]}},
                     progress=False)
    cfg = T.resolve_config(sets=["env.max_cycles=20", "ppo.n_steps=16", "ppo.batch_size=48", "ppo.net_arch=[16]",
                                 "train.total_timesteps=48", "train.n_copies=1", "train.eval_every=0",
                                 "train.critic_warmup=1000000", "observation.crossing=true",
                                 f"train.init_from={clone}"])
    T.train(cfg, tmp_path / "run", progress=False)
    a, b = PPOPolicy.load(clone), PPOPolicy.load(tmp_path / "run" / "final.zip")
    assert b.waypoint_cfg["crossing"] is True and a.waypoint_cfg["crossing"] is False
    assert b.obs_dim == a.obs_dim + 1
    envs = [placed_env(3, obstacles=[box((0.0, -0.65), (0.6, 0.1))], lidar=True) for _ in range(2)]
    oa, ob = envs[0].reset(seed=0)[0], envs[1].reset(seed=0)[0]
    for pol, env in zip((a, b), envs):
        pol.reset(env, seed=0)
    assert envs[1].unwrapped.cable_crossings().any()
    for _ in range(5):
        xa, xb = a.act(oa), b.act(ob)
        for k in xa:
            np.testing.assert_allclose(xa[k], xb[k], atol=1e-5)
        oa = envs[0].step(xa)[0]
        ob = envs[1].step(xb)[0]


def test_the_setting_is_checked_and_recorded_episodes_do_not_rebuild_the_column(tmp_path):
    from agents import train as T
    from agents.collect import collect
    from agents.dataset import DatasetError, load_transitions
    from cabletow_env.config import ConfigError

    with pytest.raises(ConfigError, match="observation.crossing: expected true or false"):
        T.resolve_config(sets=["observation.crossing=3"])
    data = tmp_path / "d.h5"
    collect("scripted", ["open_field"], data, 1, seed=1, max_cycles=10, progress=False)
    with pytest.raises(DatasetError, match="cannot be rebuilt from a recorded episode"):
        load_transitions(data, waypoints={"crossing": True})


def test_the_batched_training_env_gives_the_column_of_the_one_by_one_path(tmp_path):
    """A scene whose wall lies across robot 0's cable at the start (3 robots, small start noise): the batched
    worlds (the flags of the physics readout) and the one-by-one copies (the snapshot) give the same rows, bit
    for bit, and the column is set at some steps and clear at others as the robots move."""
    import yaml

    from agents.batched_training import BatchedTrainingEnv
    from agents.train import _EnvFactory
    from agents.vec_env import BatchedVecEnv, ParallelVecEnv
    from test_batched_training import _cfg, _same_transitions

    scene = tmp_path / "wall.yaml"
    scene.write_text(yaml.safe_dump({
        "name": "wall", "bounds": [-5.0, -5.0, 10.0, 5.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "goal": {"x": 6.0, "y": 0.0, "tolerance": 0.3}, "max_cycles": 40,
        "start_noise": {"xy": 0.05, "theta": 0.05, "cable": [0.95, 0.98]}, "obstacles": WALL}))
    cfg = _cfg(observation={"crossing": True}, scenario=str(scene), lidar=True)
    old = ParallelVecEnv([_EnvFactory(cfg, str(scene)) for _ in range(2)])
    new = BatchedVecEnv(BatchedTrainingEnv([_EnvFactory(cfg, str(scene))() for _ in range(2)]))
    for v in (old, new):
        v.seed(3)
    seen: list = []
    assert _same_transitions(old, new, seed=0, steps=60, record=seen) >= 6
    flags = np.stack(seen)[..., -1]  # (steps, slots): the last column
    assert set(np.unique(flags)) == {0.0, 1.0}
    assert 10 <= flags.sum() < flags.size - 10
    old.close()
    new.close()
