"""The one policy interface every controller implements, and the policy registry.

A policy controls the whole team through the parallel API::

    policy = make_policy("scripted")
    obs, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    while env.agents:
        actions = policy.act(obs)          # {agent: float32 array of shape (3,)}
        obs, rew, term, trunc, infos = env.step(actions)
    print(policy.metrics())                 # policy-specific figures (replan times ...)
    policy.close()

Decentralized policies (PPO) compute each agent's action from that agent's own
observation only; planners (the expert) may read ``env.unwrapped.snapshot()``,
a plain record of the world, never pymunk objects.

Policy names understood by :func:`make_policy` and the CLI: ``random``,
``scripted``, ``expert``, ``expert:PATH`` (the expert with a YAML config
file in the schema of ``configs/expert.yaml``; keys it leaves out keep their
defaults), ``ppo:PATH`` (a checkpoint written by ``cabletow train``), and ``best`` (the best policy the project ships, used by
``make demo``).
"""

from __future__ import annotations

import abc
from typing import Any, Mapping

import numpy as np

__all__ = ["Policy", "Overlay", "make_policy", "POLICY_NAMES"]

#: A drawing primitive in world coordinates for the renderer's overlay hook:
#: ``{"kind": "polyline" | "points", "points": (k, 2) array, "color": (r, g, b), "width": px}``.
Overlay = Mapping[str, Any]

POLICY_NAMES = ("random", "scripted", "expert", "expert:PATH", "ppo:PATH", "best")


class Policy(abc.ABC):
    """Base class of every team controller (random, scripted, expert, PPO)."""

    #: Short name used in tables and plots.
    name: str = "policy"

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode. ``env`` is the (wrapped) parallel env, already reset."""
        self.env = env

    @abc.abstractmethod
    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Return one action (float32, shape (3,), in [-1, 1]) for every agent in ``observations``."""

    def metrics(self) -> dict[str, Any]:
        """Policy-specific episode figures, merged into the evaluation's metrics."""
        return {}

    def overlay(self) -> list[Overlay]:
        """Primitives the renderer draws on top of the world (plans, local goals)."""
        return []

    def close(self) -> None:
        """Release resources (worker processes, solvers)."""


def make_policy(name: str, **kwargs: Any) -> Policy:
    """Build a policy from its name (see module docs). Unknown names raise ``ValueError``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"policy name must be a non-empty string, allowed: {', '.join(POLICY_NAMES)}")
    if name == "best":
        name = best_policy_name()
    if name == "random":
        from baselines.scripted import RandomPolicy

        return RandomPolicy(**kwargs)
    if name == "scripted":
        from baselines.scripted import ScriptedPolicy

        return ScriptedPolicy(**kwargs)
    if name == "expert":
        from baselines.expert import ExpertPolicy

        return ExpertPolicy(**kwargs)
    if name.startswith("expert:"):
        from pathlib import Path

        from baselines.expert import ExpertPolicy

        path = name[len("expert:"):]
        if not path:
            raise ValueError("policy 'expert:PATH' needs a YAML config path after 'expert:'")
        if not Path(path).is_file():
            raise ValueError(f"policy {name!r}: expert config file {path!r} does not exist")
        policy = ExpertPolicy(config=path, **kwargs)
        policy.name = f"expert:{Path(path).stem}"  # tables tell configurations apart
        return policy
    if name.startswith("ppo:"):
        from agents.ppo_policy import PPOPolicy

        path = name[len("ppo:"):]
        if not path:
            raise ValueError("policy 'ppo:PATH' needs a checkpoint path after 'ppo:'")
        policy = PPOPolicy.load(path, **kwargs)
        from pathlib import Path

        policy.name = f"ppo:{Path(path).stem}"  # tables tell checkpoints apart
        return policy
    raise ValueError(f"unknown policy {name!r}; allowed: {', '.join(POLICY_NAMES)}")


def best_policy_name() -> str:
    """The best policy the project ships: the expert when its solver stack imports, else scripted."""
    try:
        import baselines.expert  # noqa: F401
    except ImportError:
        return "scripted"
    return "expert"
