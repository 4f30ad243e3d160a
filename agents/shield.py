"""A decentralized safety filter for any team policy: ``shield:SPEC`` (e.g. ``shield:ppo:PATH``).

Each robot filters its own velocity command with what its own observation holds, its LiDAR ranges,
so the wrapped policy stays decentralized; the filter costs a few numpy operations and a loop over
each robot's active rays per step (compiled by numba).

Per ray ``j`` (robot frame direction ``u_j`` at ``2 pi j / rays``) the free gap is
``s_j = range_j - r(u_j)``, with ``r(u)`` the distance from the robot's centre to its own box edge in
that direction (``min(L/2 / |cos|, W/2 / |sin|)``).  The command ``v`` (m/s, robot frame) must
satisfy, for every ray with ``s_j < activation``, the discrete barrier condition

    v . u_j <= (s_j - margin) / horizon,

i.e. the robot may close the gap to ``margin`` no faster than in ``horizon`` seconds, and must back
away when it is inside the margin.  ``v`` is projected onto these half-planes (a few sweeps of
sequential projection, which converge for the handful of rays that are active at once), then onto
the command box.  The yaw rate is left as the policy gave it, unless ``rotation`` is on: then a turn
counts too.  Turning the robot by ``omega`` changes the gap of the point a ray sees at ``r'(u_j) omega``
(its own edge ``r`` at the point's angle in the robot frame changes as the frame turns), so the rule becomes

    v . u_j - r'(u_j) omega <= (s_j - margin) / horizon,

and ``(v, omega)`` is projected in that space (a turn that swings a corner into a wall beside the robot is
cut, or the robot backs off as it turns).  LiDAR sees obstacles, walls, the load
and the teammates alike, so one rule covers robot-obstacle, robot-load and robot-robot contacts;
it cannot keep the load itself off an obstacle (load-obstacle contacts are the policy's business).

The filter acts on the command, not on the robot's velocity, which lags it: braking is limited by the
same traction envelope as driving, ``F(v) = 14 N max(0.2, 1 - v / 1.2 m/s)``, so a robot needs 0.24 m to
stop from 0.6 m/s and 1.17 m from 1 m/s (:func:`stopping_distance`).  The rule above therefore slows a
robot before contact rather than guaranteeing none.  The optional **braking bound** (``brake`` > 0, the
fraction of the envelope counted on for braking) adds, for every ray, the condition that the robot can
still stop ``margin`` short of what the ray sees after one policy period at its speed:

    v . u_j <= V_j - max(0, c_j - V_j),   d(V_j) = s_j - margin,

with ``d`` the stopping distance and ``c_j`` the robot's own closing speed along the ray (observation
``vx, vy``): a robot already faster than ``V_j`` is told to slow by the excess.  It is off by default
(``brake = 0``): a checkpoint whose recorded shield settings have no ``brake`` was trained without it.

The defaults (``margin = 0.03`` m, ``horizon = 0.3`` s, ``activation = 0.3`` m) are
the lenient end on purpose: with 0.08 m / 0.4 s / 0.6 m a policy trained without the filter got through
``narrow_gap`` in only 2 of 4 validation episodes (seeds 20000-20003), the robots kept too far apart to
pass the gap together; with the defaults 4 of 4, with 1.0 contacts per episode instead of 60.5.
The optional **detour** rule (``detour``, off by default; :mod:`agents.detour`) goes first: a robot
whose LiDAR sees its own cable line blocked by an obstacle is commanded around the obstacle's near end,
and that command then goes through the rules above.

Needs an env with LiDAR (the default); without it the filter refuses, naming the setting.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Mapping

import numpy as np

from cabletow_env.policy import Policy, make_policy

__all__ = ["Shield", "ShieldedPolicy", "ShieldGeometry", "filter_velocity", "shield_actions", "own_extent", "own_extent_slope",
           "stopping_distance", "make_shield", "make_safe", "SAFE",
           "check_shield_settings", "DEFAULTS", "make_detour"]

#: The filter's settings (see the module docs for where the numbers come from).
DEFAULTS = {"margin": 0.03, "horizon": 0.3, "activation": 0.3, "brake": 0.0, "rotation": False, "detour": False}


def own_extent(angles: np.ndarray, half_length: float, half_width: float) -> np.ndarray:
    """Distance from the centre of a ``2 half_length x 2 half_width`` box to its edge along each angle
    (robot frame, 0 = forward)."""
    c, s = np.abs(np.cos(angles)), np.abs(np.sin(angles))
    with np.errstate(divide="ignore"):
        return np.minimum(np.where(c > 1e-12, half_length / np.maximum(c, 1e-12), np.inf),
                          np.where(s > 1e-12, half_width / np.maximum(s, 1e-12), np.inf))


def own_extent_slope(angles: np.ndarray, half_length: float, half_width: float) -> np.ndarray:
    """``d r / d theta`` of :func:`own_extent` (m/rad): ``a sin / (|cos| cos)`` on the front and back faces
    (``r = a / |cos|``), ``-b cos / (|sin| sin)`` on the sides (``r = b / |sin|``); at a corner the face
    that :func:`own_extent` picks."""
    c, s = np.cos(angles), np.sin(angles)
    front = half_length * np.abs(s) <= half_width * np.abs(c)  # own_extent's min is the front/back face
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(front, half_length * s / (np.abs(c) * c), -half_width * c / (np.abs(s) * s))


def stopping_distance(speeds: np.ndarray, robot: Any, brake: float, latency: float) -> np.ndarray:
    """Distance (m) a robot needs to stop from each speed when it brakes with ``brake`` x its traction
    envelope ``robot.traction`` (the simulator's one definition) after ``latency`` s at the speed:
    ``v latency + int_0^v m u / (brake F(u)) du``, integrated by the trapezoid rule on a 1 mm/s grid."""
    grid = np.linspace(0.0, max(float(np.max(speeds)), 1e-3), 2001)
    integrand = robot.mass * grid / (brake * np.asarray(robot.traction(grid), dtype=float))
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(grid))])
    return np.interp(speeds, grid, cum) + np.asarray(speeds, dtype=float) * latency


@functools.cache
def _kernel():
    """The numba-compiled loop of :func:`_project`, compiled on first use (about 1.9 s, or 0.7 s from numba's
    on-disk cache) so that importing the package does not pay for numba."""
    from cabletow_env.jit import njit

    @njit()
    def project_rows(out, rows, d2, bound, active, vmax, sweeps):  # pragma: no cover - compiled
        planar = out.shape[1] == 2
        bx, by = vmax[0], vmax[1]
        bw = math.inf if planar else vmax[2]
        for i in range(out.shape[0]):
            x, y = out[i, 0], out[i, 1]
            w = 0.0 if planar else out[i, 2]
            for _ in range(sweeps):
                moved = False
                for j in range(rows.shape[0]):
                    if not active[i, j]:
                        continue
                    dx, dy, dw = rows[j, 0], rows[j, 1], rows[j, 2]
                    excess = (x * dx + y * dy + w * dw - bound[i, j]) / d2[j]
                    if excess > 1e-12:
                        x -= excess * dx
                        y -= excess * dy
                        w -= excess * dw
                        moved = True
                x, y, w = min(max(x, -bx), bx), min(max(y, -by), by), min(max(w, -bw), bw)
                if not moved:
                    break
            out[i, 0] = x
            out[i, 1] = y
            if not planar:
                out[i, 2] = w

    return project_rows


def _project(v: np.ndarray, dirs: np.ndarray, bound: np.ndarray, active: np.ndarray, vmax: np.ndarray,
             sweeps: int) -> np.ndarray:
    """Sequential projection of each row of ``v`` onto its active half-spaces ``v . dirs[j] <= bound[i, j]``
    in ray order, then onto the box ``|v| <= vmax``, ``sweeps`` times or until a sweep changes nothing.
    ``v`` is ``[N, 2]`` (planar velocity) or ``[N, 3]`` (with the yaw rate, ``dirs`` then ``[R, 3]``); a row
    without an active ray is returned as it is.

    The loop runs compiled by numba: the same loop in plain Python floats cost 470 us per call with 12
    robots in ``cluttered`` (about 40 active rays each, rotation rule on; 200 recorded calls of
    ``generalist_ctde_detour``, median), the compiled one 18 us with identical results, float for float,
    on those calls and on 3,000 random ones (numpy's per-ray calls on arrays of 2 or 3 would cost more than
    either). A planar row is handled as ``(u_x, u_y, 0)`` with ``|row|^2 = 1`` exactly and the yaw rate
    untouched, which computes what the 2-D projection does."""
    out = np.array(v, dtype=np.float64, order="C")
    planar = out.shape[1] == 2
    dirs = np.asarray(dirs, dtype=np.float64)
    rows = np.ascontiguousarray(np.column_stack([dirs, np.zeros(len(dirs))]) if planar else dirs)
    d2 = np.ones(len(rows)) if planar else rows[:, 0] * rows[:, 0] + rows[:, 1] * rows[:, 1] + rows[:, 2] * rows[:, 2]
    _kernel()(out, rows, d2, np.ascontiguousarray(bound, dtype=np.float64),
              np.ascontiguousarray(active, dtype=np.bool_), np.ascontiguousarray(vmax, dtype=np.float64), int(sweeps))
    return out


def filter_velocity(v: np.ndarray, dirs: np.ndarray, gaps: np.ndarray, vmax: np.ndarray, margin: float,
                    horizon: float, activation: float, sweeps: int = 4, approach: np.ndarray | None = None,
                    brake_activation: float = 0.0) -> np.ndarray:
    """Bring the commands ``v`` (``[N, 2]``, or one ``(2,)``) into ``{v : v . dirs[j] <= (gaps[:, j] - margin)
    / horizon}`` for the rays with ``gaps[:, j] < activation`` (``gaps`` ``[N, R]``, ``dirs`` ``[R, 2]``),
    then into the box ``|v| <= vmax``; see the module docs.

    With ``approach`` (``[N, R]``, the braking bound of each ray, m/s) the rays with ``gaps <
    brake_activation`` also get ``v . dirs[j] <= approach[:, j]``, and the tighter bound counts.

    With ``v`` ``[N, 3]`` (velocity and yaw rate), ``dirs`` ``[R, 3]`` and ``vmax`` of 3 the same holds in that
    space (the rotation rule of the module docs).

    Sequential projection onto the half-planes in ray order, ``sweeps`` times (a convex feasibility
    iteration: with one active ray it is the exact projection, with several it lands in their
    intersection when a sweep changes nothing)."""
    one = np.ndim(v) == 1
    k = np.shape(dirs)[1]
    v = np.array(v, dtype=float).reshape(-1, k)
    gaps = np.asarray(gaps, dtype=float).reshape(len(v), -1)
    active = gaps < activation
    bound = np.where(active, (gaps - margin) / horizon, np.inf)
    if approach is not None:
        braking = gaps < brake_activation
        bound = np.where(braking, np.minimum(bound, np.asarray(approach, dtype=float).reshape(gaps.shape)), bound)
        active |= braking
    if active.any():
        v = _project(v, np.asarray(dirs, dtype=float), bound, active, np.asarray(vmax, dtype=float), sweeps)
    return v[0] if one else v


def shield_actions(actions: np.ndarray, lidar: np.ndarray, geometry: "ShieldGeometry", margin: float,
                   horizon: float, activation: float, brake: float = 0.0, rotation: bool = False,
                   velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Filtered copies of normalized actions ``[N, 3]`` given each robot's LiDAR observation ``[N, R]``
    (ranges / range, as in the observation); also which rows changed.  With ``brake > 0`` the robots' own
    velocities ``[N, 2]`` (robot frame, m/s, observation entries ``vx, vy``) set the braking bounds; with
    ``rotation`` the yaw rate is filtered with the velocity (module docs)."""
    a = np.asarray(actions, dtype=float)
    gaps = np.asarray(lidar, dtype=float) * geometry.max_range - geometry.own
    k = 3 if rotation else 2
    scale = geometry.scale3[:k]
    dirs = geometry.dirs3 if rotation else geometry.dirs
    v = a[:, :k] * scale
    approach, reach = None, 0.0
    if brake > 0:
        if velocity is None:
            raise ValueError("the braking bound (brake > 0) needs the robots' own velocities")
        allowed, reach = geometry.braking(gaps, margin, brake)
        # closing speed along each ray now; a robot faster than its braking bound is told to slow by the excess
        closing = np.asarray(velocity, dtype=float).reshape(-1, 2) @ geometry.dirs.T
        approach = allowed - np.maximum(closing - allowed, 0.0)
    w = filter_velocity(v, dirs, gaps, scale, margin, horizon, activation, approach=approach, brake_activation=reach)
    out = a.copy()
    out[:, :k] = w / scale
    # np.isclose(w, v, atol=1e-9)'s test written out: 10 us instead of 48 for 12 robots (timeit), as its
    # general inf/nan handling is not needed for finite commands
    return out, ~(np.abs(w - v) <= 1e-9 + 1e-5 * np.abs(v)).all(axis=1)


class ShieldGeometry:
    """What the filter needs from an env: ray directions, the robot's own extent along each ray, the
    LiDAR range, the command scale, where the own velocity sits in the observation, and the robot's
    traction envelope and policy period for the braking bound (read from ``env.unwrapped``)."""

    def __init__(self, raw: Any):
        if not raw.lidar_on:
            raise ValueError("the shield filters with the robots' LiDAR, which this env has switched off "
                             "(lidar=False); allowed: an env with lidar enabled (the default)")
        rays = raw.layout.lidar_rays
        self.slice = raw.layout.lidar_slice
        self.velocity = [raw.layout.index("vx"), raw.layout.index("vy")]
        self.max_range = float(raw.config["lidar"]["range"])
        ang = np.arange(rays) * (2 * np.pi / rays)
        self.dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        rp = raw.params.robot
        self.robot = rp
        self.latency = float(raw.params.policy_dt)
        self.own = own_extent(ang, rp.length / 2, rp.width / 2)
        self.scale3 = np.asarray(rp.action_scale, dtype=float)[:3]
        self.scale = self.scale3[:2]
        # (u_x, u_y, -dr/dtheta) per ray: the rotation rule's row, v . u - r'(theta) omega <= bound
        self.dirs3 = np.column_stack([self.dirs, -own_extent_slope(ang, rp.length / 2, rp.width / 2)])
        self._tables: dict[tuple[float, float], tuple[np.ndarray, np.ndarray, float]] = {}

    def braking(self, gaps: np.ndarray, margin: float, brake: float) -> tuple[np.ndarray, float]:
        """The closing speed along each ray from which the robot still stops ``margin`` short of what the
        ray sees (the inverse of :func:`stopping_distance`), and the gap beyond which no command speed
        needs the bound (``margin`` + the stopping distance from the fastest command)."""
        key = (float(margin), float(brake))
        if key not in self._tables:
            fastest = float(np.hypot(*self.scale))
            speeds = np.linspace(0.0, 2.0 * fastest, 801)  # covers a robot dragged faster than it can command
            dist = stopping_distance(speeds, self.robot, brake, self.latency)
            self._tables[key] = (dist, speeds, float(margin + np.interp(fastest, speeds, dist)))
        dist, speeds, reach = self._tables[key]
        return np.interp(np.asarray(gaps, dtype=float) - margin, dist, speeds, left=0.0), reach


def check_shield_settings(margin: Any, horizon: Any, activation: Any, brake: Any = 0.0, rotation: Any = False,
                          detour: Any = False, what: str = "shield") -> None:
    for key, val in (("rotation", rotation), ("detour", detour)):
        if not isinstance(val, bool):
            raise ValueError(f"{what} {key} must be true or false, got {val!r}")
    for key, val in (("margin", margin), ("horizon", horizon), ("activation", activation), ("brake", brake)):
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val) or val < 0:
            raise ValueError(f"{what} {key} must be a finite number >= 0, got {val!r}")
    if horizon <= 0 or activation <= margin:
        raise ValueError(f"{what} needs horizon > 0 and activation > margin, got horizon {horizon!r}, "
                         f"activation {activation!r}, margin {margin!r}")
    if brake > 1:
        raise ValueError(f"{what} brake is the fraction of the traction envelope counted on for braking: "
                         f"0 (off) to 1, got {brake!r}")


