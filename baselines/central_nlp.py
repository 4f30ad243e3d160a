"""Problem (9) of the paper's centralized trajectory optimizer as one CasADi ``nlpsol`` for IPOPT (``CentralNLP``).

The planner that solves it for each mode and selects a plan is :class:`baselines.centralized.CentralizedPlanner`;
its settings (``CentralizedConfig``) and the plan record (``CentralPlan``) are in :mod:`baselines.central_config`.
This module also holds the geometry helpers: the robot-team polygon pieces (``team_shapes``), the neighbouring
robots (``neighbour_pairs``) and the fixed-size stand-in for an obstacle (``_fit_obstacle``, used by the planner).

Model and transcription (what IPOPT sees)
-----------------------------------------
*States.*  Per knot ``k`` the decision vector holds the load state
``(x_l, y_l, theta_l, vx_l, vy_l, omega_l)`` and, per robot, its position and
velocity ``(x_ri, y_ri, vx_ri, vy_ri)``; the virtual inputs ``u_i`` (2-D force)
and the tensions ``T_i``.  The paper's cable coordinates ``(theta_i, l_i)`` are
algebraic functions of these: ``l_i = ||r_ri - r_ai||`` with
``r_ai = r_l + R(theta_l) a_i``, ``e_ri = (r_ri - r_ai) / l_i``.  This is the
same configuration as eqs. (1)-(3) (robot positions are the forward kinematics
of ``(theta_i, l_i)``) but keeps the robots' dynamics linear (double
integrators ``m_r r_ri'' = u_i - T_i e_ri``) instead of nesting the
trigonometry of robot accelerations written in cable coordinates.  Measured
with an (untuned) prototype of the cable-coordinate variant (states
``theta_i, l_i`` and their rates, controls their second derivatives, ``u_i``
from the kinematics; taut mode = bounds on ``l_i``): on the same 6 replayed
scaling_gap snapshots x 8 modes (n = 3, cold starts) it needed 4940 IPOPT
iterations with 29 failed solves, against 988 and none for this formulation:
the traction limit couples every robot to the tensions through the load's
acceleration.  ``cable_angle``/``cable_length`` of a plan are computed from it.

*Cable angle convention* (``CableState``): ``theta_i`` is measured from the
attachment's outward direction ``alpha_i = atan2(a_i)`` in the load frame, so
``theta_i in [-90, 90] deg`` is the linear constraint
``(r_ri - r_ai) . R(theta_l) [cos alpha_i, sin alpha_i] >= 0``.

*Dynamics* (eqs. 1-3), collocated with the trapezoidal rule (9d)::

    m_l r_l''     = sum_i T_i e_ri + f            (f: ground friction, |f| <= F_c = mu_tan m_l g)
    I_l theta_l'' = sum_i (R a_i) x T_i e_ri + t_f  (|t_f| <= T_c = mu_tor m_l g)
    m_r r_ri''    = u_i - T_i e_ri

*Friction* (``friction="coulomb"``; the default is "smooth", see below): stick/slip is exact up to
``friction_comp``.  The load's velocities use a time-stepping scheme (Stewart-Trinkle / Anitescu-Potra):
over interval k the cable force is the trapezoid mean ``F_k+1/2`` and the friction ``f_k`` a decision
variable, with::

    v_k+1 = v_k + dt (F_k+1/2 + f_k) / m_l,      |f_k| <= F_c,
    v_k+1 = -gamma_k f_k / F_c,   gamma_k >= 0,   gamma_k (1 - |f_k|^2 / F_c^2) <= friction_comp

(and the same for the spin with ``t_f``, ``T_c``, ``gamma_w``).  Friction opposes the velocity at the END of
the interval, and the load slides (``gamma > 0``) only with the friction at its limit.  Hence: from rest a
pull ``|F| <= F_c`` leaves the load at rest (any ``v_k+1 != 0`` would need ``m |v_k+1| = dt (F.v^ - F_c) < 0``);
a pull above accelerates it at exactly ``(|F| - F_c) / m``; a load coasting with no pull stops within the
interval as Coulomb friction stops it.  The relaxation bounds creep by ``friction_comp r / (1 - r^2)`` at
``r = |F| / F_c`` (1e-4 m/s: 0.7 mm/s at 22.9 N on the heavy load's 24.5 N).  Positions stay trapezoidal.

From rest, a plan whose pull stays below friction is a flat stationary point (no motion whatever the
tensions), and the relaxed complementarity has another at ``f = 0`` (``v = -gamma f`` has no derivative in
``gamma``); from the static cold guess IPOPT stopped at once.  A cold start therefore begins at a towing guess
(``CentralizedPlanner._towing_guess``) and, should that not converge, starts again from the team at rest
(``_ColdRetrySolver``, ``CentralNLP.static_guess``); a mode whose previous plan never slides although its
robots could move the load starts cold, not warm (``CentralizedPlanner._stuck``).  The load's velocity at knot 0 is held at the
measured one (not the soft ``Q_init``): with the soft condition the 1 kg load pulled 4.8 N "started" at
0.46 m/s for a price of 21 and coasted on.  A mode that cannot move the load (below) fixes ``gamma = 0`` too.
Measurements and what is still missing: docs/expert.md.

``friction="smooth"`` instead writes ``f = -F_c v / sqrt(|v|^2 + eps_v^2)`` and ``t_f = -T_c tanh(omega /
eps_w)`` into the trapezoidal dynamics (``friction_eps_v`` 0.03 m/s, ``friction_eps_w`` 0.3 rad/s).  That
model has no stiction: a pull ``F < F_c`` creeps the load at ``eps_v F / sqrt(F_c^2 - F^2)`` (22.9 N on the
heavy load: 0.08 m/s), while the simulator's friction joint holds it still.  At narrow_gap seed 1 the team
held a side robot pulling 70 degrees off the motion for 45 s while every plan predicted 0.3-0.4 m of
progress.  (Judging each plan afterwards by a replay with exact friction did not help: from rest every
mode's plan leaned on creep while its tensions built up, so every mode scored alike.)  The smooth model is
still the default: the Coulomb one cost 4.4x its replan wall time (6.8x CPU) in ``bench planner --n 3`` and
still stops in stuck local minima (two taut cables from slack on the heavy load: no motion planned).

*Limits.*  (9b) robot speed ``|v_ri| <= v_sagittal_max``, ``theta_i`` in
[-90, 90] deg, ``l_i in [cable.min_length, cable.length]``; the load and the
robots stay inside the world bounds minus a margin.  (9c) the simulator drives
each robot through a joint whose TOTAL force is capped by the traction
envelope, so ``|u_i| <= RobotParams.traction(|v_ri|) + m_r * u_extra_accel``, the simulator's own
function ``f_stall * max(f_min_fraction, 1 - |v| / v_free)``
(``traction_envelope=False`` uses the constant ``f_stall``; ``u_extra_accel``
defaults to 0).  Tensions ``0 <= T_i <= tension_max`` (default ``2 f_stall``).

*Modes* (9e): slack ``T_i = 0, l_i <= l0``; taut ``T_i >= 0, l_i = l0``.  A mode
whose taut robots together pull less than the load's Coulomb friction
(``sum f_stall < mu_tan m_l g``) also fixes the load's velocity at zero: it
cannot move (the Coulomb model says so too; the bounds make that solve cheaper, and they keep the
smooth model honest).  The
mode only changes variable bounds (``T``) and constraint bounds (``l_i^2``),
so ONE built ``nlpsol`` serves every mode, cold and warm starts alike.  ``modes="complementarity"``
builds the paper's comparison baseline instead: every cable free, with the
Scholtes relaxation ``T_i (l0 - l_i) <= s`` and ``s`` driven down over a few
warm-started solves.

*Cost* (10): soft initial condition ``Q_init``, goal ``Q_goal`` on the load
pose at the last knot, ``Q_x`` on the velocities (positions are not penalised:
penalising absolute positions is meaningless in a world frame), ``R`` on
``u``, ``Q_t`` on ``T``, ``w_length (l0 - l_i)^2``, and ``K eps^2`` on the
collision slacks; ``w_progress`` (default 0, not in the paper) optionally
tracks the goal at every knot.

*Collision avoidance* (9f / 11), duality (``baselines.duality``): at every
knot, against each of at most ``max_obstacles`` convex obstacles nearest the
segment from the load to the local goal (within ``obstacle_radius``; unused
slots get far-away dummy boxes so the structure is fixed), for

* the load rectangle, in H-form (eq. 11 with ``nu``), clearance ``d_load``;
* the robot-team polygon in the *vertex form* (``duality.separation_vertices``:
  exact, and immune to a triangle flipping orientation), clearance ``d_team``
  (robots are points here, so ``d_team`` includes half a robot; it is a
  parameter of the NLP, see *Two clearances* below):
  n = 1: the segment load centre - robot; n = 2: triangle (load centre, r1, r2);
  n = 3: triangle (r1, r2, r3) as in the paper; n > 3 (not convex in general,
  Remark 1): a FAN TRIANGULATION (load centre, r_i, r_{i+1}) over consecutive
  robots in attachment-angle order, closing (r_n, r_1) when the attachments go
  all round the load (angular gap < 180 deg).

*Two clearances* (not in the paper): every replan first plans with the
PREFERRED team clearance ``d_team`` (0.6 m: half a robot's diagonal, 0.29 m, plus
0.3 m for the decentralized planners' tracking error).  Only when no mode then
keeps its collision slacks below ``relax_eps`` and brings the load at least
``min_progress`` closer to the local goal (or no mode succeeds) are all modes solved again with the MINIMUM clearance ``d_team_min``
(0.35 m), and that round's choice is used.  With the minimum alone, the
three-robot team passed ``narrow_gap`` with all cables taut and the side cables
swung forward, robots 0.1 m from the wall and close to each other (robot-robot
contacts in 3 of 5 seeds); with the preferred clearance alone, it
could not pass 1.6 m openings of ``random`` worlds.  With both, the team passes
the 2.2 m gap with a slack cable, as the paper's team does, and still squeezes
through narrow openings.  After a replan that needed the second round, the next
``relax_hold`` replans start with ``d_team_min`` (one round, not two): in the
2.4 m gap of ``scaling_gap`` a 12-robot team needed the second round at most
replans, which doubled their time.  ``d_team_min >= d_team`` switches the second round off.

Not in the paper: neighbouring robots (attachment-angle order) keep their
centres ``d_robot`` apart, since the simulated robots have a footprint
(without it, teams of 8+ robots bumped into each other in the benchmark).

Obstacles with more than ``max_obstacle_edges`` edges are replaced by their
smallest enclosing rectangle aligned with one of their edges (a conservative,
fixed-size stand-in); fewer edges are padded by repeating a face.

*Warm starts*: primal and dual solutions of the same mode from the previous
call, shifted by the elapsed time (interpolated between knots; the new tail knots moved on at
their velocity), with IPOPT's ``warm_start_init_point``; otherwise a cold
guess: the team at rest where it is (taut robots moved out to ``l0``) with
feasible duals from ``duality.initial_duals``.  A mode's own previous solution
is used only when its shifted first knot is within ``warm_max_mismatch`` (0.3) of the
current state: a plan the team did not follow is a worse start than the cold guess.
Runs of ``bench planner --n 3`` one after another: always warm 0.30-0.50 s (eps_v 0.1) and
0.51-0.54 s (eps_v 0.03); gated at 0.3, 0.21-0.27 s and 0.18-0.22 s (medians of 10 replans).

*Tautening* (not in the paper): (9e) holds a taut cable at ``l0`` over the whole horizon.  For a cable that
is slack now, the soft initial condition then "moves" the robot out to ``l0`` at knot 0 for a price
(``w_init_pos`` x the gap^2) instead of planning the move: a slack robot 0.2 m short made the all-taut mode
cost 40 more than the others, so the team kept towing the heavy load with two robots at 0.13 m/s
(narrow_gap seed 4).  Such a cable is held at ``l0`` from knot ``taut_knot(l0 - l_i)`` on and carries no
tension before it: no earlier than ``taut_from_knot`` (2, i.e. 0.6 s), and no earlier than its robot can take up
the slack, accelerating out and braking again at ``a = f_stall / m_r = 1.17 m/s^2``, i.e. ``2 sqrt((l0 - l_i) / a)``
(0.3 m of slack: 1.0 s, knot 4).  A fixed 0.6 s covers only 0.105 m of slack; with more, the plan could only meet
it by "moving" the robot at knot 0.

*Readiness* (not in the paper): the cost of (10) looks at the load only, so a slack robot has no reason to be
anywhere in particular.  Through and after the narrow gap the slack robot trails behind the load (narrow_gap
seed 0 without this term: cable 0.60-0.70 m long, pointing 65-100 deg back from its face, for 34 s); from there it
could only pull the load backwards, and a plan that swings it round to pull sees no gain within one horizon
(the swing takes most of the 3.3 s), so every replan kept it trailing while two robots towed the heavy load at
their 0.15 m/s (three would tow it at 0.5 m/s).  For each cable that is slack NOW
(in every mode alike, so the modes' warm starts stay consistent with what the team executes), the last knot
costs ``w_i (1 - e_i . u_i + 1 - l_i / l0)``: ``e_i`` the cable's direction, ``u_i`` its ready direction, half-way
between the goal direction ``g^`` and the attachment's outward normal ``n_i`` (45 deg off the motion for a side
robot: a direction the robot can reach round the outside of the load, and at straight back the term still has
a gradient, which ``1 - e_i . g^`` would not), and ``l_i / l0`` its length (a ready robot can pull without
tautening first).  ``w_i = w_ready a_i``, with ``a_i`` the best alignment with ``g^`` that the cable's half-plane
allows (1 for the front half, 0 for a cable that can only point away).  ``w_ready = 5`` pays for the swing: from
straight back to the ready direction the term gains 5 (1 + cos 45 deg) = 8.5, and the swing (about 2.4 m round
the load in one horizon, 0.7 m/s over 11 knots) costs ``w_vel`` 0.5 x 0.7^2 x 11 = 2.7 in velocity cost.  Taut
cables get no term: their direction is set by the pull.  The metric (12) does not include it.

*Selection* (12): metric ``||x_1 - x_init||^2_Qinit + ||x_N - x_goal||^2_Qgoal``
``+ K sum eps^2 + switch_penalty * (# cables whose mode differs from the previous best)``;
solves that failed are only chosen when nothing succeeded.  ``success`` is
True only when IPOPT converged AND an independent check of every bound and
constraint at the returned point passes within ``feasibility_tol``.

``CentralizedPlanner.plan`` never raises because IPOPT failed: status, success and n_failed say so.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import casadi as ca
import numpy as np

from cabletow_env.geometry import attachment_world, cable_length_angle
from cabletow_env.params import PhysicalParams

from .central_config import CentralizedConfig
from .duality import halfspaces_from_vertices, separation_hform, separation_vertices, signed_area
from .nlp_compile import ipopt_solver
from .parallel import CONVERGED
from .solver_threads import single_threaded_blas

__all__ = ["CentralNLP", "team_shapes", "neighbour_pairs"]


# ----------------------------------------------------------------------------- geometry helpers


def team_shapes(attachments: np.ndarray, kind: str = "fan") -> list[tuple[int, ...]]:
    """Vertex index lists of the robot-team polygon pieces; index -1 is the load centre, i >= 0 robot i.

    ``kind="hull"`` gives one piece, the convex hull of the load centre and every robot
    (the vertex form needs no ordering), for any n.
    """
    att = np.asarray(attachments, float)
    n = len(att)
    if kind == "hull" and n > 3:
        return [(-1, *range(n))]
    if n == 1:
        return [(-1, 0)]
    if n == 2:
        order = np.argsort(np.arctan2(att[:, 1], att[:, 0]))
        return [(-1, int(order[0]), int(order[1]))]
    if n == 3:
        order = np.argsort(np.arctan2(att[:, 1], att[:, 0]))
        return [tuple(int(o) for o in order)]
    ang = np.arctan2(att[:, 1], att[:, 0])
    order = [int(o) for o in np.argsort(ang)]
    shapes = [(-1, order[j], order[j + 1]) for j in range(n - 1)]
    gap = (ang[order[0]] + 2 * math.pi) - ang[order[-1]]
    if gap < math.pi - 1e-6:
        shapes.append((-1, order[-1], order[0]))
    return shapes


def neighbour_pairs(attachments: np.ndarray) -> list[tuple[int, int]]:
    """Robots next to each other in attachment-angle order (closing pair when they go all round)."""
    att = np.asarray(attachments, float)
    n = len(att)
    if n < 2:
        return []
    ang = np.arctan2(att[:, 1], att[:, 0])
    order = [int(o) for o in np.argsort(ang)]
    pairs = [(order[j], order[j + 1]) for j in range(n - 1)]
    if n >= 3 and (ang[order[0]] + 2 * math.pi) - ang[order[-1]] < math.pi - 1e-6:
        pairs.append((order[-1], order[0]))
    return pairs


def _fit_obstacle(V: np.ndarray, n_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with exactly n_edges rows for a convex polygon (pad by repetition or enclose).

    Clockwise vertex lists are accepted (reversed); non-convex ones raise ``ValueError``.
    """
    V = np.asarray(V, float)
    if signed_area(V) < 0:
        V = V[::-1]
    if len(V) > n_edges:
        # smallest enclosing rectangle aligned with one of the edges: conservative stand-in
        best = None
        for j in range(len(V)):
            e = V[(j + 1) % len(V)] - V[j]
            c, s = e / np.linalg.norm(e)
            R = np.array([[c, -s], [s, c]])
            loc = V @ R
            lo, hi = loc.min(0), loc.max(0)
            area = float(np.prod(hi - lo))
            if best is None or area < best[0]:
                rect = np.array([[hi[0], hi[1]], [lo[0], hi[1]], [lo[0], lo[1]], [hi[0], lo[1]]]) @ R.T
                best = (area, rect)
        V = best[1]
        if np.linalg.det(np.stack([V[1] - V[0], V[2] - V[1]])) < 0:
            V = V[::-1]
    A, b = halfspaces_from_vertices(V)
    k = len(b)
    if k < n_edges:
        A = np.vstack([A, np.repeat(A[-1:], n_edges - k, axis=0)])
        b = np.concatenate([b, np.repeat(b[-1:], n_edges - k)])
    return A, b


