"""The cable-towing PettingZoo parallel environment (see ``cabletow_v0`` for the documentation page)."""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .config import ConfigError, load_defaults, merge_checked, suggest
from .feasibility import check_world
from .geometry import Clearance
from .lidar import Lidar
from .metrics import EpisodeMetrics
from .observation import ObservationLayout
from .params import CableParams, LoadParams, PhysicalParams, RobotParams
from .physics import WALL_RADIUS, World
from .scenarios import N_ROBOTS_RANGE, Scenario, formation_poses, load_scenario_spec
from .snapshot import BodyState, CableState, Snapshot
from .stages import STATE_CLIP, Worlds, state_vectors

__all__ = ["CableTowEnv", "ENV_KWARGS", "UnknownArgumentError"]

ENV_KWARGS = ("scenario", "n_robots", "load", "max_cycles", "render_mode", "lidar", "physics", "lidar_config",
              "observation", "cables", "reward", "termination")


class UnknownArgumentError(ConfigError, TypeError):
    """An unknown keyword argument to the env (a ``TypeError`` as Python gives, and a ``ConfigError``)."""


def _resolve_config(spec_overrides: Mapping[str, Any], kw_sections: Mapping[str, Any]) -> dict[str, Any]:
    cfg = load_defaults()
    cfg = merge_checked(cfg, spec_overrides, "scenario.overrides", open_keys=("load_presets",))
    cfg = merge_checked(cfg, kw_sections, "env config", open_keys=("load_presets",))
    return cfg


def _params_from_config(phys: dict[str, Any], n: int, load: str) -> PhysicalParams:
    presets = phys["load_presets"]
    if load not in presets:
        raise ConfigError(f"unknown load preset {load!r}; allowed: {', '.join(sorted(presets))}")
    try:
        lp = LoadParams(**{**phys["load"], **presets[load]})
        rp = RobotParams(**phys["robot"])
        cp = CableParams(**phys["cable"])
    except TypeError as e:
        raise ConfigError(f"physics: {e}") from e
    for where, obj in (("physics.load", lp), ("physics.robot", rp), ("physics.cable", cp)):
        for k, v in vars(obj).items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{where}.{k}: expected a finite number, got {v!r}")
            if k in ("mu_tan", "mu_tor", "f_min_fraction"):
                if v < 0:
                    raise ConfigError(f"{where}.{k}: must be >= 0, got {v}")
            elif v <= 0:
                raise ConfigError(f"{where}.{k}: must be positive, got {v}")
    if cp.min_length >= cp.length:
        raise ConfigError(f"physics.cable.min_length ({cp.min_length}) must be below physics.cable.length ({cp.length})")
    att = phys.get("attachments")
    if att is not None:
        if not isinstance(att, (list, tuple)) or len(att) != n:
            raise ConfigError(f"physics.attachments: expected a list of {n} [x, y] points (one per robot), got {att!r}")
        pts = []
        for k, p in enumerate(att):
            try:
                x, y = float(p[0]), float(p[1])
            except (TypeError, ValueError, IndexError, KeyError) as e:
                raise ConfigError(f"physics.attachments[{k}]: expected [x, y], got {p!r}") from e
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ConfigError(f"physics.attachments[{k}]: expected finite numbers, got {p!r}")
            if abs(abs(x) - lp.width / 2) > 1e-6 and abs(abs(y) - lp.height / 2) > 1e-6 or \
                    abs(x) > lp.width / 2 + 1e-6 or abs(y) > lp.height / 2 + 1e-6:
                raise ConfigError(f"physics.attachments[{k}]: ({x}, {y}) is not on the load's surface "
                                  f"(|x| = {lp.width / 2} or |y| = {lp.height / 2})")
            pts.append((x, y))
        att = tuple(pts)
    for k in ("policy_dt",):
        if phys[k] <= 0:
            raise ConfigError(f"physics.{k}: must be positive, got {phys[k]}")
    for k in ("substeps", "solver_iterations"):
        if phys[k] < 1:
            raise ConfigError(f"physics.{k}: must be a positive integer, got {phys[k]}")
    return PhysicalParams(load=lp, robot=rp, cable=cp, n_robots=n, attachments=att or (),
                          policy_dt=phys["policy_dt"], substeps=int(phys["substeps"]),
                          solver_iterations=int(phys["solver_iterations"]))


