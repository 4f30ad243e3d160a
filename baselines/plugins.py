"""The policies ``baselines`` provides to :func:`cabletow_env.policy.make_policy`.

Each factory is declared in ``pyproject.toml`` under the entry-point group
``cabletow.policies`` and is called as ``factory(arg, **kwargs)``, ``arg``
being the text after ``name:`` (``None`` without a colon).  The solver stack
(CasADi) is imported only when an expert is built.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["make_random", "make_scripted", "make_expert", "make_best"]


def _no_arg(name: str, arg: str | None) -> None:
    if arg is not None:
        raise ValueError(f"policy {name!r} takes no argument after ':', got {name}:{arg}")


def make_random(arg: str | None = None, **kwargs: Any):
    _no_arg("random", arg)
    from .scripted import RandomPolicy

    return RandomPolicy(**kwargs)


def make_scripted(arg: str | None = None, **kwargs: Any):
    _no_arg("scripted", arg)
    from .scripted import ScriptedPolicy

    return ScriptedPolicy(**kwargs)


def make_expert(arg: str | None = None, **kwargs: Any):
    """``expert`` (``configs/expert.yaml``) or ``expert:PATH`` (a YAML file in that schema; missing keys keep defaults)."""
    from .expert import ExpertPolicy

    if arg is None:
        return ExpertPolicy(**kwargs)
    if not arg:
        raise ValueError("policy 'expert:PATH' needs a YAML config path after 'expert:'")
    if not Path(arg).is_file():
        raise ValueError(f"policy 'expert:{arg}': expert config file {arg!r} does not exist")
    policy = ExpertPolicy(config=arg, **kwargs)
    policy.name = f"expert:{Path(arg).stem}"  # tables tell configurations apart
    return policy


def make_best(arg: str | None = None, **kwargs: Any):
    """The best policy shipped: the expert when its solver stack imports, else the scripted tow."""
    _no_arg("best", arg)
    try:
        import baselines.expert  # noqa: F401
    except ImportError:
        return make_scripted(None, **kwargs)
    return make_expert(None, **kwargs)


make_random.forms = ("random",)  # type: ignore[attr-defined]
make_scripted.forms = ("scripted",)  # type: ignore[attr-defined]
make_expert.forms = ("expert", "expert:PATH")  # type: ignore[attr-defined]
make_best.forms = ("best",)  # type: ignore[attr-defined]
