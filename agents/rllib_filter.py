"""Observation normalization on the RLlib path (``train.normalize_obs``): one running mean and standard
deviation shared by every robot, as the shared module is.

RLlib's :class:`~ray.rllib.connectors.env_to_module.MeanStdFilter` with ``multi_agent=True`` keeps one
filter per agent id (``robot_0``, ``robot_1``, ...), so a module trained with three robots would meet
``robot_5`` with no statistics at all; :class:`SharedMeanStdFilter` is that connector with a single
filter that every robot's observation updates and is normalized by.  Its arithmetic is RLlib's:
``clip((x - mean) / (std + 1e-6), -10, 10)`` with the unbiased running variance, the statistics
including the observation being normalized (it is pushed first).

The statistics travel with a checkpoint in :data:`agents.rllib_train.META_FILE` as plain lists
(:func:`filter_stats`), so :class:`agents.rllib_train.RLlibPolicy` normalizes with them at inference
(:func:`normalize`) without the connector and without updating them.  A run that starts from an SB3
policy (``train.init_from``) seeds the filter with that policy's ``VecNormalize`` statistics
(:func:`stats_from_vecnormalize`), so the copied actor sees the inputs it was trained on.

Importing this module imports RLlib; :mod:`agents.rllib_train` imports it only where RLlib is needed.
"""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from ray.rllib.connectors.env_to_module.mean_std_filter import MeanStdFilter
from ray.rllib.utils.filter import MeanStdFilter as _Filter
from ray.rllib.utils.filter import RunningStat

__all__ = ["SharedMeanStdFilter", "make_connector", "filter_stats", "normalize", "stats_from_vecnormalize", "running_stat_state",
           "STD_EPS", "CLIP", "PRIOR_COUNT"]

#: RLlib's ``SMALL_NUMBER`` added to the standard deviation, and the filter's clip (``clip_by_value``)
STD_EPS = 1e-6
CLIP = 10.0


def normalize(obs: np.ndarray, stats: Mapping[str, Any]) -> np.ndarray:
    """``obs`` (``[..., D]``) normalized with recorded statistics (``{"mean", "std", "clip"}``), float32."""
    mean = np.asarray(stats["mean"], dtype=np.float64)
    std = np.asarray(stats["std"], dtype=np.float64)
    if obs.shape[-1] != mean.shape[0]:
        raise ValueError(f"observation filter: the observation has {obs.shape[-1]} entries, the statistics "
                         f"{mean.shape[0]}")
    clip = float(stats["clip"])
    return np.clip((np.asarray(obs, dtype=np.float64) - mean) / (std + STD_EPS), -clip, clip).astype(np.float32)


def running_stat_state(mean: np.ndarray, var: np.ndarray, count: int) -> dict[str, Any]:
    """A ``ray.rllib.utils.filter.RunningStat`` state with ``count`` samples of this ``mean`` and unbiased
    ``var`` (``sum_sq_diff = var (count - 1)``), nothing in its delta buffers."""
    mean = np.asarray(mean, dtype=np.float64)
    rs = RunningStat(mean.shape)
    rs.num_pushes = int(count)
    rs.mean_array = mean.copy()
    rs.sum_sq_diff_array = np.asarray(var, dtype=np.float64) * max(int(count) - 1, 0)
    return rs.to_state()


#: the sample count given to SB3 statistics that do not record theirs (the policy zips here record ``mean``,
#: ``var``, ``clip_obs`` and ``epsilon``): the order of a long training run's, so a fine-tune moves them slowly
PRIOR_COUNT = 1_000_000


def stats_from_vecnormalize(norm: Mapping[str, Any], dim: int) -> dict[Any, Any]:
    """The first ``dim`` entries of an SB3 checkpoint's observation statistics (``meta["normalize"]``:
    ``mean``, ``var``, and ``count`` if recorded, else :data:`PRIOR_COUNT`) as a :class:`SharedMeanStdFilter`
    state."""
    count = max(int(round(float(norm.get("count", PRIOR_COUNT)))), 2)
    return {None: {"shape": np.array([dim]), "de_mean_to_zero": True, "de_std_to_one": True, "clip_by_value": CLIP,
                   "running_stats": [running_stat_state(np.asarray(norm["mean"][:dim]),
                                                        np.asarray(norm["var"][:dim]), count)]}}


def filter_stats(state: Mapping[Any, Any]) -> dict[str, Any]:
    """``{"mean", "std", "clip", "count"}`` (lists) of a :class:`SharedMeanStdFilter` state."""
    (only,) = state.values()
    rs = RunningStat.from_state(only["running_stats"][0])
    return {"mean": rs.mean.astype(float).tolist(), "std": rs.std.astype(float).tolist(),
            "clip": float(only["clip_by_value"]), "count": int(rs.n)}


class SharedMeanStdFilter(MeanStdFilter):
    """RLlib's ``MeanStdFilter`` with one filter for every agent (see the module docs)."""

    @staticmethod
    def _agent_box(space: gym.Space) -> gym.spaces.Box:
        if isinstance(space, gym.spaces.Dict):
            boxes = list(space.spaces.values())
            if not boxes or not all(isinstance(b, gym.spaces.Box) for b in boxes) or len({b.shape for b in boxes}) != 1:
                raise ValueError(f"SharedMeanStdFilter needs one Box shape for every agent, got {space}")
            return boxes[0]
        if not isinstance(space, gym.spaces.Box):
            raise ValueError(f"SharedMeanStdFilter normalizes Box observations, got {space}")
        return space

    def _init_new_filters(self):
        box = self._agent_box(self.input_observation_space)
        self._filters = {None: _Filter(np.array(box.shape), demean=self.de_mean_to_zero, destd=self.de_std_to_one,
                                       clip=self.clip_by_value)}

    def __call__(self, *, rl_module, batch, episodes, explore=None, persistent_data=None, **kwargs):
        if self._filters is None:
            self._init_new_filters()
        f = self._filters[None]
        out_space = self.observation_space
        for sa_episode in self.single_agent_episode_iterator(episodes):
            obs = sa_episode.get_observations(indices=-1)
            sa_episode.set_observations(at_indices=-1, new_data=f(obs, update=self._update_stats))
            sa_episode.observation_space = (out_space[sa_episode.agent_id]
                                            if isinstance(out_space, gym.spaces.Dict) else out_space)
        return batch


def make_connector(env: Any = None, spaces: Any = None, device: Any = None) -> SharedMeanStdFilter:
    """``env_runners(env_to_module_connector=make_connector)``: a fresh filter per env runner (RLlib merges
    the runners' statistics after every training step and broadcasts them)."""
    return SharedMeanStdFilter(clip_by_value=CLIP)
