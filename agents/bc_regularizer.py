"""Behaviour-cloning steps between PPO updates: keep a fine-tuned actor close to the expert.

PPO fine-tuning from a clone optimizes the training reward only, and it may do so by unlearning what
the demonstrations taught: with a contact penalty, the cheapest policy on the gap scenes is one that
never pulls the load into the gap (measured: a CTDE fine-tune of the generalist kept ``open_field`` and
``cluttered`` and fell from 70 % and 45 % to 0 % on ``diagonal_gap`` and ``narrow_gap``).  The remedy
of DAPG (Rajeswaran et al., 2018) and of "PPO + BC" is to keep a behaviour-cloning term on the
demonstrations during RL.  Here the term is applied as separate optimizer steps: after every rollout,
before PPO's update, ``steps`` Adam steps of the Gaussian negative log-likelihood of the expert's
actions on random batches of the demonstration rows (config section ``bc`` of ``cabletow train``).

Contracts:

* only the actor's mean moves (its MLP and action head); the log standard deviation, i.e. PPO's
  exploration noise, and the critic are left to PPO;
* the demonstration observations are normalized with the run's own observation statistics (the
  actor's part is frozen at the clone's during fine-tuning, see ``agents.train._init_from``), so the
  BC rows reach the actor on exactly the scale of the rollout rows; a CTDE critic's global-state part
  is filled with zeros, which the actor does not read;
* while the actor is frozen (``train.critic_warmup``) no BC step runs.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["BCRegularizer", "bc_parameters"]


def bc_parameters(policy: Any) -> list[Any]:
    """The actor-mean parameters a BC step updates: the policy MLP and the action head (not log_std,
    not the critic)."""
    return [p for name, p in policy.named_parameters()
            if name.startswith(("mlp_extractor.policy_net", "action_net"))]


class BCRegularizer:
    """An SB3 callback factory (``as_callback()``) running BC steps on demonstration rows after each rollout.

    ``obs`` ``[N, D]`` raw (unnormalized) actor observations with waypoint features and ``actions``
    ``[N, 3]`` the expert's actions, e.g. from :func:`agents.dataset.load_transitions`.
    """

    def __init__(self, obs: np.ndarray, actions: np.ndarray, steps: int, batch_size: int = 512,
                 learning_rate: float = 1e-4, seed: int = 0):
        obs = np.asarray(obs, np.float32)
        actions = np.asarray(actions, np.float32)
        if obs.ndim != 2 or actions.shape != (len(obs), 3) or not len(obs):
            raise ValueError(f"BC regularizer needs obs [N, D] and actions [N, 3] with N >= 1, "
                             f"got {obs.shape} and {actions.shape}")
        if steps < 0 or batch_size < 1 or not learning_rate > 0:
            raise ValueError(f"BC regularizer needs steps >= 0, batch_size >= 1 and learning_rate > 0, "
                             f"got {steps}, {batch_size}, {learning_rate}")
        self.obs, self.actions = obs, actions
        self.steps, self.batch_size, self.learning_rate = int(steps), int(batch_size), float(learning_rate)
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_files(cls, paths: Sequence[str], waypoints: Mapping[str, Any] | None = None,
                   **kwargs: Any) -> "BCRegularizer":
        """Rows of the successful (or expert-labelled) episodes of ``paths``, their waypoint features
        under ``waypoints`` (the run's settings; replayed where the files hold others)."""
        from .dataset import load_transitions

        data = load_transitions(list(paths), with_waypoints=True, successful_only=True, waypoints=waypoints)
        return cls(data["obs"], data["actions"], **kwargs)

    def normalized_batch(self, idx: np.ndarray, venv: Any, full_dim: int) -> np.ndarray:
        """Rows ``idx`` as the policy sees them: the run's VecNormalize scaling, zeros past the actor's part."""
        x = self.obs[idx].astype(np.float64)
        d = x.shape[1]
        if venv is not None and getattr(venv, "norm_obs", False):
            mean, var = venv.obs_rms.mean[:d], venv.obs_rms.var[:d]
            x = np.clip((x - mean) / np.sqrt(var + venv.epsilon), -venv.clip_obs, venv.clip_obs)
        out = np.zeros((len(idx), full_dim), np.float32)
        out[:, :d] = x
        return out

    def as_callback(self) -> Any:
        import torch
        from stable_baselines3.common.callbacks import BaseCallback

        reg = self

        class _Cb(BaseCallback):
            def _on_training_start(self) -> None:
                policy = self.model.policy
                self.full_dim = int(self.model.observation_space.shape[0])
                actor_dim = int(getattr(policy, "actor_dim", None) or self.full_dim)
                if reg.obs.shape[1] != actor_dim:
                    raise ValueError(f"bc.data rows have {reg.obs.shape[1]} observation values, the actor takes "
                                     f"{actor_dim} (recorded with another observation layout or waypoint count)")
                self.params = bc_parameters(policy)
                self.opt = torch.optim.Adam(self.params, lr=reg.learning_rate)

            def _on_rollout_end(self) -> None:
                if not reg.steps or not all(p.requires_grad for p in self.params):
                    return  # the actor is frozen (critic warm-up)
                policy = self.model.policy
                venv = self.model.get_vec_normalize_env()
                acts = torch.as_tensor(reg.actions)
                losses = []
                policy.set_training_mode(True)
                for _ in range(reg.steps):
                    idx = reg.rng.integers(0, len(reg.obs), size=reg.batch_size)
                    x = torch.as_tensor(reg.normalized_batch(idx, venv, self.full_dim))
                    loss = -policy.get_distribution(x).log_prob(acts[idx]).mean()
                    self.opt.zero_grad()
                    loss.backward()
                    self.opt.step()
                    losses.append(loss.item())
                policy.set_training_mode(False)
                policy.zero_grad(set_to_none=True)  # log_std got a gradient too; PPO's step must not see it
                self.logger.record("train/bc_nll", float(np.mean(losses)))

            def _on_step(self) -> bool:
                return True

        return _Cb()
