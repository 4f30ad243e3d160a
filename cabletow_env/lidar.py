"""2D LiDAR: ray casting from each robot's centre against all edges in the world.

The rays of all robots are intersected with all segments (obstacle and wall
edges, the load's edges, the other robots' edges) in one vectorized numpy
computation per policy step.  It is several times faster than the equivalent
loop of ``Space.segment_query_first`` calls (192 per step for 3 robots x 64
rays), which is why pymunk's query is not used here: ``cabletow bench env``
prints both timings, and ``tests/test_lidar.py`` checks that both give the
same ranges.

Static edges farther than the range from every robot cannot be hit, so each
scan keeps only those whose bounding box lies within ``max_range`` of a robot:
a grid of ``max_range / 2`` cells, filled once, gives the candidate edges of
the cells around each robot, a box test keeps the ones in range, and the ray
arithmetic runs over those.  The cost follows the obstacles near the team,
not all of them (2,000 boxes, 8,000 edges: see ``cabletow bench env
--obstacles 2000``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Lidar", "BatchLidar", "pad_static", "scan_batch"]


class Lidar:
    """Ranges (n, rays) in metres, clipped at ``max_range``; rays start at each robot's heading.

    The ranges come from :func:`scan_batch` (one world: ``B = 1`` with the static edges near the team).
    Its arrays are laid out (segments, robots, rays) so that the closest hit is a reduction over the
    segments axis (numpy reduces a short trailing axis several times slower).  Segments are the static edges
    (obstacles, walls), then the load's 4 edges, then each robot's 4 edges; a robot's rays ignore
    its own edges.
    """

    def __init__(self, n_robots: int, rays: int, max_range: float, static_polys: list[np.ndarray],
                 robot_half: tuple[float, float], load_half: tuple[float, float]):
        self.n, self.rays, self.max_range = n_robots, rays, float(max_range)
        self.offsets = np.arange(rays) * (2 * np.pi / rays)
        if static_polys:
            a = np.concatenate([p for p in static_polys])
            e = np.concatenate([np.roll(p, -1, axis=0) - p for p in static_polys])
        else:
            a, e = np.zeros((0, 2)), np.zeros((0, 2))
        self._sax, self._say = a[:, 0].copy(), a[:, 1].copy()
        self._sex, self._sey = e[:, 0].copy(), e[:, 1].copy()
        b = a + e
        self._lo = np.minimum(a, b)  # (S, 2) bounding box of each static edge
        self._hi = np.maximum(a, b)
        # local corners (anticlockwise) of the load and each robot
        halves = np.array([load_half] + [robot_half] * n_robots, dtype=float)
        self._lx = halves[:, :1] * np.array([1.0, -1.0, -1.0, 1.0])
        self._ly = halves[:, 1:] * np.array([1.0, 1.0, -1.0, -1.0])
        self._nxt = (np.arange(4) + 1) % 4
        n_team = 4 * (n_robots + 1)  # the load's edges, then each robot's
        own = np.zeros((n_team, n_robots), dtype=bool)  # (team edge, robot): the robot's own edges
        for i in range(n_robots):
            own[4 * (i + 1):4 * (i + 2), i] = True
        self._not_own = ~own
        self._n_static = len(a)
        self._cell = self.max_range / 2
        buckets: dict[tuple[int, int], list[int]] = {}
        if len(a):
            c0 = np.floor(self._lo / self._cell).astype(int)
            c1 = np.floor(self._hi / self._cell).astype(int)
            for k in range(len(a)):
                for i in range(c0[k, 0], c1[k, 0] + 1):
                    for j in range(c0[k, 1], c1[k, 1] + 1):
                        buckets.setdefault((i, j), []).append(k)
        self._buckets = {c: np.array(v, dtype=np.intp) for c, v in buckets.items()}
        self._near_cache: tuple[np.ndarray, np.ndarray] | None = None

    #: the near set is gathered for the range plus this margin (m) and reused until a robot has moved
    #: farther than the margin from where it was gathered (at 1 m/s: about once per second of motion)
    REUSE_MARGIN = 1.0

    def _near_static(self, xy: np.ndarray) -> np.ndarray:
        """Indices of static edges that may come within ``max_range`` of a robot at ``xy``: every edge whose
        bounding box meets the robots' bounding box grown by the range (a superset, and an edge may appear
        twice; extra edges cannot change a range, which is the nearest hit clipped at ``max_range``)."""
        if not np.isfinite(xy).all():
            return np.arange(self._n_static)
        cached = self._near_cache
        if cached is not None and cached[0].shape == xy.shape and np.abs(xy - cached[0]).max() <= self.REUSE_MARGIN:
            return cached[1]
        near = self._gather(xy, self.max_range + self.REUSE_MARGIN)
        self._near_cache = (np.array(xy, dtype=float), near)
        return near

    def _gather(self, xy: np.ndarray, r: float) -> np.ndarray:
        cell = self._cell
        x0, y0 = xy.min(axis=0) - r
        x1, y1 = xy.max(axis=0) + r
        i0, i1, j0, j1 = (int(np.floor(v / cell)) for v in (x0, x1, y0, y1))
        get = self._buckets.get
        found = [b for i in range(i0, i1 + 1) for j in range(j0, j1 + 1) if (b := get((i, j))) is not None]
        if not found:
            return np.zeros(0, dtype=np.intp)
        cand = np.concatenate(found)
        lo, hi = self._lo[cand], self._hi[cand]
        return cand[(lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)]

    def scan(self, state: np.ndarray) -> np.ndarray:
        """Ranges (n, rays) for the body state rows [load, robot_0, ...] (x, y, theta first)."""
        k = self._near_static(state[1:, :2])
        return scan_batch(state[None], self._sax[k][None], self._say[k][None], self._sex[k][None],
                          self._sey[k][None], self)[0]

    def hit_points(self, state: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """World points (n, rays, 2) at the measured ranges."""
        ang = state[1:, 2:3] + self.offsets[None, :]
        return np.stack([state[1:, 0:1] + ranges * np.cos(ang), state[1:, 1:2] + ranges * np.sin(ang)], axis=-1)


def pad_static(lidars: list[Lidar]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The static edges of several worlds' LiDARs as arrays (B, S_max): shorter lists are padded with
    zero-length edges at the origin, which no ray can hit (their cross product with any ray is 0, so
    ``t`` is NaN and the hit test fails), so the padded scan gives each world's own ranges exactly."""
    s_max = max(len(l_._sax) for l_ in lidars)
    out = [np.zeros((len(lidars), s_max)) for _ in range(4)]
    for b, l_ in enumerate(lidars):
        k = len(l_._sax)
        for arr, src in zip(out, (l_._sax, l_._say, l_._sex, l_._sey)):
            arr[b, :k] = src
    return tuple(out)


