"""One policy step of ``B`` worlds as named stages over arrays ``[B, ...]``.

:class:`Worlds` holds the step-to-step state of ``B`` worlds that share a team (same ``n``, parameters,
config and observation layout) but each have their own pymunk space, scene and seed.  Its
:meth:`Worlds.step` runs the stages in this order:

1. **command** (:meth:`~Worlds.command`): actions ``[B, n, 3]`` -> control-body velocities in the world
   frame, yaw rates and traction caps ``[B, n]``.
2. **physics** (:meth:`~Worlds.physics`): the one Python loop over worlds: set the commands, run the
   substeps, read the body states, cable tensions, drive impulses and contact events of each world.
3. **readout** (:meth:`~Worlds.readout`): cable geometry, taut hysteresis, the cable-crossing and
   penetration queries (pymunk, only in the worlds that need them), team clearance, LiDAR.
4. **metrics** (:meth:`~Worlds.metrics_stage`): episode metrics, in place, in a :class:`BatchMetrics`.
5. **termination** (:meth:`~Worlds.termination`): blow-up, success, collision, time limit.
6. **reward** (:meth:`~Worlds.reward`): the shared team reward ``[B]``.
7. **observation** (:meth:`~Worlds.observe`): ``[B, n, D]`` float32.

:class:`cabletow_env.env.CableTowEnv` steps a ``Worlds`` of one world and
:class:`cabletow_env.batched.BatchedCableTowEnv` one of ``B``: there is one definition of the
physics readout, metrics, termination, reward and observation.  Every stage is elementwise across
worlds (reductions only run within one world), so a world gives bit-identical numbers whichever batch
it is stepped in (``tests/test_batched.py`` checks it against one-by-one ``parallel_env`` runs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .geometry import BatchClearance, attachment_world, cable_length_angle
from .lidar import BatchLidar
from .metrics import BatchMetrics
from .physics import COLLISION_KINDS, traction_caps

if TYPE_CHECKING:  # pragma: no cover
    from .env import CableTowEnv

__all__ = ["Worlds", "StepOutput", "state_vectors", "STATE_CLIP", "BLOWUP_NONE", "BLOWUP_NONFINITE", "BLOWUP_SPEED", "BLOWUP_PENETRATION"]

BLOWUP_NONE, BLOWUP_NONFINITE, BLOWUP_SPEED, BLOWUP_PENETRATION = 0, 1, 2, 3
#: the global state (``state_space``) is clipped to +- this
STATE_CLIP = 100.0
_KIND_INDEX = {k: i for i, k in enumerate(COLLISION_KINDS)}


def state_vectors(state: np.ndarray, length: np.ndarray, angle: np.ndarray, tension: np.ndarray, taut: np.ndarray,
                  l0: np.ndarray, goal: np.ndarray, steps: np.ndarray, max_cycles: np.ndarray) -> np.ndarray:
    """The global state (``CableTowEnv.state()``) of ``B`` worlds, float32 ``(B, 7 + 11 n + 3)``: the load, then each
    robot, as (x, y, cos, sin, vx, vy, omega); each cable (length / l0, angle, tension / 200, taut); the goal (x, y);
    the elapsed fraction of ``max_cycles``; clipped to +-100, non-finite values read as 0.

    Arguments are the :class:`Worlds` arrays: body states (B, n+1, 6), cable length, angle, tension and taut flag
    (B, n), cable rest length (B,), goal (B, 2), steps and step limit (B,)."""
    from .observation import TENSION_MAX

    B = state.shape[0]
    st = np.nan_to_num(state)
    rows = np.stack((st[..., 0], st[..., 1], np.cos(st[..., 2]), np.sin(st[..., 2]), st[..., 3], st[..., 4],
                     st[..., 5]), axis=-1)
    cab = np.stack((length / l0[:, None], angle, np.nan_to_num(tension) / TENSION_MAX, taut.astype(float)), axis=-1)
    v = np.concatenate([rows.reshape(B, -1), cab.reshape(B, -1), goal, (steps / max_cycles)[:, None]], axis=1)
    return np.clip(v, -STATE_CLIP, STATE_CLIP).astype(np.float32)


@dataclass
class StepOutput:
    """What one step of ``B`` worlds returns (all arrays have the worlds first)."""

    obs: np.ndarray          # (B, n, D) float32
    reward: np.ndarray       # (B,) float64, the team reward
    terminated: np.ndarray   # (B,) bool
    truncated: np.ndarray    # (B,) bool
    collided: np.ndarray     # (B, n) bool: robot i was in a contact that began in this step
    end_reason: np.ndarray   # (B,) object: the episode's end reason where it ended, else "running"


class Worlds:
    """The step-to-step state of ``B`` worlds (see the module docstring), built from reset envs."""

    def __init__(self, envs: Sequence["CableTowEnv"], metrics: BatchMetrics | None = None):
        first = envs[0]
        self.B, self.n = len(envs), first.n
        self.params, self.config, self.layout = first.params, first.config, first.layout
        self.max_cycles = np.zeros(len(envs), dtype=np.int64)
        self.scale = np.asarray(first._scale, dtype=float)
        self.l0 = np.zeros(len(envs))  # cable length per world (domain randomization may vary it)
        self.body_radius = first._body_radius
        B, n = self.B, self.n
        self.worlds = [None] * B
        self.state = np.zeros((B, n + 1, 6))
        self.att = np.zeros((B, n, 2))
        self.length = np.zeros((B, n))
        self.angle = np.zeros((B, n))
        self.tension = np.zeros((B, n))
        self.taut = np.zeros((B, n), dtype=bool)
        self.crossing = np.zeros((B, n), dtype=bool)
        # contacts in progress at the end of the step: [:, 0] the load on an obstacle, [:, 1 + i] robot i
        # touching anything (the worlds' begin/separate counts, :attr:`cabletow_env.physics.World.touch`)
        self.touching = np.zeros((B, n + 1), dtype=bool)
        self.dist = np.zeros(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self.goal = np.zeros((B, 2))
        self.goal_tol = np.zeros(B)
        self.lidar_on = first._lidar is not None
        self.lidar_ranges = np.zeros((B, n, first._lidar.rays)) if self.lidar_on else None
        if metrics is not None and metrics.B != B:
            raise ValueError(f"metrics hold {metrics.B} worlds, expected {B}")
        self.metrics = metrics if metrics is not None else BatchMetrics(B, n)
        self.lidar = BatchLidar([e._lidar for e in envs]) if self.lidar_on else None
        self.clearance = BatchClearance([e._clearance for e in envs])
        self._events: list[list] = [[] for _ in range(B)]
        self._no_pen = np.full(B, np.nan)  # penetration not read (read-only; copied before a write)
        self._running = np.full(B, "running", dtype=object)
        self.impulse = np.zeros(B)
        for b, env in enumerate(envs):
            self.load_env(b, env, rescene=False)

    # ---------------------------------------------------------------- bookkeeping
    def load_env(self, b: int, env: "CableTowEnv", rescene: bool = True) -> None:
        """World ``b`` := the state of ``env`` right after its ``reset()`` (its world, scene, flags, metrics)."""
        if env.n != self.n:
            raise ValueError(f"world {b}: n_robots={env.n}, the batch has {self.n}")
        self.worlds[b] = env.world
        self.state[b] = env._state
        self.att[b], self.length[b], self.angle[b] = env._geom
        self.tension[b] = env.world.tension
        self.taut[b] = env._taut
        self.crossing[b] = env._crossing
        self.touching[b] = env.world.touch > 0
        self.dist[b] = env._dist
        self.steps[b] = env._steps
        self.goal[b] = env._goal
        self.goal_tol[b] = env.scenario.goal_tolerance
        self.l0[b] = env.params.cable.length
        self.max_cycles[b] = env.max_cycles
        if self.lidar_on:
            self.lidar_ranges[b] = env._lidar_ranges
            if rescene:
                self.lidar.set_world(b, env._lidar)
        if rescene:
            self.clearance.set_world(b, env._clearance)
        if env.metrics is not self.metrics:
            self.metrics.copy_row(b, env.metrics, 0)

    def store(self, b: int, env: "CableTowEnv") -> None:
        """Write world ``b``'s current state into ``env`` (its world), so ``env.snapshot()`` describes it now."""
        env._state, env._geom = self.state[b].copy(), (self.att[b].copy(), self.length[b].copy(), self.angle[b].copy())
        env._taut, env._crossing, env._steps = self.taut[b].copy(), self.crossing[b].copy(), int(self.steps[b])
        env._dist = float(self.dist[b])
        if self.lidar_on:
            env._lidar_ranges = self.lidar_ranges[b].copy()

    # ---------------------------------------------------------------- stages
    def command(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Actions (B, n, 3) in [-1, 1] -> world-frame velocity targets vx, vy, yaw rates, traction caps (B, n)."""
        cmd = a * self.scale
        th = self.state[:, 1:, 2]
        c, s = np.cos(th), np.sin(th)
        vx = c * cmd[..., 0] - s * cmd[..., 1]
        vy = s * cmd[..., 0] + c * cmd[..., 1]
        speeds = np.hypot(self.state[:, 1:, 3], self.state[:, 1:, 4])
        return vx, vy, cmd[..., 2], traction_caps(self.params.robot, speeds)

    def physics(self, vx: np.ndarray, vy: np.ndarray, w: np.ndarray, caps: np.ndarray) -> None:
        """The loop over worlds: command, substeps, readout of body states, tensions, impulses, events."""
        substeps = self.params.substeps
        vx, vy, w, caps = vx.tolist(), vy.tolist(), w.tolist(), caps.tolist()
        for b, world in enumerate(self.worlds):
            world.set_commands(vx[b], vy[b], w[b], caps[b])
            world.step(substeps)
            self.state[b] = world.body_state()
            self.tension[b] = world.tension
            self.impulse[b] = world.drive_impulse_sum()
            self._events[b] = world.step_events
            self.touching[b] = world.touch > 0

    def readout(self) -> None:
        """Cable geometry, taut flags, crossings, clearance and LiDAR from the new body states."""
        st, m, l0 = self.state, self.metrics, self.l0[:, None]
        lth = st[:, 0, 2]
        a = self.worlds[0].attachments
        self.att = np.stack(attachment_world(st[:, 0, 0:1], st[:, 0, 1:2], np.cos(lth)[:, None], np.sin(lth)[:, None],
                                             a[:, 0], a[:, 1]), axis=-1)
        d = st[:, 1:, :2] - self.att
        self.length, self.angle = cable_length_angle(d[..., 0], d[..., 1], lth[:, None], self.worlds[0]._att_alpha)
        cab = self.config["cables"]
        taut = np.where(self.taut, self.length >= cab["slack_off"] * l0, self.length >= cab["taut_on"] * l0)
        self._switches = np.count_nonzero(taut != self.taut, axis=1)
        self.taut = taut
        cl = self.clearance
        if cl.has_obstacles.any():  # worlds without obstacles keep their (all False) crossing flags
            # obstacles whose circumscribed circle is farther than a cable from a robot are skipped
            near = cl.centre_gaps(st[:, :, :2]).min(axis=2)  # (B, n+1)
            cand = (near[:, 1:] < l0 + 1e-6) & cl.has_obstacles[:, None]
            crossing = np.where(cl.has_obstacles[:, None], False, self.crossing)
            any_cand = cand.any(axis=1)
            if any_cand.any():
                for b in np.flatnonzero(any_cand).tolist():
                    crossing[b] = self.worlds[b].cable_crossings(self.att[b], st[b, 1:, :2], cand[b])
            self._new_crossings = np.count_nonzero(crossing & ~self.crossing, axis=1)
            self.crossing = crossing
            need = cl.has_obstacles & ((near - self.body_radius).min(axis=1) < m.min_clearance)
            if need.any():
                idx = np.flatnonzero(need)
                d = cl.team(st, idx)
                mc = m.min_clearance[idx]
                m.min_clearance[idx] = np.where(d < mc, d, mc)
        else:
            self._new_crossings = 0
        if self.lidar_on:
            self.lidar_ranges = self.lidar.scan(st)

    def metrics_stage(self, prev_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accumulate the episode metrics; returns the contact events per world (B,) and collided robots (B, n)."""
        m, st = self.metrics, self.state
        m.steps[:] = self.steps
        m.time[:] = self.steps * self.params.policy_dt
        m.switches += self._switches
        m.cable_crossings += self._new_crossings
        m.contact_time += self.touching.any(axis=1) * self.params.policy_dt
        m.max_overstretch[:] = np.fmax(m.max_overstretch, self.length.max(axis=1) - self.l0)
        m.max_tension[:] = np.fmax(m.max_tension, self.tension.max(axis=1))
        m.path_length += np.hypot(st[:, 0, 0] - prev_xy[:, 0], st[:, 0, 1] - prev_xy[:, 1])
        m.effort += self.impulse / self.worlds[0].dt * self.params.policy_dt
        n_events = np.zeros(self.B, dtype=np.int64)
        collided = np.zeros((self.B, self.n), dtype=bool)
        for b, events in enumerate(self._events):
            if events:
                n_events[b] = len(events)
                for kind, i in events:
                    m.collisions[b, _KIND_INDEX[kind]] += 1
                    if i >= 0:
                        collided[b, i] = True
        return n_events, collided

    def termination(self, n_events: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Blow-up code (B,) int (``BLOWUP_*``), penetration read (B,) (NaN where not read), distance of the
        load to the goal (B,) and success (B,) bool.

        Penetration is read when a contact began in the step and every 5th step otherwise (a batch read of
        all arbiters; deep penetrations build up over several steps, so this does not miss them)."""
        term = self.config["termination"]
        st = self.state
        dist = np.hypot(st[:, 0, 0] - self.goal[:, 0], st[:, 0, 1] - self.goal[:, 1])
        code = np.zeros(self.B, dtype=np.int64)
        flat = st.reshape(self.B, -1)
        # one test over all worlds first (the common case: none blew up), the per-world test only if needed
        speed = np.abs(st[:, :, 3:5]).reshape(self.B, -1)
        if not (np.isfinite(flat).all() and speed.max() <= term["max_speed"]):
            nonfinite = ~np.isfinite(flat).all(axis=1)
            with np.errstate(invalid="ignore"):
                fast = ~nonfinite & (speed.max(axis=1) > term["max_speed"])
            code[nonfinite] = BLOWUP_NONFINITE
            code[fast] = BLOWUP_SPEED
        pen = self._no_pen
        read = (code == BLOWUP_NONE) & ((n_events > 0) | (self.steps % 5 == 0))
        if read.any():
            pen = pen.copy()
            for b in np.flatnonzero(read).tolist():
                pen[b] = self.worlds[b].max_penetration()
            code[read & (pen > term["max_penetration"])] = BLOWUP_PENETRATION
        success = (code == BLOWUP_NONE) & (dist <= self.goal_tol)
        return code, pen, dist, success

    def reward(self, a: np.ndarray, code: np.ndarray, dist: np.ndarray, success: np.ndarray,
               n_events: np.ndarray) -> np.ndarray:
        """Team reward (B,): progress + success bonus - effort - time - contacts (weights in ``reward``)."""
        rw = self.config["reward"]
        r = np.where(code == BLOWUP_NONE, rw["progress"] * (self.dist - dist), 0.0)
        r = r - (rw["effort"] * (a * a).reshape(self.B, -1).sum(axis=1) / (a.shape[1] * a.shape[2])
                 + rw["time"] + rw["collision"] * n_events)
        return np.where(success, r + rw["success"], r)

    def state_vectors(self) -> np.ndarray:
        """The global state of every world (:func:`state_vectors`), (B, 7 + 11 n + 3) float32."""
        return state_vectors(self.state, self.length, self.angle, self.tension, self.taut, self.l0, self.goal,
                             self.steps, self.max_cycles)

    def observe(self, sanitize: bool = False) -> np.ndarray:
        """Observations (B, n, D) float32; ``sanitize`` replaces non-finite values by 0 (after a blow-up)."""
        st, att, length, angle, tension, lid = self.state, self.att, self.length, self.angle, self.tension, \
            self.lidar_ranges
        if sanitize:
            st, att, length, angle, tension = (np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
                                               for x in (st, att, length, angle, tension))
            lid = None if lid is None else np.nan_to_num(lid)
        return self.layout.build_batch(st, att, length, angle, tension, self.taut.astype(float), self.goal,
                                       self.l0[:, None], lid, self.config["lidar"]["range"])

    # ---------------------------------------------------------------- the step
    def step(self, a: np.ndarray) -> StepOutput:
        """One policy step of every world; ``a`` (B, n, 3) already checked and clipped to [-1, 1]."""
        prev_xy = self.state[:, 0, :2].copy()
        self.physics(*self.command(a))
        self.steps += 1
        self.readout()
        n_events, collided = self.metrics_stage(prev_xy)
        code, pen, dist, success = self.termination(n_events)
        r = self.reward(a, code, dist, success, n_events)
        self.dist = dist
        m, term = self.metrics, self.config["termination"]
        blowup = code != BLOWUP_NONE
        ended = blowup | success
        if term["on_collision"]:
            ended |= n_events > 0
        truncated = ~ended & (self.steps >= self.max_cycles)
        end_reason = self._running
        done = ended | truncated
        if done.any():
            end_reason = end_reason.copy()
            for b in np.flatnonzero(done).tolist():
                end_reason[b] = self._end_reason(int(code[b]), float(pen[b]), bool(success[b]), bool(truncated[b]))
                m.end_reason[b] = end_reason[b]
            m.success |= success
            m.time_to_goal[success] = m.time[success]
        obs = self.observe(sanitize=bool(blowup.any()))
        return StepOutput(obs, r, ended, truncated, collided, end_reason)

    def _end_reason(self, code: int, pen: float, success: bool, truncated: bool) -> str:
        term = self.config["termination"]
        if code == BLOWUP_NONFINITE:
            return "blowup: non-finite body state"
        if code == BLOWUP_SPEED:
            return f"blowup: body speed above {term['max_speed']} m/s"
        if code == BLOWUP_PENETRATION:
            return f"blowup: contact penetration {pen:.3f} m above {term['max_penetration']} m"
        if success:
            return "success"
        if truncated:
            return "max_cycles"
        return "collision"

    def load_clearance(self, below: float = np.inf) -> np.ndarray:
        """(B,) distance from each world's load box to its nearest obstacle now (inf without obstacles); the
        single env's :meth:`~cabletow_env.env.CableTowEnv.load_clearance`, world by world.

        ``below``: only clearances below it are measured; a world whose load's bounding circle is at least
        ``below`` from every obstacle's reads inf.  The exact test costs about 0.13 ms per world (a third of a
        32-world batch step, measured here), the bound a vectorized pass over all worlds."""
        out = np.full(self.B, np.inf)
        cl = self.clearance
        # the padding obstacles are far but finite, so with below = inf every world with obstacles is measured
        bound = cl.centre_gaps(self.state[:, :1, :2])[:, 0, :].min(axis=1) - self.body_radius[0]
        todo = np.flatnonzero(cl.has_obstacles & (bound < below))
        for b in todo.tolist():
            out[b] = cl.items[b].body(self.state[b], 0)
        return out

    def infos(self, b: int, collided: np.ndarray) -> list[dict[str, Any]]:
        """The per-robot info dicts of world ``b`` (what ``parallel_env`` returns)."""
        ln, an, t, tt, cr = (x[b].tolist() for x in (self.length, self.angle, self.tension, self.taut, self.crossing))
        col, tch = collided.tolist(), self.touching[b, 1:].tolist()
        return [{"cable_length": ln[i], "cable_angle": an[i], "tension": t[i], "taut": tt[i],
                 "cable_crosses_obstacle": cr[i], "collision": col[i], "touching": tch[i]} for i in range(self.n)]
