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

Registry
--------
``cabletow_env`` imports nothing from the packages built on it.  Policies are
found by name through the entry-point group ``cabletow.policies``
(:data:`POLICY_GROUP`): each entry point names a factory
``factory(arg, **kwargs) -> Policy``, where ``arg`` is the text after the
first ``:`` of the policy name (``None`` without one).  The project declares in
``pyproject.toml``:

==================  ==========================================================
``random``          uniform random actions (``baselines``)
``scripted``        the scripted tow (``baselines``)
``expert``          the paper's cascaded planner; ``expert:PATH`` with a YAML
                    config in the schema of ``configs/expert.yaml`` (``baselines``)
``best``            the best shipped policy: the expert when its solver stack
                    imports, else scripted (``make demo``) (``baselines``)
``ppo:PATH``        a checkpoint written by ``cabletow train`` (``agents``)
``shield:SPEC``     the policy ``SPEC`` behind a LiDAR safety filter on every
                    robot's command (``agents.shield``)
``safe:SPEC``       the same filter with its braking bound and rotation rule on
==================  ==========================================================

Another installed package adds a policy with one line in its own
``pyproject.toml``::

    [project.entry-points."cabletow.policies"]
    mine = "mypackage.policies:make_mine"

Without packaging, :func:`register_policy` adds a factory in the running
process, and a name of the form ``module:Class`` (any importable module, any
attribute path) builds ``Class(**kwargs)`` directly, so
``cabletow run --policy mypolicies:Greedy`` works for a class on ``sys.path``.
A registered name wins over a module of the same name.  The object built must
be a :class:`Policy`; anything else is refused with its type named.
"""

from __future__ import annotations

import abc
import importlib
from importlib import metadata
from typing import Any, Callable, Mapping

import numpy as np

from .plugins import INSTALL_HINT, entry_points

__all__ = ["Policy", "Overlay", "make_policy", "register_policy", "policy_names", "POLICY_GROUP"]

#: Entry-point group the packages above ``cabletow_env`` fill with policy factories.
POLICY_GROUP = "cabletow.policies"

#: A drawing primitive in world coordinates for the renderer's overlay hook:
#: ``{"kind": "polyline" | "points", "points": (k, 2) array, "color": (r, g, b), "width": px}``.
Overlay = Mapping[str, Any]

#: ``factory(arg, **kwargs) -> Policy``; ``arg`` is the text after ``name:`` or None.
PolicyFactory = Callable[..., "Policy"]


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
        """Primitives the renderer draws on top of the world (plans, local goals).

        :func:`cabletow_env.evaluation.run_episode` hands this method to ``env.unwrapped.set_overlays``,
        so it is called once per rendered frame.
        """
        return []

    def set_acting(self, acting: bool) -> None:
        """Whether this policy's actions are the ones applied to the env (True unless told otherwise).

        A DAgger labeller is not acting: its answers are recorded while another policy drives.  A policy
        that judges its own earlier actions by their effect on the world (the expert's stall detector)
        must not do so then, since the effect it sees is the other policy's.  Called after :meth:`reset`;
        the default ignores it."""

    def set_cpu_budget(self, cpus: int) -> None:
        """The number of CPUs this policy may use (a Ray task's ``num_cpus``); called before
        :meth:`reset`.  The default ignores it; a policy with worker processes sizes them to it."""

    def close(self) -> None:
        """Release resources (worker processes, solvers)."""


_LOCAL: dict[str, PolicyFactory] = {}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Add (or replace) a policy factory in this process, beside the entry points of :data:`POLICY_GROUP`."""
    if not isinstance(name, str) or not name or ":" in name or name != name.strip():
        raise ValueError(f"policy name must be a non-empty string without ':' or surrounding spaces, got {name!r}")
    if not callable(factory):
        raise ValueError(f"policy {name!r}: the factory must be callable as factory(arg, **kwargs), got {factory!r}")
    _LOCAL[name] = factory


def _factories() -> dict[str, Any]:
    """Name -> factory (registered in-process) or entry point (not loaded yet); in-process names win."""
    found: dict[str, Any] = dict(entry_points(POLICY_GROUP))
    found.update(_LOCAL)
    return found


def policy_names() -> list[str]:
    """The policy names as users write them (``expert``, ``expert:PATH``, ``ppo:PATH`` ...).

    A factory lists its forms in a ``forms`` attribute; without one its name is the only form.
    """
    names: list[str] = []
    for name, f in _factories().items():
        if isinstance(f, metadata.EntryPoint):
            try:
                f = f.load()
            except Exception:  # a provider that does not import still shows by name
                f = None
        names += list(getattr(f, "forms", None) or (name,))
    return names


def _allowed() -> str:
    names = policy_names()
    listed = ", ".join(names) if names else f"none registered ({INSTALL_HINT})"
    return f"{listed}, or module:Class (an importable Policy subclass)"


def _from_module(module: str, attr: str, name: str, kwargs: dict[str, Any]) -> Any:
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and (module == e.name or module.startswith(e.name + ".")):
            raise ValueError(f"unknown policy {name!r}: {module!r} is neither a registered policy nor an importable "
                             f"module; allowed: {_allowed()}") from None
        raise ValueError(f"policy {name!r}: importing module {module!r} failed: {e}") from e
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {name!r}: module {module!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"policy {name!r}: {module}:{attr} is a {type(obj).__name__}, not a Policy class or factory")
    return obj(**kwargs)


def make_policy(name: str, **kwargs: Any) -> Policy:
    """Build a policy from its name (see module docs); ``kwargs`` go to the factory or class.

    Unknown names raise ``ValueError`` listing the registered names.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"policy name must be a non-empty string, got {name!r}; allowed: {_allowed()}")
    head, sep, arg = name.partition(":")
    factory = _factories().get(head)
    if isinstance(factory, metadata.EntryPoint):
        try:
            factory = factory.load()
        except ImportError as e:
            raise ValueError(f"policy {head!r} is provided by {factory.value!r}, which does not import: {e}") from e
    if factory is not None:
        policy = factory(arg if sep else None, **kwargs)
    elif sep and arg:
        policy = _from_module(head, arg, name, kwargs)
        if isinstance(policy, Policy) and type(policy).name == Policy.name:
            policy.name = name  # tables name the class the user gave
    else:
        raise ValueError(f"unknown policy {name!r}; allowed: {_allowed()}")
    if not isinstance(policy, Policy):
        raise ValueError(f"policy {name!r} built a {type(policy).__name__}, which is not a "
                         f"cabletow_env.policy.Policy (subclass it and implement act())")
    return policy
