"""Settings of the centralized planner (``CentralizedConfig``) and the plan it returns (``CentralPlan``).

Section names in quotes ("Friction", "Two clearances", "Tautening") are those of the design notes of
:mod:`baselines.central_nlp`; the planner itself is :class:`baselines.centralized.CentralizedPlanner`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

__all__ = ["CentralizedConfig", "CentralPlan"]


# ----------------------------------------------------------------------------- config


def typed_value(label: str, type_name: str, v: Any, infinite: bool = False) -> Any:
    """``v`` as a settings field of type ``type_name``: "int" (a whole number, also 5.0), "float" (a finite number,
    or infinite with ``infinite``), "bool" (true or false only); other types pass as they are.  A wrong value is a
    ``ValueError`` naming ``label`` and what is allowed.  The planners' settings share it."""
    if type_name == "int":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v:
            raise ValueError(f"{label}={v!r} must be an integer")
        return int(v)
    if type_name == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or (math.isinf(v) and not infinite):
            raise ValueError(f"{label}={v!r} must be a finite number")
        return float(v)
    if type_name == "bool" and not isinstance(v, bool):
        raise ValueError(f"{label}={v!r} must be true or false")
    return v


@dataclass
class CentralizedConfig:
    """Settings of the centralized planner (all keys; ``from_dict`` rejects unknown ones).

    horizon: knots N.  dt: seconds between knots.
    max_obstacles: obstacle slots M (nearest to the load-goal segment).  obstacle_radius: m, ignore farther ones.
    max_obstacle_edges: faces per obstacle slot (obstacles with more are replaced by an enclosing rectangle).
    team_polygon: "fan" (n > 3: fan triangulation, Remark 1) or "hull" (one convex hull of the load centre and
        all robots: conservative, one dual set per obstacle instead of one per triangle; measured SLOWER than
        the fan on replayed scaling_gap replans: n = 12 11.6 s vs 7.7 s CPU, n = 6 4.9 s vs 3.2 s).
    modes: "enumerate" (Alg. 1: one NLP per fixed mode) or "complementarity" (one NLP, Scholtes relaxation).
    enumerate_max_n: enumerate all 2^n modes up to this n; above it use mode_budget modes (Remark 3).
    mode_budget: modes per replan for n > enumerate_max_n (incl. previous best, all-taut, previous best with one flip).
    parallel: solve the modes in a forked process pool; workers: its size.
    d_load, d_team: clearances (m) of the load rectangle and (preferred) of the robot-team polygon.
    d_team_min, min_progress, relax_eps: the team clearance (m) of the second round, run when the best plan of the
        first needs a collision slack eps > relax_eps (m) or brings the load less than min_progress (m) closer to
        the local goal (see "Two clearances").  relax_hold: after such a replan, this many following replans are
        solved directly with d_team_min (one round instead of two while the team is in a narrow passage).
    d_robot: minimum distance (m) between neighbouring robots' centres (0 = off; not in the paper).
    w_init_pos, w_init_vel: Q_init on positions/angles and on velocities.
    w_goal_pos, w_goal_theta: Q_goal on the load position and heading at the last knot.
    w_vel: Q_x on all velocities.  w_u: R.  w_tension: Q_t.  w_length: weight of (l0 - l_i)^2.
    w_tension_rate: weight of (T_i,k - T_i,k-1)^2, with friction="coulomb" only (not in the paper): that model sees only each interval's
        mean pull, so without it the plans' tensions zigzagged between knots (17-48 N on the heavy load) and the
        simulated load, pulled by those forces interpolated in time, ended 4.4 cm off the plan's 0.85 m; with
        0.01, 1 mm (test_plan_replayed_on_the_simulated_load).
    w_slack: K on the collision slacks eps^2.  w_progress: stage goal tracking (0 = the paper's cost).
    w_ready: weight of the readiness term of the cables that are slack now (see "Readiness"; 0 = off, the paper's cost).
    switch_penalty: metric penalty per cable whose mode differs from the previous best.
    friction: "coulomb" (exact stick/slip, time-stepping with a complementarity per interval; see "Friction") or
        "smooth" (the default: the sign functions smoothed with friction_eps_v / friction_eps_w; no stiction, a
        pull below the limit creeps the load).  "coulomb" is not the default because its NLP still stops in
        stuck local minima (docs/expert.md, "Status").  friction_comp: relaxation s of the stick/slip complementarity (m/s).
        friction_spin: "coulomb" (the spin too has exact stick/slip) or "smooth" (tanh with friction_eps_w).
    friction_eps_v (m/s), friction_eps_w (rad/s): smoothing of the friction sign functions (friction="smooth").
    traction_envelope: bound |u_i| by the force-speed envelope (else by f_stall).  u_extra_accel: m/s^2 added to the bound (times m_r).
    tension_max_factor: T_i <= factor * f_stall.  omega_max: bound on the load's yaw rate (rad/s).
    bounds_margin: m kept from the world bounds by the robots (the load centre keeps at least its half-diagonal + 5 cm).
    max_iter, max_cpu_time: IPOPT limits per solve.  max_iter is the limit that binds, a count, so that a replan
        depends on its inputs alone; max_cpu_time is only a safety net far above 150 iterations (the longest solve
        measured, 9 robots on scaling_gap, took 13 s of CPU).  IPOPT counts the process's CPU time, which grows
        with what else runs on the machine, and a CPU limit that binds makes an episode depend on it: with 2 s,
        9 robots on scaling_gap seed 1 (``python -m baselines.expert --scenario scaling_gap --n-robots 9 --seed 1``)
        reached the goal in 23.65 s with 20 contacts alone and in 22.55 s with 5 beside a busy process (8 of 100
        solves stopped at the limit after 110-147 iterations; both runs with two BLAS threads, see
        baselines.solver_threads); with 150 iterations alone, both runs gave the same episode (docs/expert.md,
        "Solve limits").
        tol, acceptable_tol, acceptable_iter: IPOPT's termination
        (tol 1e-3 / acceptable_iter 2 took 3-13 % fewer iterations than 1e-4 / 5 on replayed replans, n = 3, 6, 12;
        acceptable_tol 1 with acceptable_constr_viol_tol = feasibility_tol / 2 another 13-15 %, n = 3, 6).
    feasibility_tol: the independent constraint check's tolerance.
    scholtes: relaxation sequence s for modes="complementarity".  complementarity_max_time: cap (s) of that sequence (checked after each step; each step also has max_cpu_time).
    warm_start: reuse the previous solution of the same mode.
    warm_max_mismatch: start cold instead when the shifted first knot is farther than this (max abs) from x_init
        (default 0.3; inf = always warm; measured for 0.3: a mode whose plan the team did not follow, e.g. one with the pulling cable slack, drifts away from the
        executed state; replayed replans, n = 3, 4 scenarios x 10 snapshots, each warm-startable mode solved both
        ways: mismatch >= 0.3 (147 solves) took 5427 IPOPT iterations warm against 3195 cold, below 0.3 (141 solves)
        warm is quicker, 1629 against 2266).  Whole replays vs inf: total iterations -37 % (scaling_gap n = 3), -32 %
        (narrow_gap), -30 % (cluttered), -8 % (diagonal_gap), -19 % (n = 6), -8 % (n = 12); chosen metric (12) unchanged).
    warm_shift: "interpolate" (the previous solution at the elapsed time, between knots) or "knot" (shifted by the
        nearest whole number of knots: 3 knots = 0.9 s for the 1 s replan period, so the first knot lags 0.1 s).
    taut_from_knot: a cable that is slack now but taut in the mode is held at l0 from this knot on at the earliest (0 = from the
        start, as (9e) reads), and later when its robot needs longer to take up the slack (see "Tautening").
    mu_init, bound_push: IPOPT's mu_init and warm_start_*_bound_push (the solver always uses warm_start_init_point).
    ipopt: extra IPOPT options {name: value} passed as they are (an unknown one makes every solve fail with status Invalid_Option).
    jit: run the NLP's functions as C compiled once per machine and problem (baselines.nlp_compile: the same iterates
        to the last bit, 14-21 % less CPU per replan for n = 3; CABLETOW_NLP_JIT=0 turns it off process-wide).
    """

    horizon: int = 12
    dt: float = 0.3
    max_obstacles: int = 2
    obstacle_radius: float = 4.0
    max_obstacle_edges: int = 4
    team_polygon: str = "fan"
    modes: str = "enumerate"
    enumerate_max_n: int = 3
    mode_budget: int = 4
    parallel: bool = True
    workers: int = 2
    d_load: float = 0.15
    d_team: float = 0.6
    d_team_min: float = 0.35
    min_progress: float = 0.2
    relax_eps: float = 0.05
    relax_hold: int = 2
    d_robot: float = 0.6
    w_init_pos: float = 1000.0
    w_init_vel: float = 100.0
    w_goal_pos: float = 20.0
    w_goal_theta: float = 5.0
    w_vel: float = 0.5
    w_u: float = 1e-3
    w_tension: float = 1e-3
    w_tension_rate: float = 0.01
    w_length: float = 1.0
    w_slack: float = 1e4
    w_progress: float = 0.0
    w_ready: float = 5.0
    switch_penalty: float = 0.5
    friction: str = "smooth"
    friction_comp: float = 1e-4
    friction_spin: str = "coulomb"
    friction_eps_v: float = 0.03
    friction_eps_w: float = 0.3
    traction_envelope: bool = True
    u_extra_accel: float = 0.0
    tension_max_factor: float = 2.0
    omega_max: float = 2.0
    bounds_margin: float = 0.3
    max_iter: int = 150
    max_cpu_time: float = 30.0
    tol: float = 1e-3
    acceptable_tol: float = 1.0
    acceptable_iter: int = 2
    feasibility_tol: float = 2e-3
    scholtes: tuple[float, ...] = (1e-1, 1e-2, 1e-3)
    complementarity_max_time: float = 60.0
    warm_start: bool = True
    warm_max_mismatch: float = 0.3
    warm_shift: str = "interpolate"
    taut_from_knot: int = 2
    mu_init: float = 1e-3
    bound_push: float = 1e-4
    ipopt: dict = field(default_factory=dict)
    jit: bool = True

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = typed_value(f"CentralizedConfig.{f.name}", f.type, getattr(self, f.name),
                            infinite=f.name == "warm_max_mismatch")
            setattr(self, f.name, v)
        self.scholtes = tuple(float(s) for s in self.scholtes)
        if not isinstance(self.ipopt, Mapping) or not all(isinstance(k, str) for k in self.ipopt):
            raise ValueError(f"CentralizedConfig.ipopt must be a mapping of IPOPT option names to values, got {self.ipopt!r}")
        self.ipopt = dict(self.ipopt)
        checks = [
            ("horizon", self.horizon >= 3, "an integer >= 3"),
            ("dt", self.dt > 0, "> 0"),
            ("max_obstacles", self.max_obstacles >= 1, "an integer >= 1"),
            ("max_obstacle_edges", self.max_obstacle_edges >= 3, "an integer >= 3"),
            ("modes", self.modes in ("enumerate", "complementarity"), "'enumerate' or 'complementarity'"),
            ("team_polygon", self.team_polygon in ("fan", "hull"), "'fan' or 'hull'"),
            ("warm_shift", self.warm_shift in ("interpolate", "knot"), "'interpolate' or 'knot'"),
            ("friction", self.friction in ("coulomb", "smooth"), "'coulomb' or 'smooth'"),
            ("friction_spin", self.friction_spin in ("coulomb", "smooth"), "'coulomb' or 'smooth'"),
            ("mode_budget", self.mode_budget >= 1, "an integer >= 1"),
            ("workers", self.workers >= 1, "an integer >= 1"),
            ("max_iter", self.max_iter >= 1, "an integer >= 1"),
            ("relax_hold", self.relax_hold >= 0, "an integer >= 0"),
            ("taut_from_knot", 0 <= self.taut_from_knot < self.horizon, "an integer in [0, horizon)"),
            ("max_cpu_time", self.max_cpu_time > 0, "> 0"),
            ("scholtes", len(self.scholtes) >= 1 and all(s > 0 for s in self.scholtes), "a non-empty list of positive numbers"),
        ]
        for f in dataclasses.fields(self):
            if f.name.startswith(("w_", "d_")) or f.name in ("switch_penalty", "u_extra_accel", "bounds_margin", "min_progress", "relax_eps"):
                checks.append((f.name, getattr(self, f.name) >= 0, ">= 0"))
            if f.name in ("friction_eps_v", "friction_eps_w", "friction_comp", "tension_max_factor", "omega_max", "obstacle_radius",
                          "tol", "acceptable_tol", "feasibility_tol", "mu_init", "bound_push",
                          "complementarity_max_time"):
                checks.append((f.name, getattr(self, f.name) > 0, "> 0"))
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"CentralizedConfig.{name}={getattr(self, name)!r} is invalid: must be {allowed}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "CentralizedConfig":
        d = dict(d or {})
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in d if k not in allowed]
        if unknown:
            raise ValueError(f"unknown CentralizedConfig key(s) {unknown}; allowed keys: {', '.join(allowed)}")
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ----------------------------------------------------------------------------- plan record


