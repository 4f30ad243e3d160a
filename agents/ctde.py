"""Centralized training, decentralized execution: a critic that sees the global state, actors that do not.

Each robot's training input is ``[own observation | global state]``.  The
actor of :class:`CTDEPolicy` reads only the first ``actor_dim`` values (the
robot's own observation, with its waypoint features), so the deployed policy
needs nothing but what the robot observes; the critic reads both parts, which
gives the value function the team's full situation (every robot, cable and the
load) during training, as in MAPPO-style CTDE.  All robots share the network
(parameter sharing).

The global state (:func:`global_state`) has a fixed size for any team size up to
12 robots (the env's maximum), so one network trains across a team-size
curriculum: load pose and velocity relative to the goal, then for each of 12 robot
slots the robot's pose and velocity relative to the load, its cable's length,
angle, tension and taut flag, and a presence mask, then the elapsed fraction
of the episode.

At run time :class:`agents.ppo_policy.PPOPolicy` feeds zeros in place of the
global part; the actor's output does not depend on it
(``tests/test_ctde.py`` checks this).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

__all__ = ["CTDEExtractor", "CTDEPolicy", "CriticWarmup", "global_state", "global_states", "GLOBAL_STATE_DIM", "MAX_ROBOTS"]

MAX_ROBOTS = 12
_PER_ROBOT = 12  # dx, dy, cos, sin, vx, vy, omega, l/l0, angle, tension/200, taut, present
GLOBAL_STATE_DIM = 7 + MAX_ROBOTS * _PER_ROBOT + 1


def global_state(env: Any) -> np.ndarray:
    """The critic's view of a cabletow env (parallel or wrapped), float32 ``[GLOBAL_STATE_DIM]``.

    Built from ``env.unwrapped.state()`` (see its docstring for the layout), re-expressed relative to the
    goal and the load so it does not depend on where the scene lies in the world (:func:`global_states`).
    """
    base = env.unwrapped
    return global_states(base.state()[None], base.n)[0]


def global_states(states: np.ndarray, n: int) -> np.ndarray:
    """:func:`global_state` of ``B`` worlds with ``n`` robots from their env global states ``(B, 7 + 11 n + 3)``
    (``CableTowEnv.state()``, ``Worlds.state_vectors()``): float32 ``(B, GLOBAL_STATE_DIM)``."""
    s = np.asarray(states, np.float64)
    B = s.shape[0]
    load = s[:, :7]
    robots = s[:, 7:7 + 7 * n].reshape(B, n, 7)
    cables = s[:, 7 + 7 * n:7 + 11 * n].reshape(B, n, 4)
    goal = s[:, 7 + 11 * n:9 + 11 * n]
    out = np.zeros((B, GLOBAL_STATE_DIM))
    out[:, 0:2] = load[:, :2] - goal
    out[:, 2:7] = load[:, 2:7]
    rows = np.zeros((B, MAX_ROBOTS, _PER_ROBOT))
    rows[:, :n, 0:2] = robots[:, :, :2] - load[:, None, :2]
    rows[:, :n, 2:7] = robots[:, :, 2:7]
    rows[:, :n, 7:11] = cables
    rows[:, :n, 11] = 1.0
    out[:, 7:7 + MAX_ROBOTS * _PER_ROBOT] = rows.reshape(B, -1)
    out[:, -1] = s[:, -1]
    return np.clip(out, -100.0, 100.0).astype(np.float32)


def _mlp(in_dim: int, arch: list[int], activation: Any) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    last = in_dim
    for h in arch:
        layers += [nn.Linear(last, h), activation()]
        last = h
    return nn.Sequential(*layers), last


class CTDEExtractor(nn.Module):
    """SB3's ``MlpExtractor`` contract (``latent_dim_pi``, ``latent_dim_vf``, ``forward_actor``,
    ``forward_critic``) with the actor restricted to the first ``actor_dim`` features."""

    def __init__(self, feature_dim: int, actor_dim: int, pi: list[int], vf: list[int], activation_fn: Any):
        super().__init__()
        if not 0 < actor_dim < feature_dim:
            raise ValueError(f"CTDE: actor_dim must be in (0, {feature_dim}), got {actor_dim}")
        self.actor_dim = int(actor_dim)
        self.policy_net, self.latent_dim_pi = _mlp(actor_dim, pi, activation_fn)
        self.value_net, self.latent_dim_vf = _mlp(feature_dim, vf, activation_fn)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., :self.actor_dim])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class CTDEPolicy(ActorCriticPolicy):
    """An SB3 ``ActorCriticPolicy`` whose actor sees the first ``actor_dim`` observation values only.

    Use as ``PPO(CTDEPolicy, env, policy_kwargs={"actor_dim": D, "net_arch": dict(pi=[...], vf=[...])})``;
    the observation is ``[own (D values) | global state]``.  The default (flatten) features extractor
    has no parameters, so sharing it between actor and critic leaks nothing.
    """

    def __init__(self, *args: Any, actor_dim: int, **kwargs: Any):
        self.actor_dim = int(actor_dim)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch
        if isinstance(arch, dict):
            pi, vf = list(arch.get("pi", [64, 64])), list(arch.get("vf", [64, 64]))
        else:
            pi = vf = list(arch or [64, 64])
        self.mlp_extractor = CTDEExtractor(self.features_dim, self.actor_dim, pi, vf, self.activation_fn)


def _actor_parameters(policy: Any) -> list[Any]:
    return [p for name, p in policy.named_parameters()
            if not name.startswith(("value_net", "mlp_extractor.value_net"))]


class CriticWarmup:
    """Freeze the actor for the first ``steps`` agent steps of PPO fine-tuning.

    A policy cloned from demonstrations (behaviour cloning) brings an actor but no critic; PPO's first
    advantages from an untrained critic are noise, and their updates wreck the cloned actor.  Until
    ``steps`` the actor's parameters get no gradient (``requires_grad = False``), so PPO fits only the
    value function; then they are released.  Use as an SB3 callback (``as_callback()``).
    """

    def __init__(self, steps: int):
        if steps < 0:
            raise ValueError(f"critic warmup steps must be >= 0, got {steps!r}")
        self.steps = int(steps)

    def as_callback(self) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        warm = self

        class _Cb(BaseCallback):
            def _on_training_start(self) -> None:
                self._set(self.model.num_timesteps < warm.steps)

            def _set(self, frozen: bool) -> None:
                self.frozen = frozen
                for p in _actor_parameters(self.model.policy):
                    p.requires_grad_(not frozen)

            def _on_rollout_end(self) -> None:
                if self.frozen and self.model.num_timesteps >= warm.steps:
                    self._set(False)

            def _on_step(self) -> bool:
                return True

        return _Cb()