def _box(cx: float, cy: float, half: float) -> np.ndarray:
    return np.array([[cx + half, cy + half], [cx - half, cy + half], [cx - half, cy - half], [cx + half, cy - half]])


def _rot(th):
    c, s = ca.cos(th), ca.sin(th)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


# ----------------------------------------------------------------------------- the NLP


class CentralNLP:
    """Problem (9) for n robots as one CasADi ``nlpsol`` whose bounds select the mode.

    Layout: ``w`` is N knot blocks, each ``[state (6+4n), u (2n), T (n), duals]``;
    ``g`` is, per knot, the path rows, then (k < N-1) the trapezoidal rows.
    ``p = [x_init (6+4n), goal (3), w_goal_theta, A (M*E*2), b (M*E), readiness weights (n), ready directions
    (2n), s, d_team]``.
    """

    def __init__(self, params: PhysicalParams, cfg: CentralizedConfig, complementarity: bool = False):
        self.params, self.cfg, self.complementarity = params, cfg, complementarity
        n = self.n = params.n_robots
        N, M, E = cfg.horizon, cfg.max_obstacles, cfg.max_obstacle_edges
        self.N, self.M, self.E = N, M, E
        self.nx = 6 + 4 * n
        self.att = np.asarray(params.attachments, float)
        self.alpha = np.arctan2(self.att[:, 1], self.att[:, 0])
        self.shapes = team_shapes(self.att, cfg.team_polygon)
        self.neighbour_pairs = neighbour_pairs(self.att)
        S = len(self.shapes)
        self.n_dual_obs = (E + 4 + 1) + S * (E + 1)
        self.coulomb = cfg.friction == "coulomb"
        # per knot k < N-1, the friction of interval k: force (2), slide rate gamma (m/s), torque, spin rate gamma_w
        self.spin_coulomb = self.coulomb and cfg.friction_spin == "coulomb"
        self.n_fric = (5 if self.spin_coulomb else 3) if self.coulomb else 0
        self.fric0 = self.nx + 3 * n + M * self.n_dual_obs  # first friction column of a knot block
        self.nk = self.fric0 + self.n_fric
        self.nw = N * self.nk
        lp, rp, cp = params.load, params.robot, params.cable
        l0, lmin, g0 = cp.length, cp.min_length, params.g
        Fc, Tc = lp.mu_tan * lp.mass * g0, lp.mu_tor * lp.mass * g0  # Coulomb force (N) and torque (N m) limits

        w = ca.SX.sym("w", self.nw)
        npar = self.nx + 3 + 1 + M * E * 3 + 3 * n + 1 + 1
        p = ca.SX.sym("p", npar)
        self.npar = npar
        x_init = p[: self.nx]
        goal = p[self.nx: self.nx + 3]
        w_th = p[self.nx + 3]
        off = self.nx + 4
        A_all = ca.reshape(p[off: off + M * E * 2], M * E, 2)
        off += M * E * 2
        b_all = p[off: off + M * E]
        off += M * E
        w_ready = p[off: off + n]  # per-robot weights of the readiness term (see "Readiness")
        u_ready = ca.reshape(p[off + n: off + 3 * n], 2, n)  # per-robot ready directions (unit vectors, world)
        s_comp = p[off + 3 * n]
        d_team = p[off + 3 * n + 1]  # the team clearance of this solve (see "Two clearances")

        def blk(k):
            return w[k * self.nk: (k + 1) * self.nk]

        def unpack(k):
            z = blk(k)
            x = z[: self.nx]
            u = ca.reshape(z[self.nx: self.nx + 2 * n], 2, n)
            T = z[self.nx + 2 * n: self.nx + 3 * n]
            return z, x, u, T

        box_loc = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
        box_off = np.array([lp.width / 2, lp.height / 2, lp.width / 2, lp.height / 2])

        def kin(x):
            rl, th = x[0:2], x[2]
            R = _rot(th)
            robots = [x[6 + 4 * i: 8 + 4 * i] for i in range(n)]
            rvel = [x[8 + 4 * i: 10 + 4 * i] for i in range(n)]
            c, s = R[0, 0], R[1, 0]  # the nodes of R: a second cos/sin node would reorder the derivatives
            ra = [ca.vertcat(*attachment_world(rl[0], rl[1], c, s, *map(float, self.att[i]))) for i in range(n)]
            delta = [robots[i] - ra[i] for i in range(n)]
            l2 = [ca.sumsqr(dl) for dl in delta]
            return R, robots, rvel, ra, delta, l2

        def dyn(x, u, T):
            R, robots, rvel, ra, delta, l2 = kin(x)
            v_l, om = x[3:5], x[5]
            F = ca.SX.zeros(2)
            tau = 0
            racc = []
            for i in range(n):
                e = delta[i] / ca.sqrt(l2[i])
                F += T[i] * e
                arm = ra[i] - x[0:2]
                tau += T[i] * (arm[0] * e[1] - arm[1] * e[0])
                racc.append((u[:, i] - T[i] * e) / rp.mass)
            if self.coulomb:  # the ground friction enters per interval (see "Friction"), not per knot
                a_l, alpha = F / lp.mass, tau / lp.moment
                if not self.spin_coulomb:
                    alpha = (tau - Tc * ca.tanh(om / cfg.friction_eps_w)) / lp.moment
            else:
                fric = lp.mu_tan * lp.mass * g0 * v_l / ca.sqrt(ca.sumsqr(v_l) + cfg.friction_eps_v**2)
                a_l = (F - fric) / lp.mass
                alpha = (tau - lp.mu_tor * lp.mass * g0 * ca.tanh(om / cfg.friction_eps_w)) / lp.moment
            # order must match the state: [x, y, th, vx, vy, om, (px, py, vx, vy)_i]
            return ca.vertcat(v_l, om, a_l, alpha, *[ca.vertcat(rvel[i], racc[i]) for i in range(n)])

        def ready_deficit(x):
            # sum_i w_i (1 - e_i . u_i + 1 - l_i / l0) at this knot (see "Readiness"): e_i is cable i's direction,
            # l_i its length, u_i its ready direction
            _, _, _, _, delta, l2 = kin(x)
            out = 0
            for i in range(n):
                li = ca.sqrt(l2[i])
                out += w_ready[i] * (2.0 - ca.dot(delta[i], u_ready[:, i]) / li - li / l0)
            return out

        g_rows, lbg, ubg = [], [], []
        self.len_rows = np.zeros((N, n), dtype=int)  # g index of the l_i^2 rows (mode bounds)
        self.path_idx: list[list[int]] = []
        self.dyn_idx: list[list[int]] = []
        nrow = [0]

        def add(expr, lb, ub):
            expr = ca.vec(expr)
            m = expr.shape[0]
            g_rows.append(expr)
            lbg.extend(np.broadcast_to(np.asarray(lb, float), (m,)).tolist())
            ubg.extend(np.broadcast_to(np.asarray(ub, float), (m,)).tolist())
            idx = list(range(nrow[0], nrow[0] + m))
            nrow[0] += m
            return idx

        J = 0
        eps_terms = []
        Winit = np.concatenate([[cfg.w_init_pos] * 3, [cfg.w_init_vel] * 3,
                                np.tile([cfg.w_init_pos] * 2 + [cfg.w_init_vel] * 2, n)])
        vel_mask = np.concatenate([[0, 0, 0, 1, 1, 1], np.tile([0, 0, 1, 1], n)]).astype(float)
        fk = []
        for k in range(N):
            z, x, u, T = unpack(k)
            R, robots, rvel, ra, delta, l2 = kin(x)
            rows_k = []
            # cable length (mode bounds set per solve), angle, speed, traction
            for i in range(n):
                idx = add(l2[i], lmin**2, l0**2)
                self.len_rows[k, i] = idx[0]
                rows_k += idx
                nrm = ca.mtimes(R, ca.DM([math.cos(self.alpha[i]), math.sin(self.alpha[i])]))
                rows_k += add(ca.dot(delta[i], nrm), 0.0, ca.inf)
                rows_k += add(ca.sumsqr(rvel[i]), -ca.inf, rp.v_sagittal_max**2)
                if cfg.traction_envelope:
                    spd = ca.sqrt(ca.sumsqr(rvel[i]) + 1e-4)
                    cap = rp.traction(spd) + rp.mass * cfg.u_extra_accel  # the simulator's envelope
                    rows_k += add(ca.sumsqr(u[:, i]) - cap**2, -ca.inf, 0.0)
                    if rp.v_sagittal_max >= rp.v_free:  # else the speed bound already keeps cap > 0
                        rows_k += add(cap, 0.0, ca.inf)
                else:
                    cap = rp.f_stall + rp.mass * cfg.u_extra_accel
                    rows_k += add(ca.sumsqr(u[:, i]), -ca.inf, cap**2)
                if complementarity:
                    rows_k += add(T[i] * (l0 - ca.sqrt(l2[i])) - s_comp, -ca.inf, 0.0)
            # neighbouring robots keep apart (not in the paper: its robots are points; ours have a size)
            if cfg.d_robot > 0:
                for i, j in self.neighbour_pairs:
                    rows_k += add(ca.sumsqr(robots[i] - robots[j]), cfg.d_robot**2, ca.inf)
            # collision avoidance
            Gl, gl = ca.mtimes(ca.DM(box_loc), R.T), None
            gl = ca.DM(box_off) + ca.mtimes(Gl, x[0:2])
            verts = {-1: x[0:2]}
            for i in range(n):
                verts[i] = robots[i]
            dual0 = self.nx + 3 * n
            for m in range(M):
                A = A_all[m * E:(m + 1) * E, :]
                b = b_all[m * E:(m + 1) * E]
                o = dual0 + m * self.n_dual_obs
                lam, nu, eps = z[o:o + E], z[o + E:o + E + 4], z[o + E + 4]
                for expr, lb, ub in separation_hform(Gl, gl, A, b, lam, nu, eps, cfg.d_load):
                    rows_k += add(expr, lb, ub)
                eps_terms.append(eps)
                o += E + 5
                for sh in self.shapes:
                    lam, eps = z[o:o + E], z[o + E]
                    V = ca.horzcat(*[verts[j] for j in sh]).T
                    for expr, lb, ub in separation_vertices(V, A, b, lam, eps, d_team):
                        rows_k += add(expr, lb, ub)
                    eps_terms.append(eps)
                    o += E + 1
            self.path_idx.append(rows_k)
            # cost
            J += cfg.w_u * ca.sumsqr(u) + cfg.w_tension * ca.sumsqr(T)
            if k >= 1 and cfg.w_tension_rate > 0 and self.coulomb:
                J += cfg.w_tension_rate * ca.sumsqr(T - unpack(k - 1)[3])
            if k >= 1:
                J += cfg.w_vel * ca.sumsqr(vel_mask * x)
                for i in range(n):
                    J += cfg.w_length * (l0 - ca.sqrt(l2[i])) ** 2
            if cfg.w_progress > 0:
                J += cfg.w_progress * ca.sumsqr(x[0:2] - goal[0:2]) / N
            fk.append(dyn(x, u, T))
            if k == 0:
                J += ca.sumsqr(np.sqrt(Winit) * (x - x_init))
            if k == N - 1:
                J += cfg.w_goal_pos * ca.sumsqr(x[0:2] - goal[0:2]) + w_th * (x[2] - goal[2]) ** 2
                J += ready_deficit(x)
            if k >= 1:
                zp, xp, _, _ = unpack(k - 1)
                res = x - xp - cfg.dt / 2 * (fk[k - 1] + fk[k])
                if not self.coulomb:
                    self.dyn_idx.append(add(res, 0.0, 0.0))
                    continue
                # time-stepping Coulomb friction of interval k-1 (see "Friction"): the friction force f and
                # torque tf act over the interval and oppose the velocity at its END (maximum dissipation)
                fr = zp[self.fric0: self.fric0 + self.n_fric]
                f, gam = fr[0:2], fr[2]  # friction / F_c, slide rate (m/s)
                res = ca.vertcat(res[0:3], res[3:5] - cfg.dt * Fc * f / lp.mass, res[5:])
                if self.spin_coulomb:
                    tf, gam_w = fr[3], fr[4]  # friction torque / T_c, spin rate (rad/s)
                    res = ca.vertcat(res[0:5], res[5] - cfg.dt * Tc * tf / lp.moment, res[6:])
                rows = add(res, 0.0, 0.0)
                rows += add(x[3:5] + gam * f, 0.0, 0.0)  # v_k = -gamma f: sliding against the friction
                rows += add(ca.sumsqr(f), -ca.inf, 1.0)  # |friction| <= mu_tan m g (the circular cone)
                rows += add(gam * (1.0 - ca.sumsqr(f)), -ca.inf, cfg.friction_comp)  # slides only at the limit
                if self.spin_coulomb:
                    rows += add(x[5] + gam_w * tf, 0.0, 0.0)
                    rows += add(gam_w * (1.0 - tf**2), -ca.inf, cfg.friction_comp)
                self.dyn_idx.append(rows)
        eps_all = ca.vertcat(*eps_terms)
        J += cfg.w_slack * ca.sumsqr(eps_all)
        G = ca.vertcat(*g_rows)
        self.ng = G.shape[0]
        self.lbg0, self.ubg0 = np.array(lbg), np.array(ubg)

        # metric (12) pieces, evaluated outside the solver
        z0, x0, _, _ = unpack(0)
        zN, xN, _, _ = unpack(N - 1)
        metric = (ca.sumsqr(np.sqrt(Winit) * (x0 - x_init))
                  + cfg.w_goal_pos * ca.sumsqr(xN[0:2] - goal[0:2]) + w_th * (xN[2] - goal[2]) ** 2
                  + cfg.w_slack * ca.sumsqr(eps_all))
        self.eval_fn = ca.Function("eval", [w, p], [J, G, metric, eps_all])

        # variable bounds (mode-independent part)
        lbx = np.full((N, self.nk), -np.inf)
        ubx = np.full((N, self.nk), np.inf)
        lbx[:, 5], ubx[:, 5] = -cfg.omega_max, cfg.omega_max
        self.T_cols = np.arange(self.nx + 2 * n, self.nx + 3 * n)
        lbx[:, self.T_cols] = 0.0
        ubx[:, self.T_cols] = cfg.tension_max_factor * rp.f_stall
        self.dual_cols = np.arange(self.nx + 3 * n, self.fric0)
        lbx[:, self.dual_cols] = 0.0
        if self.coulomb:
            c = self.fric0
            lbx[:, c + 2] = 0.0  # gamma >= 0
            if self.spin_coulomb:
                lbx[:, c + 4] = 0.0  # gamma_w >= 0
                lbx[:, c + 3], ubx[:, c + 3] = -1.0, 1.0  # friction torque / its limit
            lbx[-1, c:c + self.n_fric], ubx[-1, c:c + self.n_fric] = 0.0, 0.0  # the last knot starts no interval
        self.lbx0, self.ubx0 = lbx, ubx

        nlp = {"x": w, "p": p, "f": J, "g": G}
        base = {
            "print_level": 0, "sb": "yes", "max_iter": int(cfg.max_iter), "max_cpu_time": float(cfg.max_cpu_time),
            "tol": float(cfg.tol), "acceptable_tol": float(cfg.acceptable_tol), "acceptable_iter": int(cfg.acceptable_iter),
            # an "acceptable" stop must still be feasible enough for the independent check
            "acceptable_constr_viol_tol": 0.5 * float(cfg.feasibility_tol),
            # Per-iteration cost (MUMPS factorizations dominate, ~2.4 ms per iteration for n = 3).  Measured on
            # 320 captured solves (n = 3, four scenarios; min CPU of 2 runs, iteration counts unchanged to within
            # 0.1 %): no MUMPS scaling / permuting scaling (the KKT system is already scaled by IPOPT) 3-13 % less
            # CPU (also n = 6: -13 %), fast_step_computation (no residual check of the step) another 7-8 %.
            "mumps_scaling": 0, "mumps_permuting_scaling": 0, "fast_step_computation": "yes",
        }
        # ONE solver for every mode and for cold and warm starts.  warm_start_init_point with a small
        # mu_init is used for cold starts too (zero multipliers, pushed off their bounds): on replayed
        # scaling_gap replans (n = 3, 6 snapshots x 8 modes) it needed 1549 IPOPT iterations against
        # 3167 for IPOPT's default start, 1727 with mu_init 1e-2 and 1834 with 1e-4.
        push = float(cfg.bound_push)
        ipopt = dict(base, warm_start_init_point="yes", warm_start_bound_push=push, warm_start_slack_bound_push=push,
                     warm_start_mult_bound_push=push, mu_init=float(cfg.mu_init))
        ipopt.update(cfg.ipopt)
        #: The IPOPT options every solve of this NLP uses (``max_iter`` is the limit that binds; see
        #: :class:`baselines.central_config.CentralizedConfig`'s ``max_cpu_time``).
        self.ipopt_options = dict(ipopt)
        opts = {"print_time": False, "error_on_fail": False}
        single_threaded_blas()  # an episode must not depend on the BLAS threads (baselines.solver_threads)
        self.solver = ipopt_solver("central", nlp, dict(opts, ipopt=ipopt), jit=cfg.jit)
        if self.coulomb:  # cold starts from the towing guess, then from rest (see "Friction")
            self.solver = _ColdRetrySolver(self, self.solver)

    def static_guess(self, w: np.ndarray) -> np.ndarray:
        """``w`` with the team and the load held at knot 0 (zero velocities, forces and tensions, not sliding)."""
        W = np.asarray(w, float).reshape(self.N, self.nk).copy()
        n = self.n
        pos_cols = [0, 1, 2] + [c for i in range(n) for c in (6 + 4 * i, 7 + 4 * i)]
        vel_cols = [3, 4, 5] + [c for i in range(n) for c in (8 + 4 * i, 9 + 4 * i)]
        W[:, pos_cols] = W[0, pos_cols]
        W[:, vel_cols] = 0.0
        W[:, self.nx: self.nx + 3 * n] = 0.0  # u and T
        if self.coulomb:
            W[:, self.fric0 + 2:] = 0.0  # gamma (and the spin's variables)
        return W.ravel()

    # --- bounds -------------------------------------------------------------------------------
    def taut_knot(self, slack: bool | float) -> int:
        """The first knot at which a cable may be taut (see "Tautening"): 0 for a cable taut now (``slack``
        False or 0), else ``taut_from_knot``, and for ``slack`` metres of slack no earlier than its robot can
        take them up: 2 sqrt(slack / a) with a = f_stall / m_r (accelerate out, then brake to the load's speed)."""
        if not slack:
            return 0
        k0 = self.cfg.taut_from_knot
        if isinstance(slack, (bool, np.bool_)):
            return k0
        rp = self.params.robot
        t = 2.0 * math.sqrt(float(slack) / (rp.f_stall / rp.mass))
        return int(min(self.N - 1, max(k0, math.ceil(t / self.cfg.dt - 1e-9))))

    def bounds(self, mode: Sequence[int] | None, world_bounds: Sequence[float] | None,
               slack_now: Sequence[bool] | None = None):
        """(lbx, ubx, lbg, ubg) for a mode (None = complementarity: every cable free).

        ``slack_now[i]``: cable i is slack at the start (True, or its slack ``l0 - l_i`` in metres).  A taut
        cable of the mode is then held at ``l0`` only from knot ``taut_knot(slack_now[i])`` on, and carries no
        tension before it (see "Tautening").
        """
        n, cp = self.n, self.params.cable
        lbx, ubx = self.lbx0.copy(), self.ubx0.copy()
        lbg, ubg = self.lbg0.copy(), self.ubg0.copy()
        if world_bounds is not None:
            xmin, ymin, xmax, ymax = (float(v) for v in world_bounds)
            mg = self.cfg.bounds_margin
            lp = self.params.load
            mg_load = max(mg, 0.5 * math.hypot(lp.width, lp.height) + 0.05)  # any heading keeps the corners in
            cols_x = [6 + 4 * i for i in range(n)]
            cols_y = [7 + 4 * i for i in range(n)]
            lbx[:, cols_x], ubx[:, cols_x] = xmin + mg, xmax - mg
            lbx[:, cols_y], ubx[:, cols_y] = ymin + mg, ymax - mg
            lbx[:, 0], ubx[:, 0] = xmin + mg_load, xmax - mg_load
            lbx[:, 1], ubx[:, 1] = ymin + mg_load, ymax - mg_load
        if mode is not None:
            for i, taut in enumerate(mode):
                if taut:
                    k0 = self.taut_knot(slack_now[i]) if slack_now is not None else 0
                    lbg[self.len_rows[k0:, i]] = cp.length**2
                    ubx[:k0, self.T_cols[i]] = 0.0
                else:
                    ubx[:, self.T_cols[i]] = 0.0
            rp, lp = self.params.robot, self.params.load
            if sum(mode) * rp.f_stall < lp.mu_tan * lp.mass * self.params.g:
                # the taut robots together cannot overcome the load's Coulomb friction: it stays put (stiction).
                # Without this the smoothed friction lets the model creep the load (a lone robot on the heavy
                # load at about 0.07 m/s), and a team at the narrow gap chose that mode over and over and stalled.
                k1 = 1 if self.coulomb else 0  # Coulomb: knot 0 holds the measured velocity (see CentralizedPlanner._task)
                lbx[k1:, 3:6] = 0.0
                ubx[k1:, 3:6] = 0.0
                if self.coulomb:  # stuck: no slide or spin rate either (else v = -gamma f leaves them degenerate)
                    c = self.fric0
                    ubx[:, c + 2] = 0.0
                    if self.spin_coulomb:
                        ubx[:, c + 4] = 0.0
        return lbx.ravel(), ubx.ravel(), lbg, ubg

    # --- parameters ---------------------------------------------------------------------------
    def params_vector(self, x_init: np.ndarray, goal: np.ndarray, w_theta: float,
                      A: np.ndarray, b: np.ndarray, s: float = 1.0, d_team: float | None = None) -> np.ndarray:
        """The parameters of one solve; the readiness weights are 0 (set them with ``with_ready``)."""
        d = self.cfg.d_team if d_team is None else float(d_team)
        ready = np.zeros(3 * self.n)
        ready[self.n::2] = 1.0  # unit directions (+x) for the unused weights
        return np.concatenate([x_init, goal, [w_theta], A.reshape(-1, order="F"), b.ravel(), ready, [s, d]])

    def with_ready(self, p: np.ndarray, weights: Sequence[float], directions: np.ndarray) -> np.ndarray:
        """``p`` with the readiness weights (n) and ready directions ((n, 2) unit vectors) set."""
        out = np.array(p, float, copy=True)
        n = self.n
        out[-2 - 3 * n: -2 - 2 * n] = np.asarray(weights, float).ravel()
        out[-2 - 2 * n: -2] = np.asarray(directions, float).reshape(n, 2).ravel()
        return out

    # --- shifting for warm starts ---------------------------------------------------------------
    def shift_primal(self, w: np.ndarray, k: float, extrapolate: bool = True) -> np.ndarray:
        """Knot blocks shifted k knots earlier; the new tail repeats the last knot moved on at its velocity.

        ``k`` may be fractional (a replan period that is not a multiple of dt): the blocks are then
        interpolated linearly between neighbouring knots.
        Measured on replayed scaling_gap replans (total IPOPT iterations, n = 3 / n = 6):
        moved on at the velocity 1074 / 548, plain repeat 1040 / 592 (one failure each),
        tail at rest with zero forces 2322 / 614.
        """
        W = np.asarray(w, float).reshape(self.N, self.nk)
        src = np.arange(self.N) + float(k)
        lo = np.minimum(np.floor(src).astype(int), self.N - 1)
        hi = np.minimum(lo + 1, self.N - 1)
        frac = np.clip(src - lo, 0.0, 1.0)[:, None]
        frac[lo == hi] = 0.0
        out = (1.0 - frac) * W[lo] + frac * W[hi]
        if extrapolate and k > 0:
            extra = np.maximum(src - (self.N - 1), 0) * self.cfg.dt
            pos = [0, 1, 2] + [c for i in range(self.n) for c in (6 + 4 * i, 7 + 4 * i)]
            vel = [3, 4, 5] + [c for i in range(self.n) for c in (8 + 4 * i, 9 + 4 * i)]
            out[:, pos] += extra[:, None] * out[:, vel]
        return out.ravel()

    def shift_dual_g(self, lam_g: np.ndarray, k: float) -> np.ndarray:
        """Constraint multipliers shifted k knots earlier (fractional k: the nearest knot)."""
        k = int(round(float(k)))
        out = lam_g.copy()
        P = np.array(self.path_idx)
        D = np.array(self.dyn_idx)
        src = np.minimum(np.arange(self.N) + k, self.N - 1)
        out[P.ravel()] = lam_g[P[src].ravel()]
        srcd = np.minimum(np.arange(self.N - 1) + k, self.N - 2)
        out[D.ravel()] = lam_g[D[srcd].ravel()]
        return out

    # --- unpacking -----------------------------------------------------------------------------
    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        n, N = self.n, self.N
        W = np.asarray(w, float).reshape(N, self.nk)
        X = W[:, : self.nx]
        load = X[:, 0:3]
        load_vel = X[:, 3:6]
        R = X[:, 6:].reshape(N, n, 4)
        robots, robot_vel = R[:, :, 0:2], R[:, :, 2:4]
        u = W[:, self.nx: self.nx + 2 * n].reshape(N, n, 2)
        T = W[:, self.T_cols]
        th = load[:, 2:3]
        ra = np.stack(attachment_world(load[:, 0:1], load[:, 1:2], np.cos(th), np.sin(th),
                                       self.att[None, :, 0], self.att[None, :, 1]), -1)
        d = robots - ra
        length, ang = cable_length_angle(d[..., 0], d[..., 1], th, self.alpha[None, :])
        out = {"state": X, "load": load, "load_vel": load_vel, "robots": robots, "robot_vel": robot_vel,
               "force": u, "tension": T, "cable_length": length, "cable_angle": ang, "attach": ra}
        if self.coulomb:  # ground friction of each interval (the last knot's is unused): N and N m
            lp, g0 = self.params.load, self.params.g
            out["friction"] = W[:, self.fric0:self.fric0 + 2] * lp.mu_tan * lp.mass * g0
            if self.spin_coulomb:
                out["friction_torque"] = W[:, self.fric0 + 3] * lp.mu_tor * lp.mass * g0
        return out

    def pack_state(self, load_pose, load_vel, robots, robot_vel) -> np.ndarray:
        x = np.zeros(self.nx)
        x[0:3], x[3:6] = load_pose, load_vel
        for i in range(self.n):
            x[6 + 4 * i: 8 + 4 * i] = robots[i]
            x[8 + 4 * i: 10 + 4 * i] = robot_vel[i]
        return x

    def violation(self, w, p, lbx, ubx, lbg, ubg) -> tuple[float, float, np.ndarray]:
        """(max violation of bounds and constraints, cost, metric) at w, computed independently of IPOPT."""
        J, G, metric, _ = self.eval_fn(w, p)
        G = np.asarray(G).ravel()
        viol = max(
            float(np.max(np.maximum(lbx - w, 0.0), initial=0.0)), float(np.max(np.maximum(w - ubx, 0.0), initial=0.0)),
            float(np.max(np.maximum(lbg - G, 0.0), initial=0.0)), float(np.max(np.maximum(G - ubg, 0.0), initial=0.0)),
        )
        return viol, float(J), float(metric)


