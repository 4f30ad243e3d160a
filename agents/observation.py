"""Learned agents' observation: the env's own observation plus the next K waypoints of the A* load path.

The expert follows the A* path of :mod:`baselines.global_planner`; to make the
comparison fair the PPO agents get the same path, from the same code (imported,
not copied): the next ``k`` waypoints ``spacing`` metres apart along the path
ahead of the load, each expressed relative to the robot in the robot's frame
(x forward, y left), clipped to ``[-clip, clip]`` metres.  The path is planned
once per reset and replanned only when the load strays more than
``replan_distance`` from it (the planner's own cache does the test); when A*
finds no path the straight segment from the load to the goal stands in.

:class:`WaypointFeatures` computes the extra features from a snapshot (used by
the wrapper during training and by :class:`agents.ppo_policy.PPOPolicy` at run
time, so both see exactly the same numbers); :class:`WaypointObservation` is
the PettingZoo parallel wrapper that appends them to every agent's
observation, with an exact float32 ``Box`` space.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from baselines.global_planner import GlobalPlanner, NoPathError, path_waypoints

__all__ = ["WaypointFeatures", "WaypointObservation", "robot_index"]


def robot_index(agent: str) -> int:
    """Index ``i`` of agent ``robot_i``."""
    prefix, _, num = str(agent).rpartition("_")
    if prefix != "robot" or not num.isdigit():
        raise ValueError(f"agent names must look like 'robot_<i>', got {agent!r}")
    return int(num)


class WaypointFeatures:
    """Next-``k`` A* waypoints relative to each robot, from snapshots.

    :param k: number of waypoints (>= 1).
    :param spacing: distance between waypoints along the path (m, > 0).
    :param clip: each relative coordinate is clipped to ``[-clip, clip]`` m (> 0).
    :param replan_distance: replan when the load is farther than this from the path (m).
    """

    def __init__(self, k: int = 4, spacing: float = 0.75, clip: float = 6.0, replan_distance: float = 1.0,
                 planner_kwargs: dict[str, Any] | None = None):
        if int(k) != k or k < 1:
            raise ValueError(f"waypoints k must be a positive integer, got {k!r}")
        if not spacing > 0:
            raise ValueError(f"waypoint spacing must be > 0 m, got {spacing!r}")
        if not clip > 0:
            raise ValueError(f"waypoint clip must be > 0 m, got {clip!r}")
        self.k, self.spacing, self.clip = int(k), float(spacing), float(clip)
        self._planner_kwargs = dict(planner_kwargs or {}, replan_distance=replan_distance)
        self.planner = GlobalPlanner(**self._planner_kwargs)
        self.path: np.ndarray | None = None
        self.n_plans = 0
        self.plan_time_s = 0.0

    @property
    def size(self) -> int:
        return 2 * self.k

    def _plan(self, snap: Any) -> np.ndarray:
        try:
            path = self.planner.plan(snap)
            info = self.planner.last_info
            if not info.get("cached", False):
                self.n_plans += 1
                self.plan_time_s += float(info.get("time_s", 0.0))
        except NoPathError:
            if self.path is None or self.path.shape[0] != 2:
                path = np.array([[snap.load.x, snap.load.y, snap.load.theta], [snap.goal[0], snap.goal[1], snap.load.theta]])
            else:
                path = self.path
        return np.asarray(path, dtype=float)

    def reset(self, snap: Any) -> None:
        """Plan a fresh path for a new episode (a new planner: results never depend on earlier episodes)."""
        self.planner = GlobalPlanner(**self._planner_kwargs)
        self.path = None
        self.path = self._plan(snap)

    def __call__(self, snap: Any) -> np.ndarray:
        """Features for every robot, shape ``(n_robots, 2k)``, float32."""
        if self.path is None:
            self.reset(snap)
        else:
            self.path = self._plan(snap)  # cached unless the load left the path
        wps = path_waypoints(self.path, np.array([snap.load.x, snap.load.y]), self.k, self.spacing)  # (k, 2)
        out = np.empty((snap.n_robots, self.size), dtype=np.float32)
        for i, r in enumerate(snap.robots):
            c, s = np.cos(r.theta), np.sin(r.theta)
            d = wps - np.array([r.x, r.y])
            local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
            out[i] = np.clip(local, -self.clip, self.clip).reshape(-1)
        return out


class WaypointObservation(BaseParallelWrapper):
    """Append :class:`WaypointFeatures` to every agent's (Box) observation."""

    def __init__(self, env: Any, k: int = 4, spacing: float = 0.75, clip: float = 6.0, replan_distance: float = 1.0):
        super().__init__(env)
        self.features = WaypointFeatures(k=k, spacing=spacing, clip=clip, replan_distance=replan_distance)
        self._spaces: dict[str, spaces.Box] = {}
        for agent in env.possible_agents:
            base = env.observation_space(agent)
            if not isinstance(base, spaces.Box) or len(base.shape) != 1:
                raise ValueError(f"WaypointObservation needs a flat Box observation, agent {agent!r} has {base}")
            low = np.concatenate([base.low.astype(np.float32), np.full(self.features.size, -self.features.clip, np.float32)])
            high = np.concatenate([base.high.astype(np.float32), np.full(self.features.size, self.features.clip, np.float32)])
            self._spaces[agent] = spaces.Box(low, high, dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._spaces[agent]

    def _augment(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not obs:
            return obs
        feats = self.features(self.env.unwrapped.snapshot())
        return {
            a: np.concatenate([np.asarray(o, dtype=np.float32), feats[robot_index(a)]])
            for a, o in obs.items()
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.features.reset(self.env.unwrapped.snapshot())
        return self._augment(obs), infos

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        return self._augment(obs), rew, term, trunc, infos