class CableTowEnv(ParallelEnv):
    """n robots towing one box with cables; see :mod:`cabletow_env.cabletow_v0`."""

    metadata = {"render_modes": ["human", "rgb_array"], "name": "cabletow_v0", "is_parallelizable": True,
                "render_fps": 20}

    def __init__(self, scenario: Any = "open_field", n_robots: int | None = None, load: str | None = None,
                 max_cycles: int | None = None, render_mode: str | None = None, lidar: bool | int | None = None,
                 physics: Mapping[str, Any] | None = None, lidar_config: Mapping[str, Any] | None = None,
                 observation: Mapping[str, Any] | None = None, cables: Mapping[str, Any] | None = None,
                 reward: Mapping[str, Any] | None = None, termination: Mapping[str, Any] | None = None,
                 **unknown: Any):
        if unknown:
            key = sorted(unknown)[0]
            raise UnknownArgumentError(f"unknown keyword argument {key!r}{suggest(str(key), list(ENV_KWARGS))}; "
                                       f"allowed: {', '.join(ENV_KWARGS)}")
        self._init_kwargs = dict(scenario=scenario, n_robots=n_robots, load=load, max_cycles=max_cycles,
                                 render_mode=render_mode, lidar=lidar, physics=physics, lidar_config=lidar_config,
                                 observation=observation, cables=cables, reward=reward, termination=termination)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not supported; allowed: None, "
                             + ", ".join(repr(m) for m in self.metadata["render_modes"]))
        self.render_mode = render_mode
        self.spec_ = load_scenario_spec(scenario)
        # pickles carry the scenario by content (see __getstate__), never by a path that may move or change
        self._init_kwargs["scenario"] = self.spec_.data
        n = self.spec_.n_robots if n_robots is None else n_robots
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not N_ROBOTS_RANGE[0] <= n <= N_ROBOTS_RANGE[1]:
            raise ValueError(f"n_robots must be an integer from 1 to 12, got {n!r}")
        self.n = int(n)
        self.max_cycles = self.spec_.max_cycles if max_cycles is None else max_cycles
        if isinstance(self.max_cycles, bool) or not isinstance(self.max_cycles, (int, np.integer)) or self.max_cycles < 1:
            raise ValueError(f"max_cycles must be a positive integer, got {max_cycles!r}")
        sections = {k: v for k, v in dict(physics=physics, lidar=lidar_config, observation=observation,
                                           cables=cables, reward=reward, termination=termination).items()
                    if v is not None}
        cfg = _resolve_config(self.spec_.overrides, sections)
        if lidar is not None:
            if isinstance(lidar, (bool, np.bool_)):
                cfg["lidar"]["enabled"] = bool(lidar)
            elif isinstance(lidar, (int, np.integer)) and lidar > 0:
                cfg["lidar"]["enabled"], cfg["lidar"]["rays"] = True, int(lidar)
            elif isinstance(lidar, Mapping):
                raise ValueError(f"lidar takes True, False or a ray count, got the mapping {dict(lidar)!r}; "
                                 f"LiDAR settings (enabled, rays, range) go in lidar_config, "
                                 f"e.g. lidar_config={dict(lidar)!r}")
            else:
                raise ValueError(f"lidar must be True, False or a positive ray count, got {lidar!r}")
        if cfg["lidar"]["rays"] < 1 or cfg["lidar"]["range"] <= 0:
            raise ValueError("lidar.rays must be >= 1 and lidar.range > 0")
        if not 0 < cfg["cables"]["slack_off"] <= cfg["cables"]["taut_on"] <= 1.0:
            raise ValueError("cables: need 0 < slack_off <= taut_on <= 1")
        if cfg["observation"]["teammates"] < 0:
            raise ValueError("observation.teammates must be >= 0")
        self.config = cfg
        self.load_name = self.spec_.load if load is None else load
        self.params = _params_from_config(cfg["physics"], self.n, self.load_name)
        check_world(self.spec_, self.params, WALL_RADIUS)
        self.lidar_on = bool(cfg["lidar"]["enabled"])
        self.layout = ObservationLayout(cfg["observation"]["teammates"], cfg["lidar"]["rays"] if self.lidar_on else 0)

        self.possible_agents = [f"robot_{i}" for i in range(self.n)]
        self.agents: list[str] = []
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_space = spaces.Box(self.layout.low, self.layout.high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_spaces = {a: copy.deepcopy(obs_space) for a in self.possible_agents}
        self.action_spaces = {a: copy.deepcopy(act_space) for a in self.possible_agents}
        sdim = 7 + 7 * self.n + 4 * self.n + 2 + 1
        big = np.full(sdim, STATE_CLIP, dtype=np.float32)
        self.state_space = spaces.Box(-big, big, dtype=np.float32)
        self._scale = np.array(self.params.robot.action_scale)
        self._renderer = None
        self.world: World | None = None
        self.scenario: Scenario | None = None
        self._np_random = np.random.default_rng()

    # ---------------------------------------------------------------- spaces
    # Plain dict look-ups: the same object on every call (as PettingZoo asks), and, unlike an lru_cache on
    # the method, no cache that holds a reference to every env ever queried.
    def observation_space(self, agent: str) -> spaces.Box:
        try:
            return self.observation_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}") from None

    def action_space(self, agent: str) -> spaces.Box:
        try:
            return self.action_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}") from None

    def _require_reset(self, what: str) -> None:
        if self.world is None:
            raise RuntimeError(f"{what} called before the first reset(); call reset() first")

    # ---------------------------------------------------------------- reset
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
            for i, a in enumerate(self.possible_agents):
                self.action_spaces[a].seed(seed + i)
                self.observation_spaces[a].seed(seed + i)
        self._replay = {"rng_state": copy.deepcopy(self._np_random.bit_generator.state), "actions": []}
        lp = self.params.load
        self.scenario = self.spec_.build(self._np_random, 0.5 * math.hypot(lp.width, lp.height))
        sc = self.scenario
        start, fractions = self.spec_.draw_start(self._np_random, self.n)
        robot_poses = formation_poses(start, self.params.attachments, self.params.cable.length, fractions)
        self.world = World(self.params, sc.bounds, sc.obstacles, start, robot_poses)
        bad = self.world.shapes_in_collision()
        if bad:
            raise ValueError(f"scenario {sc.name!r} with n_robots={self.n}: start pose in collision "
                             f"({', '.join(bad)} overlap an obstacle or each other); move start or obstacles")
        # the walls' inner surfaces (the wall segments have a radius) as seen by the LiDAR
        x0, y0, x1, y1 = sc.bounds
        r = WALL_RADIUS
        walls = np.array([[x0 + r, y0 + r], [x1 - r, y0 + r], [x1 - r, y1 - r], [x0 + r, y1 - r]], dtype=float)
        rp = self.params.robot
        self._lidar = Lidar(self.n, self.layout.lidar_rays, self.config["lidar"]["range"],
                            list(sc.obstacles) + [walls], (rp.length / 2, rp.width / 2),
                            (lp.width / 2, lp.height / 2)) if self.lidar_on else None
        self._clearance = Clearance(list(sc.obstacles), [(lp.width / 2, lp.height / 2)]
                                    + [(rp.length / 2, rp.width / 2)] * self.n)
        self._body_radius = np.array([0.5 * math.hypot(lp.width, lp.height)]
                                     + [0.5 * math.hypot(rp.length, rp.width)] * self.n)
        self._goal = np.array(sc.goal, dtype=float)
        self.agents = list(self.possible_agents)
        self._agent_set = set(self.agents)
        self.metrics = EpisodeMetrics(self.n)
        self._steps = 0
        self._state = self.world.body_state()
        att, length, angle = self.world.cable_geometry(self._state)
        self._taut = length >= self.config["cables"]["taut_on"] * self.params.cable.length
        self._crossing = self.world.cable_crossings(att, self._state[1:, :2])
        self._dist = float(np.hypot(*(self._state[0, :2] - self._goal)))
        self._geom = (att, length, angle)
        self._lidar_ranges = self._lidar.scan(self._state) if self._lidar else None
        self._update_clearance()
        obs = self._observe()
        infos = self._infos(np.zeros(self.n, dtype=bool))
        if self.render_mode == "human":
            self.render()
        return obs, infos

    # ---------------------------------------------------------------- step
    def check_action(self, agent: str, value: Any) -> np.ndarray:
        """One agent's action as a float64 (3,) array, clipped to [-1, 1]; ``ValueError`` naming the agent otherwise.

        Accepted: a real-valued (integer or floating) array or sequence of 3 finite numbers.  Rejected,
        because a conversion would silently change the value: None, strings (also numeric ones), bools,
        complex numbers (the imaginary part would be dropped), masked arrays (the mask would be ignored)
        and object arrays."""
        if value is None:
            raise ValueError(f"action for {agent} is None; expected 3 finite numbers (sagittal, lateral, yaw rate)")
        if isinstance(value, np.ma.MaskedArray):
            raise ValueError(f"action for {agent} is a masked array; masked values have no meaning as an action, "
                             "pass a plain array of 3 finite numbers")
        if isinstance(value, (str, bytes)):
            raise ValueError(f"action for {agent} is a string ({value!r}); expected 3 finite numbers")
        if isinstance(value, (list, tuple)):
            for x in value:
                if isinstance(x, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or x is None:
                    raise ValueError(f"action for {agent} contains {x!r} ({type(x).__name__}); "
                                     "expected 3 real numbers (int or float)")
        try:
            v = np.asarray(value)
        except (ValueError, TypeError) as e:
            raise ValueError(f"action for {agent} is not an array of numbers (ragged or mixed: {e}); "
                             "expected shape (3,)") from None
        if v.dtype.kind not in "iuf":
            kinds = {"b": "bool", "c": "complex", "U": "string", "S": "bytes", "O": "object", "M": "datetime",
                     "m": "timedelta", "V": "void"}
            raise ValueError(f"action for {agent} has dtype {v.dtype} ({kinds.get(v.dtype.kind, v.dtype.kind)}); "
                             "expected real numbers (int or float)")
        if v.shape != (3,):
            raise ValueError(f"action for {agent} must have shape (3,) (sagittal, lateral, yaw rate), "
                             f"got shape {v.shape}")
        v = v.astype(np.float64)
        if not np.isfinite(v).all():
            raise ValueError(f"action for {agent} contains NaN or inf; actions must be finite numbers in [-1, 1]")
        return np.clip(v, -1.0, 1.0)

    def _check_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        if actions.keys() != self._agent_set:
            unknown = sorted(map(str, set(actions) - self._agent_set))
            missing = sorted(self._agent_set - set(actions))
            msg = []
            if unknown:
                msg.append(f"unknown agent(s) {', '.join(map(repr, unknown))}")
            if missing:
                msg.append(f"missing action(s) for {', '.join(missing)}")
            raise ValueError("; ".join(msg) + f"; expected one action for each of {', '.join(self.agents)}")
        vals = [actions[ag] for ag in self.agents]
        # fast path: plain float arrays (what policies and Box.sample() give) are stacked in one call
        if all(type(v) is np.ndarray and v.dtype.kind == "f" and v.shape == (3,) for v in vals):
            a = np.array(vals, dtype=np.float64)
            if np.isfinite(a).all():
                return np.clip(a, -1.0, 1.0)
        return np.stack([self.check_action(ag, v) for ag, v in zip(self.agents, vals)])

    def step(self, actions: Mapping[str, Any]):
        self._require_reset("step()")
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        a = self._check_actions(actions)
        self._replay["actions"].append(a)
        core = self._worlds()
        out = core.step(a[None])
        self._state, self._geom = core.state[0], (core.att[0], core.length[0], core.angle[0])
        self._taut, self._crossing, self._dist = core.taut[0], core.crossing[0], float(core.dist[0])
        self._steps = int(core.steps[0])
        if self._lidar is not None:
            self._lidar_ranges = core.lidar_ranges[0]
        obs = {a_: out.obs[0, i] for i, a_ in enumerate(self.possible_agents)}
        r, ended, truncated = float(out.reward[0]), bool(out.terminated[0]), bool(out.truncated[0])
        rewards = dict.fromkeys(self.agents, r)
        terminations = dict.fromkeys(self.agents, ended)
        truncations = dict.fromkeys(self.agents, truncated)
        infos = dict(zip(self.possible_agents, core.infos(0, out.collided[0])))
        if ended or truncated:
            ep = self.metrics.as_dict()
            for a_ in self.agents:
                infos[a_]["episode"] = ep
                infos[a_]["end_reason"] = self.metrics.end_reason[0]
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    # ---------------------------------------------------------------- helpers
    def _worlds(self) -> Worlds:
        """This env's world as a :class:`Worlds` of one (the stages shared with the batched env), built once
        per episode."""
        core = getattr(self, "_core", None)
        if core is None or core.worlds[0] is not self.world:
            core = self._core = Worlds([self], metrics=self.metrics)
        return core

    def _update_clearance(self) -> None:
        if self._clearance.empty:
            return
        d = self._clearance.team(self._state)
        if d < self.metrics.min_clearance[0]:
            self.metrics.min_clearance[0] = d

    def _observe(self) -> dict[str, np.ndarray]:
        o = self.layout.build(self._state, *self._geom, self.world.tension, self._taut.astype(float), self._goal,
                              self.params.cable.length, self._lidar_ranges, self.config["lidar"]["range"])
        return {a: o[i] for i, a in enumerate(self.possible_agents) if a in self._agent_set}

    def _infos(self, collided: np.ndarray) -> dict[str, dict[str, Any]]:
        att, length, angle = self._geom
        t = self.world.tension
        return {a: {"cable_length": float(length[i]), "cable_angle": float(angle[i]), "tension": float(t[i]),
                    "taut": bool(self._taut[i]), "cable_crosses_obstacle": bool(self._crossing[i]),
                    "collision": bool(collided[i]), "touching": bool(self.world.touch[1 + i] > 0)}
                for i, a in enumerate(self.possible_agents) if a in self._agent_set}

    # ---------------------------------------------------------------- extras
    def state(self) -> np.ndarray:
        """Global state: load (x, y, cos, sin, vx, vy, omega), each robot (same 7), each cable
        (length/l0, angle, tension/200, taut), goal (x, y), elapsed fraction of max_cycles."""
        self._require_reset("state()")
        _, length, angle = self._geom
        return state_vectors(self._state[None], length[None], angle[None], np.asarray(self.world.tension)[None],
                             self._taut[None], np.array([self.params.cable.length]), np.asarray(self._goal)[None],
                             np.array([self._steps]), np.array([self.max_cycles]))[0]

    def load_clearance(self) -> float:
        """Distance (m) from the load's box to the nearest obstacle now (about 0 in contact, the boundaries'
        distance; inf without obstacles)."""
        self._require_reset("load_clearance()")
        return float(self._clearance.body(self._state, 0))

    def body_states(self) -> np.ndarray:
        """Body states ``(n + 1, 6)`` float64, rows [load, robot_0, ...], columns x, y, theta (world, m and
        rad), vx, vy (world, m/s), omega (rad/s): a copy, the cheap per-step readout (a few us, where
        :meth:`snapshot` builds ~100-400 us of records) for code that needs only poses."""
        self._require_reset("body_states()")
        return np.array(self._state, dtype=float)

    def cable_crossings(self) -> np.ndarray:
        """``(n,)`` bool, a copy: whether each robot's cable, as the straight segment from the robot to its
        attachment point on the load, crosses an obstacle now (the infos' ``cable_crosses_obstacle``)."""
        self._require_reset("cable_crossings()")
        return np.array(self._crossing, dtype=bool)

    def snapshot(self) -> Snapshot:
        """A plain, read-only record of the world for planners (no pymunk objects)."""
        self._require_reset("snapshot()")
        st = self._state
        att, length, angle = self._geom
        t = self.world.tension
        bodies = [BodyState(*map(float, row)) for row in st]
        cables = tuple(CableState(float(length[i]), float(angle[i]), float(max(t[i], 0.0)), bool(self._taut[i]),
                                  tuple(map(float, self.params.attachments[i])), (float(att[i, 0]), float(att[i, 1])),
                                  bool(self._crossing[i])) for i in range(self.n))
        obstacles = []
        for o in self.scenario.obstacles:
            arr = np.array(o, dtype=float)
            arr.setflags(write=False)
            obstacles.append(arr)
        sc = self.scenario
        return Snapshot(time=self._steps * self.params.policy_dt, step=self._steps, load=bodies[0],
                        robots=tuple(bodies[1:]), cables=cables, obstacles=tuple(obstacles),
                        goal=(float(sc.goal[0]), float(sc.goal[1])), goal_tolerance=float(sc.goal_tolerance),
                        bounds=tuple(map(float, sc.bounds)), params=self.params, scenario=sc.name)

    def lidar_points(self) -> list[np.ndarray] | None:
        """World-frame LiDAR hit points per robot from the last step (rays at max range excluded)."""
        self._require_reset("lidar_points()")
        if self._lidar_ranges is None:
            return None
        r = self.config["lidar"]["range"]
        hits = self._lidar.hit_points(self._state, self._lidar_ranges)
        return [h[rng < r - 1e-9] for h, rng in zip(hits, self._lidar_ranges)]

    def episode_metrics(self) -> dict[str, Any]:
        self._require_reset("episode_metrics()")
        return self.metrics.as_dict()

    #: What :meth:`render` draws on top of the world: a sequence of overlays or a callable returning one.
    _overlay_source: Any = ()

    def set_overlays(self, overlays: Any) -> None:
        """Set the overlays :meth:`render` draws over the world (:data:`cabletow_env.policy.Overlay` records).

        ``overlays`` is a sequence of overlays, a callable with no arguments that returns one at each
        :meth:`render` call (e.g. a policy's bound ``overlay`` method, so plans drawn in ``"human"``
        mode follow the policy), or None for none.  :meth:`render` takes no arguments, as PettingZoo,
        Gymnasium and RLlib's wrappers call it.
        """
        if overlays is None:
            overlays = ()
        if not callable(overlays) and (isinstance(overlays, (str, bytes, Mapping)) or not hasattr(overlays, "__iter__")):
            raise ValueError("set_overlays expects a sequence of overlay mappings, a callable returning one, or None; "
                             f"got {type(overlays).__name__}")
        self._overlay_source = overlays if callable(overlays) else tuple(overlays)

    def render(self):
        """Draw the world (``"rgb_array"``: an (H, W, 3) uint8 array; ``"human"``: a window) with the overlays
        of :meth:`set_overlays`."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array' or 'human'")
            return None
        self._require_reset("render()")
        if self._renderer is None:
            from .render import Renderer

            self._renderer = Renderer(self.render_mode, self.scenario.bounds, fps=self.metadata["render_fps"])
        src = self._overlay_source
        overlays = src() if callable(src) else src
        return self._renderer.render(self.snapshot(), self.lidar_points(), overlays or ())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # Pickling.  pymunk cannot pickle a space with collision callbacks, so a pickled env carries its
    # constructor arguments (the scenario as its validated content, not as a name or path) and, mid-episode, the generator state at reset and the (clipped) actions
    # taken since; unpickling rebuilds the world and replays them.  The simulation is deterministic,
    # so the copy continues bit for bit where the original was (tests/test_env_api.py checks it).
    def __getstate__(self):
        state = {"init_kwargs": self._init_kwargs}
        if self.world is not None:
            state["replay"] = {"rng_state": self._replay["rng_state"],
                               "actions": [x.copy() for x in self._replay["actions"]],
                               "agents": list(self.agents)}
        return state

    def __setstate__(self, state):
        self.__init__(**state["init_kwargs"])
        rep = state.get("replay")
        if rep is None:
            return
        self._np_random.bit_generator.state = copy.deepcopy(rep["rng_state"])
        self.reset()
        self._replay["rng_state"] = copy.deepcopy(rep["rng_state"])
        for a in rep["actions"]:
            self.step({ag: a[i] for i, ag in enumerate(self.possible_agents)})
        self.agents = list(rep["agents"])
        self._agent_set = set(self.agents)
