"""What the expert knows about the world: ground truth, or LiDAR + a load Kalman filter.

Paper, Sec. "System Integration": obstacles are perceived by the robots' 2D
LiDARs at 5 Hz, the hit points grouped into bounding boxes by Euclidean
distance clustering; the load pose comes from a noisy detector (an AprilTag
seen by a camera) and is tracked by a Kalman filter.

With ``mode="ground_truth"`` (the default) :class:`Perception` passes the
snapshot's obstacles and load state through.  With ``mode="lidar"``:

* hit points (world frame, from all robots) are stored in a voxel map (static
  world: the map accumulates what every robot has seen), after removing the
  points on the load and the robots (their known footprints grown by
  ``self_margin``) and on the world's walls (the bounds are known);
* every ``1 / obstacle_rate_hz`` seconds the map is clustered
  (:func:`euclidean_clusters`) and each cluster becomes a minimum-area
  oriented bounding box grown by ``box_padding`` (:func:`bounding_box`);
* the load pose is measured with Gaussian noise (``load_noise_xy``,
  ``load_noise_theta``) and filtered by :class:`LoadKalmanFilter`, a
  constant-velocity model on (x, y, theta).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from cabletow_env.geometry import convex_hull, polygon_halfplanes, wrap_angle

__all__ = [
    "PERCEPTION_MODES",
    "lidar_hit_points",
    "remove_points_in_polygons",
    "euclidean_clusters",
    "bounding_box",
    "LoadKalmanFilter",
    "Perception",
    "Perceived",
]

PERCEPTION_MODES = ("ground_truth", "lidar")


def lidar_hit_points(origin: np.ndarray, heading: float, angles: np.ndarray, ranges: np.ndarray,
                     max_range: float) -> np.ndarray:
    """World-frame hit points (m, 2) of one scan; rays at or beyond ``max_range`` hit nothing.

    ``angles`` are relative to the robot's heading; ``origin`` is the sensor position.
    """
    angles = np.asarray(angles, dtype=float).ravel()
    ranges = np.asarray(ranges, dtype=float).ravel()
    if angles.shape != ranges.shape:
        raise ValueError(f"angles {angles.shape} and ranges {ranges.shape} must have the same shape")
    hit = np.isfinite(ranges) & (ranges < max_range * (1 - 1e-6))
    a = heading + angles[hit]
    r = ranges[hit]
    o = np.asarray(origin, dtype=float)[:2]
    return o + np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def remove_points_in_polygons(points: np.ndarray, polygons: Sequence[np.ndarray], margin: float = 0.0) -> np.ndarray:
    """The points lying outside every convex polygon grown by ``margin`` (approximately: half-planes shifted)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    keep = np.ones(len(pts), dtype=bool)
    for poly in polygons:
        a, b = polygon_halfplanes(np.asarray(poly, dtype=float))
        inside = np.all(pts @ a.T <= b + margin, axis=1)
        keep &= ~inside
    return pts[keep]


