"""BC steps between PPO updates (agents.bc_regularizer): what moves, what does not, on what scale."""

from __future__ import annotations

import types

import numpy as np
import pytest
import torch

from agents.bc_regularizer import BCRegularizer, bc_parameters
from tests.test_ctde import _ctde_model

TARGET = np.array([0.5, -0.3, 0.2], np.float32)


def _rollout_end(model, reg):
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, []))
    cb = reg.as_callback()
    cb.init_callback(model)
    cb.on_training_start({}, {})
    cb.on_rollout_end()
    return cb


def test_bc_steps_pull_the_actor_mean_to_the_expert_and_leave_log_std_and_critic_alone():
    model = _ctde_model(actor_dim=5, global_dim=4)
    pol = model.policy
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(256, 5)).astype(np.float32)
    acts = np.tile(TARGET, (256, 1))
    log_std0 = pol.log_std.detach().clone()
    critic0 = {k: v.detach().clone() for k, v in pol.state_dict().items() if "value" in k}
    x = torch.as_tensor(np.concatenate([obs, np.zeros((256, 4), np.float32)], 1))
    with torch.no_grad():
        err0 = float((pol.get_distribution(x).distribution.mean - torch.as_tensor(TARGET)).abs().mean())
    _rollout_end(model, BCRegularizer(obs, acts, steps=300, batch_size=64, learning_rate=1e-2))
    with torch.no_grad():
        mu = pol.get_distribution(x).distribution.mean
    # the expert's action is the same constant everywhere: the fitted mean must be that constant
    assert err0 > 0.1
    np.testing.assert_allclose(mu.numpy(), np.tile(TARGET, (256, 1)), atol=0.05)
    assert torch.equal(pol.log_std, log_std0)
    for k, v in pol.state_dict().items():
        if k in critic0:
            assert torch.equal(v, critic0[k]), k
    assert all(p.grad is None for p in pol.parameters())  # nothing left for PPO's own step
    # the steps ran and logged their mean NLL: with log_std kept at 0 (std 1) in 3 dimensions it is
    # 1.5 ln(2 pi) + |mu - a|^2 / 2 per row, at least 2.757, and near it once the mean has converged
    assert 1.5 * np.log(2 * np.pi) <= model.logger.name_to_value["train/bc_nll"] < 1.5 * np.log(2 * np.pi) + 0.1


def test_no_bc_step_while_the_actor_is_frozen():
    model = _ctde_model()
    for p in bc_parameters(model.policy):
        p.requires_grad_(False)
    before = [p.detach().clone() for p in bc_parameters(model.policy)]
    obs = np.ones((8, 5), np.float32)
    _rollout_end(model, BCRegularizer(obs, np.tile(TARGET, (8, 1)), steps=50, learning_rate=1e-2))
    assert all(torch.equal(a, p) for a, p in zip(before, bc_parameters(model.policy)))
    assert "train/bc_nll" not in model.logger.name_to_value  # no BC step ran, so none was logged


def test_demonstrations_are_scaled_like_the_rollouts():
    """VecNormalize's rule by hand: (x - mean) / sqrt(var + eps), clipped to +-clip_obs; zeros past the actor."""
    reg = BCRegularizer(np.array([[3.0, -1.0], [100.0, 0.0]], np.float32), np.zeros((2, 3), np.float32), steps=1)
    venv = types.SimpleNamespace(norm_obs=True, epsilon=0.0, clip_obs=10.0,
                                 obs_rms=types.SimpleNamespace(mean=np.array([1.0, 1.0, 5.0]),
                                                               var=np.array([4.0, 1.0, 9.0])))
    got = reg.normalized_batch(np.array([0, 1]), venv, full_dim=4)
    np.testing.assert_allclose(got, [[1.0, -2.0, 0.0, 0.0], [10.0, -1.0, 0.0, 0.0]])


def test_rows_of_another_width_are_refused_naming_both_widths():
    model = _ctde_model(actor_dim=5)
    with pytest.raises(ValueError, match="7 observation values, the actor takes 5"):
        _rollout_end(model, BCRegularizer(np.zeros((4, 7), np.float32), np.zeros((4, 3), np.float32), steps=1))
    with pytest.raises(ValueError, match="steps >= 0"):
        BCRegularizer(np.zeros((4, 5), np.float32), np.zeros((4, 3), np.float32), steps=-1)


