"""Recorded episodes of any policy in one HDF5 file: schema, writer, reader and loaders.

The layout follows Minari's (one group per episode, Gymnasium's names for the
step arrays) with a multi-agent axis, because Minari 0.5.4 does not support
PettingZoo environments (its issue #190).  The schema is documented, with a
table, in ``docs/dataset.md``; :data:`FORMAT` and :data:`FORMAT_VERSION` name it.

Crash safety: an episode is kept in memory while it plays and written in one
short transaction (open, write the group, flush, close) with its ``complete``
flag set last.  Readers skip groups without the flag and the writer deletes
them when it opens the file again, so a collector killed at any moment loses
at most the episode in progress and the file stays readable.

Every episode is an independent unit of work named by its *unit key*
``"<scenario>|n=<n>|load=<load>|seed=<seed>"``; a collector that reruns the same
command skips the units already in the file (resume, no duplicates).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

__all__ = ["FORMAT", "FORMAT_VERSION", "DatasetError", "EpisodeBuffer", "EpisodeWriter", "EpisodeReader",
           "unit_key", "load_transitions", "TransitionDataset"]

FORMAT = "cabletow-episodes"
FORMAT_VERSION = 1

#: Arrays every episode group holds: name -> (number of leading time rows relative to T, dtype).
#: T is the number of steps; observations and per-step readouts have T + 1 rows (the last one is the
#: observation after the final step, as in Minari).
EPISODE_ARRAYS = {
    "observations": (1, np.float32),    # [T+1, n, D]
    "actions": (0, np.float32),         # [T, n, 3], the actions applied to the env
    "rewards": (0, np.float32),         # [T] (the team reward, shared by every robot)
    "terminations": (0, np.bool_),      # [T]
    "truncations": (0, np.bool_),       # [T]
    "state": (1, np.float32),           # [T+1, S], env.state()
    "infos/tension": (1, np.float32),   # [T+1, n], N
    "infos/taut": (1, np.bool_),        # [T+1, n]
}
OPTIONAL_ARRAYS = {
    "features/waypoints": (1, np.float32),  # [T+1, n, 2k], the learned agents' A* waypoint features
    "expert_actions": (0, np.float32),      # [T, n, 3], labels from the expert (DAgger), if not the actor
}


class DatasetError(ValueError):
    """A dataset file that is missing, unreadable, or not in this schema (the message says which)."""


def unit_key(scenario: str, n_robots: int, load: str, seed: int) -> str:
    return f"{scenario}|n={int(n_robots)}|load={load}|seed={int(seed)}"


def _h5py():
    try:
        import h5py
    except ImportError as e:  # pragma: no cover - h5py is a dependency
        raise DatasetError("reading or writing datasets needs h5py (pip install h5py)") from e
    return h5py


@dataclass
class EpisodeBuffer:
    """One episode being recorded; :meth:`add_step` per step, then :meth:`arrays`."""

    obs: list[np.ndarray] = field(default_factory=list)
    state: list[np.ndarray] = field(default_factory=list)
    tension: list[np.ndarray] = field(default_factory=list)
    taut: list[np.ndarray] = field(default_factory=list)
    waypoints: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    expert_actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)

    def add_observation(self, obs: np.ndarray, state: np.ndarray, tension: np.ndarray, taut: np.ndarray,
                        waypoints: np.ndarray | None = None) -> None:
        self.obs.append(np.asarray(obs, np.float32))
        self.state.append(np.asarray(state, np.float32))
        self.tension.append(np.asarray(tension, np.float32))
        self.taut.append(np.asarray(taut, bool))
        if waypoints is not None:
            self.waypoints.append(np.asarray(waypoints, np.float32))

    def add_step(self, action: np.ndarray, reward: float, terminated: bool, truncated: bool,
                 expert_action: np.ndarray | None = None) -> None:
        self.actions.append(np.asarray(action, np.float32))
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(bool(truncated))
        if expert_action is not None:
            self.expert_actions.append(np.asarray(expert_action, np.float32))

    def arrays(self) -> dict[str, np.ndarray]:
        T = len(self.actions)
        if T == 0 or len(self.obs) != T + 1:
            raise DatasetError(f"an episode needs T >= 1 steps and T + 1 observations, got {T} and {len(self.obs)}")
        out = {
            "observations": np.stack(self.obs), "actions": np.stack(self.actions),
            "rewards": np.asarray(self.rewards, np.float32), "terminations": np.asarray(self.terminations, bool),
            "truncations": np.asarray(self.truncations, bool), "state": np.stack(self.state),
            "infos/tension": np.stack(self.tension), "infos/taut": np.stack(self.taut),
        }
        if self.waypoints:
            out["features/waypoints"] = np.stack(self.waypoints)
        if self.expert_actions:
            if len(self.expert_actions) != T:
                raise DatasetError(f"expert labels for {len(self.expert_actions)} of {T} steps")
            out["expert_actions"] = np.stack(self.expert_actions)
        return out


def _json_attr(v: Any) -> str:
    return json.dumps(v, sort_keys=True, default=_json_default)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


class EpisodeWriter:
    """Appends complete episodes to ``path`` (created if missing).

    ``header`` (JSON-able) describes what every episode in the file shares: ``fingerprint`` (see
    :mod:`cabletow_env.fingerprint`), ``fingerprint_hash``, ``obs_dim``, ``obs_names``, ``waypoints``
    (the feature settings, or None).  Opening an existing file checks that its header agrees and
    names the keys that differ otherwise.
    """

    def __init__(self, path: str | Path, header: Mapping[str, Any]):
        self.path = Path(path)
        self.header = dict(header)
        h5py = _h5py()
        if self.path.is_dir():
            raise DatasetError(f"dataset path {str(self.path)!r} is a directory; give a file name such as data.h5")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            with _open(self.path, "a") as f:
                _check_format(f, self.path)
                stored = json.loads(f.attrs["header"])
                diff = sorted(k for k in set(stored) | set(self.header) if stored.get(k) != self.header.get(k))
                if diff:
                    raise DatasetError(f"{self.path}: the file was recorded with other settings ({', '.join(diff)} "
                                       "differ); write to a new file or rerun with the file's settings")
                for name in [k for k in f if k.startswith("episode_") and not f[k].attrs.get("complete", False)]:
                    del f[name]  # a collector was killed while writing it
                _update_totals(f)
        else:
            tmp = self.path.with_name(self.path.name + ".tmp")
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = FORMAT
                f.attrs["format_version"] = FORMAT_VERSION
                f.attrs["header"] = _json_attr(self.header)
                f.attrs["total_episodes"] = 0
                f.attrs["total_steps"] = 0
            os.replace(tmp, self.path)  # a new file appears whole or not at all

    def units(self) -> set[str]:
        """Unit keys of the complete episodes in the file."""
        with EpisodeReader(self.path) as r:
            return {ep.attrs["unit"] for ep in r.episodes()}

    def append(self, buf: EpisodeBuffer, attrs: Mapping[str, Any]) -> int:
        """Write one finished episode; returns its id.  ``attrs`` must hold ``unit`` and ``metrics``."""
        arrays = buf.arrays()
        if "unit" not in attrs:
            raise DatasetError("episode attrs need a 'unit' key (see unit_key)")
        with _open(self.path, "a") as f:
            ids = [int(k.split("_", 1)[1]) for k in f if k.startswith("episode_")]
            eid = max(ids, default=-1) + 1
            g = f.create_group(f"episode_{eid}")
            for name, arr in arrays.items():
                g.create_dataset(name, data=arr, compression="gzip", compression_opts=4, shuffle=True)
            g.attrs["id"] = eid
            g.attrs["total_steps"] = int(arrays["actions"].shape[0])
            for k, v in attrs.items():
                g.attrs[k] = v if isinstance(v, (str, int, float, bool, np.integer, np.floating)) else _json_attr(v)
            f.flush()
            g.attrs["complete"] = True
            _update_totals(f)
        return eid


def _open(path: Path, mode: str):
    h5py = _h5py()
    try:
        return h5py.File(path, mode)
    except FileNotFoundError as e:
        raise DatasetError(f"dataset file not found: {str(path)!r}") from e
    except OSError as e:
        raise DatasetError(f"{str(path)!r} is not a readable HDF5 dataset (truncated or another format): {e}") from e


def _check_format(f: Any, path: Path) -> None:
    if f.attrs.get("format") != FORMAT:
        raise DatasetError(f"{path}: not a cabletow episode file (attribute 'format' is "
                           f"{f.attrs.get('format')!r}, expected {FORMAT!r})")
    if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
        raise DatasetError(f"{path}: schema version {f.attrs.get('format_version')!r}, this code reads {FORMAT_VERSION}")


def _update_totals(f: Any) -> None:
    done = [f[k] for k in f if k.startswith("episode_") and f[k].attrs.get("complete", False)]
    f.attrs["total_episodes"] = len(done)
    f.attrs["total_steps"] = int(sum(int(g.attrs["total_steps"]) for g in done))


class Episode:
    """One stored episode: ``ep["observations"]`` etc. (numpy arrays), ``ep.attrs`` (decoded)."""

    def __init__(self, group: Any):
        self._g = group
        self.attrs: dict[str, Any] = {}
        for k, v in group.attrs.items():
            if isinstance(v, bytes):
                v = v.decode()
            if isinstance(v, str) and v[:1] in "{[":
                try:
                    v = json.loads(v)
                except json.JSONDecodeError:
                    pass
            self.attrs[k] = v.item() if isinstance(v, np.generic) else v

    def __contains__(self, name: str) -> bool:
        return name in self._g

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._g:
            raise DatasetError(f"episode {self.attrs.get('id')} has no array {name!r}")
        return self._g[name][()]

    @property
    def steps(self) -> int:
        return int(self.attrs["total_steps"])


class EpisodeReader:
    """Read a dataset file; checks the schema of every episode it hands out."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.is_dir():
            raise DatasetError(f"dataset path {str(self.path)!r} is a directory, expected an .h5 file")
        self._f = _open(self.path, "r")
        try:
            _check_format(self._f, self.path)
            self.header = json.loads(self._f.attrs["header"])
        except Exception:
            self._f.close()
            raise

    def __enter__(self) -> "EpisodeReader":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        self._f.close()

    @property
    def total_episodes(self) -> int:
        return int(self._f.attrs["total_episodes"])

    @property
    def total_steps(self) -> int:
        return int(self._f.attrs["total_steps"])

    def episodes(self) -> Iterator[Episode]:
        keys = sorted((k for k in self._f if k.startswith("episode_")), key=lambda k: int(k.split("_", 1)[1]))
        for k in keys:
            g = self._f[k]
            if not g.attrs.get("complete", False):
                continue
            self._check_episode(g, k)
            yield Episode(g)

    def _check_episode(self, g: Any, name: str) -> None:
        missing = [a for a in EPISODE_ARRAYS if a not in g]
        if missing:
            raise DatasetError(f"{self.path}: {name} lacks {', '.join(missing)} (schema {FORMAT} v{FORMAT_VERSION})")
        T = g["actions"].shape[0]
        n = g["actions"].shape[1] if g["actions"].ndim == 3 else -1
        for a, (extra, _) in {**EPISODE_ARRAYS, **{k: v for k, v in OPTIONAL_ARRAYS.items() if k in g}}.items():
            if g[a].shape[0] != T + extra:
                raise DatasetError(f"{self.path}: {name}/{a} has {g[a].shape[0]} rows, expected {T + extra}")
        obs = g["observations"]
        D = int(self.header.get("obs_dim", obs.shape[-1]))
        if obs.ndim != 3 or obs.shape[1] != n or obs.shape[2] != D:
            raise DatasetError(f"{self.path}: {name}/observations has shape {obs.shape}, expected ({T + 1}, {n}, {D})")