def euclidean_clusters(points: np.ndarray, tolerance: float, min_points: int = 1) -> list[np.ndarray]:
    """Group points into clusters whose members chain within ``tolerance`` (m) of each other.

    Connected components of the graph of point pairs closer than ``tolerance``
    (pairs found by hashing points into cells of that size, so only
    neighbouring cells are compared; components by vectorized label
    propagation).  Clusters smaller than ``min_points`` are dropped (noise).
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance must be > 0 m, got {tolerance}")
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(pts)
    if n == 0:
        return []
    cells = np.floor(pts / tolerance).astype(np.int64)
    buckets: dict[tuple[int, int], list[int]] = {}
    for idx, cell in enumerate(map(tuple, cells)):
        buckets.setdefault(cell, []).append(idx)
    keys = {k: np.array(v) for k, v in buckets.items()}
    t2 = tolerance * tolerance
    pi, pj = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for (cx, cy), members in keys.items():
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                other = keys.get((cx + dx, cy + dy))
                if other is None or (dx, dy) < (0, 0):
                    continue
                d2 = ((pts[members, None, :] - pts[None, other, :]) ** 2).sum(-1)
                ii, jj = np.nonzero(d2 <= t2)
                pi.append(members[ii])
                pj.append(other[jj])
    i_all, j_all = np.concatenate(pi), np.concatenate(pj)
    # connected components by min-label propagation with pointer jumping (vectorized)
    roots = np.arange(n)
    while True:
        new = roots.copy()
        np.minimum.at(new, i_all, roots[j_all])
        np.minimum.at(new, j_all, roots[i_all])
        new = new[new]
        if np.array_equal(new, roots):
            break
        roots = new
    out = []
    for r in np.unique(roots):
        c = pts[roots == r]
        if len(c) >= min_points:
            out.append(c)
    return out


def bounding_box(points: np.ndarray, padding: float = 0.0) -> np.ndarray:
    """Minimum-area oriented rectangle (4, 2), anticlockwise, around ``points``, grown by ``padding``.

    Tried orientations are the convex hull's edges (the optimum is aligned with
    one of them).  One or two points or a line give a thin box of half-width ``padding``.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        raise ValueError("bounding_box needs at least one point")
    hull = convex_hull(pts)
    if len(hull) >= 3:
        edges = np.roll(hull, -1, axis=0) - hull
        angles = np.arctan2(edges[:, 1], edges[:, 0])
    elif len(hull) == 2:
        d = hull[1] - hull[0]
        angles = np.array([np.arctan2(d[1], d[0])])
    else:
        angles = np.array([0.0])
    best = None
    for a in np.unique(np.round(angles % (np.pi / 2), 12)):
        c, s = np.cos(a), np.sin(a)
        rot = np.array([[c, s], [-s, c]])  # world -> box frame
        q = hull @ rot.T
        lo, hi = q.min(axis=0), q.max(axis=0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0] - 1e-12:
            best = (area, a, lo, hi)
    assert best is not None
    _, a, lo, hi = best
    lo, hi = lo - padding, hi + padding
    corners = np.array([[hi[0], hi[1]], [lo[0], hi[1]], [lo[0], lo[1]], [hi[0], lo[1]]])
    c, s = np.cos(a), np.sin(a)
    return corners @ np.array([[c, -s], [s, c]]).T


class LoadKalmanFilter:
    """Constant-velocity Kalman filter on (x, y, theta); state (x, y, theta, vx, vy, omega).

    ``accel_std`` (m/s^2) and ``alpha_std`` (rad/s^2) are the white-noise
    accelerations of the motion model; ``meas_std_xy`` (m) and ``meas_std_theta``
    (rad) the measurement noise.  Heading innovations are wrapped to [-pi, pi).
    """

    def __init__(self, meas_std_xy: float, meas_std_theta: float, accel_std: float = 1.0,
                 alpha_std: float = 2.0) -> None:
        for name, v in (("meas_std_xy", meas_std_xy), ("meas_std_theta", meas_std_theta),
                        ("accel_std", accel_std), ("alpha_std", alpha_std)):
            if not v > 0:
                raise ValueError(f"{name} must be > 0, got {v}")
        self.r = np.diag([meas_std_xy**2, meas_std_xy**2, meas_std_theta**2])
        self.q_acc = np.array([accel_std**2, accel_std**2, alpha_std**2])
        self.x: np.ndarray | None = None
        self.p = np.eye(6)

    def reset(self, z: np.ndarray) -> None:
        self.x = np.concatenate([np.asarray(z, dtype=float)[:3], np.zeros(3)])
        self.p = np.diag(np.concatenate([np.diag(self.r), [1.0, 1.0, 1.0]]))

    def predict(self, dt: float) -> None:
        if self.x is None:
            return
        f = np.eye(6)
        f[:3, 3:] = dt * np.eye(3)
        # discrete white-noise acceleration model, per axis
        g = np.zeros((6, 3))
        g[:3] = 0.5 * dt**2 * np.eye(3)
        g[3:] = dt * np.eye(3)
        self.x = f @ self.x
        self.x[2] = wrap_angle(self.x[2])
        self.p = f @ self.p @ f.T + g @ np.diag(self.q_acc) @ g.T

    def update(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float)[:3]
        if self.x is None:
            self.reset(z)
            assert self.x is not None
            return self.x.copy()
        h = np.zeros((3, 6))
        h[:, :3] = np.eye(3)
        y = z - h @ self.x
        y[2] = wrap_angle(y[2])
        s = h @ self.p @ h.T + self.r
        k = self.p @ h.T @ np.linalg.inv(s)
        self.x = self.x + k @ y
        self.x[2] = wrap_angle(self.x[2])
        self.p = (np.eye(6) - k @ h) @ self.p
        return self.x.copy()


@dataclass
class Perceived:
    """What the planners use this step."""

    obstacles: list[np.ndarray]
    #: Load state (x, y, theta, vx, vy, omega), estimated or true.
    load: np.ndarray
    #: True when the obstacle list was refreshed this step.
    refreshed: bool


