"""Centralized critic, decentralized actor (agents.ctde) and the physics/observation fingerprint."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from agents.ctde import GLOBAL_STATE_DIM, MAX_ROBOTS, CTDEPolicy, global_state
from agents.ppo_policy import META_KEY, PPOPolicy
from cabletow_env import cabletow_v0
from cabletow_env.fingerprint import env_fingerprint, fingerprint_diff, fingerprint_hash


def _ctde_model(actor_dim=5, global_dim=4):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    class _E(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (actor_dim + global_dim,), np.float32)
        action_space = gym.spaces.Box(-1, 1, (3,), np.float32)

        rng = np.random.default_rng(0)

        def reset(self, seed=None, options=None):
            return self.rng.normal(size=actor_dim + global_dim).astype(np.float32), {}

        def step(self, a):
            return self.rng.normal(size=actor_dim + global_dim).astype(np.float32), float(a[0]), False, False, {}

    return PPO(CTDEPolicy, DummyVecEnv([_E]), n_steps=16, batch_size=16, seed=0, device="cpu",
               policy_kwargs={"actor_dim": actor_dim, "net_arch": dict(pi=[16, 16], vf=[16, 16])})


def test_actor_ignores_the_critics_inputs_and_the_critic_does_not():
    model = _ctde_model()
    pol = model.policy
    rng = np.random.default_rng(0)
    own = rng.normal(size=(8, 5)).astype(np.float32)
    g1, g2 = rng.normal(size=(8, 4)).astype(np.float32), rng.normal(size=(8, 4)).astype(np.float32)
    o1, o2 = torch.as_tensor(np.hstack([own, g1])), torch.as_tensor(np.hstack([own, g2]))
    with torch.no_grad():
        d1, d2 = pol.get_distribution(o1).distribution, pol.get_distribution(o2).distribution
        torch.testing.assert_close(d1.mean, d2.mean, rtol=0, atol=0)
        torch.testing.assert_close(d1.stddev, d2.stddev, rtol=0, atol=0)
        v1, v2 = pol.predict_values(o1), pol.predict_values(o2)
        assert (v1 - v2).abs().max() > 1e-4  # the critic reads the global part
        own2 = own.copy()
        own2[:, 0] += 1.0
        d3 = pol.get_distribution(torch.as_tensor(np.hstack([own2, g1]))).distribution
        assert (d3.mean - d1.mean).abs().max() > 1e-4  # the actor reads its own part
    # gradients of the action mean with respect to the global part are exactly zero
    x = o1.clone().requires_grad_(True)
    pol.get_distribution(x).distribution.mean.sum().backward()
    assert torch.all(x.grad[:, 5:] == 0) and torch.any(x.grad[:, :5] != 0)
    with pytest.raises(ValueError, match="actor_dim must be in"):
        _ctde_model(actor_dim=9, global_dim=0)


def test_global_state_layout_by_hand():
    """Load relative to the goal, each robot relative to the load, padded to 12 slots with a mask."""
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=2)
    env.reset(seed=0)
    base = env.unwrapped
    snap = base.snapshot()
    g = global_state(env)
    assert g.shape == (GLOBAL_STATE_DIM,) == (7 + 12 * MAX_ROBOTS + 1,)
    np.testing.assert_allclose(g[0:2], [snap.load.x - 6.0, snap.load.y - 0.0], atol=1e-5)  # goal at (6, 0)
    np.testing.assert_allclose(g[2:4], [np.cos(snap.load.theta), np.sin(snap.load.theta)], atol=1e-6)
    rows = g[7:7 + 12 * MAX_ROBOTS].reshape(MAX_ROBOTS, 12)
    for i in range(2):
        r = snap.robots[i]
        np.testing.assert_allclose(rows[i, :2], [r.x - snap.load.x, r.y - snap.load.y], atol=1e-5)
        np.testing.assert_allclose(rows[i, 7], snap.cables[i].length / 1.0, atol=1e-5)
        assert rows[i, 11] == 1.0
    assert np.all(rows[2:] == 0.0)
    assert g[-1] == 0.0  # no step taken yet


def test_global_state_carries_the_velocities_and_the_elapsed_fraction():
    """One robot drives forward while turning (command (1, 0, 0.1)) for 20 of 100 steps: its cable is taut and the
    1 kg load slides (about 0.5 m/s).  The load's and the robot's world velocity (vx, vy, omega) sit in their
    slots, the robot's heading as cos and sin, and the last entry is 20 / 100 = 0.2."""
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=1, max_cycles=100)
    env.reset(seed=0)
    for _ in range(20):
        env.step({a: np.array([1.0, 0.0, 0.1], np.float32) for a in env.agents})
    snap = env.unwrapped.snapshot()
    g = global_state(env)
    assert snap.load.vx > 0.3 and abs(snap.robots[0].omega) > 0.1  # moving, so zeros in the slots would not pass
    np.testing.assert_allclose(g[4:7], [snap.load.vx, snap.load.vy, snap.load.omega], atol=1e-5)
    r = snap.robots[0]
    rows = g[7:7 + 12 * MAX_ROBOTS].reshape(MAX_ROBOTS, 12)
    np.testing.assert_allclose(rows[0, 2:7], [np.cos(r.theta), np.sin(r.theta), r.vx, r.vy, r.omega], atol=1e-5)
    assert g[-1] == pytest.approx(0.2)


