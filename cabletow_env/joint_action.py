"""The joint-action view: the whole team as one Gymnasium agent (``cabletow/CableTowCentralized-v0``).

One agent controls all robots: the action is every robot's action
concatenated (``Box(-1, 1, (3 n,), float32)``, robot 0 first), and the
observation is every robot's observation concatenated.  The reward is the
shared team reward.  Termination/truncation and ``info`` (the per-robot infos
under ``info["agents"]``) come from the parallel env.  For users of plain
Gymnasium or stable-baselines3 who do not want a multi-agent API.  (The
planner of the same name, ``baselines.centralized``, is unrelated: it is the
expert's trajectory optimizer.)

Videos: ``gymnasium.wrappers.RecordVideo`` needs moviepy, which the project
does not install.  Record with the env's own path instead, which needs only
imageio-ffmpeg: ``cabletow run --policy P --scenario S --video out.mp4``, or
collect ``env.render()`` frames (``render_mode="rgb_array"``) and write them
with :func:`cabletow_env.video.write_video`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .env import CableTowEnv

__all__ = ["JointActionEnv"]


class JointActionEnv(gym.Env):
    metadata = CableTowEnv.metadata

    def __init__(self, **kwargs: Any):
        self.par = CableTowEnv(**kwargs)
        self.render_mode = self.par.render_mode
        agents = self.par.possible_agents
        obs = [self.par.observation_space(a) for a in agents]
        self.observation_space = gym.spaces.Box(np.concatenate([o.low for o in obs]),
                                                np.concatenate([o.high for o in obs]), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(3 * len(agents),), dtype=np.float32)
        self._agents = agents

    def _flat(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([obs[a] for a in self._agents]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return self._flat(obs), {"agents": infos}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} (3 per robot, robot 0 first), got {a.shape}")
        acts = {ag: a[3 * i: 3 * i + 3] for i, ag in enumerate(self._agents)}
        obs, rew, term, trunc, infos = self.par.step(acts)
        info: dict[str, Any] = {"agents": infos}
        first = infos[self._agents[0]]
        if "episode" in first:
            info["episode_metrics"] = first["episode"]
        return self._flat(obs), float(rew[self._agents[0]]), bool(term[self._agents[0]]), \
            bool(trunc[self._agents[0]]), info

    def render(self):
        return self.par.render()

    def set_overlays(self, overlays) -> None:
        """Overlays drawn by :meth:`render` (see :meth:`cabletow_env.env.CableTowEnv.set_overlays`)."""
        self.par.set_overlays(overlays)

    def snapshot(self):
        return self.par.snapshot()

    def close(self):
        self.par.close()
