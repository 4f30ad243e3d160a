"""The actor of an SB3 Gaussian MLP policy, run in numpy for a few rows at a time.

A team policy acts on ``n`` rows (one per robot, 1 to 12) per step.  For so few rows SB3's
``model.predict`` costs ~1.3 ms on this 2-core machine (observation checks, tensor conversion, torch
dispatch of each small layer), while the same two 128-unit layers in numpy cost ~30 us
(``cabletow bench act``: ~25x, measured in one run).  :class:`NumpyActor` copies the actor's weights out of a
``stable_baselines3`` ``ActorCriticPolicy`` (or :class:`agents.ctde.CTDEPolicy`, whose actor reads
the first ``actor_dim`` inputs) once, and computes the Gaussian's mean and standard deviation with the
same arithmetic (float32, the same layer order).  The weights are copies: retraining the model after
building the actor does not change it (build a new one).

Supported: the flatten features extractor (no parameters), ``mlp_extractor.policy_net`` made of
``Linear`` and ``Tanh``/``ReLU``/``ELU``/``LeakyReLU`` layers, a linear ``action_net``, and a
state-independent diagonal Gaussian (SB3's default ``DiagGaussianDistribution`` without
``use_sde`` or ``squash_output``).  Anything else raises ``ValueError`` naming the part, and the
caller falls back to torch.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

__all__ = ["NumpyActor"]


def _activation(module: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    name = type(module).__name__
    if name == "Tanh":
        return np.tanh
    if name == "ReLU":
        return lambda x: np.maximum(x, 0.0)
    if name == "ELU":
        alpha = float(module.alpha)
        return lambda x: np.where(x > 0, x, alpha * np.expm1(np.minimum(x, 0.0)))
    if name == "LeakyReLU":
        slope = float(module.negative_slope)
        return lambda x: np.where(x > 0, x, slope * x)
    return None


class NumpyActor:
    """Mean and standard deviation of a policy's action distribution, in numpy (see module docs).

    :param policy: an SB3 ``ActorCriticPolicy`` (``model.policy``).
    :param actor_dim: how many leading inputs the actor reads (default: all).
    """

    def __init__(self, policy: Any, actor_dim: int | None = None):
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.torch_layers import FlattenExtractor

        if getattr(policy, "use_sde", False) or getattr(policy, "squash_output", False):
            raise ValueError("NumpyActor: gSDE and squashed outputs are not supported")
        if not isinstance(policy.action_dist, DiagGaussianDistribution):
            raise ValueError(f"NumpyActor: needs a diagonal Gaussian, got {type(policy.action_dist).__name__}")
        if not isinstance(policy.pi_features_extractor, FlattenExtractor):
            raise ValueError(f"NumpyActor: needs the flatten features extractor, got "
                             f"{type(policy.pi_features_extractor).__name__}")
        self.layers: list[tuple[np.ndarray, np.ndarray] | Callable[[np.ndarray], np.ndarray]] = []
        for m in policy.mlp_extractor.policy_net:
            if type(m).__name__ == "Linear":
                self.layers.append((m.weight.detach().cpu().numpy().T.astype(np.float32).copy(),
                                    m.bias.detach().cpu().numpy().astype(np.float32).copy()))
                continue
            act = _activation(m)
            if act is None:
                raise ValueError(f"NumpyActor: unsupported actor layer {type(m).__name__}")
            self.layers.append(act)
        an = policy.action_net
        if type(an).__name__ != "Linear":
            raise ValueError(f"NumpyActor: action_net must be Linear, got {type(an).__name__}")
        self.w_out = an.weight.detach().cpu().numpy().T.astype(np.float32).copy()
        self.b_out = an.bias.detach().cpu().numpy().astype(np.float32).copy()
        self.std = np.exp(policy.log_std.detach().cpu().numpy().astype(np.float32))
        self.in_dim = int(self.layers[0][0].shape[0]) if self.layers and isinstance(self.layers[0], tuple) \
            else int(self.w_out.shape[0])
        self.actor_dim = int(actor_dim) if actor_dim is not None else None

    def mean(self, x: np.ndarray) -> np.ndarray:
        """The Gaussian's mean (rows, action_dim) float32 for inputs (rows, D) (D >= the actor's inputs)."""
        h = np.asarray(x, dtype=np.float32)
        if self.actor_dim is not None:
            h = h[:, :self.actor_dim]
        if h.shape[1] != self.in_dim:
            raise ValueError(f"NumpyActor: got {h.shape[1]} inputs per row, the actor takes {self.in_dim}")
        for layer in self.layers:
            h = h @ layer[0] + layer[1] if isinstance(layer, tuple) else layer(h)
        return h @ self.w_out + self.b_out
