"""Run a PPO checkpoint written by ``cabletow train`` as a decentralized team policy.

Every robot runs the same network on its own observation (parameter
sharing, decentralized execution).  A checkpoint is one SB3 ``.zip``; the
training code stores what is needed to rebuild the observation in the model
as ``cabletow_meta`` (saved inside the zip):

* ``obs_dim``: the network's input size;
* ``waypoints``: the :class:`agents.observation.WaypointFeatures` settings
  (the next-k A* waypoints appended to the env observation);
* ``normalize``: VecNormalize's observation mean / variance / clip, or None.

The policy accepts either the plain env observation (it then appends the
waypoints itself, with the lookup the batched training env uses: the A* path
from a snapshot at reset and when the load leaves it, the next-k lookup from
``env.unwrapped.body_states()`` every step) or an observation already carrying them (an env wrapped
in :class:`agents.observation.WaypointObservation`).  Any other size raises a
``ValueError`` naming both sizes.  The env's teammate part of the observation
does not depend on the team size, so a policy trained with 3 robots runs on
other team sizes.

The network runs in numpy (:class:`agents.numpy_actor.NumpyActor`, ~25x cheaper
than ``model.predict`` for a team's few rows); a policy it does not support
runs through torch.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cabletow_env.policy import Policy

from .numpy_actor import NumpyActor
from .observation import DEFAULT_WAYPOINTS, BatchWaypointFeatures, PolicyInput, waypoint_settings

__all__ = ["PPOPolicy", "META_KEY", "DEFAULT_WAYPOINTS", "waypoint_settings"]

META_KEY = "cabletow_meta"


SHIPPED_DIR = Path(__file__).resolve().parent / "checkpoints"


def _resolve_checkpoint(p: Path) -> Path:
    """``p`` itself, else with ``.zip`` added, else a shipped checkpoint: ``agents/checkpoints/X.zip``
    (as written from a source checkout) or a bare name ``X`` resolve inside the installed package."""
    candidates = [p, p.with_suffix(".zip")] if p.suffix != ".zip" else [p]
    parts = p.parts
    if len(parts) >= 2 and parts[-2] == "checkpoints" and (len(parts) == 2 or parts[-3] == "agents"):
        candidates.append(SHIPPED_DIR / p.name)
    if len(parts) == 1:
        candidates += [SHIPPED_DIR / p.name, SHIPPED_DIR / f"{p.name}.zip"]
    for c in candidates:
        if c.is_file():
            return c
    return p


def check_fingerprint(expected: Any, env: Any, what: str, allow_mismatch: bool = False) -> None:
    """Compare a recorded physics/observation fingerprint with ``env``'s: a difference is a ``ValueError``
    naming every rule that differs (a warning with ``allow_mismatch``); no record gets a warning.  Used by
    every kind of checkpoint (SB3 zips, RLlib directories)."""
    import warnings

    from cabletow_env.fingerprint import env_fingerprint, fingerprint_diff

    if not expected:
        warnings.warn(f"{what} records no physics/observation fingerprint; it cannot be checked against this env",
                      stacklevel=3)
        return
    diff = fingerprint_diff(expected, env_fingerprint(env))
    if diff:
        msg = (f"{what} was trained with other physics or observation rules than this env "
               f"(checkpoint != env): {'; '.join(diff[:12])}{' ...' if len(diff) > 12 else ''}")
        if not allow_mismatch:
            raise ValueError(msg + "; retrain it, or load it with allow_fingerprint_mismatch=True")
        warnings.warn(msg, stacklevel=3)


class PPOPolicy(Policy):
    """Shared-network policy from a PPO model (see module docs).

    ``deterministic=True`` (the default, what ``ppo:PATH`` gives) acts with the
    Gaussian's mean; ``deterministic=False`` samples from it with a generator
    seeded by ``reset(env, seed)``, so a sampled episode is reproducible too.
    """

    name = "ppo"

    def __init__(self, model: Any, meta: Mapping[str, Any] | None = None, path: str | None = None,
                 deterministic: bool = True, allow_fingerprint_mismatch: bool = False):
        self.model = model
        self.allow_fingerprint_mismatch = bool(allow_fingerprint_mismatch)
        self.deterministic = bool(deterministic)
        self._rng = np.random.default_rng(0)
        meta = dict(meta or {})
        self.path = path
        space = model.observation_space
        self.obs_dim = int(meta.get("obs_dim", space.shape[0]))
        if self.obs_dim != int(space.shape[0]):
            raise ValueError(f"{path}: checkpoint metadata says obs_dim {self.obs_dim}, network takes {space.shape[0]}")
        # a CTDE network (agents.ctde) takes [own observation | global state]; its actor reads only the
        # first actor_dim values, and the deployed policy feeds zeros for the rest
        self.actor_dim = int((meta.get("ctde") or {}).get("actor_dim", self.obs_dim))
        if not 0 < self.actor_dim <= self.obs_dim:
            raise ValueError(f"{path}: checkpoint metadata says actor_dim {self.actor_dim}, network takes {self.obs_dim}")
        self.waypoint_cfg = waypoint_settings(meta.get("waypoints"))
        norm = meta.get("normalize")
        if norm:
            self._mean = np.asarray(norm["mean"], dtype=np.float64)
            self._std = np.sqrt(np.asarray(norm["var"], dtype=np.float64) + float(norm.get("epsilon", 1e-8)))
            self._clip = float(norm.get("clip_obs", 10.0))
            if self._mean.shape != (self.obs_dim,):
                raise ValueError(f"{path}: normalization stats have size {self._mean.shape[0]}, network takes {self.obs_dim}")
        else:
            self._mean = None
        self.meta = meta
        try:
            self.actor: NumpyActor | None = NumpyActor(model.policy, self.actor_dim if self.actor_dim < self.obs_dim
                                                       else None)
        except ValueError:
            self.actor = None  # an architecture NumpyActor does not cover runs through torch
        self.input = PolicyInput(self.waypoint_cfg)
        #: a checkpoint trained with the LiDAR safety filter in the loop (train config ``shield``) acts through it
        self.shield = None
        if meta.get("shield"):
            from .shield import Shield

            self.shield = Shield(**meta["shield"])
        self.env: Any = None

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu", deterministic: bool = True,
             allow_fingerprint_mismatch: bool = False, **kwargs: Any) -> "PPOPolicy":
        """Load a checkpoint ``.zip``; clear ``ValueError`` when it is missing or unreadable.

        ``allow_fingerprint_mismatch`` downgrades the physics/observation fingerprint check at
        :meth:`reset` from an error to a warning.
        """
        if kwargs:
            raise ValueError(f"PPOPolicy.load got unknown argument(s) {sorted(kwargs)}; allowed: device, "
                             "deterministic, allow_fingerprint_mismatch")
        p = _resolve_checkpoint(Path(path))
        if not p.is_file():
            raise ValueError(f"PPO checkpoint not found: {str(path)!r} (expected a .zip written by 'cabletow train')")
        if not zipfile.is_zipfile(p):
            raise ValueError(f"PPO checkpoint {str(p)!r} is corrupt or not a checkpoint: not a zip archive")
        from stable_baselines3 import PPO

        try:
            model = PPO.load(str(p), device=device)
        except Exception as e:  # SB3 raises many kinds for a damaged archive
            raise ValueError(f"PPO checkpoint {str(p)!r} is corrupt or not an SB3 PPO model: {type(e).__name__}: {e}") from e
        return cls(model, getattr(model, META_KEY, None), path=str(p), deterministic=deterministic,
                   allow_fingerprint_mismatch=allow_fingerprint_mismatch)

    # -- Policy API -----------------------------------------------------------
    def check_fingerprint(self, env: Any) -> None:
        """Compare the checkpoint's physics/observation fingerprint with ``env``'s (:func:`check_fingerprint`)."""
        check_fingerprint(self.meta.get("fingerprint"), env, f"checkpoint {self.path!r}", self.allow_fingerprint_mismatch)

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self._rng = np.random.default_rng(seed)
        self.input.reset(env, self.actor_dim, f"checkpoint {self.path!r}")
        self.check_fingerprint(env)
        if self.shield:
            self.shield.reset(env.unwrapped)

    @property
    def features(self) -> BatchWaypointFeatures | None:
        return self.input.features

    def observation_batch(self, observations: Mapping[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
        """The network's (normalized) inputs for ``observations``, one row per agent."""
        agents, obs = self.input(observations)
        if obs.shape[1] != self.actor_dim:
            raise ValueError(f"observation size mismatch: got {obs.shape[1]} values per agent, checkpoint expects {self.actor_dim}")
        if self.actor_dim < self.obs_dim:  # CTDE: the critic's global part, unused by the actor
            obs = np.concatenate([obs, np.zeros((len(obs), self.obs_dim - self.actor_dim), np.float32)], axis=1)
        if self._mean is not None:
            obs = np.clip((obs - self._mean) / self._std, -self._clip, self._clip)
        return agents, obs.astype(np.float32)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not observations:
            return {}
        agents, batch = self.observation_batch(observations)
        if self.actor is not None:
            actions = self.actor.mean(batch)
            if not self.deterministic:
                actions = actions + self.actor.std * self._rng.standard_normal(actions.shape)
        else:
            actions = self._act_torch(batch)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        if self.shield:
            actions = self.shield(actions, np.stack([observations[a] for a in agents]))
        return {a: actions[k] for k, a in enumerate(agents)}

    def _act_torch(self, batch: np.ndarray) -> np.ndarray:
        # A few rows through a small MLP: torch's intra-op threads only add overhead, and on a busy
        # machine they cost 30-60 ms per call instead of ~1 ms (measured), so run it single-threaded.
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            if self.deterministic:
                actions, _ = self.model.predict(batch, deterministic=True)
                return np.asarray(actions)
            with torch.no_grad():
                obs_t, _ = self.model.policy.obs_to_tensor(batch)
                dist = self.model.policy.get_distribution(obs_t).distribution
                mean, std = dist.mean.numpy(), dist.stddev.numpy()
            return mean + std * self._rng.standard_normal(mean.shape)
        finally:
            torch.set_num_threads(threads)

    def metrics(self) -> dict[str, Any]:
        if self.features is None:
            return {}
        w = self.features.items[0]
        return {"global_plans": w.n_plans, "global_plan_time_s": w.plan_time_s}

    def overlay(self) -> list[dict[str, Any]]:
        if self.features is None or self.features.items[0].path is None:
            return []
        return [{"kind": "polyline", "points": np.asarray(self.features.items[0].path)[:, :2], "color": (90, 160, 255), "width": 2}]