class Shield:
    """The filter with its settings, bound to an env's geometry by :meth:`reset`; every user of the
    filter (``ShieldedPolicy``, a shield-trained ``PPOPolicy``, both training paths) goes through it.
    ``steps`` and ``filtered`` count the robot steps seen and changed, ``detoured`` those the detour rule
    commanded."""

    def __init__(self, margin: float = DEFAULTS["margin"], horizon: float = DEFAULTS["horizon"],
                 activation: float = DEFAULTS["activation"], brake: float = DEFAULTS["brake"],
                 rotation: bool = DEFAULTS["rotation"], detour: bool = DEFAULTS["detour"]):
        check_shield_settings(margin, horizon, activation, brake, rotation, detour)
        self.settings = {"margin": float(margin), "horizon": float(horizon), "activation": float(activation),
                         "brake": float(brake), "rotation": rotation, "detour": detour}
        # what shield_actions takes (the detour rule runs before it)
        self._rules = {k: v for k, v in self.settings.items() if k != "detour"}
        self.geometry: ShieldGeometry | None = None
        self.detour_geometry = None
        self.steps = self.filtered = self.detoured = 0

    def reset(self, raw: Any) -> None:
        """Read the geometry of ``raw`` (an unwrapped env); refuses an env without LiDAR."""
        self.geometry = ShieldGeometry(raw)
        if self.settings["detour"]:
            from .detour import DetourGeometry

            self.detour_geometry = DetourGeometry(raw)

    def __call__(self, actions: np.ndarray, observations: np.ndarray) -> np.ndarray:
        """Filtered float32 copies of actions ``[..., 3]`` given the observations ``[..., D]`` they answer."""
        g = self.geometry
        a = np.asarray(actions, dtype=float)
        obs = np.asarray(observations, dtype=float)
        flat = a.reshape(-1, 3)
        rows = obs.reshape(len(flat), -1)
        detoured = np.zeros(len(flat), dtype=bool)
        if self.settings["detour"]:
            from .detour import detour_actions

            flat, detoured = detour_actions(flat, rows, self.detour_geometry)
        out, changed = shield_actions(flat, rows[:, g.slice], g, velocity=rows[:, g.velocity], **self._rules)
        self.steps += len(out)
        self.filtered += int((changed | detoured).sum())
        self.detoured += int(detoured.sum())
        return out.reshape(a.shape).astype(np.float32)

    def filter_dict(self, actions: Mapping[str, Any], observations: Mapping[str, np.ndarray]) -> dict[str, Any]:
        """``actions`` (one per agent) through :meth:`__call__`; agents without an observation pass unchanged."""
        agents = [k for k in actions if k in observations]
        if not agents:
            return dict(actions)
        out = self(np.stack([np.asarray(actions[k], dtype=float) for k in agents]),
                   np.stack([np.asarray(observations[k], dtype=float) for k in agents]))
        return {**actions, **{k: out[i] for i, k in enumerate(agents)}}


