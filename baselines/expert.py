"""The expert: the paper's cascaded planner as a :class:`~cabletow_env.policy.Policy`.

Cascade (paper Fig. 2 and Algorithm 1):

1. **Global planner** (:mod:`baselines.global_planner`): A* for the load from
   its pose to the goal, at reset and again at each replan when the obstacle
   set has changed or the load left the path.
2. **Centralized planner** (:mod:`baselines.centralized`, Algorithm 1): every
   ``replan_period`` seconds of *simulated* time, a local goal
   ``local_goal_distance`` ahead of the load on the global path, and one
   hybrid-mode trajectory optimization for the whole team.  The simulation
   waits for the solve (it is synchronous), so the replan wall-clock times
   are reported in :meth:`ExpertPolicy.metrics` rather than hidden.
3. **Decentralized planners** (:mod:`baselines.decentralized`), one per robot,
   every env step (20 Hz): toward a point ``decentralized.lookahead`` (0.3 m)
   ahead of the robot on its centralized trajectory, or the plan's own
   position for the end of the decentralized horizon when that is farther
   along (so a robot that lags behind the schedule catches up).  Each robot
   avoids the obstacles, the world's walls, the load and its nearest
   teammates, each moved on at its current velocity to every node of the
   plan (``decentralized.moving_slots``); it faces along its planned motion,
   forwards or backwards.

Stalls: a replan at which the load did not follow the last plan, or stood
still for ``stall_standstill_s`` whatever the plans said, is a stall
(:meth:`ExpertPolicy._stalled`); the next replans exclude the stalled modes,
use the minimum team clearance and, after a pull below friction, plan with
the exact stick/slip model (``escape_exact_replans``).

Robustness: a failed centralized solve keeps the previous plan (which is
indexed by time, i.e. shifted), and with no previous plan the team is
commanded to stop; a failed decentralized solve returns that robot's
previous command decayed.  All are counted in :meth:`metrics`.

Perception (``perception: ground_truth | lidar``, :mod:`baselines.perception`):
with ``lidar`` the planners see obstacles clustered from the robots' LiDAR
hits and a Kalman-filtered noisy load pose instead of the truth; the robots'
own states are taken as known (the paper's robots localize themselves).

Configuration: ``configs/expert.yaml`` (``ExpertPolicy(config=None | path |
mapping, **overrides)``; unknown keys raise ``ValueError`` naming the key and
the allowed ones).
"""

from __future__ import annotations

import dataclasses
import math
import time
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from baselines.duality import polygon_distance
from baselines.decentralized import DecentralizedConfig, DecentralizedPlanner, swept_box
from baselines.global_planner import (
    GlobalPlanner,
    NoPathError,
    lookahead_point,
    point_at_arclength,
    project_onto_path,
)
from baselines.perception import PERCEPTION_MODES, Perception
from cabletow_env.config import load_yaml, merge_checked
from cabletow_env.geometry import attachment_world, wrap_angle
from cabletow_env.policy import Overlay, Policy
from cabletow_env.snapshot import BodyState, Snapshot

__all__ = ["ExpertPolicy", "load_expert_config", "wall_boxes", "ESCAPE_EXACT_WHEN"]

#: which stalls hand the next replans to the exact stick/slip model (``escape_exact_when``): those whose plan
#: pulled below friction (``creep``), or every one (``stall``)
ESCAPE_EXACT_WHEN = ("creep", "stall")


def _default_config_path() -> Path:
    try:
        p = Path(str(resources.files("cabletow_configs") / "expert.yaml"))
        if p.exists():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    return Path(__file__).resolve().parent.parent / "configs" / "expert.yaml"


