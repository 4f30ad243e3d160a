"""A tiny PettingZoo ParallelEnv for testing the agents/ adapter and training loop without the simulator.

Agents push one shared point along a line: the point moves by the mean of the
agents' first action component times 0.1 per step, plus seeded noise.  The
episode terminates for everybody when the point reaches ``|x| >= 1`` and is
truncated for everybody after ``max_cycles`` steps.  Reward: the point's
progress towards +1 (so pushing right is good); the info carries ``success``.
Observations are float32 ``(x, t / max_cycles, noise)``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class ToyPushEnv(ParallelEnv):
    metadata = {"name": "toy_push_v0", "render_modes": []}

    def __init__(self, n_agents: int = 2, max_cycles: int = 10, noise: float = 0.01):
        self.possible_agents = [f"robot_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        self.render_mode = None
        self.max_cycles = max_cycles
        self.noise = noise
        self._obs_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.rng = np.random.default_rng()
        self.x = 0.0
        self.t = 0

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    def _obs(self):
        return {
            a: np.array([self.x, self.t / self.max_cycles, self.rng.normal() * self.noise], np.float32)
            for a in self.agents
        }

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.x = float(self.rng.uniform(-0.2, 0.2))
        self.t = 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        push = np.mean([float(np.clip(actions[a][0], -1, 1)) for a in self.agents])
        old = self.x
        self.x += 0.1 * push + self.rng.normal() * self.noise
        self.t += 1
        success = self.x >= 1.0
        term = abs(self.x) >= 1.0
        trunc = (self.t >= self.max_cycles) and not term
        obs = self._obs()
        rew = {a: float(self.x - old) + (1.0 if success else 0.0) for a in self.agents}
        terms = {a: bool(term) for a in self.agents}
        truncs = {a: bool(trunc) for a in self.agents}
        infos = {a: {"success": bool(success)} if (term or trunc) else {} for a in self.agents}
        if term or trunc:
            self.agents = []
        return obs, rew, terms, truncs, infos


def make_toy(index: int = 0, **kw):
    return ToyPushEnv(**kw)