def load_transitions(paths: str | Path | Sequence[str | Path], with_waypoints: bool = True,
                     labels: str = "auto", successful_only: bool = False,
                     expected_obs_dim: int | None = None,
                     waypoints: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Per-agent (observation, action) pairs from one or more files, for behaviour cloning.

    Returns ``{"obs": [N, D'], "actions": [N, 3], "returns": [N] (discounted, gamma 0.99, the team
    reward to go), "episode": [N] (a running episode index), "env_steps": the number of env steps
    loaded}``, one row per (step, robot).  ``D'`` is
    the env observation plus the waypoint features when ``with_waypoints`` (the learned agents' input).
    ``labels``: ``"actions"`` (what was applied), ``"expert"`` (DAgger labels; error if absent) or
    ``"auto"`` (expert labels where an episode has them, else the applied actions).
    ``successful_only`` drops the failed episodes whose targets are their applied actions (a failed
    demonstration teaches the failure); an episode trained on its expert labels is kept whatever
    its outcome, since DAgger's labels are the expert's answers at the states where the learner
    went wrong, the data DAgger exists to collect.
    ``waypoints``: the waypoint-feature settings to load the features under (keys of
    :data:`agents.observation.DEFAULT_WAYPOINTS`); where a file was recorded with others, its episodes
    are replayed to recompute them (:func:`agents.refeature.replay_waypoints`).  ``None``: as stored.
    """
    from .observation import waypoint_settings

    if isinstance(paths, (str, Path)):
        paths = [paths]
    if labels not in ("auto", "actions", "expert"):
        raise ValueError(f"labels must be 'auto', 'actions' or 'expert', got {labels!r}")
    obs_rows, act_rows, ret_rows, ep_rows = [], [], [], []
    k = 0
    env_steps = 0
    for p in paths:
        with EpisodeReader(p) as r:
            stored = waypoint_settings(r.header.get("waypoints"))
            want = None if waypoints is None else {**stored, **dict(waypoints)}
            replay = with_waypoints and want is not None and want != stored
            for ep in r.episodes():
                use_labels = labels == "expert" or (labels == "auto" and "expert_actions" in ep)
                if successful_only and not use_labels and not ep.attrs.get("metrics", {}).get("success", False):
                    continue
                o = ep["observations"][:-1]  # [T, n, D]
                if with_waypoints:
                    if "features/waypoints" not in ep:
                        raise DatasetError(f"{p}: episode {ep.attrs['id']} has no waypoint features "
                                           "(recorded without them); load with with_waypoints=False")
                    if replay:
                        from .refeature import replay_waypoints

                        wp = replay_waypoints(ep, stored, want)
                    else:
                        wp = ep["features/waypoints"]
                    o = np.concatenate([o, wp[:-1]], axis=2)
                if use_labels:
                    a = ep["expert_actions"]
                else:
                    a = ep["actions"]
                T, n, D = o.shape
                if expected_obs_dim is not None and D != expected_obs_dim:
                    raise DatasetError(f"{p}: observations have {D} values per agent, the policy takes "
                                       f"{expected_obs_dim}")
                g = np.empty(T)
                acc = 0.0
                rew = ep["rewards"].astype(np.float64)
                for t in range(T - 1, -1, -1):
                    acc = rew[t] + 0.99 * acc * (not ep["terminations"][t])
                    g[t] = acc
                obs_rows.append(o.reshape(T * n, D))
                act_rows.append(a.reshape(T * n, 3))
                ret_rows.append(np.repeat(g, n))
                ep_rows.append(np.full(T * n, k))
                env_steps += T
                k += 1
    if not obs_rows:
        raise DatasetError(f"no {'successful ' if successful_only else ''}episodes in {', '.join(map(str, paths))}")
    dims = {x.shape[1] for x in obs_rows}
    if len(dims) > 1:
        raise DatasetError(f"the files hold observations of different sizes {sorted(dims)}; load them separately")
    return {"obs": np.concatenate(obs_rows).astype(np.float32), "actions": np.concatenate(act_rows).astype(np.float32),
            "returns": np.concatenate(ret_rows).astype(np.float32), "episode": np.concatenate(ep_rows),
            "env_steps": np.int64(env_steps)}


def TransitionDataset(paths: Any, **kwargs: Any):
    """A ``torch.utils.data.TensorDataset`` of (observation, action, return) rows (see :func:`load_transitions`)."""
    import torch

    d = load_transitions(paths, **kwargs)
    return torch.utils.data.TensorDataset(torch.as_tensor(d["obs"]), torch.as_tensor(d["actions"]),
                                          torch.as_tensor(d["returns"]))