class Perception:
    """Obstacles and load state for the expert; see the module docs for the two modes."""

    def __init__(self, mode: str = "ground_truth", obstacle_rate_hz: float = 5.0,
                 cluster_tolerance: float = 0.3, min_cluster_points: int = 3, box_padding: float = 0.05,
                 voxel: float = 0.05, self_margin: float = 0.1, wall_margin: float = 0.15,
                 load_noise_xy: float = 0.05, load_noise_theta: float = 0.05,
                 kf_accel_std: float = 1.0, kf_alpha_std: float = 2.0, seed: int | None = None) -> None:
        if mode not in PERCEPTION_MODES:
            raise ValueError(f"perception mode {mode!r} not allowed; allowed: {', '.join(PERCEPTION_MODES)}")
        if not obstacle_rate_hz > 0:
            raise ValueError(f"obstacle_rate_hz must be > 0, got {obstacle_rate_hz}")
        if not voxel > 0:
            raise ValueError(f"voxel must be > 0 m, got {voxel}")
        self.mode = mode
        self.period = 1.0 / obstacle_rate_hz
        self.cluster_tolerance = cluster_tolerance
        self.min_cluster_points = int(min_cluster_points)
        self.box_padding = box_padding
        self.voxel = voxel
        self.self_margin = self_margin
        self.wall_margin = wall_margin
        self.load_noise = (float(load_noise_xy), float(load_noise_theta))
        self.kf = LoadKalmanFilter(max(load_noise_xy, 1e-6), max(load_noise_theta, 1e-6), kf_accel_std, kf_alpha_std)
        self.rng = np.random.default_rng(seed)
        self._voxels: set[tuple[int, int]] = set()
        self._obstacles: list[np.ndarray] = []
        self._last_refresh = -np.inf
        self._last_time: float | None = None
        #: Raw (noisy) load measurement of the last step, for evaluation.
        self.last_measurement: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._voxels.clear()
        self._obstacles = []
        self._last_refresh = -np.inf
        self._last_time = None
        self.kf.x = None
        self.last_measurement = None

    # ------------------------------------------------------------------ steps

    def update(self, snap: Any, hit_points: np.ndarray | None = None) -> Perceived:
        """Perceive at the snapshot's time. ``hit_points``: world-frame LiDAR hits (m, 2) of all robots."""
        if self.mode == "ground_truth":
            return Perceived([np.asarray(o, float) for o in snap.obstacles], snap.load.as_array(), True)
        t = float(snap.time)
        load = self._track_load(snap, t)
        if hit_points is not None and len(hit_points):
            self.add_points(snap, hit_points)
        refreshed = False
        if t - self._last_refresh >= self.period - 1e-9:
            self._obstacles = self.obstacles_from_map()
            self._last_refresh = t
            refreshed = True
        return Perceived(list(self._obstacles), load, refreshed)

    def _track_load(self, snap: Any, t: float) -> np.ndarray:
        sxy, sth = self.load_noise
        z = np.array([snap.load.x, snap.load.y, snap.load.theta], dtype=float)
        z = z + self.rng.normal(0.0, 1.0, 3) * np.array([sxy, sxy, sth])
        z[2] = wrap_angle(z[2])
        self.last_measurement = z
        if self._last_time is not None:
            self.kf.predict(t - self._last_time)
        self._last_time = t
        return self.kf.update(z)

    def add_points(self, snap: Any, hit_points: np.ndarray) -> None:
        """Drop points on the load, the robots and the walls; store the rest in the voxel map."""
        pts = np.asarray(hit_points, dtype=float).reshape(-1, 2)
        own = [snap.load_corners()] + [snap.robot_corners(i) for i in range(snap.n_robots)]
        pts = remove_points_in_polygons(pts, own, self.self_margin)
        xmin, ymin, xmax, ymax = snap.bounds
        m = self.wall_margin
        inner = (pts[:, 0] > xmin + m) & (pts[:, 0] < xmax - m) & (pts[:, 1] > ymin + m) & (pts[:, 1] < ymax - m)
        for cell in map(tuple, np.floor(pts[inner] / self.voxel).astype(np.int64)):
            self._voxels.add(cell)

    def map_points(self) -> np.ndarray:
        if not self._voxels:
            return np.zeros((0, 2))
        return (np.array(sorted(self._voxels), dtype=float) + 0.5) * self.voxel

    def obstacles_from_map(self) -> list[np.ndarray]:
        pts = self.map_points()
        clusters = euclidean_clusters(pts, self.cluster_tolerance, self.min_cluster_points)
        return [bounding_box(c, self.box_padding + 0.5 * self.voxel) for c in clusters]
