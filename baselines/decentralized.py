"""The expert's decentralized planner: one small trajectory optimization per robot per step.

Paper, Sec. "Decentralized Planner for Each Robot": each robot follows its
centralized trajectory towards a goal a short distance (0.3 m) ahead on it,
modelled as a double integrator in (x, y, phi) with trapezoidal collocation,
the current state as an initial-condition constraint, a cost on the final
node's distance to the goal, velocity limits, and duality-based avoidance
(eq. 11) of the robot's bounding box against the obstacles, the load and the
other robots.  The first planned velocity, in the robot's frame, is the
command for the locomotion controller (here: the env action after dividing
by ``params.robot.action_scale``).

Formulation (``N`` intervals of ``dt``; node 0 is the current state)

* state ``X_k = (x, y, phi, vx, vy, omega)`` (world frame), input ``U_k = (ax, ay, alpha)``;
* ``X_0 = x_init``; ``p_{k+1} = p_k + dt/2 (v_k + v_{k+1})``, ``v_{k+1} = v_k + dt/2 (a_k + a_{k+1})``;
* ``|v . e_phi| <= v_sagittal_max``, ``|v . e_phi_perp| <= v_lateral_max`` (robot frame;
  node 1, whose velocity is the command, also in the current heading's frame),
  ``|omega| <= yaw_rate_max`` for k >= 1 (all from ``params.robot``); input boxes
  ``|a| <= accel_max``, ``|alpha| <= alpha_max``;
* cost ``w_goal |p_N - g|^2 + w_heading (1 - cos(phi_N - phi_g)) + w_v sum |v_k|^2
  + w_u sum |U_k|^2 + K sum eps^2`` (with ``slack_per_margin``, each ``eps`` scaled by its margin);
* ``traction_envelope`` (off by default; in closed loop it did not lower the contacts, docs/expert.md):
  ``|a_k| <= traction(|v_k|) / m`` at every node, the force-speed envelope of
  ``params.robot`` that caps the simulated drive (:meth:`cabletow_env.physics.World.command`): 1.17 m/s^2 at
  rest, 0.68 at 0.5 m/s.  Without it only ``accel_max`` (2 m/s^2) bounds the plan, and a robot at 0.5 m/s
  plans to stop in 0.25 s and 0.06 m where the drive needs 0.55 s and 0.15 m: ``scaling_gap``, 12 robots,
  seed 2, a slack robot backing towards the load at 0.49 m/s, 0.19 m from it, planned to stop short of it
  and hit it (5 robot-load contact events);
* avoidance in the *vertex form* of :mod:`baselines.duality` with the obstacle
  as the vertex set and the robot's box as the half-plane set:
  ``(A(phi) o_j - b(phi, p))^T lam >= d - eps`` for every obstacle vertex ``o_j``,
  ``||A^T lam|| <= 1``, ``lam, eps >= 0`` (so a polygon is padded to a fixed
  vertex count by repeating a vertex, which changes nothing).  With
  ``shared_duals`` (default) one ``lam`` per obstacle serves every node:
  the separating direction ``A(phi_k)^T lam`` still turns with the robot, and a
  feasible point certifies the clearance at every node (a sufficient
  condition, slightly conservative over the 0.6 s horizon), with a quarter of
  the dual variables; ``||A^T lam||`` does not depend on ``phi`` (A's rows are a
  rotated orthonormal frame), so its row is added once.
* the slack ``eps`` softens the margin.  With ``slack_per_node`` each node has its own
  ``eps`` (the dual ``lam`` stays shared).  This matters when a margin is already violated
  at node 1, which the robot cannot move out of (from rest ``dt^2/2`` x 1.17 m/s^2 = 6 mm):
  a teammate's swept box can cover the robot's current footprint.  One shared ``eps`` then
  has to absorb node 1's violation, so it relaxes every later node by as much, and the plan
  does not restore the distance.  With one ``eps`` per node only node 1 pays; the later
  nodes must still keep the distance or pay for their own violation.
* ``signed_distance``: ``||A^T lam|| = 1`` instead of ``<= 1``.  With ``<= 1``, ``lam = 0`` satisfies a
  margin row with ``eps = d`` whenever the boxes overlap, however deep: every overlapping position costs the
  same slack, nothing in the cost points out of the overlap, and a robot that a teammate's swept box covers
  stands still or moves on into it (``scaling_gap``, 9 robots, seed 1: two robots stayed in contact for
  0.65 s, 14 robot-robot contact events).  With a unit ``A^T lam`` the best margin is the signed distance
  along ``A^T lam``, negative inside, so the slack grows with the depth and its gradient points out.  A
  separated pair's optimum is the same (a positive margin is largest at unit norm).  The cold guess then
  puts a unit ``A^T lam`` towards each slot's centroid (0.5 on all four faces gives ``A^T lam = 0``, where
  the equality's gradient vanishes).
* ``moving_slots``: the load and the other robots enter at their present pose and velocity, and at node
  ``k`` the slot's vertices are moved on by ``k dt`` times its velocity (the velocity is an NLP parameter).
  Without it each is the box it sweeps over the whole horizon (:func:`swept_box`), held at every node: a
  teammate that follows at the robot's own speed then covers the robot's footprint, and with
  ``signed_distance`` the robot is pushed sideways out of a box it can never leave, into its other
  neighbours (``scaling_gap``, 12 robots, seed 0: 70 robot-robot contact events, against 0 with both).
  One ``lam`` per slot still serves every node: a feasible point certifies the clearance at each node from
  the slot's predicted pose there.
* ``slack_per_margin`` (off by default; in closed loop it did not lower the contacts, docs/expert.md): a
  slot's slack costs
  ``slack_penalty (eps d_robot / d_j)^2``, i.e. in fractions of its own margin ``d_j``: a robot-robot slack
  costs ``slack_penalty`` per m^2, a load slack (``d`` = 0.03 m) 11x as much per metre and an obstacle's
  (0.05 m) 4x.  When the margins cannot all be kept (a robot squeezed between the load and a teammate that
  comes on, expecting it to go on at its present speed), a plain ``eps^2`` spreads equal slacks in metres,
  which uses up the load's 0.03 m before a third of the 0.1 m to the teammate: ``scaling_gap``, 7 robots,
  seed 0 had a robot touch the load with 0.034 m of slack on both.  Per margin, the load keeps most of its
  margin and the teammate's larger margin gives way first (replayed solves of that episode).

The NLP is built once with CasADi SX and ``nlpsol('ipopt')``; everything that
changes per step (initial state, goal, obstacle vertices) is a parameter, and
each solve is warm-started from the previous solution.  Unused obstacle slots
hold a far-away dummy box.  A failed solve never raises: the previous command,
decayed by ``fallback_decay``, is returned and counted.

``python -m baselines.decentralized`` prints the per-solve time (median/max).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from baselines.central_config import typed_value
from baselines.duality import polygon_distance, separation_vertices
from baselines.nlp_compile import ipopt_solver
from baselines.perception import bounding_box
from baselines.solver_threads import single_threaded_blas

__all__ = ["DecentralizedConfig", "DecentralizedPlanner", "DecentralizedResult", "select_obstacles", "swept_box",
           "benchmark"]


@dataclass(frozen=True)
class DecentralizedConfig:
    horizon: int = 6  # intervals
    dt: float = 0.1  # s per interval
    lookahead: float = 0.3  # m: the goal's distance ahead of the robot on its centralized path
    w_goal: float = 20.0
    w_heading: float = 1.0
    w_velocity: float = 0.05
    w_input: float = 0.02
    slack_penalty: float = 1.0e4
    safety_distance: float = 0.05  # m, between the robot's box and obstacles
    load_distance: float = 0.03  # m, between the robot's box and the load
    robot_distance: float = 0.1  # m, between the robot's box and the other robots' (swept) boxes
    accel_max: float = 2.0  # m/s^2, per world axis (with traction_envelope the envelope binds first)
    traction_envelope: bool = False  # |a_k| <= params.robot.traction(|v_k|) / mass (see module docs; measured, not default)
    alpha_max: float = 10.0  # rad/s^2
    n_obstacles: int = 3  # environment obstacle slots (nearest)
    n_robots: int = 4  # other-robot slots (nearest; the expert uses min(this, n - 1))
    max_vertices: int = 8  # vertex slots per obstacle; larger polygons use their bounding box
    shared_duals: bool = True  # one lam per obstacle for the whole horizon (see module docs)
    slack_per_node: bool = True  # with shared_duals: one eps per obstacle and node (see module docs)
    obstacle_radius: float = 3.0  # m: obstacles farther than this from the robot are left out
    fallback_decay: float = 0.5
    max_iter: int = 60
    tol: float = 1.0e-4
    feasibility_tol: float = 1.0e-3  # a max-iterations iterate this feasible is used
    signed_distance: bool = True  # ||A^T lam|| = 1: the slack grows with a penetration (see module docs)
    moving_slots: bool = True  # the load and the robots at their predicted pose at each node (see module docs)
    slack_per_margin: bool = False  # a slack costs in fractions of its own margin (see module docs; measured, not default)
    jit: bool = True  # the NLP's functions as compiled C (baselines.nlp_compile; the same iterates to the last bit)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "DecentralizedConfig":
        d = dict(d or {})
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(allowed))
        if unknown:
            raise ValueError(f"unknown decentralized planner key(s) {unknown}; allowed: {', '.join(allowed)}")
        for f in fields(cls):  # the type of every given value (a string "no" is not false, 2.5 slots are not a count)
            if f.name in d:
                d[f.name] = typed_value(f"decentralized planner key {f.name}", f.type, d[f.name])
        cfg = cls(**d)
        if cfg.horizon < 2 or cfg.dt <= 0 or cfg.lookahead <= 0:
            raise ValueError("decentralized: horizon must be >= 2, dt > 0 and lookahead > 0")
        if cfg.n_obstacles < 0 or cfg.n_robots < 0 or cfg.max_vertices < 4:
            raise ValueError("decentralized: n_obstacles, n_robots >= 0 and max_vertices >= 4 required")
        return cfg


@dataclass
class DecentralizedResult:
    """One solve: the env action, the world-frame plan, and how it went."""

    action: np.ndarray  # (3,) float32 in [-1, 1]
    command: np.ndarray  # (3,) sagittal, lateral (m/s), yaw rate (rad/s)
    positions: np.ndarray  # (N+1, 2) planned robot positions
    success: bool
    status: str
    solve_time: float


def _dummy_box(center: np.ndarray, size: float = 0.2) -> np.ndarray:
    h = size / 2
    return np.asarray(center, float) + np.array([[h, -h], [h, h], [-h, h], [-h, -h]])


def _pad_vertices(poly: np.ndarray, k: int) -> np.ndarray:
    p = np.asarray(poly, dtype=float)
    if len(p) > k:
        p = bounding_box(p)
    if len(p) < k:
        p = np.vstack([p, np.repeat(p[-1:], k - len(p), axis=0)])
    return p


def swept_box(x: float, y: float, heading: float, vx: float, vy: float, length: float, width: float,
              duration: float) -> np.ndarray:
    """A box (4, 2), aligned with ``heading``, covering a robot's footprint over ``duration`` s at constant velocity.

    Other robots are obstacles that move: the decentralized planner avoids the region each
    neighbour sweeps over the planning horizon (a conservative box keeps the 4-vertex NLP).
    """
    c, s = math.cos(heading), math.sin(heading)
    vl, vt = (c * vx + s * vy) * duration, (-s * vx + c * vy) * duration  # travel in the robot's frame
    hl, hw = length / 2, width / 2
    lo = np.array([-hl + min(vl, 0.0), -hw + min(vt, 0.0)])
    hi = np.array([hl + max(vl, 0.0), hw + max(vt, 0.0)])
    local = np.array([[hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]], [lo[0], lo[1]]])
    return local @ np.array([[c, -s], [s, c]]).T + np.array([x, y])


def select_obstacles(position: np.ndarray, polygons: Sequence[np.ndarray], n: int, radius: float) -> list[np.ndarray]:
    """The ``n`` polygons nearest to ``position`` (exact point-polygon distance) within ``radius``."""
    return [np.asarray(polygons[i], float) for i in _nearest(position, polygons, n, radius)]


def _nearest(position: np.ndarray, polygons: Sequence[np.ndarray], n: int, radius: float) -> list[int]:
    """The indices of :func:`select_obstacles`'s polygons, nearest first."""
    if n <= 0 or not len(polygons):
        return []
    p = np.asarray(position, float).reshape(1, 2)
    d = [polygon_distance(p, np.asarray(q, float)) for q in polygons]
    return [int(i) for i in np.argsort(d) if d[i] <= radius][:n]