class ShieldedPolicy(Policy):
    """``inner``'s actions, each robot's planar command filtered by its own LiDAR (see module docs)."""

    def __init__(self, inner: Policy, margin: float = DEFAULTS["margin"], horizon: float = DEFAULTS["horizon"],
                 activation: float = DEFAULTS["activation"], brake: float = DEFAULTS["brake"],
                 rotation: bool = DEFAULTS["rotation"], detour: bool = DEFAULTS["detour"]):
        self.shield = Shield(margin, horizon, activation, brake, rotation, detour)
        self.inner = inner
        self.name = f"shield:{inner.name}"

    @property
    def margin(self) -> float:
        return self.shield.settings["margin"]

    @property
    def horizon(self) -> float:
        return self.shield.settings["horizon"]

    @property
    def activation(self) -> float:
        return self.shield.settings["activation"]

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self.shield.reset(env.unwrapped)
        self.shield.steps = self.shield.filtered = self.shield.detoured = 0
        self.inner.reset(env, seed)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return self.shield.filter_dict(self.inner.act(observations), observations)

    def metrics(self) -> dict[str, Any]:
        out = {**self.inner.metrics(), "shield_filtered_rate": self.shield.filtered / max(1, self.shield.steps)}
        if self.shield.settings["detour"]:
            out["detour_rate"] = self.shield.detoured / max(1, self.shield.steps)
        return out

    def overlay(self):
        return self.inner.overlay()

    def set_acting(self, acting: bool) -> None:
        self.inner.set_acting(acting)

    def set_cpu_budget(self, cpus: int) -> None:
        self.inner.set_cpu_budget(cpus)

    def close(self) -> None:
        self.inner.close()