def test_fingerprint_diff_names_each_rule():
    a = {"physics": {"robot": {"f_stall": 14.0, "v_free": 1.2}}, "observation": {"names": ["x", "y", "z"]}}
    b = {"physics": {"robot": {"f_stall": 10.0, "v_free": 1.2}}, "observation": {"names": ["x", "q", "z"]}}
    assert fingerprint_diff(a, b) == ["observation.names[1]: 'y' != 'q'", "physics.robot.f_stall: 14.0 != 10.0"]
    assert fingerprint_diff(a, a) == []
    assert fingerprint_hash(a) != fingerprint_hash(b) and len(fingerprint_hash(a)) == 16


def test_fingerprint_covers_physics_and_layout_but_not_team_size_or_mass():
    def fp(**kw):
        e = cabletow_v0.parallel_env(scenario="open_field", **kw)
        return env_fingerprint(e)

    base = fp()
    assert fp(n_robots=5) == base and fp(load="heavy") == base
    assert "physics.robot.f_stall: 14.0 != 10.0" in fingerprint_diff(base, fp(physics={"robot": {"f_stall": 10.0}}))
    assert any(d.startswith("observation.size: 98 != 34") for d in fingerprint_diff(base, fp(lidar=False)))
    assert any(d.startswith("physics.substeps") for d in fingerprint_diff(base, fp(physics={"substeps": 5})))


def test_checkpoint_with_other_physics_is_refused_naming_the_rule(tmp_path):
    from agents.imitation import make_learner

    env = cabletow_v0.parallel_env(scenario="open_field")
    env.reset(seed=0)
    model = make_learner(98 + 8)
    fp = env_fingerprint(env)
    fp["physics"]["robot"]["f_stall"] = 10.0  # as if trained with the older traction
    setattr(model, META_KEY, {"obs_dim": 106, "fingerprint": fp})
    model.save(tmp_path / "old.zip")
    pol = PPOPolicy.load(tmp_path / "old.zip")
    with pytest.raises(ValueError, match=r"physics.robot.f_stall: 10.0 != 14.0"):
        pol.reset(env, seed=0)
    lenient = PPOPolicy.load(tmp_path / "old.zip", allow_fingerprint_mismatch=True)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        lenient.reset(env, seed=0)
    assert any("f_stall" in str(x.message) for x in w)
    # the same rules: no error, and the policy acts
    setattr(model, META_KEY, {"obs_dim": 106, "fingerprint": env_fingerprint(env)})
    model.save(tmp_path / "new.zip")
    ok = PPOPolicy.load(tmp_path / "new.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok.reset(env, seed=0)
    obs, _ = env.reset(seed=0)
    assert set(ok.act(obs)) == set(env.agents)


def test_deployed_ctde_checkpoint_pads_the_global_part(tmp_path):
    """A CTDE network takes [own | global]; the deployed policy feeds zeros for the global part and its
    actions equal the actor's on the own part alone."""
    env = cabletow_v0.parallel_env(scenario="open_field")
    obs, _ = env.reset(seed=0)
    own = 106
    model = _ctde_model(actor_dim=own, global_dim=GLOBAL_STATE_DIM)
    setattr(model, META_KEY, {"obs_dim": own + GLOBAL_STATE_DIM, "fingerprint": env_fingerprint(env),
                              "ctde": {"actor_dim": own, "global_dim": GLOBAL_STATE_DIM}})
    model.save(tmp_path / "ctde.zip")
    pol = PPOPolicy.load(tmp_path / "ctde.zip")
    pol.reset(env, seed=0)
    agents, batch = pol.observation_batch(obs)
    assert batch.shape == (3, own + GLOBAL_STATE_DIM) and np.all(batch[:, own:] == 0)
    acts = pol.act(obs)
    full = np.hstack([batch[:, :own], np.random.default_rng(1).normal(size=(3, GLOBAL_STATE_DIM))]).astype(np.float32)
    other, _ = pol.model.predict(full, deterministic=True)
    np.testing.assert_allclose(np.stack([acts[a] for a in agents]), np.clip(other, -1, 1), atol=1e-6)


def test_critic_warmup_freezes_the_actor_only_until_its_step():
    from agents.ctde import CriticWarmup, _actor_parameters

    model = _ctde_model()
    actor0 = [p.detach().clone() for p in _actor_parameters(model.policy)]
    critic0 = model.policy.value_net.weight.detach().clone()
    model.learn(32, callback=CriticWarmup(10_000).as_callback())  # two rollouts of 16, all inside the warmup
    assert all(torch.equal(a, p) for a, p in zip(actor0, _actor_parameters(model.policy)))
    assert not torch.equal(critic0, model.policy.value_net.weight)
    model.learn(48, callback=CriticWarmup(16).as_callback(), reset_num_timesteps=True)  # released after 16
    assert any(not torch.equal(a, p) for a, p in zip(actor0, _actor_parameters(model.policy)))
    with pytest.raises(ValueError, match=">= 0"):
        CriticWarmup(-1)


def test_fine_tuning_keeps_the_cloned_actors_input_statistics():
    """FrozenPrefixRunningMeanStd: the first k entries keep their mean and variance whatever the data;
    the others follow the usual running update (hand check: one batch of constant 10s from mean 0, var 1,
    count 1e-4 gives a mean of 10 / (1 + 1e-4) up to rounding)."""
    from agents.train import FrozenPrefixRunningMeanStd

    rms = FrozenPrefixRunningMeanStd(frozen=2, shape=(4,))
    rms.mean[:2], rms.var[:2] = [1.0, -1.0], [4.0, 9.0]
    rms.update(np.full((8, 4), 10.0))
    np.testing.assert_array_equal(rms.mean[:2], [1.0, -1.0])
    np.testing.assert_array_equal(rms.var[:2], [4.0, 9.0])
    np.testing.assert_allclose(rms.mean[2:], 10.0 * 8 / (8 + 1e-4), rtol=1e-9)