class DecentralizedPlanner:
    """One robot's planner (build one per robot; each keeps its own warm start)."""

    def __init__(self, params: Any, config: DecentralizedConfig | Mapping[str, Any] | None = None) -> None:
        self.params = params
        self.cfg = config if isinstance(config, DecentralizedConfig) else DecentralizedConfig.from_dict(config)
        rp = params.robot
        self.scale = np.array(rp.action_scale, dtype=float)
        self.n_slots = self.cfg.n_obstacles + 1 + self.cfg.n_robots  # env obstacles, load, robots
        # Two NLPs: 4 vertex slots (boxes: the load, robots, perceived and most scenario obstacles)
        # and max_vertices slots; padding a box to 8 slots duplicates constraint rows and costs
        # about 1.5x the solve time, so the smaller one is used whenever every slot is a box.
        self._built: dict[int, dict[str, Any]] = {}
        self._use(4)
        self.reset()

    # ------------------------------------------------------------ building

    _BUILT = ("solver", "lbg", "ubg", "lbx", "ubx", "nx", "ng", "N", "K", "P", "_iX", "_iU", "_iL", "_iE")

    def _use(self, K: int) -> None:
        """Switch to the NLP with K vertex slots per obstacle (built on first use)."""
        if getattr(self, "K", None) == K:
            return
        if K not in self._built:
            self._build(K)
            self._built[K] = {a: getattr(self, a) for a in self._BUILT}
        self.__dict__.update(self._built[K])

    def _build(self, K: int) -> None:
        cfg, rp = self.cfg, self.params.robot
        N, dt, P = cfg.horizon, cfg.dt, self.n_slots
        X = ca.SX.sym("X", 6, N + 1)
        U = ca.SX.sym("U", 3, N + 1)
        n_dual = P if cfg.shared_duals else P * N
        n_eps = P * N if (cfg.slack_per_node or not cfg.shared_duals) else P
        LAM = ca.SX.sym("lam", 4, n_dual)
        EPS = ca.SX.sym("eps", n_eps)
        x0 = ca.SX.sym("x0", 6)
        goal = ca.SX.sym("goal", 3)
        OB = ca.SX.sym("ob", 2 * K, P)  # column j: slot j's vertices (x1, y1, x2, y2, ...)
        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(LAM), EPS)
        p = ca.vertcat(x0, goal, ca.vec(OB))
        if cfg.moving_slots:
            VEL = ca.SX.sym("vel", 2, P)  # column j: slot j's velocity
            p = ca.vertcat(p, ca.vec(VEL))
        g, lbg, ubg = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            n = expr.shape[0]
            lbg.extend([lo] * n)
            ubg.extend([hi] * n)

        add(X[:, 0] - x0, 0.0, 0.0)
        for k in range(N):
            pk, vk, ak = X[:3, k], X[3:, k], U[:, k]
            pk1, vk1, ak1 = X[:3, k + 1], X[3:, k + 1], U[:, k + 1]
            add(pk1 - pk - dt / 2 * (vk + vk1), 0.0, 0.0)
            add(vk1 - vk - dt / 2 * (ak + ak1), 0.0, 0.0)
        if cfg.traction_envelope:  # the acceleration the drive's force cap allows at the node's speed
            for k in range(N + 1):
                # |a| <= traction(|v|) / m with smooth norms (sqrt(x^2 + d^2) - d, within d = 0.01 of |x|):
                # below the envelope's floor (0.96 m/s) it reads |a| + (f_stall / m v_free) |v| <= f_stall / m,
                # a convex set, where |a|^2 <= cap(|v|)^2 is not: from a cold start out of a 0.03 m overlap, with
                # slack_per_margin too, IPOPT needed 301 iterations with the squared form and 135 with this one
                # (33 without the envelope)
                na = ca.sqrt(U[0, k] ** 2 + U[1, k] ** 2 + 1e-4) - 1e-2
                speed = ca.sqrt(X[3, k] ** 2 + X[4, k] ** 2 + 1e-4) - 1e-2
                add(na - rp.traction(speed) / rp.mass, -ca.inf, 0.0)
        half = np.array([rp.length / 2, rp.width / 2, rp.length / 2, rp.width / 2])
        # each slot's margin: env obstacles, the load, the other robots
        dj = np.array([cfg.safety_distance] * cfg.n_obstacles + [cfg.load_distance]
                      + [cfg.robot_distance] * (P - cfg.n_obstacles - 1))
        cost = 0
        for k in range(1, N + 1):
            phi = X[2, k]
            c, s = ca.cos(phi), ca.sin(phi)
            vx, vy = X[3, k], X[4, k]
            add(c * vx + s * vy, -rp.v_sagittal_max, rp.v_sagittal_max)
            add(-s * vx + c * vy, -rp.v_lateral_max, rp.v_lateral_max)
            if k == 1:  # the command is executed in the current heading's frame: limit it there too
                c0, s0 = ca.cos(x0[2]), ca.sin(x0[2])
                add(c0 * vx + s0 * vy, -rp.v_sagittal_max, rp.v_sagittal_max)
                add(-s0 * vx + c0 * vy, -rp.v_lateral_max, rp.v_lateral_max)
            # robot box as half-planes: unit outward normals (world) and offsets
            A = ca.vertcat(ca.horzcat(c, s), ca.horzcat(-s, c), ca.horzcat(-c, -s), ca.horzcat(s, -c))
            b = ca.DM(half) + ca.mtimes(A, X[:2, k])
            for j in range(P):
                V = ca.reshape(OB[:, j], 2, K).T  # (K, 2)
                if cfg.moving_slots:  # where the slot will be at node k, at its present velocity
                    V = V + ca.repmat((k * dt * VEL[:, j]).T, K, 1)
                col = j if cfg.shared_duals else (k - 1) * P + j
                ecol = (k - 1) * P + j if n_eps > P else col
                rows = separation_vertices(V, A, b, LAM[:, col], EPS[ecol], float(dj[j]), signed=cfg.signed_distance)
                if cfg.shared_duals and k > 1:
                    # ||A(phi)^T lam|| does not depend on phi (A's rows are a rotated orthonormal
                    # frame), so the norm row is the same at every node: keep the margins only
                    rows = rows[:1]
                for expr, lo, hi in rows:
                    add(expr, lo, hi)
            cost += cfg.w_velocity * ca.sumsqr(X[3:5, k]) + cfg.w_velocity * X[5, k] ** 2
        cost += cfg.w_input * ca.sumsqr(U)
        cost += cfg.w_goal * ca.sumsqr(X[:2, N] - goal[:2])
        cost += cfg.w_heading * (1 - ca.cos(X[2, N] - goal[2]))
        if cfg.slack_per_margin:
            # eps_j d_robot / d_j: a robot-robot slack costs slack_penalty per m^2, the load's and an obstacle's
            # as much per fraction of their (smaller) margins
            scale = np.tile(cfg.robot_distance / dj, n_eps // P)  # EPS[(k-1) P + j], or EPS[j] for a shared one
            cost += cfg.slack_penalty * ca.sumsqr(EPS * ca.DM(scale))
        else:
            cost += cfg.slack_penalty * ca.sumsqr(EPS)
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": cfg.max_iter,
            "ipopt.tol": cfg.tol,
            "ipopt.acceptable_tol": 1e-3,
            "ipopt.acceptable_iter": 3,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
            "ipopt.mu_init": 1e-2,
        }
        single_threaded_blas()  # an episode must not depend on the BLAS threads (baselines.solver_threads)
        self.solver = ipopt_solver("decentralized", nlp, opts, jit=cfg.jit)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        nx = w.shape[0]
        lbx, ubx = -np.inf * np.ones(nx), np.inf * np.ones(nx)
        nX, nU, nL = 6 * (N + 1), 3 * (N + 1), 4 * n_dual
        self._iX, self._iU, self._iL = 0, nX, nX + nU
        self._iE = nX + nU + nL
        # yaw rate bound (nodes >= 1), input bounds, lam >= 0, eps >= 0
        for k in range(1, N + 1):
            lbx[6 * k + 5], ubx[6 * k + 5] = -rp.yaw_rate_max, rp.yaw_rate_max
        for k in range(N + 1):
            base = nX + 3 * k
            lbx[base:base + 2], ubx[base:base + 2] = -cfg.accel_max, cfg.accel_max
            lbx[base + 2], ubx[base + 2] = -cfg.alpha_max, cfg.alpha_max
        lbx[self._iL:] = 0.0
        self.lbx, self.ubx = lbx, ubx
        self.nx, self.ng = nx, len(lbg)
        self.N, self.K, self.P = N, K, P

    # ------------------------------------------------------------ solving

    def reset(self) -> None:
        self._x = None
        self._lam_x = None
        self._lam_g = None
        self.last_action = np.zeros(3, dtype=np.float32)
        self.n_solves = 0
        self.n_failed = 0
        self.n_cold_retries = 0
        self.solve_times: list[float] = []

    def _initial_guess(self, x0: np.ndarray, slots: Sequence[np.ndarray]) -> np.ndarray:
        w = np.zeros(self.nx)
        N = self.N
        for k in range(N + 1):
            st = x0.copy()
            st[:3] = x0[:3] + k * self.cfg.dt * x0[3:]
            w[6 * k:6 * k + 6] = st
        w[self._iL:self._iE] = 0.5
        if self.cfg.signed_distance:
            # a unit separating direction towards each slot's centroid (0.5 on all four faces has A^T lam = 0,
            # where the gradient of ||A^T lam||^2 = 1 vanishes)
            c, s = math.cos(x0[2]), math.sin(x0[2])
            L = np.zeros((len(slots), 4))
            for j, q in enumerate(slots):
                u = np.mean(np.asarray(q, float), axis=0) - x0[:2]
                u = u / max(float(np.hypot(*u)), 1e-9)
                a1, a2 = c * u[0] + s * u[1], -s * u[0] + c * u[1]  # in the robot frame: faces +x, +y, -x, -y
                L[j] = [max(a1, 0.0), max(a2, 0.0), max(-a1, 0.0), max(-a2, 0.0)]
            w[self._iL:self._iE] = np.tile(L.reshape(-1), 1 if self.cfg.shared_duals else self.N)  # column (k-1) P + j
        return w

    def slot_polygons(self, robot_xy: np.ndarray, obstacles: Sequence[np.ndarray], load_poly: np.ndarray | None,
                      other_robots: Sequence[np.ndarray], load_velocity: np.ndarray | None = None,
                      robot_velocities: Sequence[np.ndarray] | None = None) -> tuple[list[np.ndarray], np.ndarray]:
        """The P polygons (env obstacles, the load, other robots; dummies where missing) in slot order, and their
        velocities (P, 2): zero for obstacles, dummies and where none are given."""
        cfg = self.cfg
        far = np.asarray(robot_xy, float) + np.array([100.0, 100.0])
        env = select_obstacles(robot_xy, obstacles, cfg.n_obstacles, cfg.obstacle_radius)
        near = _nearest(robot_xy, other_robots, cfg.n_robots, cfg.obstacle_radius)
        rob = [np.asarray(other_robots[i], float) for i in near]
        slots = env + [_dummy_box(far)] * (cfg.n_obstacles - len(env))
        slots.append(np.asarray(load_poly, float) if load_poly is not None else _dummy_box(far))
        slots += rob + [_dummy_box(far)] * (cfg.n_robots - len(rob))
        vel = np.zeros((len(slots), 2))
        if load_velocity is not None and load_poly is not None:
            vel[cfg.n_obstacles] = load_velocity
        if robot_velocities is not None:
            for k, i in enumerate(near):
                vel[cfg.n_obstacles + 1 + k] = robot_velocities[i]
        return slots, vel

    def solve(self, state: np.ndarray, goal: np.ndarray, obstacles: Sequence[np.ndarray] = (),
              load_poly: np.ndarray | None = None, other_robots: Sequence[np.ndarray] = (),
              load_velocity: np.ndarray | None = None,
              robot_velocities: Sequence[np.ndarray] | None = None) -> DecentralizedResult:
        """Plan from ``state`` (x, y, phi, vx, vy, omega; world) to ``goal`` (x, y, phi). Never raises on solver failure.

        With ``moving_slots``, ``load_velocity`` (2,) and ``robot_velocities`` (one (2,) per other robot, world
        frame) move the load's and the robots' polygons on at each node; without it they are ignored."""
        x0 = np.asarray(state, dtype=float).reshape(6)
        goal = np.asarray(goal, dtype=float).reshape(3)
        slots, vel = self.slot_polygons(x0[:2], obstacles, load_poly, other_robots, load_velocity, robot_velocities)
        K = 4 if all(len(q) <= 4 for q in slots) else self.cfg.max_vertices
        if K != self.K:
            self._use(K)
            self._x = None  # the warm start belongs to the other NLP
        ob = np.stack([_pad_vertices(q, self.K).reshape(-1) for q in slots], axis=1)
        p = np.concatenate([x0, goal, ob.reshape(-1, order="F")]
                           + ([vel.reshape(-1)] if self.cfg.moving_slots else []))
        warm = self._x is not None
        t0 = time.perf_counter()
        ok, status, sol, w = self._run(x0, p, warm, slots)
        if not ok and warm:  # a warm start can stall; one retry from the cold guess
            self.n_cold_retries += 1
            ok, status, sol, w = self._run(x0, p, False, slots)
        dt_solve = time.perf_counter() - t0
        self.solve_times.append(dt_solve)
        self.n_solves += 1
        if not ok:
            self.n_failed += 1
            self._x = None
            action = (self.last_action * self.cfg.fallback_decay).astype(np.float32)
            self.last_action = action
            return DecentralizedResult(action, action * self.scale, np.repeat(x0[None, :2], self.N + 1, axis=0),
                                       False, status, dt_solve)
        self._x = w
        self._lam_x = np.asarray(sol["lam_x"]).ravel()
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        X = w[:6 * (self.N + 1)].reshape(self.N + 1, 6)
        v1, om1 = X[1, 3:5], X[1, 5]
        c, s = math.cos(x0[2]), math.sin(x0[2])
        cmd = np.array([c * v1[0] + s * v1[1], -s * v1[0] + c * v1[1], om1])
        action = np.clip(cmd / self.scale, -1.0, 1.0).astype(np.float32)
        self.last_action = action
        return DecentralizedResult(action, cmd, X[:, :2].copy(), True, status, dt_solve)

    def _run(self, x0: np.ndarray, p: np.ndarray, warm: bool,
             slots: Sequence[np.ndarray]) -> tuple[bool, str, Any, np.ndarray | None]:
        """One IPOPT call; (ok, status, solution, primal vector)."""
        if warm:
            x_init, lam_x, lam_g = self._x.copy(), self._lam_x, self._lam_g
            x_init[:6] = x0
        else:
            x_init, lam_x, lam_g = self._initial_guess(x0, slots), np.zeros(self.nx), np.zeros(self.ng)
        try:
            sol = self.solver(x0=x_init, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg,
                              lam_x0=lam_x, lam_g0=lam_g)
        except RuntimeError as e:  # CasADi raises on evaluation errors
            return False, f"error: {e}", None, None
        stats = self.solver.stats()
        status = str(stats.get("return_status", ""))
        w = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) or status in ("Solved_To_Acceptable_Level",)
        if not ok and status == "Maximum_Iterations_Exceeded":
            # an iterate that satisfies every constraint is a safe plan, if not the optimal one
            gv = np.asarray(sol["g"]).ravel()
            viol = max(float(np.max(self.lbg - gv, initial=0.0)), float(np.max(gv - self.ubg, initial=0.0)))
            ok = viol <= self.cfg.feasibility_tol
        ok = ok and bool(np.all(np.isfinite(w)))
        return ok, status, sol, w

    def planned_states(self) -> np.ndarray | None:
        """The last successful plan's states (N+1, 6), or None."""
        if self._x is None:
            return None
        return self._x[:6 * (self.N + 1)].reshape(self.N + 1, 6).copy()


