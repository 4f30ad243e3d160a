"""Learned agents' observation: the env's own observation plus the next K waypoints of the A* load path.

The expert follows the A* path of :mod:`baselines.global_planner`; to make the
comparison fair the PPO agents get the same path, from the same code (imported,
not copied): the next ``k`` waypoints ``spacing`` metres apart along the path
ahead of the load, each expressed relative to the robot in the robot's frame
(x forward, y left), clipped to ``[-clip, clip]`` metres.  The path is planned
once per reset and replanned only when the load strays more than
``replan_distance`` from it (the planner's own cache does the test); when A*
finds no path the straight segment from the load to the goal stands in.

With ``crossing`` on, one more column follows the waypoints: 1.0 while the robot's own cable, the straight
segment from the robot to its attachment on the load, crosses an obstacle (the env's
``cable_crosses_obstacle``), else 0.0.  Like the A* path it uses the map, not the robot's sensors.  It exists
for the random worlds' stuck episodes: a robot that walked round the far side of an obstacle is held against
it by its own cable, and nothing else in the input says so (docs/learning.md).

:class:`WaypointFeatures` computes the extra features from a snapshot (used by
the wrapper during training and by :class:`agents.ppo_policy.PPOPolicy` at run
time, so both see exactly the same numbers); :class:`WaypointObservation` is
the PettingZoo parallel wrapper that appends them to every agent's
observation, with an exact float32 ``Box`` space.  Both compute the features with
:func:`waypoint_features_batch`, the vectorized lookup that
:class:`BatchWaypointFeatures` runs over ``B`` worlds at once in the batched training env, so the
features a policy is trained on and the ones :class:`agents.ppo_policy.PPOPolicy` computes at run time
are the same numbers (``tests/test_batched_training.py``).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from baselines.global_planner import GlobalPlanner, NoPathError, path_waypoints

__all__ = ["check_path_margin", "check_replan_distance", "WaypointFeatures", "WaypointObservation", "BatchWaypointFeatures", "PolicyInput", "DEFAULT_WAYPOINTS", "PAST_GOAL", "waypoint_settings", "robot_index", "pad_paths",
           "path_geometry", "project_batch", "waypoint_features_batch", "to_go_batch"]


def pad_paths(paths: list[np.ndarray], k_max: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Paths (K_b, 3) as one array (B, K_max, 3), each padded with copies of its last point, and the
    number of real segments per world (B,) (``K_b - 1``, at least 1: a one-point path becomes two)."""
    ps = [np.asarray(p, dtype=float)[:, :3] if np.asarray(p).shape[1] >= 3 else
          np.hstack([np.asarray(p, dtype=float), np.zeros((len(p), 1))]) for p in paths]
    ps = [np.vstack([p, p]) if len(p) == 1 else p for p in ps]
    k = max([k_max] + [len(p) for p in ps])
    out = np.empty((len(ps), k, 3))
    for b, p in enumerate(ps):
        out[b, :len(p)] = p
        out[b, len(p):] = p[-1]
    return out, np.array([len(p) - 1 for p in ps])


def path_geometry(paths: np.ndarray, nseg: np.ndarray) -> tuple[np.ndarray, ...]:
    """What :func:`project_batch` needs of padded paths (B, K, 3) that does not depend on the query point:
    start points (B, K-1, 2), segment vectors, squared lengths (at least 1e-18), lengths (B, K-1),
    cumulative lengths (B, K) and the padding mask (B, K-1).  A path changes only at a replan, so
    :class:`BatchWaypointFeatures` computes this then, not every step."""
    p = paths[:, :, :2]
    seg = p[:, 1:] - p[:, :-1]
    seglen = np.sqrt(np.einsum("bkj,bkj->bk", seg, seg))
    cum = np.concatenate([np.zeros((len(p), 1)), np.cumsum(seglen, axis=1)], axis=1)
    pad = np.arange(seg.shape[1])[None, :] >= nseg[:, None]
    return p[:, :-1], seg, np.maximum(seglen**2, 1e-18), seglen, cum, pad


