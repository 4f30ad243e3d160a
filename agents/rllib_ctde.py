"""Centralized training, decentralized execution on the RLlib path (``ppo.policy: ctde`` with
``train.framework: rllib``): RLlib's default PPO module whose actor reads only the robot's own observation.

The training env gives every robot ``[own observation | global state]`` (:mod:`agents.ctde`, the same
layout as the SB3 path).  :class:`CTDEPPOTorchRLModule` is ``DefaultPPOTorchRLModule`` with two changes:

* the actor encoder's first layer takes the first ``actor_dim`` inputs only (``model_config["actor_dim"]``),
  so the action cannot depend on the global state, and
* its forward passes give the actor encoder those inputs and the critic encoder all of them.

Parameter sharing is RLlib's one module for every robot.  At run time :class:`agents.rllib_train.RLlibPolicy`
feeds the robot's own observation and zeros for the global part, which the actor does not read
(``tests/test_rllib_train.py`` checks that the action does not change when only the global part does).
The layer names are the default module's, so :func:`agents.rllib_train.sb3_actor_to_rllib` copies an SB3
CTDE actor into it unchanged.  Importing this module imports RLlib.
"""

from __future__ import annotations

from typing import Any

from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.models.base import ENCODER_OUT
from torch import nn

__all__ = ["CTDEPPOTorchRLModule"]


class CTDEPPOTorchRLModule(DefaultPPOTorchRLModule):
    """PPO module with a critic over ``[own observation | global state]`` and an actor over the first
    ``model_config["actor_dim"]`` inputs (see the module docs)."""

    def setup(self):
        super().setup()
        if self.model_config.get("vf_share_layers"):
            raise ValueError("CTDEPPOTorchRLModule needs separate actor and critic encoders (vf_share_layers: false)")
        self.actor_dim = int(self.model_config["actor_dim"])
        full = int(self.observation_space.shape[0])
        if not 0 < self.actor_dim < full:
            raise ValueError(f"CTDEPPOTorchRLModule: actor_dim must be in 1..{full - 1} (the observation has {full} "
                             f"inputs, the global state after the robot's own), got {self.actor_dim}")
        try:  # the layout of RLlib's default MLP encoder (ray 2.61): encoder.actor_encoder.net.mlp[0] is a Linear
            mlp = self.encoder.actor_encoder.net.mlp
            first = mlp[0]
        except (AttributeError, IndexError, TypeError) as e:
            raise ValueError("CTDEPPOTorchRLModule expects RLlib's default MLP actor encoder "
                             f"(encoder.actor_encoder.net.mlp), which this RLlib does not build: {e}") from None
        if not isinstance(first, nn.Linear):
            raise ValueError(f"CTDEPPOTorchRLModule expects an MLP actor encoder, its first layer is {type(first).__name__}")
        mlp[0] = nn.Linear(self.actor_dim, first.out_features, bias=first.bias is not None)

    def _actor_embedding(self, batch: dict[str, Any]):
        return self.encoder.actor_encoder({Columns.OBS: batch[Columns.OBS][..., : self.actor_dim]})[ENCODER_OUT]

    def _critic_embedding(self, batch: dict[str, Any]):
        return self.encoder.critic_encoder({Columns.OBS: batch[Columns.OBS]})[ENCODER_OUT]

    def _forward(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        return {Columns.ACTION_DIST_INPUTS: self.pi(self._actor_embedding(batch))}

    def _forward_train(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        return {Columns.EMBEDDINGS: self._critic_embedding(batch),
                Columns.ACTION_DIST_INPUTS: self.pi(self._actor_embedding(batch))}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None):
        if embeddings is None:
            embeddings = self._critic_embedding(batch)
        return self.vf(embeddings).squeeze(-1)