class BatchLidar:
    """The LiDAR of ``B`` worlds with the same team (same ``n``, rays, range and body sizes), scanned in one
    vectorized computation; each world keeps its own static edges (padded, see :func:`pad_static`)."""

    def __init__(self, lidars: list[Lidar]):
        self.proto = lidars[0]
        self.n, self.rays, self.max_range = self.proto.n, self.proto.rays, self.proto.max_range
        self.lidars = list(lidars)
        self._pad()

    def _pad(self) -> None:
        self.sax, self.say, self.sex, self.sey = pad_static(self.lidars)

    def set_world(self, b: int, lidar: Lidar) -> None:
        """World ``b`` has a new scene (after its reset)."""
        self.lidars[b] = lidar
        k = len(lidar._sax)
        if k > self.sax.shape[1]:
            self._pad()
            return
        for arr, src in zip((self.sax, self.say, self.sex, self.sey), (lidar._sax, lidar._say, lidar._sex, lidar._sey)):
            arr[b] = 0.0
            arr[b, :k] = src

    def scan(self, states: np.ndarray) -> np.ndarray:
        """Ranges (B, n, rays) for body states (B, n+1, 6).

        One world (a plain ``parallel_env``) scans through its own :meth:`Lidar.scan`, which keeps only the
        static edges near the team; several worlds scan all their (padded) static edges in one computation.
        Both give the same ranges: the ranges are minima over hits, and the edges left out cannot be hit."""
        if len(self.lidars) == 1:
            return self.lidars[0].scan(states[0])[None]
        return scan_batch(states, self.sax, self.say, self.sex, self.sey, self.proto)