def load_expert_config(config: str | Path | Mapping[str, Any] | None = None, **overrides: Any) -> dict[str, Any]:
    """The defaults of ``configs/expert.yaml`` updated with ``config`` (a path or mapping) and ``overrides``."""
    base = load_yaml(_default_config_path())
    # the decentralized planners' defaults live in one place, DecentralizedConfig; the YAML holds changes to them
    base["decentralized"] = merge_checked(dataclasses.asdict(DecentralizedConfig()), base.get("decentralized") or {},
                                          "expert config.decentralized")
    if config is not None:
        user = load_yaml(config) if isinstance(config, (str, Path)) else dict(config)
        base = merge_checked(base, user, "expert config", open_keys=("centralized",))
    if overrides:
        base = merge_checked(base, overrides, "expert config", open_keys=("centralized",))
    if base["perception"] not in PERCEPTION_MODES:
        raise ValueError(f"expert config.perception: {base['perception']!r} not allowed; "
                         f"allowed: {', '.join(PERCEPTION_MODES)}")
    for key in ("replan_period", "local_goal_distance", "obstacle_radius"):
        if not base[key] > 0:
            raise ValueError(f"expert config.{key}: must be > 0, got {base[key]!r}")
    if not isinstance(base["escape_modes"], bool):
        raise ValueError(f"expert config.escape_modes: must be true or false, got {base['escape_modes']!r}")
    k = base["escape_exact_replans"]
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"expert config.escape_exact_replans: must be an integer >= 0 (0 = off), got {k!r}")
    if base["escape_exact_when"] not in ESCAPE_EXACT_WHEN:
        raise ValueError(f"expert config.escape_exact_when: {base['escape_exact_when']!r} not allowed; "
                         f"allowed: {', '.join(ESCAPE_EXACT_WHEN)}")
    if not base["stall_planned"] >= 0 or not 0 <= base["stall_ratio"] <= 1:
        raise ValueError(f"expert config: stall_planned must be >= 0 m and stall_ratio in [0, 1], got "
                         f"{base['stall_planned']!r} and {base['stall_ratio']!r}")
    w = base["stall_standstill_s"]
    if not w >= 0:  # merge_checked has checked that it is a number (not a bool)
        raise ValueError(f"expert config.stall_standstill_s: must be a number of seconds >= 0 (0 = off), got {w!r}")
    DecentralizedConfig.from_dict(base["decentralized"])  # validate early
    return base


def wall_boxes(bounds: tuple[float, float, float, float], thickness: float = 0.5) -> list[np.ndarray]:
    """The world's walls as four boxes just outside ``bounds`` (for the robots' avoidance)."""
    xmin, ymin, xmax, ymax = bounds
    t = thickness

    def r(x0, y0, x1, y1):
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)

    return [r(xmin - t, ymin - t, xmax + t, ymin), r(xmin - t, ymax, xmax + t, ymax + t),
            r(xmin - t, ymin, xmin, ymax), r(xmax, ymin, xmax + t, ymax)]


