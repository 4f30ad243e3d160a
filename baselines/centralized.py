"""The paper's centralized trajectory optimizer (Alg. 1, problem (9)) with CasADi + IPOPT: ``CentralizedPlanner``.

The planner solves problem (9) for every candidate mode (or a budget of modes), in parallel, and selects the
plan by metric (12).  Its parts live in

* :mod:`baselines.central_config`: ``CentralizedConfig`` (every setting) and ``CentralPlan`` (the plan record);
* :mod:`baselines.central_nlp`: ``CentralNLP`` (the CasADi NLP), the geometry helpers (``team_shapes``,
  ``neighbour_pairs``) and the design notes: the model and its transcription (what IPOPT sees), with the
  sections "Friction", "Two clearances", "Warm starts", "Tautening" and "Selection";
* :mod:`baselines.modes` (candidate modes, the selection) and :mod:`baselines.parallel` (the process pool).

Every public name of those first two modules is importable from here as well.
``plan`` never raises because IPOPT failed: status, success and n_failed say so.
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping, Sequence

import numpy as np

from cabletow_env.geometry import attachment_world, cable_length_angle, wrap_angle
from cabletow_env.params import PhysicalParams
from cabletow_env.snapshot import Snapshot

from . import modes as modes_mod
from .central_config import CentralizedConfig, CentralPlan
from .central_nlp import CentralNLP, _box, _fit_obstacle, neighbour_pairs, team_shapes
from .duality import initial_duals, polygon_distance
from .parallel import SolveTask, SolverPool, solve_task

__all__ = ["CentralizedConfig", "CentralizedPlanner", "CentralPlan", "CentralNLP", "team_shapes", "neighbour_pairs"]


class CentralizedPlanner:
    """Alg. 1: solve (9) for every mode (or a budget of modes), in parallel, and select by (12).

    One planner serves one team size (``params.n_robots``).  Use as a context
    manager or call :meth:`close` to stop the worker processes.
    """

    def __init__(self, params: PhysicalParams, config: CentralizedConfig | Mapping[str, Any] | None = None, seed: int = 0):
        if isinstance(config, Mapping):
            config = CentralizedConfig.from_dict(config)
        self.params = params
        self.cfg = config or CentralizedConfig()
        self.rng = np.random.default_rng(seed)
        self.n = params.n_robots
        self.nlp = CentralNLP(params, self.cfg, complementarity=(self.cfg.modes == "complementarity"))
        self._warm: dict[tuple[int, ...] | None, tuple[float, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._slots: list[np.ndarray | None] = [None] * self.cfg.max_obstacles
        self._last_mode: tuple[int, ...] | None = None
        self._last_iters: dict[tuple[int, ...], int] = {}
        self.n_relaxed = 0  # replans solved with d_team_min (second rounds and held ones)
        self._fixed_tension: np.ndarray | None = None  # set only inside solve_mode(tension=...)
        self._relax_left = 0  # replans still to start directly with d_team_min (relax_hold)
        self._pool: SolverPool | None = None
        #: why the process pool could not be started (then the modes are solved in this process), else None
        self.pool_error: str | None = None
        if self.cfg.parallel and self.cfg.workers > 1 and self.cfg.modes == "enumerate":
            # forked AFTER the solver is built: the children inherit it
            try:
                self._pool = SolverPool(self.nlp, self.cfg.workers)
            except (AssertionError, OSError, RuntimeError) as exc:  # e.g. inside a daemonic worker process
                self.pool_error = f"{type(exc).__name__}: {exc}"
                self._pool = None

    # context manager / cleanup
    def __enter__(self) -> "CentralizedPlanner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset(self, seed: int | None = None) -> None:
        """Forget the previous episode: warm starts, last mode, held clearance; reseed the mode sampler."""
        self._warm.clear()
        self._last_mode = None
        self._last_iters = {}
        self._relax_left = 0
        self._slots = [None] * self.cfg.max_obstacles
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def hold_min_clearance(self) -> None:
        """Start the next ``relax_hold`` replans directly with ``d_team_min`` (e.g. when the team is stuck)."""
        self._relax_left = max(self._relax_left, int(self.cfg.relax_hold))

    def close(self) -> None:
        pool, self._pool = getattr(self, "_pool", None), None
        if pool is not None:
            pool.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    # --- inputs ---------------------------------------------------------------------------------
    def _x_init(self, snap: Snapshot) -> np.ndarray:
        L = snap.load
        return self.nlp.pack_state([L.x, L.y, L.theta], [L.vx, L.vy, L.omega],
                                   [(r.x, r.y) for r in snap.robots], [(r.vx, r.vy) for r in snap.robots])

    def _obstacles(self, snap: Snapshot, goal: np.ndarray, obstacles: Sequence[np.ndarray]):
        """Fill the M obstacle slots: nearest to the load->goal segment, keeping last call's slots stable."""
        M, E = self.cfg.max_obstacles, self.cfg.max_obstacle_edges
        seg = np.array([[snap.load.x, snap.load.y], goal[:2]])
        cands = []
        for V in obstacles:
            V = np.asarray(V, float)
            if V.ndim != 2 or V.shape[1] != 2 or len(V) < 3:
                raise ValueError(f"obstacles must be (k, 2) vertex arrays with k >= 3, got shape {V.shape}")
            dist = polygon_distance(seg, V)
            if dist <= self.cfg.obstacle_radius:
                cands.append((dist, V))
        cands.sort(key=lambda c: c[0])
        chosen = [V for _, V in cands[:M]]
        slots: list[np.ndarray | None] = [None] * M
        rest = []
        for V in chosen:  # keep an obstacle in the slot it had (its duals warm-start there)
            for j, old in enumerate(self._slots):
                if old is not None and slots[j] is None and old.shape == V.shape and np.allclose(old, V, atol=0.05):
                    slots[j] = V
                    break
            else:
                rest.append(V)
        for V in rest:
            j = next(j for j, old in enumerate(slots) if old is None)
            slots[j] = V
        self._slots = slots
        A = np.zeros((M * E, 2))
        b = np.zeros(M * E)
        polys = []
        for j, V in enumerate(slots):
            if V is None:  # far-away dummy box keeps the structure fixed
                V = _box(snap.load.x + 100.0 + 10 * j, snap.load.y + 100.0, 0.5)
            Aj, bj = _fit_obstacle(V, E)
            A[j * E:(j + 1) * E], b[j * E:(j + 1) * E] = Aj, bj
            polys.append(V)
        return A, b, polys, sum(s is not None for s in slots)

    def _cold_guess(self, snap: Snapshot, goal: np.ndarray, mode, A, b) -> np.ndarray:
        """The team at rest where it is (taut robots moved out to l0), zero forces; feasible duals.

        A static guess is dynamically consistent (no force, no motion); measured: it
        needs 2-4x fewer IPOPT iterations than a team translated towards the goal.
        """
        nlp, cfg, n = self.nlp, self.cfg, self.n
        N, E, M = nlp.N, nlp.E, nlp.M
        l0, lmin = self.params.cable.length, self.params.cable.min_length
        L = snap.load
        pos, th = np.array([L.x, L.y]), L.theta
        c, s = math.cos(th), math.sin(th)
        Rm = np.array([[c, -s], [s, c]])
        robots = []
        for i, r in enumerate(snap.robots):
            ra = np.array(attachment_world(pos[0], pos[1], c, s, nlp.att[i, 0], nlp.att[i, 1]))
            d = np.array([r.x, r.y]) - ra
            li, ang = cable_length_angle(d[0], d[1], th, nlp.alpha[i])
            li = float(li)
            ang = float(np.clip(ang, -math.pi / 2 + 0.05, math.pi / 2 - 0.05))
            taut = mode is None or mode[i]
            li = l0 if taut else float(np.clip(li, lmin, l0 - 0.02))
            robots.append(ra + li * np.array([math.cos(th + nlp.alpha[i] + ang), math.sin(th + nlp.alpha[i] + ang)]))
        blk = np.zeros(nlp.nk)
        blk[: nlp.nx] = nlp.pack_state([pos[0], pos[1], th], [0.0, 0.0, 0.0], robots, [np.zeros(2)] * n)
        # duals: one separating obstacle face per pair
        Gl = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]) @ Rm.T
        lw, lh = self.params.load.width / 2, self.params.load.height / 2
        corners = np.array([[lw, lh], [-lw, lh], [-lw, -lh], [lw, -lh]]) @ Rm.T + pos
        verts = {-1: pos, **{i: robots[i] for i in range(n)}}
        o = nlp.nx + 3 * n
        for m in range(M):
            Am, bm = A[m * E:(m + 1) * E], b[m * E:(m + 1) * E]
            lam, nu, lb = initial_duals(Am, bm, corners, Gl)
            blk[o:o + E], blk[o + E:o + E + 4] = lam, nu
            blk[o + E + 4] = max(0.0, cfg.d_load - lb)
            o += E + 5
            for sh in nlp.shapes:
                lam, _, lb = initial_duals(Am, bm, np.array([verts[j] for j in sh]))
                blk[o:o + E] = lam
                blk[o + E] = max(0.0, cfg.d_team - lb)
                o += E + 1
        W = np.tile(blk, (N, 1))
        if nlp.coulomb:
            self._towing_guess(W, pos, goal, mode)
        return W.ravel()

    def _towing_guess(self, W: np.ndarray, pos: np.ndarray, goal: np.ndarray, mode) -> None:
        """Turn the static guess ``W`` (N, nk) into the team towing the load towards the goal (Coulomb model).

        From rest, every plan whose pull stays below friction is a flat stationary point of the Coulomb
        model (no motion, whatever the tensions): from the static guess IPOPT stopped there in 2 iterations
        for every mode at narrow_gap seed 0 (heavy load), and the expert chose the all-slack mode.  The guess:
        the load and the team move along the goal direction, speeding up over 3 knots to half the speed at
        which the mode's taut robots balance friction (n f_stall (1 - v / v_free) = F_c), the taut cables
        share F_c + m a, and the friction is at its limit against the motion.  A mode too weak to move the
        load keeps the static guess (friction at its limit against the goal, gamma = 0).
        """
        nlp, cfg = self.nlp, self.cfg
        N, c, n = nlp.N, nlp.fric0, self.n
        lp, rp, g0 = self.params.load, self.params.robot, self.params.g
        Fc = lp.mu_tan * lp.mass * g0
        d = goal[:2] - pos
        dist = float(np.hypot(*d))
        if dist < 1e-9:
            return
        dh = d / dist
        W[: N - 1, c:c + 2] = -dh
        taut = [i for i in range(n) if mode is None or mode[i]]
        if not taut or len(taut) * rp.f_stall <= Fc:
            return
        v_max = rp.v_free * (1.0 - Fc / (len(taut) * rp.f_stall))
        horizon = (N - 1) * cfg.dt
        v_nom = min(0.5 * v_max, rp.v_sagittal_max, dist / horizon)
        t = np.arange(N) * cfg.dt
        ramp = 3 * cfg.dt
        speed = v_nom * np.minimum(t / ramp, 1.0)
        dist_t = np.where(t < ramp, 0.5 * v_nom * t**2 / ramp, 0.5 * v_nom * ramp + v_nom * (t - ramp))
        acc = np.where(t < ramp, v_nom / ramp, 0.0)
        W[:, 0:2] = pos + dist_t[:, None] * dh
        W[:, 3:5] = speed[:, None] * dh
        for i in range(n):
            W[:, 6 + 4 * i: 8 + 4 * i] += dist_t[:, None] * dh
            W[:, 8 + 4 * i: 10 + 4 * i] = speed[:, None] * dh
        k0 = cfg.taut_from_knot
        for i in taut:
            T = (Fc + lp.mass * acc) / len(taut)
            T[:k0] = 0.0  # a cable that is slack now pulls only from taut_from_knot on
            W[:, nlp.T_cols[i]] = T
            W[:, nlp.nx + 2 * i: nlp.nx + 2 * i + 2] = (T + rp.mass * acc)[:, None] * dh
        W[: N - 1, c + 2] = speed[1:]

    # --- planning -------------------------------------------------------------------------------
    def plan(self, snap: Snapshot, local_goal: np.ndarray, obstacles: Sequence[np.ndarray],
             prev: CentralPlan | None = None, exclude: Sequence[Sequence[int]] = ()) -> CentralPlan:
        """Plan from ``snap`` to the load pose ``local_goal`` ((x, y) or (x, y, theta)) around ``obstacles``.

        Solves every candidate mode (``modes.candidate_modes``), or the
        complementarity problem, and returns the plan chosen by metric (12).
        ``prev`` (the caller's previous plan) sets the mode the switching
        penalty refers to; warm starts come from the planner's own memory.
        ``exclude``: modes not to solve this time (the expert's escape from a stall); when it would leave
        no candidate, the all-taut mode is solved.  Ignored by the complementarity planner.
        """
        ex = {tuple(int(v) for v in m) for m in exclude}
        if any(len(m) != self.n or any(v not in (0, 1) for v in m) for m in ex):
            raise ValueError(f"exclude must hold modes of {self.n} values each 0 or 1, got {sorted(ex)!r}")
        fixed = None
        if ex and self.cfg.modes == "enumerate":
            prev_mode = tuple(prev.mode) if prev is not None else self._last_mode
            cands = modes_mod.candidate_modes(self.n, prev_mode, self.cfg.enumerate_max_n, self.cfg.mode_budget,
                                              self.rng)
            fixed = [m for m in cands if m not in ex]
            if len(fixed) < len(cands) and self.n > self.cfg.enumerate_max_n:  # top the budget up with new modes
                for m in modes_mod.all_modes(self.n):  # all-taut first, then more taut cables before fewer
                    if len(fixed) >= len(cands):
                        break
                    if m not in ex and m not in fixed:
                        fixed.append(m)
            fixed = fixed or [(1,) * self.n]
        return self._run(snap, local_goal, obstacles, prev, fixed, escape=fixed is not None)

    def solve_mode(self, snap: Snapshot, local_goal: np.ndarray, obstacles: Sequence[np.ndarray],
                   mode: Sequence[int], tension: Sequence[float] | None = None) -> CentralPlan:
        """Solve problem (9) for ONE fixed mode (0 slack / 1 taut per cable); same record as :meth:`plan`.

        ``tension`` (N per cable, optional) fixes every taut cable's tension at every knot to that value,
        so that the model's response to a given pull can be checked (the robots still have to produce it).
        """
        if self.cfg.modes != "enumerate":
            raise ValueError("solve_mode needs modes='enumerate' (the complementarity planner has no fixed modes)")
        m = tuple(int(v) for v in mode)
        if len(m) != self.n or any(v not in (0, 1) for v in m):
            raise ValueError(f"mode must be {self.n} values each 0 (slack) or 1 (taut), got {tuple(mode)!r}")
        if tension is not None:
            T = np.asarray(tension, float).ravel()
            T_max = self.cfg.tension_max_factor * self.params.robot.f_stall
            if T.shape != (self.n,) or not np.all((T >= 0) & (T <= T_max)):
                raise ValueError(f"tension must be {self.n} values in [0, {T_max:g}] N, got {tuple(tension)!r}")
            self._fixed_tension = T
        try:
            return self._run(snap, local_goal, obstacles, None, [m])
        finally:
            self._fixed_tension = None

    def _run(self, snap, local_goal, obstacles, prev, fixed_modes, escape: bool = False) -> CentralPlan:
        t_start = time.perf_counter()
        if snap.n_robots != self.n:
            raise ValueError(f"snapshot has {snap.n_robots} robots, this planner was built for n_robots={self.n}")
        goal_in = np.asarray(local_goal, float).ravel()
        if goal_in.shape not in ((2,), (3,)) or not np.all(np.isfinite(goal_in)):
            raise ValueError(f"local_goal must be finite (x, y) or (x, y, theta), got {local_goal!r}")
        th_now = snap.load.theta
        if goal_in.shape == (3,):
            th_goal = th_now + wrap_angle(goal_in[2] - th_now)  # the nearest equivalent heading
            w_th = self.cfg.w_goal_theta
        else:
            th_goal, w_th = th_now, 0.0
        goal = np.array([goal_in[0], goal_in[1], th_goal])
        x_init = self._x_init(snap)
        A, b, _, n_real = self._obstacles(snap, goal, obstacles)
        nlp, cfg = self.nlp, self.cfg
        if prev is not None and len(prev.mode) != self.n:
            raise ValueError(f"prev plan has {len(prev.mode)} cables, this planner was built for n_robots={self.n}")
        prev_mode = tuple(prev.mode) if prev is not None else self._last_mode

        if cfg.modes == "complementarity":
            results = self._solve_complementarity(snap, goal, w_th, x_init, A, b)
            records = self._records(snap, results, prev_mode)
            best = modes_mod.select_best(records)
            n_solves = len(records)
        else:
            mode_list = fixed_modes or modes_mod.candidate_modes(self.n, prev_mode, cfg.enumerate_max_n,
                                                                  cfg.mode_budget, self.rng)
            normal = fixed_modes is None or escape  # a replan (not a solve_mode call)
            held = normal and self._relax_left > 0  # the last replans needed the minimum clearance
            if held:
                self._relax_left -= 1  # solve_mode calls (fixed modes) neither use nor spend the hold
            ready = self.ready_weights(snap, goal)
            p = nlp.with_ready(nlp.params_vector(x_init, goal, w_th, A, b, d_team=cfg.d_team_min if held else cfg.d_team),
                               *ready)
            records = self._records(snap, self._solve_modes(snap, goal, mode_list, p, A, b), prev_mode)
            best = modes_mod.select_best(records)
            n_solves = len(records)
            if held:
                self.n_relaxed += 1
            elif cfg.d_team_min < cfg.d_team and not self._progressed(best, x_init, goal):
                # the preferred clearance blocks the way: all modes again with the minimum one (warm from round 1)
                p = nlp.with_ready(nlp.params_vector(x_init, goal, w_th, A, b, d_team=cfg.d_team_min), *ready)
                records2 = self._records(snap, self._solve_modes(snap, goal, mode_list, p, A, b), prev_mode)
                best2 = modes_mod.select_best(records2)
                n_solves += len(records2)
                if best2["success"] or not best["success"]:
                    records, best = records2, best2
                    self.n_relaxed += 1
                    if normal:
                        self._relax_left = cfg.relax_hold
        out = best["out"]
        sol = nlp.unpack(out["x"])
        n_failed = sum(not r["success"] for r in records)
        d_used = float(best["out"]["p"][-1]) if "p" in best["out"] else cfg.d_team  # last entry of p: d_team
        if best["success"]:
            self._last_mode = best["mode"]
        status = best["status"] if best["success"] else f"failed: {best['status']} (violation {best['violation']:.2e})"
        plan = CentralPlan(
            t=np.arange(nlp.N) * cfg.dt, load=sol["load"], robots=sol["robots"], cable_angle=sol["cable_angle"],
            cable_length=sol["cable_length"], tension=sol["tension"], mode=best["mode"], metric=float(best["metric"]),
            metric12=float(best["metric12"]),
            cost=float(best["cost"]), solve_time=time.perf_counter() - t_start, success=bool(best["success"]),
            status=status, n_solves=n_solves, n_failed=n_failed, load_vel=sol["load_vel"],
            robot_vel=sol["robot_vel"], force=sol["force"], start_time=float(snap.time),
            per_mode=[{k: v for k, v in r.items() if k != "out"} for r in records], n_obstacles=int(n_real),
            d_team=d_used,
        )
        return plan

    def _solve_modes(self, snap, goal, mode_list, p, A, b) -> list:
        """(mode, solver output, p) per mode, solved in the pool when there is one."""
        nlp = self.nlp
        tasks = [self._task(snap, goal, m, p, A, b) for m in mode_list]
        if self._pool is not None and len(tasks) > 1:
            # cold starts first, then the longest by last replan's iterations: a better makespan on the workers.
            # Cold solves took 3-107 IPOPT iterations, warm ones 3-42 (n = 3, bench planner), so the cold ones
            # are the long and unpredictable ones.  The order changes no result: each solve is independent.
            order = sorted(range(len(tasks)), key=lambda j: (tasks[j].warm, -self._last_iters.get(tasks[j].mode, 0)))
            done = self._pool.map([tasks[j] for j in order])
            outs = [None] * len(tasks)
            for j, o in zip(order, done):
                outs[j] = o
        else:
            outs = [solve_task(nlp, t) for t in tasks]
        self._last_iters = {tuple(m): int(o["iters"]) for m, o in zip(mode_list, outs)}
        for o in outs:
            o["p"] = p
        return list(zip(mode_list, outs, [p] * len(outs)))

    def _records(self, snap, results, prev_mode) -> list[dict]:
        """Selection records of solved modes; keeps the warm starts of usable solutions."""
        cfg = self.cfg
        records = []
        for mode, out, p in results:
            ok = out["converged"] and out["violation"] <= cfg.feasibility_tol
            key = tuple(mode) if mode is not None else None
            if cfg.warm_start and out["violation"] <= 10 * cfg.feasibility_tol:
                self._warm[key] = (snap.time, out["x"], out["lam_x"], out["lam_g"])
            elif key in self._warm and not out["converged"]:
                self._warm.pop(key, None)  # do not warm-start from garbage next time
            eff_mode = mode if mode is not None else out["mode"]
            sw = modes_mod.switch_cost(eff_mode, prev_mode) * cfg.switch_penalty
            records.append({"mode": tuple(int(v) for v in eff_mode), "success": ok, "status": out["status"],
                            "iters": out["iters"], "time": out["time"], "cpu": out.get("cpu", 0.0),
                            "violation": out["violation"],
                            "cost": out["cost"], "metric": out["metric"] + sw, "metric12": out["metric"],
                            "out": out})
        return records

    def _progressed(self, best: dict, x_init: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the chosen plan keeps the clearances (collision slacks <= relax_eps) and brings the load
        min_progress closer to the goal (or half the way there)."""
        if not best["success"]:
            return False
        eps = np.asarray(self.nlp.eval_fn(best["out"]["x"], best["out"]["p"])[3], float)
        if eps.size and float(eps.max()) > self.cfg.relax_eps:
            return False
        end = self.nlp.unpack(best["out"]["x"])["load"][-1, :2]
        d0 = float(np.hypot(*(x_init[:2] - goal[:2])))
        d1 = float(np.hypot(*(end - goal[:2])))
        return d0 - d1 >= min(self.cfg.min_progress, 0.5 * d0)

    def _initial(self, snap, goal, key, A, b, mode):
        """Primal and dual starting point for a mode: the shifted previous solution, else a cold guess."""
        nlp, cfg = self.nlp, self.cfg
        if cfg.warm_start and key in self._warm:
            t_prev, w, lam_x, lam_g = self._warm[key]
            k = (snap.time - t_prev) / cfg.dt
            if cfg.warm_shift == "knot":
                k = float(round(k))
            if 0 <= k < nlp.N - 1:
                w = nlp.shift_primal(w, k)
                if np.max(np.abs(w[: nlp.nx] - self._x_init(snap))) <= cfg.warm_max_mismatch and not self._stuck(w, mode):
                    lam_x = nlp.shift_primal(lam_x, k, extrapolate=False)
                    lam_g = nlp.shift_dual_g(lam_g, k)
                    return w, lam_x, lam_g, True
        return self._cold_guess(snap, goal, mode, A, b), None, None, False

    def _stuck(self, w: np.ndarray, mode) -> bool:
        """A Coulomb solution in which the load never slides although the mode's robots could move it.  Warm
        starts from it stayed stuck (the 1 kg load warm-started from a 4.8 N plan did not accelerate under
        5.205 N), so such a mode starts cold, from the towing guess."""
        nlp = self.nlp
        if not nlp.coulomb or mode is None:
            return False
        lp, rp = self.params.load, self.params.robot
        if sum(mode) * rp.f_stall <= lp.mu_tan * lp.mass * self.params.g:
            return False
        W = np.asarray(w, float).reshape(nlp.N, nlp.nk)
        return float(W[:, nlp.fric0 + 2].max()) < 0.01  # m/s; the relaxation itself creeps up to s r / (1 - r^2)

    def ready_weights(self, snap: Snapshot, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weights (n) and ready directions ((n, 2), world) of the readiness term (see "Readiness" in
        baselines.central_nlp), the same for every mode.  A robot whose cable is taut now gets weight 0, a slack one
        ``w_ready a_i``, where ``a_i`` is the best alignment with the goal direction g^ that cable i's half-plane
        allows (theta_i in [-90, 90] deg around the attachment's outward normal n_i): 1 when n_i . g^ >= 0, else
        sqrt(1 - (n_i . g^)^2), 0 for a cable that can only point away.  Its ready direction bisects g^ and n_i."""
        n = self.n
        w, u = np.zeros(n), np.tile([1.0, 0.0], (n, 1))
        d = np.asarray(goal, float)[:2] - np.array([snap.load.x, snap.load.y])
        dist = float(np.hypot(*d))
        if not self.cfg.w_ready > 0 or dist < 1e-6:
            return w, u
        gh = d / dist
        for i in range(n):
            if snap.cables[i].taut:
                continue
            ang = snap.load.theta + self.nlp.alpha[i]
            ni = np.array([math.cos(ang), math.sin(ang)])
            c = float(ni @ gh)
            w[i] = self.cfg.w_ready * (1.0 if c >= 0 else math.sqrt(max(0.0, 1.0 - c * c)))
            h = gh + ni
            if float(np.hypot(*h)) > 1e-6:
                u[i] = h / np.hypot(*h)
        return w, u

    def _task(self, snap, goal, mode, p, A, b) -> SolveTask:
        l0 = self.params.cable.length
        lbx, ubx, lbg, ubg = self.nlp.bounds(mode, snap.bounds, [max(l0 - c.length, 1e-3) if not c.taut else 0.0
                                                                for c in snap.cables])
        lbx, ubx = lbx.reshape(self.nlp.N, -1), ubx.reshape(self.nlp.N, -1)
        if self.nlp.coulomb:
            # the load starts with its measured velocity (a hard condition, not the soft Q_init): with the soft
            # one a stuck load "started" at 0.46 m/s for a price of 21 and coasted towards the goal on a pull
            # just below friction.  Any initial velocity is feasible: friction stops a load at up to
            # dt mu_tan g = 1.47 m/s within one interval.
            v0 = self._x_init(snap)[3:6].copy()
            v0[2] = float(np.clip(v0[2], -self.cfg.omega_max, self.cfg.omega_max))
            lbx[0, 3:6] = ubx[0, 3:6] = v0
        if self._fixed_tension is not None:  # solve_mode(tension=...): taut cables pull exactly that much
            for i, taut in enumerate(mode):
                cols = self.nlp.T_cols[i]
                if taut:
                    live = ubx[:, cols] > 0  # knots where the mode lets the cable pull
                    lbx[live, cols] = ubx[live, cols] = self._fixed_tension[i]
        lbx, ubx = lbx.ravel(), ubx.ravel()
        w0, lam_x, lam_g, warm = self._initial(snap, goal, tuple(mode), A, b, mode)
        w0 = np.clip(w0, lbx, ubx)
        return SolveTask(mode=tuple(mode), w0=w0, lam_x0=lam_x, lam_g0=lam_g, p=p, lbx=lbx, ubx=ubx, lbg=lbg,
                         ubg=ubg, warm=warm)

    def _solve_complementarity(self, snap, goal, w_th, x_init, A, b):
        """Scholtes relaxation T_i (l0 - l_i) <= s, s driven down with warm-started solves."""
        nlp, cfg = self.nlp, self.cfg
        lbx, ubx, lbg, ubg = nlp.bounds(None, snap.bounds)
        w0, lam_x, lam_g, warm = self._initial(snap, goal, None, A, b, None)
        w0 = np.clip(w0, lbx, ubx)
        t0, c0 = time.perf_counter(), time.process_time()
        out, p = None, None
        iters, status = 0, "not run"
        for s in cfg.scholtes:
            p = nlp.params_vector(x_init, goal, w_th, A, b, s)
            task = SolveTask(mode=None, w0=w0, lam_x0=lam_x, lam_g0=lam_g, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg,
                             warm=warm)
            out = solve_task(nlp, task)
            iters += out["iters"]
            status = out["status"]
            w0, lam_x, lam_g, warm = out["x"], out["lam_x"], out["lam_g"], True
            if time.perf_counter() - t0 > cfg.complementarity_max_time:
                out["converged"] = False
                status = f"complementarity time cap {cfg.complementarity_max_time:.0f} s reached at s={s:g}"
                break
        out["iters"], out["status"], out["time"] = iters, status, time.perf_counter() - t0
        out["cpu"] = time.process_time() - c0
        T = nlp.unpack(out["x"])["tension"]
        out["mode"] = tuple(int(v) for v in (T.max(axis=0) > 1e-2))
        return [(None, out, p)]