def make_shield(arg: str | None, **kwargs: Any) -> ShieldedPolicy:
    """``shield:SPEC``: the policy ``SPEC`` (any policy name) behind the LiDAR safety filter; keyword
    arguments ``margin``, ``horizon``, ``activation``, ``brake``, ``rotation``, ``detour`` go to the filter."""
    if not arg:
        raise ValueError("policy 'shield' needs the policy to filter: shield:SPEC, e.g. shield:ppo:PATH or "
                         "shield:scripted")
    filt = {k: kwargs.pop(k) for k in DEFAULTS if k in kwargs}
    return ShieldedPolicy(make_policy(arg, **kwargs), **filt)


make_shield.forms = ("shield:SPEC",)

#: the filter settings of ``safe:SPEC``: the braking bound and the rotation rule, as the shipped
#: ``generalist_ctde_rotation`` was trained with
SAFE = {"brake": 0.7, "rotation": True}


def make_safe(arg: str | None, **kwargs: Any) -> ShieldedPolicy:
    """``safe:SPEC``: ``shield:SPEC`` with the braking bound (``brake`` 0.7) and the rotation rule on; keyword
    arguments override them and the other filter settings."""
    if not arg:
        raise ValueError("policy 'safe' needs the policy to filter: safe:SPEC, e.g. safe:expert or safe:ppo:PATH")
    policy = make_shield(arg, **{**SAFE, **kwargs})
    policy.name = f"safe:{policy.inner.name}"
    return policy