class ExpertPolicy(Policy):
    """Global A* -> centralized hybrid-mode trajectory optimization -> per-robot decentralized planners."""

    name = "expert"

    def __init__(self, config: str | Path | Mapping[str, Any] | None = None, seed: int = 0, **overrides: Any) -> None:
        self.cfg = load_expert_config(config, **overrides)
        self.seed = int(seed)
        self.global_planner = GlobalPlanner(**self.cfg["global_planner"])
        self.dec_cfg = DecentralizedConfig.from_dict(self.cfg["decentralized"])
        self.centralized: Any = None
        self.exact: Any = None  # the same planner with the exact stick/slip model, built at the first stall
        self._central_key: Any = None
        self.decentralized: list[DecentralizedPlanner] = []
        self.perception = Perception(self.cfg["perception"], seed=self.seed, **self.cfg["lidar"])
        self._reset_state()

    # ------------------------------------------------------------------ episode

    def _reset_state(self) -> None:
        self.plan: Any = None
        self.global_path: np.ndarray | None = None
        self.local_goal: np.ndarray | None = None
        self.robot_goals: np.ndarray | None = None
        self._next_replan = -math.inf
        self._last_mode: tuple[int, ...] | None = None
        self.m: dict[str, Any] = {
            "replan_time_s": [], "mode_switches": 0, "solver_failures": 0, "centralized_mode_failures": 0,
            "fallbacks": 0, "stop_commands": 0, "global_failures": 0, "global_replans": 0,
            "decentralized_time_s": [], "decentralized_failures": 0, "decentralized_failure_status": {},
            "modes": [], "min_clearance_replans": 0, "stalls": 0, "standstills": 0, "escapes": 0, "exact_replans": 0,
            "failed_run": 0, "max_failed_run": 0, "global_failed_last": False,
        }
        self._banned: set[tuple[int, ...]] = set()  # modes the load did not follow in the current stall
        self._plan_load: np.ndarray | None = None  # the load's position when self.plan was made
        self._load_history: list[tuple[float, np.ndarray]] = []  # (time, load position) at the replans (standstill)
        self._exact_left = 0  # replans still to plan with the exact stick/slip model (escape_exact_replans)
        #: one record per replan (``python -m baselines.expert --trace`` prints them): what the team did and chose
        self.replan_log: list[dict[str, Any]] = []
        self._acting = True  # every episode starts acting; a DAgger labeller is told otherwise (set_acting)

    def reset(self, env: Any, seed: int | None = None) -> None:
        super().reset(env, seed)
        if seed is not None:
            self.seed = int(seed)
        self._reset_state()
        self.perception.reset(self.seed)
        snap = env.unwrapped.snapshot()
        params = snap.params
        key = (params, snap.n_robots)
        if self.centralized is None or key != self._central_key:
            self.close()
            self.centralized = self._make_centralized(params)
            self._central_key = key
            # other-robot slots: at most the configured number, and no more than there are other robots
            dcfg = dataclasses.replace(self.dec_cfg, n_robots=min(self.dec_cfg.n_robots, snap.n_robots - 1))
            self.decentralized = [DecentralizedPlanner(params, dcfg) for _ in range(snap.n_robots)]
        self.global_planner.forget_path()
        for planner in (self.centralized, self.exact):
            if hasattr(planner, "reset"):
                planner.reset(self.seed)  # episodes do not depend on the ones before them
        for d in self.decentralized:
            d.reset()
        perceived = self._perceive(snap)
        self._update_global_path(perceived)

    def _make_centralized(self, params: Any, exact: bool = False) -> Any:
        """The centralized planner (E1's :class:`baselines.centralized.CentralizedPlanner`); ``exact``: the same
        configuration with the exact stick/slip model (``friction: coulomb``)."""
        from baselines.centralized import CentralizedConfig, CentralizedPlanner

        central = dict(self.cfg["centralized"], **({"friction": "coulomb"} if exact else {}))
        return CentralizedPlanner(params, CentralizedConfig.from_dict(central), seed=self.seed)

    def _planner_for_replan(self, params: Any) -> Any:
        """The planner of this replan: the exact-friction one while the ``escape_exact_replans`` after a creep
        stall last, else the configured one.  The exact one is built at the first stall that needs it."""
        if self._exact_left <= 0 or getattr(getattr(self.centralized, "cfg", None), "friction", "coulomb") == "coulomb":
            return self.centralized
        if self.exact is None:
            self.exact = self._make_centralized(params, exact=True)
            self.exact.reset(self.seed)
        self._exact_left -= 1
        self.m["exact_replans"] += 1
        return self.exact

    # ------------------------------------------------------------------ perception

    def _perceive(self, snap: Snapshot) -> Snapshot:
        """The snapshot the planners see: the truth, or LiDAR obstacles and the filtered load."""
        if self.perception.mode == "ground_truth":
            return snap
        hits = self.env.unwrapped.lidar_points()
        if hits is None:
            raise ValueError("expert perception 'lidar' needs an env with lidar enabled (parallel_env(lidar=True))")
        pts = np.concatenate([h for h in hits if len(h)] or [np.zeros((0, 2))])
        out = self.perception.update(snap, pts)
        load = BodyState(*map(float, out.load))
        return dataclasses.replace(snap, load=load, obstacles=tuple(out.obstacles))

    def _update_global_path(self, snap: Snapshot) -> None:
        try:
            path = self.global_planner.plan(snap)
            if not self.global_planner.last_info.get("cached", False):
                self.m["global_replans"] += 1
            self.m["global_failed_last"] = False
        except NoPathError:
            self.m["global_failures"] += 1
            self.m["global_failed_last"] = True
            path = np.array([[snap.load.x, snap.load.y, snap.load.theta], [*snap.goal, snap.load.theta]])
        self.global_path = path

    # ------------------------------------------------------------------ acting

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        snap_true = self.env.unwrapped.snapshot()
        snap = self._perceive(snap_true)
        n = snap.n_robots
        agents = [f"robot_{i}" for i in range(n)]
        zero = {a: np.zeros(3, dtype=np.float32) for a in agents if a in observations}
        gx, gy = snap.goal
        if math.hypot(snap.load.x - gx, snap.load.y - gy) < self.cfg["goal_stop_fraction"] * snap.goal_tolerance:
            return zero
        if snap.time >= self._next_replan - 1e-9:
            self._replan(snap)
            self._next_replan = snap.time + self.cfg["replan_period"]
        if self.plan is None:
            self.m["stop_commands"] += 1
            return zero
        obstacles = list(snap.obstacles) + wall_boxes(snap.bounds)
        # the load and the other robots move: each robot avoids them at their predicted pose at each node
        # (moving_slots), or the boxes they sweep over its horizon
        horizon = self.dec_cfg.horizon * self.dec_cfg.dt
        lp, rp = snap.params.load, snap.params.robot
        sweep = 0.0 if self.dec_cfg.moving_slots else horizon  # moving slots: the poses now, moved on in the NLP
        load_poly = swept_box(snap.load.x, snap.load.y, snap.load.theta, snap.load.vx, snap.load.vy,
                              lp.width, lp.height, sweep)
        robots_poly = [swept_box(r.x, r.y, r.theta, r.vx, r.vy, rp.length, rp.width, sweep) for r in snap.robots]
        load_vel = np.array([snap.load.vx, snap.load.vy])
        robots_vel = [np.array([r.vx, r.vy]) for r in snap.robots]
        tau_now = snap.time - self.plan.start_time
        actions: dict[str, np.ndarray] = {}
        goals = np.zeros((n, 3))
        for i in range(n):
            r = snap.robots[i]
            goal = self._robot_goal(i, np.array([r.x, r.y, r.theta]), tau_now, horizon)
            goals[i] = goal
            others = [robots_poly[j] for j in range(n) if j != i]
            res = self.decentralized[i].solve(r.as_array(), goal, obstacles, load_poly, others, load_vel,
                                              [robots_vel[j] for j in range(n) if j != i])
            self.m["decentralized_time_s"].append(res.solve_time)
            if not res.success:
                self.m["decentralized_failures"] += 1
                st = self.m["decentralized_failure_status"]
                st[res.status] = st.get(res.status, 0) + 1
            if agents[i] in observations:
                actions[agents[i]] = res.action
        self.robot_goals = goals
        return actions

    def _robot_goal(self, i: int, pose: np.ndarray, tau_now: float, horizon: float) -> np.ndarray:
        """Goal (x, y, phi) for robot i: ``lookahead`` ahead on its path, or the plan's point at now + horizon."""
        path = self.plan.robot_path(i)
        path3 = np.hstack([path, np.zeros((len(path), 1))])
        s_close, _ = project_onto_path(path3, pose[:2])
        sched = self.plan.sample(tau_now + horizon, self.plan.robots)[i]
        s_sched, _ = project_onto_path(path3, sched)
        s_goal = max(s_close + self.dec_cfg.lookahead, s_sched)
        g = point_at_arclength(path3, s_goal)
        # heading: along the planned motion when it moves, else keep the current heading
        vel = None
        if getattr(self.plan, "robot_vel", None) is not None:
            vel = self.plan.sample(tau_now + horizon, self.plan.robot_vel)[i]
        if vel is not None and float(np.hypot(*vel)) > self.cfg["heading_speed_min"]:
            # face along the motion, forwards or backwards, whichever needs the smaller turn
            # (sagittal speed is limited alike both ways; a rear robot should not turn around)
            phi = math.atan2(vel[1], vel[0])
            if abs(wrap_angle(phi - pose[2])) > math.pi / 2:
                phi = wrap_angle(phi + math.pi)
        else:
            phi = pose[2]
        return np.array([g[0], g[1], pose[2] + wrap_angle(phi - pose[2])])

    def _local_goal(self, snap: Snapshot) -> np.ndarray:
        """The point ``local_goal_distance`` ahead of the load on the global path (x, y, theta).

        Near the end of the path it would sit on the final goal, and the quadratic terminal cost of (10)
        pulls less and less as the load closes in: with the heavy load, whose Coulomb friction needs two
        robots near their stall force, the plan that stops 0.37 m short cost less than the effort of
        moving on (narrow_gap seed 3 stopped there until the time limit).  With ``extend_goal`` the local
        goal stays ``local_goal_distance`` from the load, in the direction of the final goal, kept inside
        the world; the episode ends when the load is inside the goal tolerance.
        """
        D = float(self.cfg["local_goal_distance"])
        pos = snap.load.position
        goal = lookahead_point(self.global_path, pos, D)
        final = np.asarray(self.global_path[-1], float)
        to_final = final[:2] - pos
        dist = float(np.hypot(*to_final))
        if not self.cfg["extend_goal"] or dist >= D or dist < 1e-6 or float(np.hypot(*(goal[:2] - final[:2]))) > 1e-6:
            return goal
        xmin, ymin, xmax, ymax = snap.bounds
        lp = snap.params.load
        mg = 0.5 * math.hypot(lp.width, lp.height) + 0.05
        xy = np.clip(pos + D * to_final / dist, [xmin + mg, ymin + mg], [xmax - mg, ymax - mg])
        return np.array([xy[0], xy[1], goal[2]])

    def _stalled(self, snap: Snapshot) -> str | None:
        """The kind of stall at this replan (``"plan"``, ``"standstill"``), or None.

        A plan stall: the last plan had the load move at least ``stall_planned`` m by now, and it moved less than
        ``stall_ratio`` of that: the real load did not follow the plan.  Either the team did not execute the
        plan (robots lagging, a cable not yet taut, the load against an obstacle), or, with the default smooth
        friction, the plan leaned on the creep that model lets a pull below friction make.  The escape
        (``_replan``): the next replans use the minimum team clearance, so that the robots may line up closer to
        the obstacles; when the stalled plan's own pull stayed below friction (``_planned_pull_below_friction``),
        the next ``escape_exact_replans`` plan with the exact stick/slip model (baselines.central_nlp,
        "Friction"), in which such a pull moves nothing; and (``escape_modes``) they do not solve the modes the
        load did not follow while the stall lasts.

        A **standstill** is a stall too: the load moved less than ``stall_planned`` over the last
        ``stall_standstill_s`` seconds of replans, whatever the plans predicted.  The comparison with the plan
        cannot see a team whose every plan predicts (almost) no motion far from the goal: in the random world of
        seed 18 the load stood still from t = 19 s to the time limit while each plan moved it 0.01-0.03 m, so
        nothing changed."""
        if not self.cfg["stall_planned"] > 0 or not self._acting:  # off, or a labeller (set_acting)
            return None
        window = float(self.cfg["stall_standstill_s"])
        cut = snap.time - window + 1e-9  # replans at or before this are at least `window` s ago
        hist = self._load_history
        hist.append((float(snap.time), np.asarray(snap.load.position, float).copy()))
        while len(hist) > 1 and hist[1][0] <= cut:
            del hist[0]  # hist[0]: the latest replan at least `window` s ago (or the oldest kept)
        if self.plan is None or self._plan_load is None:
            return None
        if window > 0 and hist[0][0] <= cut:
            if float(np.hypot(*(hist[-1][1] - hist[0][1]))) < self.cfg["stall_planned"]:
                return "standstill"
        tau = snap.time - self.plan.start_time
        planned = float(np.hypot(*(self.plan.sample(tau, self.plan.load)[:2] - self.plan.load[0, :2])))
        moved = float(np.hypot(*(snap.load.position - self._plan_load)))
        return "plan" if planned >= self.cfg["stall_planned"] and moved < self.cfg["stall_ratio"] * planned else None

    def _planned_pull_below_friction(self, snap: Snapshot) -> bool:
        """Whether the last plan's own net cable pull on the load, ``|sum_i T_i e_i|`` at each knot executed
        by now (``e_i`` from the load's attachment point to robot ``i``), stayed below the ground friction
        ``mu_tan m g`` throughout: then whatever load motion it planned in that time was creep (the smooth
        model's), which the real load does not make."""
        plan = self.plan
        if plan is None or getattr(plan, "tension", None) is None:
            return False
        t = np.asarray(plan.t, float)
        k = max(1, int(np.searchsorted(t, snap.time - plan.start_time, side="right")))
        load, robots, tension = np.asarray(plan.load)[:k], np.asarray(plan.robots)[:k], np.asarray(plan.tension)[:k]
        c, s = np.cos(load[:, 2]), np.sin(load[:, 2])
        pull = np.zeros((k, 2))
        for i, cable in enumerate(snap.cables):
            ax, ay = cable.attachment_local
            px, py = attachment_world(load[:, 0], load[:, 1], c, s, ax, ay)
            d = robots[:, i, :] - np.column_stack([px, py])
            pull += tension[:, i, None] * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        return bool(np.max(np.linalg.norm(pull, axis=1)) < snap.params.load.friction_force)

    def _replan(self, snap: Snapshot) -> None:
        self._update_global_path(snap)
        assert self.global_path is not None
        goal = self._local_goal(snap)
        self.local_goal = goal
        radius = self.cfg["obstacle_radius"]
        lp = np.array([snap.load.x, snap.load.y])
        obstacles = [o for o in snap.obstacles if polygon_distance(lp[None, :], np.asarray(o, float)) <= radius]
        kw: dict[str, Any] = {}
        creep = False
        stall = self._stalled(snap)
        if stall is not None:
            self.m["stalls"] += 1
            self.m["standstills"] += int(stall == "standstill")
            for planner in (self.centralized, self.exact):
                if hasattr(planner, "hold_min_clearance"):
                    planner.hold_min_clearance()
            # a plan that moved the load with a pull below friction leaned on the smooth model's creep: plan the
            # next replans with the exact stick/slip model, in which such a pull moves nothing (a team pulling
            # from the sides at the mouth of narrow_gap kept "planning progress" while the load stood still).
            # A stall with a pull above friction (the load against an obstacle) keeps the configured model.
            creep = self._planned_pull_below_friction(snap)
            if creep or self.cfg["escape_exact_when"] == "stall":
                self._exact_left = max(self._exact_left, int(self.cfg["escape_exact_replans"]))
            # escape: the mode the load did not follow is not solved again while the stall lasts; each further
            # stall in a row adds its mode, so the team tries other formations instead of repeating one
            if self.plan is not None and self.cfg["escape_modes"]:
                self._banned.add(tuple(int(v) for v in self.plan.mode))
                kw["exclude"] = sorted(self._banned)
        else:
            self._banned.clear()
        planner = self._planner_for_replan(snap.params)  # building the exact planner is not replan time
        t0 = time.perf_counter()
        plan = planner.plan(snap, local_goal=goal, obstacles=obstacles, prev=self.plan, **kw)
        self.m["replan_time_s"].append(time.perf_counter() - t0)
        self._log_replan(snap, stall, creep, planner, plan, kw.get("exclude", []))
        self.m["centralized_mode_failures"] += int(getattr(plan, "n_failed", 0))
        d_pref = getattr(getattr(planner, "cfg", None), "d_team", math.nan)
        if plan.success and getattr(plan, "d_team", math.nan) < d_pref:
            self.m["min_clearance_replans"] += 1  # the preferred team clearance blocked the way
        if plan.success:
            mode = tuple(int(v) for v in plan.mode)
            if kw and mode not in self._banned:
                self.m["escapes"] += 1  # the stalled formation was replaced by another one
            if self._last_mode is not None and mode != self._last_mode:
                self.m["mode_switches"] += 1
            self._last_mode = mode
            self.m["modes"].append(mode)
            self.plan = plan
            self._plan_load = snap.load.position
            self.m["failed_run"] = 0
        else:
            self.m["solver_failures"] += 1
            self.m["failed_run"] += 1
            self.m["max_failed_run"] = max(self.m["max_failed_run"], self.m["failed_run"])
            # keep the previous plan (it is indexed by time, i.e. shifted), or with none act() commands stop
            self.m["fallbacks"] += 1

    def _log_replan(self, snap: Snapshot, stall: str | None, creep: bool, planner: Any, plan: Any,
                    excluded: list) -> None:
        load = snap.load
        end = np.asarray(plan.load)[-1] if plan.success and getattr(plan, "load", None) is not None else None
        self.replan_log.append({
            "t": round(float(snap.time), 3),
            "load": [round(float(v), 3) for v in (load.x, load.y, load.theta)],
            "load_speed": round(float(math.hypot(load.vx, load.vy)), 3),
            "stalled": stall is not None,
            "standstill": stall == "standstill",  # the stall was a standstill (see _stalled)
            "creep": bool(creep),  # the stalled plan's pull stayed below friction
            "friction": str(getattr(getattr(planner, "cfg", None), "friction", "?")),
            "success": bool(plan.success),
            "mode": [int(v) for v in plan.mode] if plan.success else None,
            "excluded": [list(m) for m in excluded],
            "plan_load_end": None if end is None else [round(float(v), 3) for v in end[:2]],
            "tension_n": [round(float(c.tension), 2) for c in snap.cables],
            "taut": [bool(c.taut) for c in snap.cables],
            "robots": [[round(float(r.x), 3), round(float(r.y), 3)] for r in snap.robots],
        })

    # ------------------------------------------------------------------ reporting

    #: consecutive replans in which every mode failed before it is named as a failure reason
    FAILED_RUN = 3

    def failure_reasons(self) -> list[str]:
        """What went wrong in this episode that the expert can name, worst first (empty if nothing)."""
        m, out = self.m, []
        if m["global_failures"]:
            total = m["global_failures"] + m["global_replans"]
            out.append(f"no global path: A* found no path for the load to the goal in {m['global_failures']} of "
                       f"{total} global plans" + (", including the last" if m["global_failed_last"] else ""))
        if m["max_failed_run"] >= self.FAILED_RUN:
            out.append(f"every mode failed: no cable mode gave a feasible plan in {m['max_failed_run']} "
                       f"consecutive replans ({m['solver_failures']} failed replans in all)")
        if m["stalls"]:
            out.append(f"stalled {m['stalls']} times: the load moved less than {self.cfg['stall_ratio']:g} of "
                       "the distance its plan predicted"
                       + (f" ({m['standstills']} standstills: less than {self.cfg['stall_planned']:g} m in "
                          f"{self.cfg['stall_standstill_s']:g} s)" if m["standstills"] else ""))
        return out

    def metrics(self) -> dict[str, Any]:
        m = self.m
        reasons = self.failure_reasons()
        rt = np.array(m["replan_time_s"], float)
        dt = np.array(m["decentralized_time_s"], float)
        return {
            "replan_time_s": list(map(float, rt)),
            "replan_time_median_s": float(np.median(rt)) if len(rt) else float("nan"),
            "replan_time_max_s": float(rt.max()) if len(rt) else float("nan"),
            "n_replans": int(len(rt)),
            "mode_switches": int(m["mode_switches"]),
            "modes": [list(x) for x in m["modes"]],
            "solver_failures": int(m["solver_failures"]),
            "centralized_mode_failures": int(m["centralized_mode_failures"]),
            "fallbacks": int(m["fallbacks"]),
            "min_clearance_replans": int(m["min_clearance_replans"]),
            "stalls": int(m["stalls"]),
            "standstills": int(m["standstills"]),
            "escapes": int(m["escapes"]),
            "exact_replans": int(m["exact_replans"]),
            "stop_commands": int(m["stop_commands"]),
            "global_failures": int(m["global_failures"]),
            "global_replans": int(m["global_replans"]),
            "decentralized_time_median_s": float(np.median(dt)) if len(dt) else float("nan"),
            "decentralized_time_max_s": float(dt.max()) if len(dt) else float("nan"),
            "decentralized_failures": int(m["decentralized_failures"]),
            "decentralized_failure_status": dict(m["decentralized_failure_status"]),
            "decentralized_cold_retries": int(sum(d.n_cold_retries for d in self.decentralized)),
            "perception": self.perception.mode,
            "failure_reason": reasons[0] if reasons else None,
            "failure_reasons": reasons,
        }

    def overlay(self) -> list[Overlay]:
        out: list[Overlay] = []
        if self.global_path is not None:
            out.append({"kind": "polyline", "points": self.global_path[:, :2].copy(), "color": (40, 170, 60), "width": 2})
        if self.plan is not None:
            out.append({"kind": "polyline", "points": np.asarray(self.plan.load)[:, :2].copy(),
                        "color": (230, 180, 20), "width": 2})
            for i in range(self.plan.n_robots):
                out.append({"kind": "polyline", "points": self.plan.robot_path(i), "color": (60, 110, 230), "width": 1})
        if self.local_goal is not None:
            out.append({"kind": "points", "points": self.local_goal[None, :2].copy(), "color": (150, 60, 200), "width": 6})
        if self.robot_goals is not None:
            out.append({"kind": "points", "points": self.robot_goals[:, :2].copy(), "color": (40, 80, 220), "width": 4})
        return out

    def set_acting(self, acting: bool) -> None:
        """Not acting (a DAgger labeller): the stall detector and its escapes are off for the episode.

        The detector compares the load's motion with the last plan's; while a learner drives, the load
        follows the learner, so every replan would look like a stall and the escape would ban the modes
        the expert would choose.  Measured on DAgger episodes (``cabletow collect --label-with expert``):
        with the learner driving, the labeller counted 3-11 stalls per episode on the gap scenes, against
        0-2 when it drove itself."""
        self._acting = bool(acting)

    def set_cpu_budget(self, cpus: int) -> None:
        """Size the centralized planner's mode-solving pool to ``cpus`` processes (1: solve the modes
        in this process).  Takes effect at the next :meth:`reset`; an already built planner with another
        pool size is closed."""
        cpus = int(cpus)
        if cpus < 1:
            raise ValueError(f"cpu budget must be an integer >= 1, got {cpus!r}")
        central = dict(self.cfg.get("centralized") or {})
        if central.get("workers") == cpus:
            return
        central["workers"] = cpus
        self.cfg["centralized"] = central
        self.close()

    def close(self) -> None:
        planners, self.centralized, self.exact, self._central_key = (self.centralized, self.exact), None, None, None
        try:
            if planners[0] is not None:
                planners[0].close()
        finally:  # the exact planner's pool is closed even if the first close raised
            if planners[1] is not None:
                planners[1].close()