def benchmark(steps: int = 200, seed: int = 0, overrides: Mapping[str, Any] | None = None) -> dict[str, float]:
    """Closed-loop timing (3-robot team slots): a robot (kinematic tracker) follows a line past boxes, the load, a robot.

    ``overrides``: :class:`DecentralizedConfig` fields to change (``n_robots`` is 2, as in a 3-robot team).
    """
    from cabletow_env.params import PhysicalParams

    params = PhysicalParams()
    planner = DecentralizedPlanner(params, DecentralizedConfig.from_dict({"n_robots": 2, **dict(overrides or {})}))
    rng = np.random.default_rng(seed)
    state = np.zeros(6)
    obstacles = [_dummy_box(np.array([2.0, 0.35]), 0.6), _dummy_box(np.array([4.0, -0.4]), 0.6),
                 _dummy_box(np.array([6.0, 1.5]), 1.0)]
    dt = params.policy_dt
    cpu: list[float] = []
    for _ in range(steps):
        goal = np.array([state[0] + planner.cfg.lookahead, 0.0, 0.0])
        load = _dummy_box(state[:2] + np.array([-1.25, 0.0]), 0.5)
        other = [_dummy_box(state[:2] + np.array([-1.25, 1.25]) + rng.normal(0, 0.05, 2), 0.4)]
        c0 = time.process_time()
        res = planner.solve(state, goal, obstacles, load, other)
        cpu.append(time.process_time() - c0)
        cmd = res.command
        c, s = math.cos(state[2]), math.sin(state[2])
        v = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]])
        state = np.array([state[0] + dt * v[0], state[1] + dt * v[1], state[2] + dt * cmd[2], v[0], v[1], cmd[2]])
    t = np.array(planner.solve_times)
    return {"median_ms": 1e3 * float(np.median(t)), "max_ms": 1e3 * float(t.max()),
            "cpu_median_ms": 1e3 * float(np.median(cpu)), "cpu_max_ms": 1e3 * float(np.max(cpu)),
            "p90_ms": 1e3 * float(np.percentile(t, 90)), "failures": planner.n_failed, "solves": planner.n_solves,
            "final_x": float(state[0])}