def test_train_config_checks_the_bc_section(tmp_path):
    from agents.train import resolve_config
    from cabletow_env.config import ConfigError

    with pytest.raises(ConfigError, match="needs bc.data"):
        resolve_config(sets=["bc.steps_per_update=5"])
    with pytest.raises(ConfigError, match="no such file: .*nope.h5"):
        resolve_config(sets=[f"bc.data=[{tmp_path / 'nope.h5'}]", "bc.steps_per_update=5"])
    with pytest.raises(ConfigError, match="bc.learning_rate must be > 0"):
        resolve_config(sets=["bc.learning_rate=0"])
    assert resolve_config()["bc"]["steps_per_update"] == 0


def test_a_fine_tune_with_bc_steps_stays_closer_to_the_demonstrations(tmp_path):
    """Two fine-tunes of one under-fitted clone of the scripted tow, PPO's own step made negligible
    (learning rate 1e-9): the one with BC steps ends with a smaller error on the demonstration actions
    than the clone, the one without keeps the clone's error."""
    from agents import train as T
    from agents.collect import collect
    from agents.dataset import load_transitions
    from agents.imitation import clone_from_files
    from agents.ppo_policy import PPOPolicy

    data = tmp_path / "scripted.h5"
    collect("scripted", ["open_field"], data, 2, seed=100, progress=False)
    clone = tmp_path / "clone.zip"
    clone_from_files([data], clone, {"bc": {"epochs": 1}, "ppo": {"net_arch": [32, 32]}}, progress=False)
    d = load_transitions(data)

    def mae(path):
        pol = PPOPolicy.load(path)
        x = np.clip((d["obs"] - pol._mean) / pol._std, -10, 10).astype(np.float32)
        pred, _ = pol.model.predict(x, deterministic=True)
        return float(np.abs(np.clip(pred, -1, 1) - d["actions"]).mean())

    common = ["env.scenario=open_field", "env.max_cycles=40", "ppo.n_steps=64", "ppo.batch_size=192",
              "ppo.n_epochs=1", "ppo.net_arch=[32, 32]", "ppo.learning_rate=1.0e-9", "train.total_timesteps=768",
              "train.n_copies=2", "train.checkpoint_every=768", "train.eval_every=0", f"train.init_from={clone}"]
    T.train(T.resolve_config(sets=common), tmp_path / "plain", progress=False)
    T.train(T.resolve_config(sets=common + [f"bc.data=[{data}]", "bc.steps_per_update=40",
                                            "bc.learning_rate=3.0e-3"]), tmp_path / "bc", progress=False)
    m0, plain, bc = mae(clone), mae(tmp_path / "plain" / "final.zip"), mae(tmp_path / "bc" / "final.zip")
    assert abs(plain - m0) < 0.01 * m0 + 1e-4
    assert bc < 0.3 * m0, (m0, plain, bc)


def test_from_files_keeps_only_the_successful_demonstrations(tmp_path):
    """A scripted episode cut at 10 steps never reaches the goal (6 m away): a failed demonstration teaches
    the failure, so a file of only that one gives no rows; next to a whole (successful) episode of T steps,
    the rows are that episode's T x 3 robots and nothing of the failed one."""
    from agents.collect import collect
    from agents.dataset import DatasetError, EpisodeReader

    failed, whole = tmp_path / "failed.h5", tmp_path / "whole.h5"
    collect("scripted", ["open_field"], failed, 1, seed=100, max_cycles=10, progress=False)
    collect("scripted", ["open_field"], whole, 1, seed=100, progress=False)
    with pytest.raises(DatasetError, match="no successful episodes"):
        BCRegularizer.from_files([str(failed)], steps=1)
    with EpisodeReader(whole) as r:
        ep = next(r.episodes())
        assert ep.attrs["metrics"]["success"]
        steps = ep.steps
    reg = BCRegularizer.from_files([str(failed), str(whole)], steps=1)
    assert reg.obs.shape[0] == reg.actions.shape[0] == 3 * steps