make_safe.forms = ("safe:SPEC",)


def make_detour(arg: str | None, **kwargs: Any) -> Policy:
    """``detour:SPEC``: ``SPEC`` with the detour rule (:mod:`agents.detour`) in its safety filter. A checkpoint
    that filters by itself (trained with ``shield.enabled``) keeps its recorded filter settings and gains the
    rule; any other policy goes behind ``shield:SPEC`` with the rule on. Keyword arguments are the filter's
    settings (``shield:SPEC``'s) and override the recorded ones."""
    if not arg:
        raise ValueError("policy 'detour' needs the policy to filter: detour:SPEC, e.g. detour:ppo:PATH or "
                         "detour:shield:scripted")
    filt = {k: kwargs.pop(k) for k in DEFAULTS if k in kwargs}
    inner = make_policy(arg, **kwargs)
    own = getattr(inner, "shield", None)
    if isinstance(own, Shield):  # filters by itself (a shield-trained checkpoint, or shield:SPEC / safe:SPEC)
        settings = {**own.settings, **filt, "detour": True}
        inner.shield = Shield(**settings)
        inner.name = f"detour:{inner.name}"
        return inner
    policy = ShieldedPolicy(inner, **{**filt, "detour": True})
    policy.name = f"detour:{inner.name}"
    return policy


make_detour.forms = ("detour:SPEC",)
