"""Env creators for RLlib (and any framework that builds envs from a config mapping in worker processes).

Each creator is a plain module-level function, so it pickles by reference: a
remote env runner that unpickles it imports :mod:`cabletow_env` itself and
needs no registry entry made in the driver process::

    from ray.tune.registry import register_env
    from cabletow_env.rllib import env_creator

    register_env("cabletow", env_creator)
    config = PPOConfig().environment("cabletow", env_config={"scenario": "open_field", "n_robots": 3})

``config`` (RLlib's ``EnvContext`` is a dict) holds the keyword arguments of
:func:`cabletow_env.cabletow_v0.parallel_env`; an unknown key raises
``ValueError`` naming it and the allowed ones.

* :func:`env_creator`: the parallel env in RLlib's ``ParallelPettingZooEnv``
  (needs ``ray[rllib]``, imported only here);
* :func:`parallel_env_creator`: the plain PettingZoo parallel env;
* :func:`joint_action_creator`: the single-agent joint-action Gymnasium view
  (:mod:`cabletow_env.joint_action`).

For Gymnasium's string ids in a fresh process, give the module to import as
Gymnasium's ``module:id`` prefix: ``gymnasium.make("cabletow_env:cabletow/CableTowCentralized-v0")``.
"""

from __future__ import annotations

import difflib
from typing import Any, Mapping

from .env import ENV_KWARGS

__all__ = ["env_creator", "parallel_env_creator", "joint_action_creator"]


def _kwargs(config: Mapping[str, Any] | None) -> dict[str, Any]:
    if config is None:
        return {}
    if not isinstance(config, Mapping):
        raise ValueError(f"env config must be a mapping of cabletow_v0.parallel_env keyword arguments, "
                         f"got {type(config).__name__}")
    kw = dict(config)
    for key in kw:
        if key not in ENV_KWARGS:
            close = difflib.get_close_matches(str(key), ENV_KWARGS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"env config: unknown key {key!r}{hint}; allowed: {', '.join(ENV_KWARGS)}")
    return kw


def parallel_env_creator(config: Mapping[str, Any] | None = None):
    """The PettingZoo parallel env built from ``config``."""
    from . import cabletow_v0

    return cabletow_v0.parallel_env(**_kwargs(config))


def joint_action_creator(config: Mapping[str, Any] | None = None):
    """The joint-action Gymnasium env (one agent, all robots' actions concatenated) built from ``config``."""
    from .joint_action import JointActionEnv

    return JointActionEnv(**_kwargs(config))


def env_creator(config: Mapping[str, Any] | None = None):
    """``ParallelPettingZooEnv(parallel_env_creator(config))`` for RLlib's multi-agent API."""
    try:
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    except ImportError as e:
        raise ImportError(f"cabletow_env.rllib.env_creator needs ray[rllib] ({e}); "
                          "parallel_env_creator gives the plain PettingZoo env") from e
    return ParallelPettingZooEnv(parallel_env_creator(config))