def _main(argv: list[str] | None = None) -> None:  # pragma: no cover - CLI entry point
    """``python -m baselines.decentralized [--set KEY=VALUE ...] [--rounds R]``: per-solve time; with ``--set``, the
    default and the changed config alternate in the same run, and the ratio of their medians is printed."""
    import argparse

    from baselines.bench_planner import _parse_overrides

    ap = argparse.ArgumentParser(description=_main.__doc__)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="DecentralizedConfig override (repeatable), e.g. --set slack_per_node=true")
    ap.add_argument("--rounds", type=int, default=3, help="benchmark runs per config (alternating)")
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args(argv)
    variants = {"default": {}}
    if args.overrides:
        variants[" ".join(args.overrides)] = _parse_overrides(args.overrides)
    medians: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(args.rounds):
        for name, ov in variants.items():
            r = benchmark(steps=args.steps, overrides=ov)
            medians[name].append(r["median_ms"])
            print(f"{name}: {r['solves']} solves, wall median {r['median_ms']:.2f} ms, "
                  f"p90 {r['p90_ms']:.2f} ms, max {r['max_ms']:.2f} ms; CPU median {r['cpu_median_ms']:.2f} ms, "
                  f"max {r['cpu_max_ms']:.2f} ms; failures {r['failures']}, final x {r['final_x']:.2f} m", flush=True)
    mid = {k: float(np.median(v)) for k, v in medians.items()}
    for name, m in mid.items():
        line = f"median of {args.rounds} run medians, {name}: {m:.2f} ms"
        if name != "default":
            line += f" ({m / mid['default']:.2f}x the default)"
        print(line)


if __name__ == "__main__":  # pragma: no cover
    _main()
