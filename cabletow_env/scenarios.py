"""Scenarios: small, self-contained descriptions of a world (the VMAS pattern).

A scenario is data: a YAML file in ``configs/scenarios/`` (or any path in the
same schema) with the keys

=============  =================================================================
``name``        identifier (string)
``description`` one line, shown by ``cabletow scenarios``
``n_robots``    default team size, 1..12
``load``        default load preset (``nominal`` or ``heavy``)
``max_cycles``  default episode length in policy steps
``bounds``      ``[xmin, ymin, xmax, ymax]`` in metres; walls stand at the bounds
``start``       the load's start pose ``{x, y, theta}`` (theta in degrees)
``goal``        ``{x, y, tolerance}`` for the load's centre (metres)
``obstacles``   list of convex obstacles, each ``{box: {center, size, angle}}``
                (angle in degrees) or ``{polygon: [[x, y], ...]}``
``random``      optional: procedural obstacles drawn from the reset seed
``overrides``   optional: env settings (same schema as ``configs/defaults.yaml``)
``start_noise`` optional: ``{xy, theta, cable}`` randomization of the start drawn
                from the reset seed: the load's position by up to ``xy`` m and
                heading by up to ``theta`` degrees (uniform), each robot at a
                fraction of ``l0`` drawn from ``cable = [lo, hi]``
                (default ``{xy: 0.1, theta: 5, cable: [0.92, 0.98]}``;
                ``{xy: 0, theta: 0, cable: [0.98, 0.98]}`` for a fixed start)
=============  =================================================================

Robots start in the formation: robot ``i`` at the drawn fraction of ``l0``
from its attachment point along the attachment's outward direction, facing
away from the load (all cables slack, close to taut).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .config import ConfigError, config_path, load_yaml
from .geometry import attachment_world, box_polygon

__all__ = ["Scenario", "ScenarioSpec", "load_scenario_spec", "scenario_names", "convex_polygon", "formation_poses"]

_KEYS = {"name", "description", "n_robots", "load", "max_cycles", "bounds", "start", "goal",
         "obstacles", "random", "overrides", "start_noise"}
DEFAULT_START_NOISE = {"xy": 0.1, "theta": 5.0, "cable": [0.92, 0.98]}
_REQUIRED = {"name", "bounds", "start", "goal"}
_RANDOM_KEYS = {"n_obstacles", "radius", "vertices", "region", "corridor_margin"}

N_ROBOTS_RANGE = (1, 12)


def scenario_names() -> list[str]:
    return sorted(p.stem for p in config_path("scenarios").glob("*.yaml"))


def _scenario_box(center: Sequence[float], size: Sequence[float], angle_deg: float) -> np.ndarray:
    """A scenario file's ``box``: vertices (4, 2), anticlockwise, starting at the corner (+w/2, -h/2) of its own
    frame (geometry.box_polygon's corners rolled by one; the planners see the edges in this order)."""
    return np.roll(box_polygon(float(center[0]), float(center[1]), math.radians(angle_deg),
                               float(size[0]), float(size[1])), 1, axis=0)


def convex_polygon(points: Sequence[Sequence[float]], where: str = "polygon") -> np.ndarray:
    """Validate a convex polygon and return its vertices anticlockwise, shape (k, 2)."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ConfigError(f"{where}: a polygon needs at least 3 [x, y] vertices, got {points!r}")
    if not np.all(np.isfinite(p)):
        raise ConfigError(f"{where}: vertices must be finite numbers")
    if np.any(np.all(np.abs(np.roll(p, -1, axis=0) - p) < 1e-9, axis=1)):
        raise ConfigError(f"{where}: two consecutive vertices coincide")
    area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    if abs(area2) < 1e-9:
        raise ConfigError(f"{where}: polygon has zero area")
    if area2 < 0:
        p = p[::-1].copy()
    e = np.roll(p, -1, axis=0) - p
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    if np.any(cross < -1e-9):
        raise ConfigError(f"{where}: polygon is not convex (obstacles must be convex polygons)")
    # all turns to the left, but a simple convex polygon turns once around (2 pi); a star that winds
    # twice (a pentagram) would pass the test above and pymunk would silently take its hull
    dots = e[:, 0] * np.roll(e[:, 0], -1) + e[:, 1] * np.roll(e[:, 1], -1)
    turning = float(np.sum(np.arctan2(cross, dots)))
    if turning > 2 * math.pi + 1e-6:
        raise ConfigError(f"{where}: polygon intersects itself (it winds {turning / (2 * math.pi):.0f} times); "
                          "obstacles must be simple convex polygons")
    return p


@dataclass(frozen=True)
class Scenario:
    """A concrete world for one episode (obstacles drawn, poses set)."""

    name: str
    description: str
    bounds: tuple[float, float, float, float]
    start: tuple[float, float, float]  # x, y, theta (rad)
    goal: tuple[float, float]
    goal_tolerance: float
    obstacles: tuple[np.ndarray, ...]


@dataclass
class ScenarioSpec:
    """The validated scenario file; :meth:`build` draws a :class:`Scenario` (random obstacles need the rng)."""

    name: str
    description: str
    n_robots: int
    load: str
    max_cycles: int
    bounds: tuple[float, float, float, float]
    start: tuple[float, float, float]
    goal: tuple[float, float]
    goal_tolerance: float
    obstacles: tuple[np.ndarray, ...]
    random: dict[str, Any] | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    data: dict[str, Any] = field(default_factory=dict)  # the validated scenario content (for pickling by content)
    start_noise: dict[str, Any] = field(default_factory=lambda: dict(DEFAULT_START_NOISE))

    def draw_start(self, rng: np.random.Generator, n: int) -> tuple[tuple[float, float, float], np.ndarray]:
        """The load's start pose and each robot's cable fraction, drawn from ``start_noise``."""
        sn = self.start_noise
        dx, dy = rng.uniform(-sn["xy"], sn["xy"], 2) if sn["xy"] > 0 else (0.0, 0.0)
        dth = math.radians(rng.uniform(-sn["theta"], sn["theta"])) if sn["theta"] > 0 else 0.0
        lo, hi = sn["cable"]
        frac = rng.uniform(lo, hi, n) if hi > lo else np.full(n, lo)
        x, y, th = self.start
        return (x + float(dx), y + float(dy), th + dth), frac

    def build(self, rng: np.random.Generator, load_half_extent: float) -> Scenario:
        obstacles = self.obstacles
        if self.random is not None:
            obstacles = obstacles + _random_obstacles(self, rng, load_half_extent)
        return Scenario(self.name, self.description, self.bounds, self.start, self.goal,
                        self.goal_tolerance, obstacles)


def load_scenario_spec(scenario: str | Path | Mapping[str, Any]) -> ScenarioSpec:
    """Load a scenario by name, by path to a YAML file, or from a mapping, and validate it."""
    if isinstance(scenario, Mapping):
        data, src = copy.deepcopy(dict(scenario)), "<mapping>"
    else:
        s = str(scenario)
        if s.endswith((".yaml", ".yml")) or "/" in s or Path(s).is_file():
            data, src = load_yaml(s), s
        else:
            names = scenario_names()
            if s not in names:
                raise ConfigError(f"unknown scenario {s!r}; allowed: {', '.join(names)} or a path to a YAML file")
            data, src = load_yaml(config_path("scenarios", f"{s}.yaml")), s
    return _validate(data, src)


def _num(v: Any, where: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")
    if positive and v <= 0:
        raise ConfigError(f"{where}: must be positive, got {v!r}")
    return float(v)


def _pose(d: Any, keys: tuple[str, ...], where: str) -> dict[str, float]:
    if not isinstance(d, Mapping):
        raise ConfigError(f"{where}: expected a mapping with keys {', '.join(keys)}, got {d!r}")
    unknown = set(d) - set(keys)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(map(str, unknown)))}; allowed: {', '.join(keys)}")
    return {k: _num(d[k], f"{where}.{k}") for k in keys if k in d}


def _validate(data: dict[str, Any], src: str) -> ScenarioSpec:
    unknown = set(data) - _KEYS
    if unknown:
        raise ConfigError(f"scenario {src}: unknown key(s) {', '.join(sorted(map(str, unknown)))}; "
                          f"allowed: {', '.join(sorted(_KEYS))}")
    missing = _REQUIRED - set(data)
    if missing:
        raise ConfigError(f"scenario {src}: missing key(s) {', '.join(sorted(missing))}")
    where = f"scenario {data['name']!r}"
    n = data.get("n_robots", 3)
    if isinstance(n, bool) or not isinstance(n, int) or not N_ROBOTS_RANGE[0] <= n <= N_ROBOTS_RANGE[1]:
        raise ConfigError(f"{where}.n_robots: must be an integer from 1 to 12, got {n!r}")
    max_cycles = data.get("max_cycles", 1000)
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1:
        raise ConfigError(f"{where}.max_cycles: must be a positive integer, got {max_cycles!r}")
    b = data["bounds"]
    if not isinstance(b, (list, tuple)) or len(b) != 4:
        raise ConfigError(f"{where}.bounds: expected [xmin, ymin, xmax, ymax], got {b!r}")
    bounds = tuple(_num(v, f"{where}.bounds") for v in b)
    if bounds[2] - bounds[0] <= 0 or bounds[3] - bounds[1] <= 0:
        raise ConfigError(f"{where}.bounds: xmax > xmin and ymax > ymin required, got {b!r}")
    st = _pose(data["start"], ("x", "y", "theta"), f"{where}.start")
    start = (st.get("x", 0.0), st.get("y", 0.0), math.radians(st.get("theta", 0.0)))
    g = _pose(data["goal"], ("x", "y", "tolerance"), f"{where}.goal")
    if "x" not in g or "y" not in g:
        raise ConfigError(f"{where}.goal: needs x and y")
    tol = g.get("tolerance", 0.3)
    if tol <= 0:
        raise ConfigError(f"{where}.goal.tolerance: must be positive, got {tol!r}")
    for label, (x, y) in (("start", start[:2]), ("goal", (g["x"], g["y"]))):
        if not (bounds[0] < x < bounds[2] and bounds[1] < y < bounds[3]):
            raise ConfigError(f"{where}.{label}: ({x}, {y}) lies outside the bounds {list(bounds)}")
    obstacles = []
    for k, ob in enumerate(data.get("obstacles") or []):
        w = f"{where}.obstacles[{k}]"
        if not isinstance(ob, Mapping) or len(ob) != 1 or next(iter(ob)) not in ("box", "polygon"):
            raise ConfigError(f"{w}: expected {{box: {{center, size, angle}}}} or {{polygon: [[x, y], ...]}}, got {ob!r}")
        kind, spec = next(iter(ob.items()))
        if kind == "box":
            if not isinstance(spec, Mapping):
                raise ConfigError(f"{w}.box: expected a mapping with center, size, angle")
            bad = set(spec) - {"center", "size", "angle"}
            if bad:
                raise ConfigError(f"{w}.box: unknown key(s) {', '.join(sorted(bad))}; allowed: center, size, angle")
            try:
                c = [_num(v, f"{w}.box.center") for v in spec["center"]]
                sz = [_num(v, f"{w}.box.size", positive=True) for v in spec["size"]]
            except (KeyError, TypeError) as e:
                raise ConfigError(f"{w}.box: needs center [x, y] and size [w, h]") from e
            if len(c) != 2 or len(sz) != 2:
                raise ConfigError(f"{w}.box: center and size must have two numbers each")
            obstacles.append(_scenario_box(c, sz, _num(spec.get("angle", 0.0), f"{w}.box.angle")))
        else:
            obstacles.append(convex_polygon(spec, f"{w}.polygon"))
        o = obstacles[-1]
        if (o.min(axis=0) < np.array(bounds[:2]) - 1e-9).any() or (o.max(axis=0) > np.array(bounds[2:]) + 1e-9).any():
            raise ConfigError(f"{w}: spans x {o[:, 0].min():g}..{o[:, 0].max():g}, y {o[:, 1].min():g}..{o[:, 1].max():g}, "
                              f"outside the bounds {list(bounds)}")
    rnd = data.get("random")
    if rnd is not None:
        if not isinstance(rnd, Mapping):
            raise ConfigError(f"{where}.random: expected a mapping")
        bad = set(rnd) - _RANDOM_KEYS
        if bad:
            raise ConfigError(f"{where}.random: unknown key(s) {', '.join(sorted(bad))}; allowed: {', '.join(sorted(_RANDOM_KEYS))}")
        rnd = {"n_obstacles": [3, 6], "radius": [0.3, 0.8], "vertices": [3, 7],
               "region": [bounds[0], bounds[1], bounds[2], bounds[3]], "corridor_margin": 0.05, **rnd}
    load = data.get("load", "nominal")
    if not isinstance(load, str):
        raise ConfigError(f"{where}.load: expected a preset name, got {load!r}")
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where}.overrides: expected a mapping")
    sn = data.get("start_noise") or {}
    if not isinstance(sn, Mapping) or set(sn) - set(DEFAULT_START_NOISE):
        raise ConfigError(f"{where}.start_noise: expected a mapping with keys xy, theta, cable, got {sn!r}")
    sn = {**DEFAULT_START_NOISE, **sn}
    for k in ("xy", "theta"):
        if _num(sn[k], f"{where}.start_noise.{k}") < 0:
            raise ConfigError(f"{where}.start_noise.{k}: must be >= 0, got {sn[k]!r}")
    cab = sn["cable"]
    if (not isinstance(cab, (list, tuple)) or len(cab) != 2
            or not 0 < _num(cab[0], f"{where}.start_noise.cable") <= _num(cab[1], f"{where}.start_noise.cable") <= 1):
        raise ConfigError(f"{where}.start_noise.cable: expected [lo, hi] with 0 < lo <= hi <= 1, got {cab!r}")
    return ScenarioSpec(
        name=str(data["name"]), description=str(data.get("description", "")), n_robots=n, load=load,
        max_cycles=max_cycles, bounds=bounds, start=start, goal=(g["x"], g["y"]), goal_tolerance=tol,
        obstacles=tuple(obstacles), random=dict(rnd) if rnd is not None else None,
        overrides=dict(overrides), source=src, data=data,  # a fresh copy: a YAML load or a deep copy of the mapping
        start_noise={"xy": float(sn["xy"]), "theta": float(sn["theta"]), "cable": [float(cab[0]), float(cab[1])]},
    )


def formation_poses(load_pose: Sequence[float], attachments: Sequence[Sequence[float]], l0: float,
                    fraction: float | Sequence[float] = 0.98) -> np.ndarray:
    """Start poses (n, 3) of the robots: along each attachment's outward direction, facing outward,
    at ``fraction`` (one number, or one per robot) of ``l0`` from the attachment point."""
    x, y, th = load_pose
    c, s = math.cos(th), math.sin(th)
    fr = np.broadcast_to(np.asarray(fraction, dtype=float), (len(attachments),))
    out = []
    for (ax, ay), fraction in zip(attachments, fr):
        alpha = math.atan2(ay, ax)
        wx, wy = attachment_world(x, y, c, s, ax, ay)
        d = th + alpha
        out.append((wx + fraction * l0 * math.cos(d), wy + fraction * l0 * math.sin(d), d))
    return np.array(out)


def _random_obstacles(spec: ScenarioSpec, rng: np.random.Generator, load_half: float) -> tuple[np.ndarray, ...]:
    """Draw convex obstacles until start, goal and a load-wide corridor are free (at most 200 tries)."""
    r = spec.random
    assert r is not None
    for _ in range(200):
        k = int(rng.integers(r["n_obstacles"][0], r["n_obstacles"][1] + 1))
        obs = []
        for _ in range(k):
            nv = int(rng.integers(r["vertices"][0], r["vertices"][1] + 1))
            rad = float(rng.uniform(*r["radius"]))
            cx = float(rng.uniform(r["region"][0], r["region"][2]))
            cy = float(rng.uniform(r["region"][1], r["region"][3]))
            ang = np.sort(rng.uniform(0, 2 * np.pi, nv)) if nv > 3 else np.array([0, 2.1, 4.2]) + rng.uniform(0, 6.28)
            # a random affine squash of a polygon inscribed in a circle stays convex
            pts = np.stack([np.cos(ang), np.sin(ang)], axis=1) * rad
            sq = rng.uniform(0.5, 1.0)
            rot = rng.uniform(0, np.pi)
            m = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]]) @ np.diag([1.0, sq])
            pts = pts @ m.T + [cx, cy]
            try:
                obs.append(convex_polygon(pts))
            except ConfigError:
                continue
        if _clear_of(obs, spec.start[:2], 1.6 + 0.3) and _clear_of(obs, spec.goal, load_half + 0.5) \
                and _corridor_exists(obs, spec, load_half + r["corridor_margin"]):
            return tuple(obs)
    raise ConfigError(f"scenario {spec.name!r}: could not draw obstacles with a free corridor in 200 tries; "
                      "reduce random.n_obstacles or random.radius")


def _point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly, np.roll(poly, -1, axis=0)
    e = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.einsum("ij,ij->i", e, e), 0, 1)
    d = np.min(np.linalg.norm(a + t[:, None] * e - p, axis=1))
    inside = np.all(e[:, 0] * (p[1] - a[:, 1]) - e[:, 1] * (p[0] - a[:, 0]) >= 0)
    return 0.0 if inside else float(d)


def _clear_of(obs: list[np.ndarray], point: Sequence[float], radius: float) -> bool:
    p = np.asarray(point, dtype=float)
    return all(_point_polygon_distance(p, o) > radius for o in obs)


def _corridor_exists(obs: list[np.ndarray], spec: ScenarioSpec, clearance: float, res: float = 0.1) -> bool:
    """Whether a disc of radius ``clearance`` can move from start to goal (flood fill on a ``res`` grid)."""
    from .feasibility import free_grid, reachable

    x0, y0 = spec.bounds[:2]
    free = free_grid(obs, spec.bounds, clearance, res)

    def cell(p):
        return (int(np.clip((p[0] - x0) // res, 0, free.shape[0] - 1)),
                int(np.clip((p[1] - y0) // res, 0, free.shape[1] - 1)))

    return reachable(free, cell(spec.start), cell(spec.goal))
