"""The numpy actor (agents.numpy_actor) against hand-set weights and against SB3's own forward pass."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.numpy_actor import NumpyActor
from cabletow_env import cabletow_v0


class _Box(gym.Env):
    def __init__(self, dim=4):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (3,), np.float32)

    def reset(self, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, a):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def _model(dim=4, arch=(8, 8), activation=torch.nn.Tanh, log_std_init=0.0):
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", _Box(dim), n_steps=16, batch_size=16, seed=0, device="cpu",
               policy_kwargs={"net_arch": list(arch), "activation_fn": activation, "log_std_init": log_std_init})


def _set_hand_weights(pol) -> None:
    """Hidden layer W x + b = (x0, 2 x1 - 1); head (h0, h1 + 0.5, h0 + h1)."""
    with torch.no_grad():
        lin = pol.mlp_extractor.policy_net[0]
        lin.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 2.0]]))
        lin.bias.copy_(torch.tensor([0.0, -1.0]))
        pol.action_net.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
        pol.action_net.bias.copy_(torch.tensor([0.0, 0.5, 0.0]))


def test_hand_set_weights_give_the_hand_computed_action():
    """One hidden tanh layer, weights chosen so that the mean is computable by hand."""
    model = _model(dim=2, arch=(2,), log_std_init=np.log(0.5))
    pol = model.policy
    _set_hand_weights(pol)
    actor = NumpyActor(pol)
    x = np.array([[0.5, 1.0]], np.float32)
    h = np.tanh([0.5, 2.0 * 1.0 - 1.0])  # (tanh 0.5, tanh 1)
    expected = [h[0], h[1] + 0.5, h[0] + h[1]]
    np.testing.assert_allclose(actor.mean(x)[0], expected, rtol=1e-6)
    np.testing.assert_allclose(actor.std, [0.5, 0.5, 0.5], rtol=1e-6)


@pytest.mark.parametrize("activation", [torch.nn.Tanh, torch.nn.ReLU, torch.nn.ELU, torch.nn.LeakyReLU])
def test_matches_sb3_forward_pass(activation):
    model = _model(dim=6, arch=(32, 16), activation=activation, log_std_init=-0.7)
    actor = NumpyActor(model.policy)
    x = np.random.default_rng(0).normal(size=(12, 6)).astype(np.float32) * 3
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(x)).distribution
    np.testing.assert_allclose(actor.mean(x), dist.mean.numpy(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(actor.std, dist.stddev.numpy()[0], rtol=1e-6)
    det, _ = model.predict(x, deterministic=True)  # SB3 clips to the action space
    np.testing.assert_allclose(np.clip(actor.mean(x), -1, 1), det, rtol=1e-5, atol=1e-6)


def test_ctde_actor_reads_only_its_inputs():
    from test_ctde import _ctde_model

    model = _ctde_model(actor_dim=5, global_dim=4)
    actor = NumpyActor(model.policy, actor_dim=5)
    rng = np.random.default_rng(1)
    own = rng.normal(size=(3, 5)).astype(np.float32)
    a1 = actor.mean(np.hstack([own, rng.normal(size=(3, 4)).astype(np.float32)]))
    a2 = actor.mean(np.hstack([own, np.zeros((3, 4), np.float32)]))
    np.testing.assert_array_equal(a1, a2)
    with torch.no_grad():
        ref = model.policy.get_distribution(torch.as_tensor(np.hstack([own, np.zeros((3, 4), np.float32)])))
    np.testing.assert_allclose(a1, ref.distribution.mean.numpy(), rtol=1e-5, atol=1e-6)


def test_unsupported_parts_and_bad_input_are_named():
    model = _model()
    actor = NumpyActor(model.policy)
    with pytest.raises(ValueError, match="got 3 inputs per row, the actor takes 4"):
        actor.mean(np.zeros((2, 3), np.float32))
    model.policy.mlp_extractor.policy_net.append(torch.nn.Softplus())
    with pytest.raises(ValueError, match="unsupported actor layer Softplus"):
        NumpyActor(model.policy)


def test_body_states_are_the_snapshot_poses():
    env = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
    env.reset(seed=2)
    env.step({a: np.array([0.5, 0.1, 0.2], np.float32) for a in env.agents})
    bs, snap = env.body_states(), env.snapshot()
    assert bs.shape == (4, 6) and bs.dtype == np.float64
    rows = [snap.load, *snap.robots]
    np.testing.assert_array_equal(bs, [[r.x, r.y, r.theta, r.vx, r.vy, r.omega] for r in rows])
    bs[0, 0] = 99.0  # a copy: writing to it does not move the load
    assert env.body_states()[0, 0] == snap.load.x
    with pytest.raises(RuntimeError, match="reset"):
        cabletow_v0.parallel_env(scenario="cluttered").body_states()


@pytest.mark.parametrize("layer, hidden", [
    (torch.nn.LeakyReLU(negative_slope=0.2), [-0.1, -0.1]),          # 0.2 * -0.5
    (torch.nn.ELU(alpha=0.5), [0.5 * np.expm1(-0.5)] * 2),           # 0.5 * (e^-0.5 - 1) = -0.19673
], ids=["LeakyReLU-slope-0.2", "ELU-alpha-0.5"])
def test_the_activation_uses_the_layers_own_slope_or_alpha(layer, hidden):
    """Hidden pre-activations W x + b = (x0, 2 x1 - 1) = (-0.5, -0.5) for x = (-0.5, 0.25), both negative,
    where LeakyReLU's slope and ELU's alpha act; non-default values (0.2, 0.5) must be read from the layer.
    The head gives (h0, h1 + 0.5, h0 + h1)."""
    model = _model(dim=2, arch=(2,))
    pol = model.policy
    pol.mlp_extractor.policy_net[1] = layer
    _set_hand_weights(pol)
    h = np.array(hidden)
    got = NumpyActor(pol).mean(np.array([[-0.5, 0.25]], np.float32))[0]
    np.testing.assert_allclose(got, [h[0], h[1] + 0.5, h[0] + h[1]], rtol=1e-6)
