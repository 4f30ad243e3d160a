"""B cable-tow worlds in one object: a multi-agent batched API and a Gymnasium ``VectorEnv``.

:class:`BatchedCableTowEnv` steps ``B`` independent worlds (each its own pymunk space, scene and seed)
with the stages of :mod:`cabletow_env.stages`: actions ``[B, n, 3]`` in; observations ``[B, n, D]``,
the team reward ``[B]``, terminations and truncations ``[B]`` and infos as arrays out.  The only Python
loop over worlds is the call into pymunk (and the reset of a world whose episode ended).

**Autoreset: same step** (Gymnasium's ``AutoresetMode.SAME_STEP``, what stable-baselines3 expects).
When world ``b``'s episode ends in a step, that step returns the reward, ``terminated``/``truncated``
of the last transition, and as ``obs[b]`` already the first observation of the world's next episode;
the last observation of the ended episode is ``infos["final_obs"][b]`` (valid where
``infos["_final_obs"][b]``), and its episode metrics (``CableTowEnv.episode_metrics()``'s dict) are
``infos["episode"][b]`` (None for worlds still running).  The next episode continues the world's own
generator, exactly as ``parallel_env``'s ``reset()`` without a seed does, so world ``b`` of a batch
reset with ``seed=s`` gives the same trajectory, episode after episode, as
``parallel_env(...).reset(seed=s + b)`` stepped with the same actions (``tests/test_batched.py``).

Info arrays (values of the step's last state, before any autoreset): ``cable_length``, ``cable_angle``,
``tension``, ``taut``, ``cable_crosses_obstacle``, ``collision``, ``touching`` ``[B, n]``; ``end_reason`` ``[B]``
(``"running"`` where the episode goes on).

:class:`CentralizedVectorEnv` is the same batch as a ``gymnasium.vector.VectorEnv`` for the
centralized view (one agent acting for the whole team: action ``[B, 3 n]``, observation ``[B, n D]``).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .env import CableTowEnv
from .stages import Worlds

__all__ = ["BatchedCableTowEnv", "CentralizedVectorEnv", "PerWorldCalls", "check_compatible"]

_SAME_SECTIONS = ("cables", "reward", "termination", "lidar", "observation")


def check_compatible(b: int, env: CableTowEnv, ref: CableTowEnv) -> None:
    """Worlds of one batch share the team: everything but the scene, the time limit, load mass/friction and
    cable length."""
    if env.n != ref.n:
        raise ValueError(f"world {b}: n_robots={env.n}, world 0 has {ref.n}; a batch needs one team size")
    for sec in _SAME_SECTIONS:
        if env.config[sec] != ref.config[sec]:
            raise ValueError(f"world {b}: config section {sec!r} differs from world 0's; a batch shares it")
    p, q = env.params, ref.params
    for name in ("robot", "attachments", "policy_dt", "substeps", "solver_iterations"):
        if getattr(p, name) != getattr(q, name):
            raise ValueError(f"world {b}: physics {name} differs from world 0's; a batch shares it")

class PerWorldCalls:
    """Per-world calls an SB3 adapter forwards for the slots it owns, on the objects in ``self.envs``."""

    envs: Sequence[Any]

    def env_method(self, name: str, args: tuple, kwargs: dict, worlds: Sequence[int]) -> list[Any]:
        return [getattr(self.envs[b], name)(*args, **kwargs) for b in worlds]

    def get_attr(self, name: str, worlds: Sequence[int]) -> list[Any]:
        return [getattr(self.envs[b], name) for b in worlds]

    def set_attr(self, name: str, value: Any, worlds: Sequence[int]) -> None:
        for b in worlds:
            setattr(self.envs[b], name, value)

    def close(self) -> None:
        for e in self.envs:
            e.close()


class BatchedCableTowEnv(PerWorldCalls):
    """``B`` cable-tow worlds stepped together (see the module docstring).

    :param num_worlds: ``B`` (>= 1) copies of ``CableTowEnv(**env_kwargs)``; or
    :param env_fns: one callable per world returning a ``CableTowEnv`` (e.g. different scenarios).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_worlds: int | None = None, *, env_fns: Sequence[Callable[[], CableTowEnv]] | None = None,
                 **env_kwargs: Any):
        if (num_worlds is None) == (env_fns is None):
            raise ValueError("give either num_worlds (with the env keyword arguments) or env_fns, not both")
        if env_fns is None:
            if isinstance(num_worlds, bool) or not isinstance(num_worlds, (int, np.integer)) or num_worlds < 1:
                raise ValueError(f"num_worlds must be a positive integer, got {num_worlds!r}")
            envs = [CableTowEnv(**env_kwargs) for _ in range(int(num_worlds))]
        else:
            if env_kwargs:
                raise ValueError("env keyword arguments go into env_fns when env_fns is given")
            envs = [fn() for fn in env_fns]
            if not envs:
                raise ValueError("env_fns must hold at least one env factory")
        for b, e in enumerate(envs):
            if not isinstance(getattr(e, "unwrapped", e), CableTowEnv) or e is not getattr(e, "unwrapped", e):
                raise ValueError(f"world {b}: env_fns must return plain CableTowEnv objects, got {type(e).__name__}")
            check_compatible(b, e, envs[0])
        self.envs = envs
        self.num_worlds = self.B = len(envs)
        self.n = envs[0].n
        self.possible_agents = list(envs[0].possible_agents)
        self.single_observation_space = envs[0].observation_space(self.possible_agents[0])
        self.single_action_space = envs[0].action_space(self.possible_agents[0])
        self.obs_size = int(self.single_observation_space.shape[0])
        self.core: Worlds | None = None

    # ---------------------------------------------------------------- reset
    def reset(self, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset every world: ``seed`` an int (world ``b`` gets ``seed + b``), a list of B seeds or None.
        Returns observations (B, n, D) and infos as arrays."""
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + b for b in range(self.B)]
        else:
            seeds = list(seed)
            if len(seeds) != self.B:
                raise ValueError(f"seed: expected an int, None or a list of {self.B} seeds, got {len(seeds)}")
        obs = np.empty((self.B, self.n, self.obs_size), dtype=np.float32)
        for b, env in enumerate(self.envs):
            obs[b] = self._reset_world(b, seeds[b], options)
        self.core = Worlds(self.envs)
        return obs, self._infos(np.zeros((self.B, self.n), dtype=bool),
                                np.full(self.B, "running", dtype=object))

    def _reset_world(self, b: int, seed: int | None, options: dict | None = None) -> np.ndarray:
        env = self.envs[b]
        o, _ = env.reset(seed=seed, options=options)
        if self.core is not None:
            self.core.load_env(b, env)
        return np.stack([o[a] for a in self.possible_agents])

    # ---------------------------------------------------------------- step
    def check_actions(self, actions: Any) -> np.ndarray:
        """Actions as float64 (B, n, 3) clipped to [-1, 1]; a bad shape or a non-finite entry raises
        ``ValueError`` naming the world and the agent."""
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"actions must be numbers in an array of shape ({self.B}, {self.n}, 3): {e}") from e
        if a.shape != (self.B, self.n, 3):
            raise ValueError(f"actions must have shape ({self.B}, {self.n}, 3) (worlds, robots, "
                             f"[sagittal, lateral, yaw rate]), got {a.shape}")
        bad = ~np.isfinite(a).all(axis=2)
        if bad.any():
            pairs = [f"world {b} {self.possible_agents[i]}" for b, i in zip(*np.nonzero(bad))]
            raise ValueError(f"action for {', '.join(pairs[:8])}{' ...' if len(pairs) > 8 else ''} contains "
                             "NaN or inf; actions must be finite numbers in [-1, 1]")
        return np.clip(a, -1.0, 1.0)

    def step(self, actions: Any):
        """One step of every world; returns obs (B, n, D), rewards (B,), terminated (B,), truncated (B,), infos."""
        if self.core is None:
            raise RuntimeError("call reset() before step()")
        a = self.check_actions(actions)
        out = self.core.step(a)
        infos = self._infos(out.collided, out.end_reason)
        done = out.terminated | out.truncated
        obs = out.obs
        if done.any():
            infos["final_obs"] = np.zeros_like(obs)
            infos["_final_obs"] = done
            episodes: list[dict | None] = [None] * self.B
            for b in np.flatnonzero(done).tolist():
                infos["final_obs"][b] = obs[b]
                episodes[b] = self.core.metrics.as_dict(b)
                obs[b] = self._reset_world(b, None)
            infos["episode"] = episodes
        return obs, out.reward, out.terminated, out.truncated, infos

    def _infos(self, collided: np.ndarray, end_reason: np.ndarray) -> dict[str, Any]:
        c = self.core
        return {"cable_length": c.length.copy(), "cable_angle": c.angle.copy(), "tension": c.tension.copy(),
                "taut": c.taut.copy(), "cable_crosses_obstacle": c.crossing.copy(), "collision": collided,
                "touching": c.touching[:, 1:].copy(),
                "end_reason": end_reason}

    # ---------------------------------------------------------------- extras
    def snapshot(self, b: int):
        """World ``b``'s :class:`~cabletow_env.snapshot.Snapshot` now (for planners)."""
        self._sync(b)
        return self.envs[b].snapshot()

    def _sync(self, b: int) -> None:
        self.core.store(b, self.envs[b])

    def episode_metrics(self, b: int) -> dict[str, Any]:
        return self.core.metrics.as_dict(b)



class CentralizedVectorEnv(gym.vector.VectorEnv):
    """The batch as a Gymnasium ``VectorEnv``: one agent acts for the whole team of each world.

    Action ``[B, 3 n]`` (robot 0 first), observation ``[B, n D]`` (robot 0's first), reward the team
    reward; autoreset ``SAME_STEP`` (see the module docstring; ``infos["final_obs"]`` is flattened too).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, **env_kwargs: Any):
        self.batch = BatchedCableTowEnv(num_envs, **env_kwargs)
        n, s = self.batch.n, self.batch.single_observation_space
        self.num_envs = self.batch.B
        self.single_observation_space = gym.spaces.Box(np.tile(s.low, n), np.tile(s.high, n), dtype=np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, shape=(3 * n,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs, infos = self.batch.reset(seed=seed, options=options)
        return obs.reshape(self.num_envs, -1), infos

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 3 * self.batch.n):
            raise ValueError(f"actions must have shape ({self.num_envs}, {3 * self.batch.n}) (3 per robot, "
                             f"robot 0 first), got {a.shape}")
        obs, r, term, trunc, infos = self.batch.step(a.reshape(self.num_envs, self.batch.n, 3))
        if "final_obs" in infos:
            infos["final_obs"] = infos["final_obs"].reshape(self.num_envs, -1)
        return obs.reshape(self.num_envs, -1), r, term, trunc, infos

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()
