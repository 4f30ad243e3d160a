"""The policy ``agents`` provides to :func:`cabletow_env.policy.make_policy` (entry point ``ppo``).

``ppo:PATH`` loads a checkpoint written by ``cabletow train``.  Its label in
tables and JSON (:func:`checkpoint_label`) is ``ppo:<stem>``, except for the
names every training run writes (``best``, ``final``, ``step_<N>``): those get
their run directory too, ``ppo:<parent>/<stem>``, so that ``best.zip`` of two
runs are told apart.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

__all__ = ["make_ppo", "make_rllib", "checkpoint_label", "RUN_FILE_STEMS"]

#: Checkpoint stems that ``cabletow train`` writes in every run directory.
RUN_FILE_STEMS = re.compile(r"^(best|final|step_\d+)$")


def checkpoint_label(path: str | Path) -> str:
    """``ppo:<stem>``, or ``ppo:<parent dir>/<stem>`` when the stem is one every run writes."""
    p = Path(path)
    if RUN_FILE_STEMS.match(p.stem):
        parent = p.resolve().parent.name
        return f"ppo:{parent}/{p.stem}" if parent else f"ppo:{p.stem}"
    return f"ppo:{p.stem}"


def make_ppo(arg: str | None = None, **kwargs: Any):
    if not arg:
        raise ValueError("policy 'ppo:PATH' needs a checkpoint path after 'ppo:'")
    from .ppo_policy import PPOPolicy

    policy = PPOPolicy.load(arg, **kwargs)
    policy.name = checkpoint_label(policy.path)
    return policy


make_ppo.forms = ("ppo:PATH",)  # type: ignore[attr-defined]


def make_rllib(arg: str | None = None, **kwargs: Any):
    """``rllib:PATH``: a checkpoint directory written by ``cabletow train`` with ``train.framework: rllib``."""
    if not arg:
        raise ValueError("policy 'rllib:PATH' needs a checkpoint directory after 'rllib:'")
    extra = sorted(set(kwargs) - {"allow_fingerprint_mismatch"})
    if extra:
        raise ValueError(f"policy 'rllib:PATH' takes only allow_fingerprint_mismatch, got {extra}")
    from .rllib_train import RLlibPolicy

    return RLlibPolicy.load(arg, **kwargs)


make_rllib.forms = ("rllib:PATH",)  # type: ignore[attr-defined]
