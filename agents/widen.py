"""Widen a trained policy's input by one column whose weights are zero, so it acts exactly as before.

Used by ``train.init_from`` when the run's input carries the cable-crossing column
(``observation.crossing``, :mod:`agents.observation`) and the checkpoint was trained without it.  The
column sits right after the actor's inputs (the end of the robot's own observation, before a CTDE
critic's global state).  Every first layer that reads position ``at`` gets a zero column there, the
observation statistics get mean 0 and variance 1 there, so a normalized input of 0/1 reaches the
network as 0/1 and the widened network's outputs (actions and values) equal the source's until training
moves the new weights.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch as th

__all__ = ["FIRST_LAYERS", "widen_state", "widen_normalize"]

#: the first linear layers of SB3's MlpExtractor / agents.ctde.CTDEExtractor, the ones that read the input
FIRST_LAYERS = ("mlp_extractor.policy_net.0.weight", "mlp_extractor.value_net.0.weight")


def widen_state(state: Mapping[str, th.Tensor], at: int) -> dict[str, th.Tensor]:
    """A copy of ``state`` (a policy's ``state_dict``) with a zero input column inserted at index ``at``
    of each of :data:`FIRST_LAYERS` (both must be present and at least ``at`` wide)."""
    out = dict(state)
    for key in FIRST_LAYERS:
        if key not in state:
            raise ValueError(f"cannot widen the input: the network has no {key} (layers: {sorted(state)[:6]} ...)")
        w = state[key]
        if not 0 <= at <= w.shape[1]:
            raise ValueError(f"cannot widen the input at column {at}: {key} reads {w.shape[1]} values")
        out[key] = th.cat([w[:, :at], th.zeros(w.shape[0], 1, dtype=w.dtype), w[:, at:]], dim=1)
    return out


def widen_normalize(norm: Mapping[str, Any] | None, at: int) -> dict[str, Any] | None:
    """Observation statistics (``cabletow_meta['normalize']``) with mean 0 and variance 1 inserted at ``at``."""
    if not norm:
        return None
    out = dict(norm)
    out["mean"] = np.insert(np.asarray(norm["mean"], dtype=np.float64), at, 0.0).tolist()
    out["var"] = np.insert(np.asarray(norm["var"], dtype=np.float64), at, 1.0).tolist()
    return out