class _ColdRetrySolver:
    """The Coulomb NLP's solver with the calling interface of a CasADi ``nlpsol`` (``solver(**args)``, ``stats()``).

    A warm start (``lam_x0`` given) is one solve.  A cold start begins at the towing guess
    (``CentralizedPlanner._towing_guess``); when that does not converge (a towing guess where the truth is a
    load at rest: 4.8 N on the nominal load's 4.905 N hit max_iter), it solves again from the team at rest
    (``CentralNLP.static_guess``).  ``stats()["iter_count"]`` sums both.
    """

    def __init__(self, nlp: "CentralNLP", solver: Any) -> None:
        self.nlp, self.exact, self._stats = nlp, solver, {}

    def stats(self) -> dict:
        return self._stats

    def __call__(self, x0, p, lbx, ubx, lbg, ubg, **warm):
        if warm:
            out = self.exact(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm)
            self._stats = dict(self.exact.stats())
            return out
        out = self.exact(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        self._stats = dict(self.exact.stats())
        iters = int(self._stats.get("iter_count", 0))
        if self._stats.get("return_status") not in CONVERGED:
            # the towing guess is a poor start where the truth is a load at rest: start from rest
            out = self.exact(x0=self.nlp.static_guess(x0), p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            self._stats = dict(self.exact.stats())
            iters += int(self._stats.get("iter_count", 0))
        self._stats["iter_count"] = iters
        return out
