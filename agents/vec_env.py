"""PettingZoo parallel env -> Stable-Baselines3 ``VecEnv``, one slot per (env copy, agent).

PPO with parameter sharing sees every robot of every env copy as one VecEnv
slot: slot ``c * n_agents + k`` is agent ``possible_agents[k]`` of copy ``c`` (with
one team size; see below for several).  All robots therefore feed the same network with their own observation
(decentralized execution) and their transitions land in one rollout buffer.

Why not SuperSuit's ``pettingzoo_env_to_vec_env_v1``: SuperSuit 3.11 reports
time-limit truncations as terminations (so the value is never bootstrapped at
the time limit) and ``PPO(seed=...)`` fails through its vector env.  This
adapter instead

* sets ``infos[i]["TimeLimit.truncated"] = True`` for a truncation (and False
  for a termination) and always keeps ``infos[i]["terminal_observation"]``, so
  SB3 bootstraps the value of truncated episodes only;
* honours ``seed()`` (SB3's convention: slot ``i`` gets ``seed + i``, applied
  at the next ``reset()``); copy ``c`` is reset with the seed of its first
  slot, so a run is reproducible from one seed;
* resets a copy automatically when its episode ends (all agents at once) and
  returns the new episode's first observation, as SB3 expects;
* can run the env copies in worker processes (``n_processes > 1``), each worker
  stepping a contiguous group of copies.

Copies may have different team sizes (``ParallelVecEnv`` only): copy ``c`` then
owns the ``len(possible_agents)`` slots after those of the copies before it, so
one network learns from teams of several sizes at once (the observation must
have the same space for every team size, as the cable-tow env's has).  Within
a copy the team is fixed: every episode must keep all of its agents until it
ends for all at once (the cable-tow env never removes a robot mid-episode); a
copy that breaks this raises ``RuntimeError``.

At the end of an episode each slot's info also carries SB3's Monitor-style
``"episode": {"r", "l", "t"}`` (that agent's return and the episode length;
an env's own ``"episode"`` metrics dict moves to ``"env_episode"``), and
``"is_success"`` when the env reports ``"success"`` (in the info or in its
episode metrics), so SB3's ``rollout/ep_rew_mean`` and
``rollout/success_rate`` are logged.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import time
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvStepReturn,
)

__all__ = ["ParallelVecEnv", "BatchedVecEnv", "ConcatVecEnv", "make_vec_env"]

EnvFn = Callable[[], Any]


class _CopyGroup:
    """A few env copies stepped in one process, auto-resetting, flattened to slots."""

    def __init__(self, env_fns: Sequence[EnvFn]):
        self.envs = [fn() for fn in env_fns]
        self.copy_agents = [list(env.possible_agents) for env in self.envs]
        for c, agents in enumerate(self.copy_agents):
            if not agents:
                raise ValueError(f"env copy {c} has no agents (possible_agents is empty)")
        first = self.envs[0]
        self.agents = self.copy_agents[0]
        self.obs_space = first.observation_space(self.agents[0])
        self.act_space = first.action_space(self.agents[0])
        for c, env in enumerate(self.envs):
            for a in self.copy_agents[c]:
                if env.observation_space(a) != self.obs_space or env.action_space(a) != self.act_space:
                    raise ValueError(
                        f"parameter sharing needs one observation/action space for all agents; agent {a!r} of env "
                        f"copy {c} has {env.observation_space(a)} / {env.action_space(a)}, agent "
                        f"{self.agents[0]!r} of copy 0 has {self.obs_space} / {self.act_space}"
                    )
        self.sizes = [len(a) for a in self.copy_agents]
        n = len(self.envs)
        self._ret = [np.zeros(k, dtype=np.float64) for k in self.sizes]
        self._len = np.zeros(n, dtype=np.int64)
        self._t0 = [time.time()] * n

    # -- helpers ---------------------------------------------------------
    def _stack(self, c: int, obs: dict) -> np.ndarray:
        env_agents = list(self.envs[c].agents)
        if env_agents != self.copy_agents[c]:
            raise RuntimeError(
                f"env copy {c} started an episode with agents {env_agents}, expected {self.copy_agents[c]} "
                "(the team of each env copy must stay fixed)"
            )
        return np.stack([np.asarray(obs[a], dtype=self.obs_space.dtype) for a in self.copy_agents[c]])

    def _reset_copy(self, c: int, seed: int | None, options: dict | None) -> tuple[np.ndarray, list[dict]]:
        obs, infos = self.envs[c].reset(seed=seed, options=options or None)
        self._ret[c][:] = 0.0
        self._len[c] = 0
        self._t0[c] = time.time()
        return self._stack(c, obs), [dict(infos.get(a, {})) for a in self.copy_agents[c]]

    # -- commands --------------------------------------------------------
    def reset(self, seeds: Sequence[int | None], options: Sequence[dict]) -> tuple[np.ndarray, list[dict]]:
        obs, infos = [], []
        for c in range(len(self.envs)):
            o, i = self._reset_copy(c, seeds[c], options[c])
            obs.append(o)
            infos.extend(i)
        return np.concatenate(obs), infos

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict], list[dict]]:
        actions = np.asarray(actions).reshape(sum(self.sizes), -1)
        starts = np.cumsum([0] + self.sizes)
        all_obs, all_rew, all_done, all_infos, reset_infos = [], [], [], [], []
        for c, env in enumerate(self.envs):
            agents = self.copy_agents[c]
            act = {a: actions[starts[c] + k] for k, a in enumerate(agents)}
            obs, rew, term, trunc, infos = env.step(act)
            self._len[c] += 1
            r = np.array([float(rew[a]) for a in agents])
            self._ret[c] += r
            t = np.array([bool(term[a]) for a in agents])
            tr = np.array([bool(trunc[a]) for a in agents])
            done = t | tr
            slot_infos = [dict(infos.get(a, {})) for a in agents]
            if done.any() and not done.all():
                raise RuntimeError(
                    f"env copy {c}: agents {[a for a, d in zip(agents, done) if d]} ended their episode "
                    "before the others; this adapter needs episodes that end for all agents at once"
                )
            o = np.stack([np.asarray(obs[a], dtype=self.obs_space.dtype) for a in agents])
            if done.all():
                elapsed = time.time() - self._t0[c]
                for k, info in enumerate(slot_infos):
                    info["terminal_observation"] = o[k]
                    info["TimeLimit.truncated"] = bool(tr[k] and not t[k])
                    env_episode = info.pop("episode", None)
                    if isinstance(env_episode, dict):
                        info["env_episode"] = env_episode
                    success = info.get("success", (env_episode or {}).get("success"))
                    if success is not None:
                        info["is_success"] = bool(success)
                    info["episode"] = {"r": float(self._ret[c][k]), "l": int(self._len[c]), "t": round(elapsed, 6)}
                o, rinfo = self._reset_copy(c, None, None)
                reset_infos.extend(rinfo)
            else:
                reset_infos.extend({} for _ in agents)
            all_obs.append(o)
            all_rew.append(r.astype(np.float32))
            all_done.append(done)
            all_infos.extend(slot_infos)
        return (np.concatenate(all_obs), np.concatenate(all_rew), np.concatenate(all_done), all_infos, reset_infos)

    def get_attr(self, name: str, copies: Sequence[int]) -> list[Any]:
        return [getattr(self.envs[c], name) for c in copies]

    def set_attr(self, name: str, value: Any, copies: Sequence[int]) -> None:
        for c in copies:
            setattr(self.envs[c], name, value)

    def env_method(self, name: str, args: tuple, kwargs: dict, copies: Sequence[int]) -> list[Any]:
        return [getattr(self.envs[c], name)(*args, **kwargs) for c in copies]

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _worker(remote, parent_remote, fns_wrapper: CloudpickleWrapper) -> None:
    # Ctrl-C reaches the whole process group; it is the parent's to handle (cabletow train saves a
    # checkpoint, then closes the workers), so a worker does not die printing a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent_remote.close()
    try:
        group = _CopyGroup(fns_wrapper.var)
        remote.send(("ok", (group.copy_agents, group.obs_space, group.act_space)))
    except Exception as exc:  # report construction errors to the parent
        remote.send(("error", exc))
        remote.close()
        return
    while True:
        try:
            cmd, data = remote.recv()
        except EOFError:
            break
        if cmd == "close":
            group.close()
            remote.send(("ok", None))
            remote.close()
            break
        try:
            if cmd == "reset":
                out = group.reset(*data)
            elif cmd == "step":
                out = group.step(data)
            elif cmd == "get_attr":
                out = group.get_attr(*data)
            elif cmd == "set_attr":
                out = group.set_attr(*data)
            elif cmd == "env_method":
                out = group.env_method(*data)
            else:
                raise ValueError(f"unknown worker command {cmd!r}")
            remote.send(("ok", out))
        except Exception as exc:
            remote.send(("error", exc))


class ParallelVecEnv(VecEnv):
    """SB3 VecEnv over ``len(env_fns)`` copies of a PettingZoo ParallelEnv (see module docs).

    :param env_fns: one callable per env copy, each returning a fresh ParallelEnv.
    :param n_processes: 1 steps every copy in this process; ``p > 1`` splits the copies
        into ``p`` contiguous groups, each in its own worker process.
    :param start_method: multiprocessing start method for the workers
        (``"forkserver"``, ``"fork"`` or ``"spawn"``; default: forkserver where available).
    """

    def __init__(self, env_fns: Sequence[EnvFn], n_processes: int = 1, start_method: str | None = None):
        env_fns = list(env_fns)
        if not env_fns:
            raise ValueError("env_fns must hold at least one env factory")
        if not isinstance(n_processes, int) or n_processes < 1:
            raise ValueError(f"n_processes must be an integer >= 1, got {n_processes!r}")
        if n_processes > len(env_fns):
            raise ValueError(f"n_processes ({n_processes}) cannot exceed the number of env copies ({len(env_fns)})")
        self.n_copies = len(env_fns)
        self.n_processes = n_processes
        self._group: _CopyGroup | None = None
        self._remotes: list = []
        self._procs: list = []
        # contiguous groups of copies, one per process
        bounds = np.linspace(0, self.n_copies, n_processes + 1).round().astype(int)
        self._groups = [list(range(bounds[p], bounds[p + 1])) for p in range(n_processes)]
        if n_processes == 1:
            self._group = _CopyGroup(env_fns)
            copy_agents, obs_space, act_space = self._group.copy_agents, self._group.obs_space, self._group.act_space
        else:
            if start_method is None:
                start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            if start_method not in mp.get_all_start_methods():
                raise ValueError(
                    f"start_method {start_method!r} not available; allowed: {', '.join(mp.get_all_start_methods())}"
                )
            ctx = mp.get_context(start_method)
            for idx in self._groups:
                remote, work_remote = ctx.Pipe()
                fns = CloudpickleWrapper([env_fns[c] for c in idx])
                proc = ctx.Process(target=_worker, args=(work_remote, remote, fns), daemon=True)
                proc.start()
                work_remote.close()
                self._remotes.append(remote)
                self._procs.append(proc)
            answers = self._recv_all(self._remotes)
            copy_agents, obs_space, act_space = [a for ans in answers for a in ans[0]], answers[0][1], answers[0][2]
            for g, ans in enumerate(answers[1:], 1):
                if ans[1] != obs_space or ans[2] != act_space:
                    raise ValueError(f"parameter sharing needs one observation/action space; the copies of worker {g} "
                                     f"have {ans[1]} / {ans[2]}, those of worker 0 {obs_space} / {act_space}")
        #: the agents of each copy; copy c owns slots starts[c] .. starts[c + 1] - 1
        self.copy_agents = [list(a) for a in copy_agents]
        self.sizes = [len(a) for a in self.copy_agents]
        self.starts = np.cumsum([0] + self.sizes)
        self.agents = self.copy_agents[0]
        #: the team size when every copy has the same one, else None
        self.n_agents = self.sizes[0] if len(set(self.sizes)) == 1 else None
        super().__init__(int(self.starts[-1]), obs_space, act_space)
        self._actions: np.ndarray | None = None
        self.closed = False

    # -- plumbing ----------------------------------------------------------
    @staticmethod
    def _recv(remote) -> Any:
        status, payload = remote.recv()
        if status == "error":
            raise payload
        return payload

    @staticmethod
    def _recv_all(remotes) -> list[Any]:
        """Receive one answer from every remote (keeping the pipes in step), then raise the first error."""
        answers = [r.recv() for r in remotes]
        for status, payload in answers:
            if status == "error":
                raise payload
        return [payload for _, payload in answers]

    def _call(self, cmd: str, per_group_data: Sequence[Any]) -> list[Any]:
        if self._group is not None:
            data = per_group_data[0]
            return [self._group.step(data) if cmd == "step" else getattr(self._group, cmd)(*data)]
        for remote, data in zip(self._remotes, per_group_data):
            remote.send((cmd, data))
        return self._recv_all(self._remotes)

    def _copy_of_slot(self, i: int) -> int:
        return int(np.searchsorted(self.starts, i, side="right")) - 1

    # -- VecEnv API ------------------------------------------------------------
    def reset(self):
        seeds = [self._seeds[self.starts[c]] for c in range(self.n_copies)]
        options = [self._options[self.starts[c]] for c in range(self.n_copies)]
        data = [([seeds[c] for c in idx], [options[c] for c in idx]) for idx in self._groups]
        outs = self._call("reset", data)
        obs = np.concatenate([o for o, _ in outs])
        self.reset_infos = [i for _, infos in outs for i in infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        acts = self._actions.reshape(self.num_envs, -1)
        data = [acts[self.starts[idx[0]]: self.starts[idx[-1] + 1]] for idx in self._groups]
        outs = self._call("step", data)
        obs = np.concatenate([o[0] for o in outs])
        rew = np.concatenate([o[1] for o in outs])
        done = np.concatenate([o[2] for o in outs])
        infos = [i for o in outs for i in o[3]]
        resets = [i for o in outs for i in o[4]]
        for k, ri in enumerate(resets):
            if ri:
                self.reset_infos[k] = ri
        return obs, rew, done, infos

    def _slots_to_copies(self, indices: VecEnvIndices) -> list[int]:
        seen: list[int] = []
        for i in self._get_indices(indices):
            c = self._copy_of_slot(i)
            if c not in seen:
                seen.append(c)
        return seen

    def _per_group(self, cmd: str, copies: Sequence[int], payload: Callable[[list[int]], tuple]) -> list[Any]:
        """Run ``cmd`` on the groups owning ``copies`` (payload gets group-local indices); results in copy order."""
        if self._group is not None:
            out = getattr(self._group, cmd)(*payload(list(copies)))
            return list(out) if out is not None else []
        sends = []
        for g, idx in enumerate(self._groups):
            local = [c - idx[0] for c in copies if c in idx]
            if local:
                self._remotes[g].send((cmd, payload(local)))
                sends.append((g, local))
        results: dict[int, Any] = {}
        outs = self._recv_all([self._remotes[g] for g, _ in sends])
        for (g, local), out in zip(sends, outs):
            if out is not None:
                for c, v in zip(local, out):
                    results[c + self._groups[g][0]] = v
        return [results[c] for c in copies] if results else []

    def _copy_results_to_slots(self, indices: VecEnvIndices, copies: list[int], values: list[Any]) -> list[Any]:
        by_copy = dict(zip(copies, values))
        return [by_copy[self._copy_of_slot(i)] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        copies = self._slots_to_copies(indices)
        vals = self._per_group("get_attr", copies, lambda local: (attr_name, local))
        return self._copy_results_to_slots(indices, copies, vals)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        copies = self._slots_to_copies(indices)
        self._per_group("set_attr", copies, lambda local: (attr_name, value, local))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Call a method once per env copy owning the slots in ``indices``; one result per slot."""
        copies = self._slots_to_copies(indices)
        vals = self._per_group("env_method", copies, lambda local: (method_name, method_args, method_kwargs, local))
        return self._copy_results_to_slots(indices, copies, vals)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        # PettingZoo envs are never wrapped in gymnasium wrappers (SB3 asks about Monitor).
        return [False for _ in self._get_indices(indices)]

    def close(self) -> None:
        if self.closed:
            return
        if self._group is not None:
            self._group.close()
        else:
            for remote in self._remotes:
                try:
                    remote.send(("close", None))
                    remote.recv()
                except (BrokenPipeError, EOFError):
                    pass
            for proc in self._procs:
                proc.join(timeout=10)
        self.closed = True

    def __del__(self):  # pragma: no cover - best effort cleanup
        try:
            self.close()
        except Exception:
            pass


