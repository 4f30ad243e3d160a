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
   (robot frame), length ``d = |a|``, direction ``e = a / d``. The hit points ``p_j = r_j u_j`` of two
   neighbouring LiDAR rays ``j, j + 1`` (directions ``u_j``, ranges ``r_j`` below the LiDAR's range) that
   lie on opposite sides of the cable line and less than ``SURFACE_GAP`` apart are one surface crossing the
   line; it blocks the cable where it crosses the line before the attachment (``0 < along < d - SHORT``,
   ``along`` measured along ``e``), unless either hit is on the load itself (``p_j``, taken into the load's
   frame with ``load_dx, load_dy, load_cos, load_sin``, inside the load's box grown by ``LATERAL``) or on a
   teammate (``p_j`` within a robot's circumradius + ``LATERAL`` of a teammate in the
   observation's teammate block). What remains is an obstacle or a wall.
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

import functools
import math

import numpy as np

__all__ = ["DetourGeometry", "blocked_cables", "detour_direction", "detour_actions", "LATERAL", "SHORT", "SURFACE_GAP"]

#: Tolerance (m) for a hit to count as the load's box or a teammate: the LiDAR's ranges are exact to the
#: float32 observation, so 0.05 m only absorbs the robots' footprint corners and the observation rounding.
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
        self.attach_ix, self.load_ix = np.array(self.attach, dtype=np.int64), np.array(self.load, dtype=np.int64)
        k = range(layout.teammates)
        self.mate_x = np.array([ix(f"mate{j}_dx") for j in k], dtype=np.int64)
        self.mate_y = np.array([ix(f"mate{j}_dy") for j in k], dtype=np.int64)
        self.mate_mask = np.array([ix(f"mate{j}_mask") for j in k], dtype=np.int64)
        self.slice = layout.lidar_slice
        self.rays = layout.lidar_rays
        self.max_range = float(raw.config["lidar"]["range"])
        self.step = 2 * np.pi / self.rays
        ang = np.arange(self.rays) * self.step
        self.dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self.hit_max = self.max_range * (1 - 1e-6)  # a range below this hit something
        lp, rp = raw.params.load, raw.params.robot
        self.load_half = (0.5 * float(lp.width), 0.5 * float(lp.height))
        self.mate_radius = 0.5 * math.hypot(rp.length, rp.width)
        self.scale = np.asarray(rp.action_scale, dtype=float)[:2]
        self.speed = float(np.min(self.scale))


def blocked_cables(obs: np.ndarray, g: DetourGeometry) -> np.ndarray:
    """``[N]`` bool: whether each robot's LiDAR sees a surface cross its cable line that is neither the
    load nor a teammate (module docs, step 1). ``obs`` is ``[N, D]`` raw observations.

    The segment between the hits of rays ``j`` and ``j + 1`` spans the polar angles ``[theta_j,
    theta_j + 2 pi / rays]`` seen from the robot, so it can cross the cable ahead of the robot only if the
    cable's direction lies in that sector: only the rays ``j0 - 1, j0, j0 + 1`` around the cable's direction
    (``j0`` the ray at or just clockwise of it) are looked at, which makes the test O(robots) instead of
    O(robots x rays). The per-robot loop runs compiled by numba (:func:`_kernel`): the same test written
    with numpy arrays over the robots cost 92-150 us per call for 1-12 robots, about forty small numpy calls
    (200 ``cluttered`` steps, medians, this machine)."""
    obs = np.ascontiguousarray(obs, dtype=np.float64)
    return _kernel()(obs, g.attach_ix, g.load_ix, g.slice.start, g.rays, g.step, g.max_range, g.hit_max, g.dirs,
                     g.load_half[0] + LATERAL, g.load_half[1] + LATERAL, g.mate_x, g.mate_y, g.mate_mask,
                     g.mate_radius + LATERAL)


@functools.cache
def _kernel():
    """:func:`blocked_cables`' loop, compiled on first use (numba caches it on disk)."""
    from cabletow_env.jit import njit

    @njit(error_model="numpy")
    def blocked_rows(obs, attach, load, lidar0, rays, step, max_range, hit_max, dirs, load_x, load_y,
                     mate_x, mate_y, mate_mask, mate_reach):  # pragma: no cover - compiled
        n = obs.shape[0]
        out = np.zeros(n, dtype=np.bool_)
        px, py, r = np.empty(3), np.empty(3), np.empty(3)
        along, side = np.empty(3), np.empty(3)
        other = np.zeros(3, dtype=np.bool_)
        for i in range(n):
            ax, ay = obs[i, attach[0]], obs[i, attach[1]]
            d = math.hypot(ax, ay)
            ex, ey = ax / max(d, 1e-9), ay / max(d, 1e-9)
            j0 = math.floor(math.atan2(ay, ax) / step)
            # the load's relative pose: centre, and cos, sin of (load heading - robot heading)
            lcx, lcy, c, s = obs[i, load[0]], obs[i, load[1]], obs[i, load[2]], obs[i, load[3]]
            for k in range(3):  # rays j0 - 1, j0, j0 + 1: hit points in the robot frame
                ray = (j0 - 1 + k) % rays
                r[k] = obs[i, lidar0 + ray] * max_range
                px[k], py[k] = r[k] * dirs[ray, 0], r[k] * dirs[ray, 1]
                along[k] = px[k] * ex + py[k] * ey
                side[k] = py[k] * ex - px[k] * ey  # signed distance from the cable line
                # on the load's own box (the observed relative pose, in the load's frame) or near a teammate
                qx, qy = px[k] - lcx, py[k] - lcy
                other[k] = abs(c * qx + s * qy) <= load_x and abs(-s * qx + c * qy) <= load_y
                for m in range(mate_x.shape[0]):
                    if obs[i, mate_mask[m]] > 0.5 and math.hypot(px[k] - obs[i, mate_x[m]],
                                                                  py[k] - obs[i, mate_y[m]]) < mate_reach:
                        other[k] = True
            for a in range(2):  # the pairs (j0 - 1, j0) and (j0, j0 + 1)
                b = a + 1
                # hits on both sides of the line, close enough to be one surface, neither the load nor a mate
                if not (r[a] < hit_max and r[b] < hit_max and side[a] * side[b] <= 0 and side[a] != side[b]):
                    continue
                if not math.hypot(px[a] - px[b], py[a] - py[b]) < SURFACE_GAP or other[a] or other[b]:
                    continue
                t = side[a] / (side[a] - side[b])
                cut = along[a] + t * (along[b] - along[a])  # where the surface crosses the line
                if cut > 0 and cut < d - SHORT:
                    out[i] = True
        return out

    return blocked_rows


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
