"""B training worlds stepped together: the batched counterpart of :class:`agents.training_env.TrainingEnv`.

:class:`BatchedTrainingEnv` holds one :class:`~agents.training_env.TrainingEnv` per world and lets it do
what happens at a reset (curriculum switch, domain-randomized physics, the world's seed from its own
generator, the A* path), so episodes start exactly as they do in the one-by-one path.  Between resets
it steps all worlds with the stages of :mod:`cabletow_env.stages` and appends the waypoint features
from :class:`~agents.observation.BatchWaypointFeatures` (the path is replanned only when a load leaves
it; no snapshot per step).  The ``path_progress`` shaping uses the same arc-length-to-go arithmetic
(:func:`~agents.observation.to_go_batch`) as ``TrainingEnv``; with the per-robot shaping of
``TrainingEnv`` (``own_contact``, ``own_crossing``, ``own_touching``, ``load_touching``) the rewards are
``[B, n]``, from the core's ``collided``, ``crossing`` and ``touching`` flags, else the team reward ``[B]``
(``load_near``, a team cost, does not make them per robot).

Multi-agent batched API (what :class:`agents.vec_env.BatchedVecEnv` uses): ``reset(seed)`` -> obs
``[B, n, D]``; ``step(actions [B, n, 3])`` -> obs, rewards ``[B]``, terminated ``[B]``, truncated ``[B]``,
(or ``[B, n]``, above) infos, with same-step autoreset (see :mod:`cabletow_env.batched`: ``infos["final_obs"]``,
``infos["_final_obs"]``, ``infos["episode"]``).  ``tests/test_batched_training.py`` checks that the SB3
view of it gives the same transitions as :class:`agents.vec_env.ParallelVecEnv` over ``TrainingEnv`` copies.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from cabletow_env.batched import PerWorldCalls, check_compatible
from cabletow_env.stages import Worlds

from .observation import BatchWaypointFeatures, to_go_batch
from .training_env import TrainingEnv, near_cost

__all__ = ["BatchedTrainingEnv"]


class BatchedTrainingEnv(PerWorldCalls):
    """See the module docstring; ``trainers`` are fresh ``TrainingEnv`` objects, one per world."""

    def __init__(self, trainers: Sequence[TrainingEnv]):
        self.trainers = list(trainers)
        if not self.trainers:
            raise ValueError("BatchedTrainingEnv needs at least one TrainingEnv")
        self.B = self.num_worlds = len(self.trainers)
        first = self.trainers[0]
        self.possible_agents = list(first.possible_agents)
        self.n = len(self.possible_agents)
        self.single_observation_space = first.observation_space(self.possible_agents[0])
        self.single_action_space = first.action_space(self.possible_agents[0])
        wf = first.inner.features
        self.features = BatchWaypointFeatures(self.B, k=wf.k, spacing=wf.spacing, clip=wf.clip,
                                              replan_distance=first.obs_cfg["replan_distance"],
                                              past_goal=wf.past_goal, crossing=wf.crossing,
                                              path_margin=wf.path_margin)
        self.path_progress = first.path_progress
        self.own_contact, self.own_crossing = first.own_contact, first.own_crossing
        self.own_touching, self.load_touching = first.own_touching, first.load_touching
        self.load_near = first.load_near
        #: CTDE training: each robot's row ends with the critic's global state (agents.ctde.global_states)
        self.global_state = first.global_state
        self.core: Worlds | None = None
        self._to_go = np.zeros(self.B)
        self.shield = None
        if first.shield:
            from .shield import Shield

            self.shield = Shield(**first.shield.settings)
        self._obs: np.ndarray | None = None

    # ---------------------------------------------------------------- reset
    def _reset_world(self, b: int, seed: int | None, options: dict | None = None) -> np.ndarray:
        tr = self.trainers[b]
        obs, _ = tr.reset(seed=seed, options=options)
        raw = tr.unwrapped
        if self.core is not None:
            check_compatible(b, raw, self.trainers[0].unwrapped)
            self.core.load_env(b, raw)
        self.features.items[b] = tr.inner.features
        self.features._set_path(b)
        self._to_go[b] = tr._to_go
        return np.stack([obs[a] for a in self.possible_agents])

    def reset(self, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + b for b in range(self.B)]
        else:
            seeds = list(seed)
            if len(seeds) != self.B:
                raise ValueError(f"seed: expected an int, None or a list of {self.B} seeds, got {len(seeds)}")
        self.core = None
        obs = np.stack([self._reset_world(b, seeds[b], options) for b in range(self.B)])
        raws = [t.unwrapped for t in self.trainers]
        for b, r in enumerate(raws):
            check_compatible(b, r, raws[0])
        self.core = Worlds(raws)
        if self.shield:
            self.shield.reset(raws[0])
        self._obs = obs
        return obs, {}

    # ---------------------------------------------------------------- step
    def step(self, actions: Any):
        if self.core is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.B, self.n, 3):
            raise ValueError(f"actions must have shape ({self.B}, {self.n}, 3) (worlds, robots, "
                             f"[sagittal, lateral, yaw rate]), got {a.shape}")
        bad = ~np.isfinite(a).all(axis=2)
        if bad.any():
            pairs = [f"world {b} {self.possible_agents[i]}" for b, i in zip(*np.nonzero(bad))]
            raise ValueError(f"action for {', '.join(pairs[:8])} contains NaN or inf; actions must be finite")
        core = self.core
        a = np.clip(a, -1.0, 1.0)
        if self.shield:
            # float32 (Shield's output), as the one-by-one path and a deployed policy hand it to the env
            a = self.shield(a, self._obs).astype(np.float64)
        out = core.step(a)
        before = [w.path for w in self.features.items]
        feats, proj = self.features(core.state, self._snapshot, core.crossing)
        parts = [out.obs, feats]
        if self.global_state:
            from .ctde import global_states

            g = global_states(core.state_vectors(), self.n)
            parts.append(np.broadcast_to(g[:, None, :], (self.B, self.n, g.shape[1])))
        obs = np.concatenate(parts, axis=2)
        r = out.reward
        if self.path_progress:
            to_go = to_go_batch(self.features.nseg, proj)
            same = np.array([w.path is p for w, p in zip(self.features.items, before)])
            # potential-based shaping; skipped on the step where the path was replanned
            r = r + np.where(same, self.path_progress * (self._to_go - to_go), 0.0)
            self._to_go = to_go
        if self.load_near:
            # the team pays it, as TrainingEnv: a [B] cost on the team reward (per-robot rows below keep it)
            margin = self.features.items[0].path_margin
            r = r - self.load_near * near_cost(core.load_clearance(below=margin), margin)
        if self.own_contact or self.own_crossing or self.own_touching or self.load_touching:
            # per-robot credit, as TrainingEnv: the robot whose body began a contact / whose cable crosses /
            # whose body touches something; the load on an obstacle costs every robot
            r = (r[:, None] - self.own_contact * out.collided - self.own_crossing * core.crossing
                 - self.own_touching * core.touching[:, 1:] - self.load_touching * core.touching[:, :1])
        infos: dict[str, Any] = {"end_reason": out.end_reason}
        done = out.terminated | out.truncated
        if done.any():
            infos["final_obs"] = np.zeros_like(obs)
            infos["_final_obs"] = done
            episodes: list[dict | None] = [None] * self.B
            for b in np.flatnonzero(done).tolist():
                infos["final_obs"][b] = obs[b]
                episodes[b] = core.metrics.as_dict(b)
                self.trainers[b].unwrapped.agents = []
                obs[b] = self._reset_world(b, None)
            infos["episode"] = episodes
        self._obs = obs
        return obs, r, out.terminated, out.truncated, infos

    @property
    def shield_filtered(self) -> int:
        """Robot steps whose command the shield changed."""
        return self.shield.filtered if self.shield else 0

    def _snapshot(self, b: int):
        env = self.trainers[b].unwrapped
        self.core.store(b, env)
        return env.snapshot()

    # per-world calls (SB3 env_method, get_attr, set_attr, close) go to the trainers (PerWorldCalls)
    @property
    def envs(self) -> list[TrainingEnv]:
        return self.trainers