def scan_batch(states: np.ndarray, sax: np.ndarray, say: np.ndarray, sex: np.ndarray, sey: np.ndarray,
               team: Lidar) -> np.ndarray:
    """Ranges (B, n, rays) of B worlds: body states (B, n+1, 6), static edges (B, S) as start point (sax, say)
    and edge vector (sex, sey); ``team`` gives the body sizes, ray offsets and range (the same in every world).

    Ray ``o + t d`` meets segment ``a + s e`` at ``t = cross(a - o, e) / cross(d, e)`` with
    ``s = cross(a - o, d) / cross(d, e)`` in [0, 1].  Two facts halve the work, with the same float32
    operations on the same operands as the direct (segments x rays) form, so the ranges are bit for bit
    the same (checked on the paper's scenes):

    * ``cross(a - o, e)`` does not depend on the ray's direction: it is computed once per (segment, robot);
    * with an even number of rays, ray ``k + rays/2`` is ray ``k`` turned by pi, i.e. ``-d``: it has the same
      ``s`` and the opposite ``t``, so one pass over ``rays/2`` lines gives both rays (``t >= 0`` forward,
      ``t <= 0`` backward).

    Measured with 32 worlds of 3 robots and 64 rays (``cabletow bench env --lidar on``): 2.1-2.6x faster
    than the direct form on ``open_field``, ``cluttered`` and random worlds (44 -> 18, 79 -> 38,
    129 -> 49 us per world).  The arithmetic runs in float32: three times faster than float64 here
    (measured), and its ~1e-6 m rounding is far below what a float32 observation keeps anyway."""
    B = states.shape[0]
    n, rays = team.n, team.rays
    c, s = np.cos(states[:, :, 2:3]), np.sin(states[:, :, 2:3])
    bx = states[:, :, 0:1] + c * team._lx - s * team._ly  # (B, n+1, 4) corners
    by = states[:, :, 1:2] + s * team._lx + c * team._ly
    f4 = np.float32
    nxt = team._nxt
    # segments (B, S, 1, 1): the static edges, then the load's 4 edges, then each robot's 4
    ax = np.concatenate((sax, bx.reshape(B, -1)), axis=1).astype(f4)[:, :, None]
    ay = np.concatenate((say, by.reshape(B, -1)), axis=1).astype(f4)[:, :, None]
    ex = np.concatenate((sex, (bx[:, :, nxt] - bx).reshape(B, -1)), axis=1).astype(f4)[:, :, None, None]
    ey = np.concatenate((sey, (by[:, :, nxt] - by).reshape(B, -1)), axis=1).astype(f4)[:, :, None, None]
    n_dir = rays // 2 if rays % 2 == 0 else rays
    ang = states[:, 1:, 2:3] + team.offsets[None, None, :n_dir]  # (B, n, n_dir)
    dx, dy = np.cos(ang).astype(f4)[:, None], np.sin(ang).astype(f4)[:, None]  # (B, 1, n, n_dir)
    aox = (ax - states[:, 1:, 0].astype(f4)[:, None, :])[..., None]  # (B, S, n, 1)
    aoy = (ay - states[:, 1:, 1].astype(f4)[:, None, :])[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (dx * ey - dy * ex)  # (B, S, n, n_dir)
        t = (aox * ey - aoy * ex) * inv
        sp = (aox * dy - aoy * dx) * inv
    n_team = 4 * (n + 1)
    hit = (sp >= 0.0) & (sp <= 1.0)
    hit[:, -n_team:] &= team._not_own[:, :, None]  # a robot's rays ignore its own edges
    inf = f4(np.inf)
    rng = np.where(hit & (t >= 0.0), t, inf).min(axis=1)  # (B, n, n_dir)
    if n_dir != rays:
        rng = np.concatenate((rng, np.where(hit & (t <= 0.0), -t, inf).min(axis=1)), axis=2)
    return np.minimum(rng, f4(team.max_range)).astype(np.float64)