@dataclass
class CentralPlan:
    """One centralized plan: knot trajectories from the plan's start (t[0] = 0)."""

    t: np.ndarray  # (N,)
    load: np.ndarray  # (N, 3) x, y, theta
    robots: np.ndarray  # (N, n, 2)
    cable_angle: np.ndarray  # (N, n) theta_i (CableState convention)
    cable_length: np.ndarray  # (N, n)
    tension: np.ndarray  # (N, n)
    mode: tuple[int, ...]
    metric: float
    cost: float
    solve_time: float
    success: bool
    status: str
    n_solves: int
    n_failed: int
    load_vel: np.ndarray | None = None  # (N, 3)
    robot_vel: np.ndarray | None = None  # (N, n, 2)
    force: np.ndarray | None = None  # (N, n, 2) virtual inputs u_i
    start_time: float = 0.0  # snapshot time the plan starts at
    per_mode: list[dict[str, Any]] = field(default_factory=list)  # one record per solved mode
    metric12: float = float("nan")  # the selection metric (12) without the switching penalty
    n_obstacles: int = 0  # real obstacles in the problem's slots (the rest were far-away dummies)
    d_team: float = float("nan")  # the team clearance the chosen plan was solved with (see "Two clearances")

    @property
    def n_robots(self) -> int:
        return self.robots.shape[1]

    def robot_path(self, i: int) -> np.ndarray:
        if not 0 <= i < self.n_robots:
            raise ValueError(f"robot index {i} out of range 0..{self.n_robots - 1}")
        return self.robots[:, i, :].copy()

    def sample(self, tau: float | np.ndarray, arr: np.ndarray) -> np.ndarray:
        """Linear interpolation of a knot array at times tau (clamped to the horizon)."""
        tau = np.clip(np.asarray(tau, float), self.t[0], self.t[-1])
        flat = arr.reshape(len(self.t), -1)
        out = np.stack([np.interp(tau, self.t, flat[:, j]) for j in range(flat.shape[1])], axis=-1)
        return out.reshape(np.shape(tau) + arr.shape[1:])

    def shifted(self, dt: float) -> "CentralPlan":
        """This plan seen ``dt`` seconds later: trajectories interpolated at t + dt, holding the end state."""
        if not dt >= 0:
            raise ValueError(f"dt must be >= 0, got {dt}")
        tau = self.t + dt

        def sh(a):
            return None if a is None else self.sample(tau, a)

        return dataclasses.replace(
            self,
            load=sh(self.load), robots=sh(self.robots), cable_angle=sh(self.cable_angle),
            cable_length=sh(self.cable_length), tension=sh(self.tension), load_vel=sh(self.load_vel),
            robot_vel=sh(self.robot_vel), force=sh(self.force), start_time=self.start_time + dt,
            per_mode=list(self.per_mode),
        )