def project_batch(paths: np.ndarray, nseg: np.ndarray, xy: np.ndarray, geom: tuple[np.ndarray, ...] | None = None):
    """Closest points of ``xy`` (B, 2) on padded paths (B, K, 3): arc length s (B,), distance d (B,),
    segment index k (B,), fraction f (B,), segment lengths (B, K-1) and cumulative lengths (B, K).

    The arithmetic of :func:`baselines.global_planner.project_onto_path`, world by world; padding segments
    are excluded from the closest-point search.  ``geom`` reuses :func:`path_geometry` of the same paths."""
    p0, seg, l2, seglen, cum, pad = geom if geom is not None else path_geometry(paths, nseg)
    rel = xy[:, None, :] - p0
    f = np.minimum(np.maximum(np.einsum("bij,bij->bi", rel, seg) / l2, 0.0), 1.0)
    diff = p0 + f[..., None] * seg - xy[:, None, :]
    d = np.sqrt(np.einsum("bij,bij->bi", diff, diff))
    d[pad] = np.inf
    k = np.argmin(d, axis=1)
    rows = np.arange(len(p0))
    return cum[rows, k] + f[rows, k] * seglen[rows, k], d[rows, k], k, f[rows, k], seglen, cum


def to_go_batch(nseg: np.ndarray, proj) -> np.ndarray:
    """Arc length (B,) of each path left after the load's closest point on it, from a :func:`project_batch`
    result: the rest of the closest segment plus the whole segments after it (cumulative sums, so padding
    does not change the numbers)."""
    _, _, k, f, seglen, cum = proj
    rows = np.arange(len(k))
    return (1.0 - f) * seglen[rows, k] + (cum[rows, nseg] - cum[rows, k + 1])


PAST_GOAL = ("clamp", "extend")
#: The waypoint features of new datasets and trainings (:func:`waypoint_features_batch`).
DEFAULT_WAYPOINTS = {"k": 4, "spacing": 0.75, "clip": 6.0, "replan_distance": 1.0, "past_goal": "extend",
                     "crossing": False, "path_margin": 0.3}


def check_path_margin(value: Any) -> float:
    """``value`` as a path margin (m): a number >= 0, else ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"waypoint path_margin must be a number >= 0 m, got {value!r}")
    return float(value)


def check_replan_distance(value: Any) -> float:
    """``value`` as a replan distance (m): a finite number > 0, else ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
        raise ValueError(f"waypoint replan_distance must be a finite number > 0 m, got {value!r}")
    return float(value)


def waypoint_settings(stored: Mapping[str, Any] | None) -> dict[str, Any]:
    """The full waypoint settings of a checkpoint or dataset from what it stored.  Settings stored
    without ``past_goal`` come from before it existed: their features were clamped at the goal; settings
    without ``crossing`` had no crossing column, without ``path_margin`` the planner's 0.3 m."""
    stored = dict(stored or {})
    return {**DEFAULT_WAYPOINTS, "past_goal": "clamp", **stored} if stored else dict(DEFAULT_WAYPOINTS)


