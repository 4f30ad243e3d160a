"""Walking around an obstacle that blocks a robot's cable: the safety filter's ``detour`` rule.

The simulator's cable is a straight segment from the robot to its attachment point on the load; it does
not wrap around obstacles (``cable_crosses_obstacle`` in the env's infos says when it passes through one).
A robot that has walked past an obstacle on the other side from the load is then held by its cable
across the obstacle, and once its teammates pull, the cable drags it into the obstacle's face. That is
where most contacts of the learned teams in the random worlds came from: 30 validation worlds
(seeds 22200-22229, ``ppo:generalist_ctde_sizes``) had 782 contact events, and at every robot contact
begin of the nine episodes that timed out the robot's cable crossed the obstacle, was taut, and pulled the
robot toward it (more than 1 N along the direction to the obstacle) while the filtered command did not
drive into it.

The rule, per robot and from its own observation only (decentralized, like the rest of the filter):

1. **Is the cable blocked?** The cable runs from the robot's centre to ``a = (attach_dx, attach_dy)``
   (robot frame), length ``d = |a|``. A LiDAR ray ``j`` (direction ``u_j``, range ``r_j``) whose hit point
   ``p_j = r_j u_j`` lies on that line (``|p_j x e| < lateral``, ``e = a / d``) before the attachment
   (``0 < p_j . e < d - short``) hit something that the cable passes through, unless that something is
   the load itself (``r_j`` within ``lateral`` of the ray's distance to the load's box, computed from
   ``load_dx, load_dy, load_cos, load_sin`` and the load's size) or a teammate (``p_j`` within a robot's
   circumradius of a teammate in the observation's teammate block). What remains is an obstacle or a wall.
2. **Which way around?** Starting at the ray nearest the cable's direction, the rays are searched
   outwards on both sides, alternately (anticlockwise first); the first one that reaches at least ``d``
   marks the near end of the obstacle as the robot sees it. The robot is commanded along the ray one
   step (``2 pi / rays``) beyond it, at ``speed`` (the smaller of the sagittal and lateral command
   limits, so every direction is inside the command box). Its yaw rate is the policy's.
3. The command then goes through the barrier and braking rules of :mod:`agents.shield` as any other.

The rule acts only while the cable is blocked: the robot walks along the obstacle to its end, the cable
clears it, and the policy drives again. It needs no memory and no map.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DetourGeometry", "blocked_cables", "detour_direction", "detour_actions", "LATERAL", "SHORT", "SURFACE_GAP"]

#: A hit point counts as on the cable line within this distance (m) of it. The rays are 2 pi / 64 apart,
#: so at the 1 m cable length neighbouring rays are 0.1 m apart at the cable's end: 0.05 m lets one ray
#: see a thin obstacle across the line while hits beside the line do not count.
LATERAL = 0.05
#: Hits this close (m) to the attachment point do not block: the cable's end lies on the load's face.
SHORT = 0.15
#: Two neighbouring rays' hits farther apart than this (m) are not one surface (the edge of one obstacle
#: and another behind it): at the 1 m cable length neighbouring rays are 0.1 m apart, 0.4 m takes a face
#: seen at 75 degrees.
SURFACE_GAP = 0.4


class DetourGeometry:
    """What the rule reads from an env (``env.unwrapped``): observation indices, ray directions, the
    LiDAR range, the load's and the robots' sizes, the command scale."""

    def __init__(self, raw):
        layout = raw.layout
        ix = layout.index
        self.attach = [ix("attach_dx"), ix("attach_dy")]
        self.load = [ix("load_dx"), ix("load_dy"), ix("load_cos"), ix("load_sin")]
        self.mates = [(ix(f"mate{j}_dx"), ix(f"mate{j}_dy"), ix(f"mate{j}_mask")) for j in range(layout.teammates)]
        self.slice = layout.lidar_slice
        self.rays = layout.lidar_rays
        self.max_range = float(raw.config["lidar"]["range"])
        ang = np.arange(self.rays) * (2 * np.pi / self.rays)
        self.angles = ang
        self.dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        lp, rp = raw.params.load, raw.params.robot
        self.load_half = (0.5 * float(lp.width), 0.5 * float(lp.height))
        self.mate_radius = 0.5 * math.hypot(rp.length, rp.width)
        self.scale = np.asarray(rp.action_scale, dtype=float)[:2]
        self.speed = float(np.min(self.scale))


def _ray_box(origin: np.ndarray, dirs: np.ndarray, half: tuple[float, float]) -> np.ndarray:
    """Distance along each ray to a box ``|x| <= half[0], |y| <= half[1]`` (its frame), ``inf`` on a miss;
    ``origin`` ``[N, 2]``, ``dirs`` ``[N, R, 2]`` (slab method)."""
    o = origin[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        h = np.array(half)
        t1, t2 = (-h - o) * inv, (h - o) * inv
    lo = np.nanmax(np.minimum(t1, t2), axis=2)
    hi = np.nanmin(np.maximum(t1, t2), axis=2)
    return np.where((hi >= np.maximum(lo, 0.0)) & (hi > 0), np.maximum(lo, 0.0), np.inf)


def blocked_cables(obs: np.ndarray, g: DetourGeometry) -> np.ndarray:
    """``[N]`` bool: whether each robot's LiDAR sees a surface cross its cable line that is neither the
    load nor a teammate (module docs, step 1). ``obs`` is ``[N, D]`` raw observations."""
    obs = np.asarray(obs, dtype=float)
    a = obs[:, g.attach]
    d = np.hypot(a[:, 0], a[:, 1])
    e = a / np.maximum(d, 1e-9)[:, None]
    r = obs[:, g.slice] * g.max_range
    p = r[:, :, None] * g.dirs[None]  # [N, R, 2] hit points, robot frame
    along = p[:, :, 0] * e[:, None, 0] + p[:, :, 1] * e[:, None, 1]
    side = p[:, :, 1] * e[:, None, 0] - p[:, :, 0] * e[:, None, 1]  # signed distance from the cable line
    valid = r < g.max_range * (1 - 1e-6)
    # neighbouring rays j, j + 1 whose hits lie on both sides of the line, close enough to be one surface
    nxt = np.roll(np.arange(g.rays), -1)
    pair = valid & valid[:, nxt] & (side * side[:, nxt] <= 0) & (side != side[:, nxt])
    pair &= np.hypot(*(p - p[:, nxt]).transpose(2, 0, 1)) < SURFACE_GAP
    if not pair.any():
        return np.zeros(len(obs), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = side / (side - side[:, nxt])
    cut = along + t * (along[:, nxt] - along)  # where the surface crosses the line, along the cable
    pair &= (cut > 0) & (cut < (d - SHORT)[:, None])
    if not pair.any():
        return np.zeros(len(obs), dtype=bool)
    # hits on the load's own box (from the observed relative pose) or near a teammate do not count
    ld = obs[:, g.load]
    c, s = ld[:, 2], ld[:, 3]  # cos, sin of (load heading - robot heading)
    ox, oy = -ld[:, 0], -ld[:, 1]  # robot - load, robot frame
    origin = np.stack([c * ox + s * oy, -s * ox + c * oy], axis=1)
    dx, dy = g.dirs[None, :, 0], g.dirs[None, :, 1]
    dirs = np.stack([c[:, None] * dx + s[:, None] * dy, -s[:, None] * dx + c[:, None] * dy], axis=2)
    other = np.abs(_ray_box(origin, dirs, g.load_half) - r) < LATERAL
    for jx, jy, jm in g.mates:
        near = np.hypot(p[:, :, 0] - obs[:, None, jx], p[:, :, 1] - obs[:, None, jy]) < g.mate_radius + LATERAL
        other |= near & (obs[:, jm] > 0.5)[:, None]
    pair &= ~other & ~other[:, nxt]
    return pair.any(axis=1)


def detour_direction(ranges: np.ndarray, attach: np.ndarray, rays: int) -> int | None:
    """Index of the ray to walk along for one robot whose cable is blocked (module docs, step 2), or None
    when no ray reaches the attachment's distance."""
    d = math.hypot(float(attach[0]), float(attach[1]))
    j0 = int(round(math.atan2(float(attach[1]), float(attach[0])) / (2 * math.pi / rays))) % rays
    for k in range(1, rays // 2 + 1):
        for sign in (1, -1):
            if ranges[(j0 + sign * k) % rays] >= d:
                return (j0 + sign * (k + 1)) % rays
    return None


def detour_actions(actions: np.ndarray, obs: np.ndarray, g: DetourGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Copies of normalized actions ``[N, 3]`` with each blocked robot's planar command replaced by its
    detour (module docs); also which rows were replaced."""
    out = np.array(actions, dtype=float)
    blocked = blocked_cables(obs, g)
    done = np.zeros(len(out), dtype=bool)
    for i in np.flatnonzero(blocked).tolist():
        ranges = np.asarray(obs[i, g.slice], dtype=float) * g.max_range
        j = detour_direction(ranges, np.asarray(obs[i, g.attach], dtype=float), g.rays)
        if j is None:
            continue
        out[i, :2] = np.clip(g.speed * g.dirs[j] / g.scale, -1.0, 1.0)
        done[i] = True
    return out, done
