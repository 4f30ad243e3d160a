"""2D LiDAR: ray casting from each robot's centre against all edges in the world.

The rays of all robots are intersected with all segments (obstacle and wall
edges, the load's edges, the other robots' edges) in one loop compiled by
numba per policy step.  It is several times faster than the equivalent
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

import functools

import numpy as np

__all__ = ["Lidar", "BatchLidar", "pad_static", "scan_batch"]


class Lidar:
    """Ranges (n, rays) in metres, clipped at ``max_range``; rays start at each robot's heading.

    The ranges come from :func:`scan_batch` (one world: ``B = 1`` with the static edges near the team).
    Segments are the static edges (obstacles, walls), then the load's 4 edges, then each robot's 4 edges; a
    robot's rays ignore its own edges.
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
    ``s = cross(a - o, d) / cross(d, e)`` in [0, 1]; the range is the smallest ``t >= 0`` clipped at the range.
    Two facts halve the work:

    * ``cross(a - o, e)`` does not depend on the ray's direction: it is computed once per (segment, robot);
    * with an even number of rays, ray ``k + rays/2`` is ray ``k`` turned by pi, i.e. ``-d``: it has the same
      ``s`` and the opposite ``t``, so one pass over ``rays/2`` lines gives both rays (``t >= 0`` forward,
      ``t <= 0`` backward).

    The loop runs compiled (:func:`_kernel`), in float32: three times faster than float64 in the numpy form it
    replaced (measured), and its ~1e-6 m rounding is far below what a float32 observation keeps anyway.  On
    1,435 recorded scans (random worlds, ``cluttered``, ``narrow_gap``, ``open_field``; 1-12 robots; single
    envs and batches of 4-16 worlds) it gives the numpy form's ranges bit for bit at 3.3x its speed (61 against
    203 us per single-env scan, 283 against 1,017 us per batch; ad hoc comparison in one process)."""
    B = states.shape[0]
    n, rays = team.n, team.rays
    n_dir = rays // 2 if rays % 2 == 0 else rays
    ang = states[:, 1:, 2:3] + team.offsets[None, None, :n_dir]  # (B, n, n_dir)
    rng = np.empty((B, n, rays), dtype=np.float32)
    _kernel()(states, np.cos(states[:, :, 2]), np.sin(states[:, :, 2]), sax, say, sex, sey, team._lx, team._ly,
              team._nxt, np.cos(ang), np.sin(ang), team._not_own, np.float32(team.max_range), rng)
    return rng.astype(np.float64)


@functools.cache
def _kernel():
    """:func:`scan_batch`'s arithmetic, compiled by numba: the team's edges from the body poses (float64), then
    the (segments x robots x rays) loop (float32) with a running minimum instead of (B, S, n, rays / 2) arrays.

    The trigonometric functions stay in numpy (the caller passes cos and sin), and every other operation is
    the one of the vectorized numpy form this replaced, in the same precision, on the same operands, in the same
    order (numba does not contract ``a * b - c * d`` into fused multiply-adds unless ``fastmath`` is on), so
    the ranges are the same bit for bit (:func:`scan_batch`)."""
    from .jit import njit

    @njit(error_model="numpy")  # a ray parallel to an edge divides by zero: inf/NaN, no hit, as in numpy
    def scan(states, cth, sth, sax, say, sex, sey, lx, ly, nxt, cang, sang, not_own, max_range, out):
        B, s_static = sax.shape
        n, n_dir = cang.shape[1], cang.shape[2]
        n_team = not_own.shape[0]  # 4 edges each of the load and the n robots
        S = s_static + n_team
        ax = np.empty(S, np.float32)
        ay = np.empty(S, np.float32)
        ex = np.empty(S, np.float32)
        ey = np.empty(S, np.float32)
        aox = np.empty(S, np.float32)
        aoy = np.empty(S, np.float32)
        cae = np.empty(S, np.float32)
        bx = np.empty(4)
        by = np.empty(4)
        one, zero, inf = np.float32(1.0), np.float32(0.0), np.float32(np.inf)
        both = out.shape[2] != n_dir  # an even ray count: ray k + rays / 2 is ray k reversed
        for b in range(B):
            # segments: the static edges, then the load's 4 edges, then each robot's 4 (corners anticlockwise)
            for j in range(s_static):
                ax[j], ay[j] = np.float32(sax[b, j]), np.float32(say[b, j])
                ex[j], ey[j] = np.float32(sex[b, j]), np.float32(sey[b, j])
            for m in range(n + 1):
                x, y, c, s = states[b, m, 0], states[b, m, 1], cth[b, m], sth[b, m]
                for q in range(4):
                    bx[q] = x + c * lx[m, q] - s * ly[m, q]
                    by[q] = y + s * lx[m, q] + c * ly[m, q]
                for q in range(4):
                    j = s_static + 4 * m + q
                    ax[j], ay[j] = np.float32(bx[q]), np.float32(by[q])
                    ex[j], ey[j] = np.float32(bx[nxt[q]] - bx[q]), np.float32(by[nxt[q]] - by[q])
            for i in range(n):
                ox, oy = np.float32(states[b, i + 1, 0]), np.float32(states[b, i + 1, 1])
                for j in range(S):  # a - o and cross(a - o, e) do not depend on the ray
                    aox[j] = ax[j] - ox
                    aoy[j] = ay[j] - oy
                    cae[j] = aox[j] * ey[j] - aoy[j] * ex[j]
                for k in range(n_dir):
                    dxk, dyk = np.float32(cang[b, i, k]), np.float32(sang[b, i, k])
                    fwd, bwd = inf, inf
                    for j in range(S):
                        if j >= s_static and not not_own[j - s_static, i]:
                            continue  # a robot's rays ignore its own edges
                        inv = one / (dxk * ey[j] - dyk * ex[j])
                        sp = (aox[j] * dyk - aoy[j] * dxk) * inv
                        if sp >= zero and sp <= one:
                            t = cae[j] * inv
                            if t >= zero and t < fwd:
                                fwd = t
                            if t <= zero and -t < bwd:
                                bwd = -t
                    out[b, i, k] = min(fwd, max_range)
                    if both:
                        out[b, i, k + n_dir] = min(bwd, max_range)

    return scan