class BatchedVecEnv(VecEnv):
    """SB3 VecEnv over a batched multi-agent env (``B`` worlds stepped together, e.g.
    :class:`agents.batched_training.BatchedTrainingEnv` or :class:`cabletow_env.batched.BatchedCableTowEnv`):
    slot ``b * n + k`` is agent ``k`` of world ``b``, as in :class:`ParallelVecEnv`.

    The semantics of :class:`ParallelVecEnv`: ``TimeLimit.truncated`` and ``terminal_observation`` in the
    slot infos at an episode's end (the batch autoresets in the same step), Monitor-style ``episode``
    (``r``, ``l``, ``t``), the env's metrics under ``env_episode``, ``is_success``; ``seed()`` gives slot
    ``i`` ``seed + i`` and world ``b`` is reset with the seed of its first slot.  A batch reward ``[B]``
    (the team's) goes to every robot's slot of the world, a ``[B, n]`` one robot by robot.  Between episode ends
    the slot infos are empty dicts (the per-robot cable infos of the parallel env are not copied into
    them).  ``env_method``/``get_attr``/``set_attr`` reach the world owning each slot.
    """

    def __init__(self, batch: Any):
        self.batch = batch
        self.B, self.n_agents = batch.B, batch.n
        self.agents = list(batch.possible_agents)
        super().__init__(self.B * self.n_agents, batch.single_observation_space, batch.single_action_space)
        self._ret = np.zeros((self.B, self.n_agents))
        self._len = np.zeros(self.B, dtype=np.int64)
        self._t0 = np.full(self.B, time.time())
        self._actions: np.ndarray | None = None
        self.closed = False

    def reset(self):
        n = self.n_agents
        seeds = [self._seeds[b * n] for b in range(self.B)]
        opts = [self._options[b * n] for b in range(self.B)]
        obs, _ = self.batch.reset(seed=seeds, options=opts[0] or None)
        self._ret[:] = 0.0
        self._len[:] = 0
        self._t0[:] = time.time()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        n = self.n_agents
        obs, r, term, trunc, infos = self.batch.step(self._actions.reshape(self.B, n, -1))
        self._len += 1
        r = np.asarray(r, dtype=np.float64)
        r = r if r.ndim == 2 else np.repeat(r[:, None], n, axis=1)  # [B] team reward or [B, n] per robot
        self._ret += r
        done = term | trunc
        slot_infos: list[dict] = [{} for _ in range(self.num_envs)]
        if done.any():
            now = time.time()
            for b in np.flatnonzero(done).tolist():
                ep = infos["episode"][b]
                for k in range(n):
                    info = slot_infos[b * n + k]
                    info["terminal_observation"] = infos["final_obs"][b, k]
                    info["TimeLimit.truncated"] = bool(trunc[b] and not term[b])
                    info["env_episode"] = ep
                    info["is_success"] = bool(ep["success"])
                    info["episode"] = {"r": float(self._ret[b, k]), "l": int(self._len[b]),
                                       "t": round(now - self._t0[b], 6)}
                    self.reset_infos[b * n + k] = {}
                self._ret[b] = 0.0
                self._len[b] = 0
                self._t0[b] = now
        return (obs.reshape(self.num_envs, -1), r.astype(np.float32).reshape(-1), np.repeat(done, n), slot_infos)

    def _worlds(self, indices: VecEnvIndices) -> list[int]:
        out: list[int] = []
        for i in self._get_indices(indices):
            if i // self.n_agents not in out:
                out.append(i // self.n_agents)
        return out

    def _to_slots(self, indices: VecEnvIndices, worlds: list[int], values: list[Any]) -> list[Any]:
        by = dict(zip(worlds, values))
        return [by[i // self.n_agents] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        w = self._worlds(indices)
        return self._to_slots(indices, w, self.batch.get_attr(attr_name, w))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self.batch.set_attr(attr_name, value, self._worlds(indices))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Call a method once per world owning the slots in ``indices``; one result per slot."""
        w = self._worlds(indices)
        return self._to_slots(indices, w, self.batch.env_method(method_name, method_args, method_kwargs, w))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def close(self) -> None:
        if not self.closed:
            self.batch.close()
            self.closed = True


def make_vec_env(env_fn: Callable[[int], Any], n_copies: int, n_processes: int = 1,
                 start_method: str | None = None) -> ParallelVecEnv:
    """``n_copies`` copies of ``env_fn(copy_index)`` as one :class:`ParallelVecEnv`."""
    if not isinstance(n_copies, int) or n_copies < 1:
        raise ValueError(f"n_copies must be an integer >= 1, got {n_copies!r}")
    return ParallelVecEnv([_IndexedFn(env_fn, c) for c in range(n_copies)], n_processes=n_processes,
                          start_method=start_method)


class _IndexedFn:
    """Picklable ``lambda: fn(index)``."""

    def __init__(self, fn: Callable[[int], Any], index: int):
        self.fn, self.index = fn, index

    def __call__(self):
        return self.fn(self.index)


class ConcatVecEnv(VecEnv):
    """Several SB3 VecEnvs as one, their slots one after the other (e.g. one :class:`BatchedVecEnv` per team
    size: the batched worlds of one batch share a team, so ``env.team_sizes`` gives one batch per run of
    copies with the same size, in the slot order :class:`ParallelVecEnv` gives the same copies).

    ``seed()`` and ``set_options()`` give slot ``i`` what they would give it in one VecEnv (slot ``i`` of
    the whole gets ``seed + i``); ``env_method``/``get_attr``/``set_attr`` reach the part that owns each slot.
    """

    def __init__(self, parts: Sequence[VecEnv]):
        self.parts = list(parts)
        if not self.parts:
            raise ValueError("ConcatVecEnv needs at least one VecEnv")
        first = self.parts[0]
        for k, p in enumerate(self.parts[1:], 1):
            if p.observation_space != first.observation_space or p.action_space != first.action_space:
                raise ValueError(f"part {k} has observation space {p.observation_space} and action space "
                                 f"{p.action_space}; part 0 has {first.observation_space} and {first.action_space}")
        self.offsets = np.cumsum([0] + [p.num_envs for p in self.parts])
        super().__init__(int(self.offsets[-1]), first.observation_space, first.action_space)
        self.closed = False

    def _slices(self):
        return [(p, int(a), int(b)) for p, a, b in zip(self.parts, self.offsets[:-1], self.offsets[1:])]

    def reset(self):
        out = []
        self.reset_infos = []
        for p, a, b in self._slices():
            p._seeds, p._options = list(self._seeds[a:b]), list(self._options[a:b])
            out.append(p.reset())
            self.reset_infos += list(p.reset_infos)
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(out)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for p, a, b in self._slices():
            p.step_async(actions[a:b])

    def step_wait(self) -> VecEnvStepReturn:
        obs, rew, done, infos = [], [], [], []
        for p, _, _ in self._slices():
            o, r, d, i = p.step_wait()
            obs.append(o)
            rew.append(r)
            done.append(d)
            infos += list(i)
        return np.concatenate(obs), np.concatenate(rew), np.concatenate(done), infos

    def _route(self, indices: VecEnvIndices) -> list[tuple[VecEnv, list[int], list[int]]]:
        """(part, positions in the request, slots within the part) for each part that owns requested slots."""
        idx = list(self._get_indices(indices))
        out = []
        for p, a, b in self._slices():
            pos = [j for j, i in enumerate(idx) if a <= i < b]
            if pos:
                out.append((p, pos, [idx[j] - a for j in pos]))
        return out

    def _gather(self, indices: VecEnvIndices, call: Callable[[VecEnv, list[int]], list[Any]]) -> list[Any]:
        n = len(list(self._get_indices(indices)))
        res: list[Any] = [None] * n
        for p, pos, local in self._route(indices):
            for j, v in zip(pos, call(p, local)):
                res[j] = v
        return res

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._gather(indices, lambda p, local: p.get_attr(attr_name, local))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for p, _, local in self._route(indices):
            p.set_attr(attr_name, value, local)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._gather(indices, lambda p, local: p.env_method(method_name, *method_args, indices=local,
                                                                   **method_kwargs))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._gather(indices, lambda p, local: p.env_is_wrapped(wrapper_class, local))

    def close(self) -> None:
        if not self.closed:
            for p in self.parts:
                p.close()
            self.closed = True