def waypoint_features_batch(paths: np.ndarray, nseg: np.ndarray, state: np.ndarray, k: int, spacing: float,
                            clip: float, proj=None, past_goal: str = "clamp") -> np.ndarray:
    """Waypoint features (B, n, 2k) float32 for body states (B, n+1, >=3) [load, robots] on padded paths.

    The next ``k`` waypoints ``spacing`` m apart along each world's path ahead of its load (the arithmetic
    of :func:`baselines.global_planner.path_waypoints`), relative to each robot in its frame (x forward),
    clipped to ``[-clip, clip]``.  ``proj`` reuses a :func:`project_batch` result.

    A waypoint past the path's end (the goal) is, with ``past_goal="clamp"``, the goal itself; with
    ``"extend"`` it lies that much farther on, on the ray from the load through the goal (through the
    last segment when the load sits on the goal), so the waypoints keep pointing where the team must pull,
    as the expert's extended local goal does (``baselines.expert.CascadedExpert._local_goal``).  Clamped,
    all k waypoints collapse onto the goal once the load is within ``spacing`` of it, and a clone of the
    expert stalled there: on ``narrow_gap`` (heavy load) each of the 6 failed episodes inspected ended
    with the load 0.35-0.84 m from the goal (tolerance 0.3 m) and the robots crowding on it; the same
    clone with extended features passed 95 % of seeds 0-19 instead of 45 % (docs/learning.md).
    """
    if past_goal not in PAST_GOAL:
        raise ValueError(f"past_goal must be one of {', '.join(PAST_GOAL)}, got {past_goal!r}")
    B = len(paths)
    s, _, _, _, seglen, cum = proj if proj is not None else project_batch(paths, nseg, state[:, 0, :2])
    rows = np.arange(B)[:, None]
    total = cum[rows[:, 0], nseg]
    raw = np.maximum(s[:, None] + spacing * (np.arange(k) + 1.0)[None, :], 0.0)  # (B, k)
    sm = np.minimum(raw, total[:, None])
    idx = np.minimum(np.maximum((cum[:, None, :] <= sm[:, :, None]).sum(axis=2) - 1, 0), (nseg - 1)[:, None])
    sl = seglen[rows, idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(sl < 1e-12, 0.0, (sm - cum[rows, idx]) / sl)
    p0, p1 = paths[rows, idx, :2], paths[rows, idx + 1, :2]
    wps = p0 + f[..., None] * (p1 - p0)  # (B, k, 2)
    if past_goal == "extend":
        beyond = raw - total[:, None]  # (B, k), > 0 past the goal
        if (beyond > 0).any():
            end = paths[rows[:, 0], nseg, :2]  # (B, 2)
            u = end - state[:, 0, :2]
            d = np.hypot(u[:, 0], u[:, 1])
            last = end - paths[rows[:, 0], np.maximum(nseg - 1, 0), :2]
            dl = np.maximum(np.hypot(last[:, 0], last[:, 1]), 1e-12)
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.where((d > 1e-6)[:, None], u / d[:, None], last / dl[:, None])
            wps = np.where((beyond > 0)[..., None], end[:, None, :] + np.maximum(beyond, 0.0)[..., None] * u[:, None, :],
                           wps)
    rob = state[:, 1:]
    c, sn = np.cos(rob[:, :, 2])[:, :, None], np.sin(rob[:, :, 2])[:, :, None]
    dx = wps[:, None, :, 0] - rob[:, :, None, 0]  # (B, n, k)
    dy = wps[:, None, :, 1] - rob[:, :, None, 1]
    local = np.empty(dx.shape + (2,))
    local[..., 0] = c * dx + sn * dy
    local[..., 1] = c * dy - sn * dx
    np.minimum(np.maximum(local, -clip, out=local), clip, out=local)
    return local.reshape(B, rob.shape[1], 2 * k).astype(np.float32)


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
    :param past_goal: waypoints past the goal: ``"clamp"`` or ``"extend"`` (:func:`waypoint_features_batch`).
    :param crossing: append one more column per robot, 1.0 while the robot's own cable crosses an obstacle
        (the env's ``cable_crosses_obstacle``), else 0.0 (module docs).
    :param path_margin: the A* path's soft clearance around the load (m, >= 0; ``GlobalPlanner``'s ``margin``).
    """

    def __init__(self, k: int = 4, spacing: float = 0.75, clip: float = 6.0, replan_distance: float = 1.0,
                 past_goal: str = "clamp", planner_kwargs: dict[str, Any] | None = None, crossing: bool = False,
                 path_margin: float = 0.3):
        if int(k) != k or k < 1:
            raise ValueError(f"waypoints k must be a positive integer, got {k!r}")
        if not spacing > 0:
            raise ValueError(f"waypoint spacing must be > 0 m, got {spacing!r}")
        if not clip > 0:
            raise ValueError(f"waypoint clip must be > 0 m, got {clip!r}")
        if past_goal not in PAST_GOAL:
            raise ValueError(f"past_goal must be one of {', '.join(PAST_GOAL)}, got {past_goal!r}")
        if not isinstance(crossing, (bool, np.bool_)):
            raise ValueError(f"waypoint crossing must be true or false, got {crossing!r}")
        self.k, self.spacing, self.clip, self.past_goal = int(k), float(spacing), float(clip), past_goal
        self.crossing = bool(crossing)
        self.path_margin = check_path_margin(path_margin)
        self._planner_kwargs = dict(planner_kwargs or {}, replan_distance=replan_distance, margin=self.path_margin)
        self.planner = GlobalPlanner(**self._planner_kwargs)
        self.path: np.ndarray | None = None
        self.n_plans = 0
        self.plan_time_s = 0.0

    @property
    def size(self) -> int:
        return 2 * self.k + int(self.crossing)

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
        """Plan a fresh path for a new episode.  The planner forgets its path; it keeps its grid and
        heuristic caches, which are functions of the scene (obstacles, bounds, load size, goal) alone, so
        the result never depends on earlier episodes, and a repeated scene skips rebuilding them."""
        self.planner.forget_path()
        self.path = None
        self.path = self._plan(snap)

    def __call__(self, snap: Any) -> np.ndarray:
        """Features for every robot, shape ``(n_robots, size)``, float32."""
        if self.path is None:
            self.reset(snap)
        else:
            self.path = self._plan(snap)  # cached unless the load left the path
        paths, nseg = pad_paths([self.path])
        rows = [snap.load] + list(snap.robots)
        state = np.array([[[r.x, r.y, r.theta] for r in rows]])
        feats = waypoint_features_batch(paths, nseg, state, self.k, self.spacing, self.clip,
                                        past_goal=self.past_goal)[0]
        if self.crossing:
            col = np.array([[c.crosses_obstacle] for c in snap.cables], dtype=np.float32)
            feats = np.concatenate([feats, col], axis=1)
        return feats


class BatchWaypointFeatures:
    """:class:`WaypointFeatures` of ``B`` worlds, from body-state arrays (no snapshots per step).

    Each world plans its A* path at its reset (:meth:`reset_world`, from a snapshot) and again only when
    its load is farther than ``replan_distance`` from the path (the test the planner's cache makes), through
    its own :class:`WaypointFeatures` (same planner, same no-path fallback).  The next-``k`` lookup runs for
    all worlds and robots at once (:func:`waypoint_features_batch`).
    """

    def __init__(self, B: int, k: int = 4, spacing: float = 0.75, clip: float = 6.0, replan_distance: float = 1.0,
                 past_goal: str = "clamp", crossing: bool = False, path_margin: float = 0.3):
        self.items = [WaypointFeatures(k=k, spacing=spacing, clip=clip, replan_distance=replan_distance,
                                       past_goal=past_goal, crossing=crossing, path_margin=path_margin)
                      for _ in range(B)]
        self.crossing = self.items[0].crossing
        self.k, self.spacing, self.clip = self.items[0].k, self.items[0].spacing, self.items[0].clip
        self.past_goal = past_goal
        self.replan_distance = float(replan_distance)
        self.B = int(B)
        self.paths: np.ndarray | None = None
        self.nseg = np.ones(self.B, dtype=np.int64)
        self._geom: tuple[np.ndarray, ...] | None = None  # path_geometry(paths), recomputed after a path changes
        self.replans = 0  # replans after a load left its path (all worlds, all episodes)

    @property
    def size(self) -> int:
        return 2 * self.k + int(self.crossing)

    def _set_path(self, b: int) -> None:
        self._geom = None
        path = self.items[b].path
        if self.paths is None or len(path) > self.paths.shape[1]:
            self.paths, self.nseg = pad_paths([w.path if w.path is not None else path for w in self.items])
            return
        p, ns = pad_paths([path], self.paths.shape[1])
        self.paths[b], self.nseg[b] = p[0], ns[0]

    def reset_world(self, b: int, snap: Any) -> None:
        """World ``b`` started an episode: plan its path from ``snap``."""
        self.items[b].reset(snap)
        self._set_path(b)

    def __call__(self, state: np.ndarray, snapshot: Callable[[int], Any], crossing: np.ndarray | None = None):
        """Features (B, n, size) float32 for body states (B, n+1, 6); ``snapshot(b)`` gives world ``b``'s
        snapshot when its load left its path; ``crossing`` (B, n) are the worlds' cable-crossing flags,
        needed when the features carry them.  Also returns the :func:`project_batch` result (for the
        path-progress shaping)."""
        if self.crossing and crossing is None:
            raise ValueError("these waypoint features carry the cable-crossing column: pass crossing (B, n)")
        if self._geom is None:
            self._geom = path_geometry(self.paths, self.nseg)
        proj = project_batch(self.paths, self.nseg, state[:, 0, :2], self._geom)
        far = proj[1] > self.replan_distance
        if far.any():
            for b in np.flatnonzero(far).tolist():
                self.replans += 1
                w = self.items[b]
                w.path = w._plan(snapshot(b))
                self._set_path(b)
            self._geom = path_geometry(self.paths, self.nseg)
            proj = project_batch(self.paths, self.nseg, state[:, 0, :2], self._geom)
        feats = waypoint_features_batch(self.paths, self.nseg, state, self.k, self.spacing, self.clip, proj,
                                        past_goal=self.past_goal)
        if self.crossing:
            feats = np.concatenate([feats, np.asarray(crossing, dtype=np.float32)[:, :, None]], axis=2)
        return feats, proj


class PolicyInput:
    """A deployed network's per-robot input in one env: the env observation, plus the next ``k`` A*
    waypoints of the load when the network was trained with them (decided at :meth:`reset` from the
    sizes).  The waypoints come from the body poses (``env.body_states()``) and the path planned at
    reset (replanned on a real deviation), so a step costs no ``snapshot()``.  Shared by every learned
    policy (SB3 and RLlib) so that they see the same features."""

    def __init__(self, waypoints: Mapping[str, Any]):
        self.cfg = waypoint_settings(waypoints)
        self.features: BatchWaypointFeatures | None = None
        self.augment = True
        self.env: Any = None

    def reset(self, env: Any, want: int, what: str) -> None:
        """Plan the episode's path; ``want`` is the network's input size, ``what`` names it in errors."""
        wp = self.cfg
        self.env = env
        self.features = BatchWaypointFeatures(1, k=wp["k"], spacing=wp["spacing"], clip=wp["clip"],
                                              replan_distance=wp["replan_distance"],
                                              past_goal=wp["past_goal"], crossing=wp["crossing"],
                                              path_margin=wp["path_margin"])
        size = int(np.prod(env.observation_space(env.possible_agents[0]).shape))
        if size == want:
            self.augment = False
        elif size + self.features.size == want:
            self.augment = True
            self.features.reset_world(0, env.unwrapped.snapshot())
        else:
            raise ValueError(f"observation size mismatch: the env gives {size} values per agent "
                             f"({size + self.features.size} with {wp['k']} waypoints"
                             f"{' and the crossing flag' if wp['crossing'] else ''} appended) but {what} "
                             f"expects {want}")

    def __call__(self, observations: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
        """``(agents, [n, D])``: the agents in order and their input rows."""
        agents = list(observations)
        obs = np.stack([np.asarray(observations[a], dtype=np.float32).reshape(-1) for a in agents])
        if self.augment:
            if self.env is None or self.features is None:
                raise RuntimeError("the policy's reset(env) must be called before act()")
            base = self.env.unwrapped
            feats, _ = self.features(base.body_states()[None], lambda b: base.snapshot(),
                                     base.cable_crossings()[None] if self.features.crossing else None)
            obs = np.concatenate([obs, feats[0][[robot_index(a) for a in agents]]], axis=1)
        return agents, obs


class WaypointObservation(BaseParallelWrapper):
    """Append :class:`WaypointFeatures` to every agent's (Box) observation."""

    def __init__(self, env: Any, k: int = 4, spacing: float = 0.75, clip: float = 6.0, replan_distance: float = 1.0,
                 past_goal: str = "clamp", crossing: bool = False, path_margin: float = 0.3):
        super().__init__(env)
        self.features = WaypointFeatures(k=k, spacing=spacing, clip=clip, replan_distance=replan_distance,
                                         past_goal=past_goal, crossing=crossing, path_margin=path_margin)
        self._spaces: dict[str, spaces.Box] = {}
        for agent in env.possible_agents:
            base = env.observation_space(agent)
            if not isinstance(base, spaces.Box) or len(base.shape) != 1:
                raise ValueError(f"WaypointObservation needs a flat Box observation, agent {agent!r} has {base}")
            c, w = self.features.clip, 2 * self.features.k
            low = np.concatenate([base.low.astype(np.float32), np.full(w, -c, np.float32),
                                  np.zeros(int(self.features.crossing), np.float32)])
            high = np.concatenate([base.high.astype(np.float32), np.full(w, c, np.float32),
                                   np.ones(int(self.features.crossing), np.float32)])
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