def _main(argv: list[str] | None = None) -> None:  # pragma: no cover - CLI entry point
    """Measured expert episodes: ``python -m baselines.expert --scenario narrow_gap --load heavy --episodes 1``."""
    import argparse
    import json

    from tqdm.auto import tqdm

    from cabletow_env.evaluation import make_env, run_episode, summarize

    ap = argparse.ArgumentParser(description=_main.__doc__)
    ap.add_argument("--scenario", default="narrow_gap")
    ap.add_argument("--n-robots", type=int, default=None)
    ap.add_argument("--load", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--config", default=None, help="an expert config YAML (configs/expert.yaml's keys)")
    ap.add_argument("--perception", default=None, choices=PERCEPTION_MODES)
    ap.add_argument("--json", default=None, help="write the per-episode metrics here")
    ap.add_argument("--trace", action="store_true",
                    help="print one JSON line per replan (time, load, stall, friction model, mode, plan end, tensions)")
    args = ap.parse_args(argv)
    overrides = {"perception": args.perception} if args.perception else {}
    env = make_env(args.scenario, n_robots=args.n_robots, load=args.load)
    pol = ExpertPolicy(args.config, **overrides)
    rows = []
    keys = ("success", "end_reason", "time_to_goal_s", "steps", "collisions", "min_clearance_m",
            "slack_taut_switches", "n_replans", "replan_time_median_s", "replan_time_max_s", "mode_switches",
            "solver_failures", "fallbacks", "decentralized_time_median_s", "decentralized_time_max_s",
            "decentralized_failures", "failure_reason")
    try:
        for k in range(args.episodes):
            bar = tqdm(desc=f"expert {args.scenario} seed {args.seed + k}", unit="step", leave=False)
            t0 = time.perf_counter()
            contacts: list[dict[str, Any]] = []
            seen: dict[str, int] = {}  # contacts of each kind already recorded

            def observe(env_, obs, actions=None, *rest, infos=None, seed=args.seed + k):
                # --trace: the time and kind of every contact that begins (the env's running counts)
                if not args.trace or actions is None:
                    return
                t = round(float(env_.unwrapped.snapshot().time), 3)
                for kind, count in env_.unwrapped.episode_metrics()["collisions_by_kind"].items():
                    contacts.extend({"seed": seed, "t": t, "contact": kind} for _ in range(int(count) - seen.get(kind, 0)))
                    seen[kind] = int(count)

            res = run_episode(env, pol, args.seed + k, on_step=lambda _: bar.update(1), observer=observe)
            bar.close()
            if args.trace:
                for rec in sorted([{"seed": args.seed + k, **r} for r in pol.replan_log] + contacts,
                                  key=lambda r: (r["t"], "contact" in r)):
                    print(json.dumps(rec), flush=True)
            m = res.metrics
            m["wall_time_s"] = time.perf_counter() - t0
            rows.append(m)
            print(json.dumps({k2: m.get(k2) for k2 in ("seed", "n_robots", "load", *keys, "wall_time_s")}), flush=True)
    finally:
        pol.close()
        env.close()
    if len(rows) > 1:
        print(json.dumps(summarize(rows)))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1, default=str)


if __name__ == "__main__":  # pragma: no cover
    _main()
