"""The env one training slot-group steps: cabletow_v0 + waypoints, with curriculum and domain randomization.

:class:`TrainingEnv` is a PettingZoo ParallelEnv that owns an inner
``cabletow_v0.parallel_env`` wrapped in
:class:`agents.observation.WaypointObservation`.  At every reset it

* switches to the scenario set by :meth:`set_scenario` (the curriculum; the
  switch waits for the next reset, so an episode never changes world midway);
* draws the randomized physical parameters (load mass, load-ground friction,
  cable length) uniformly from their ranges and passes them to the env as
  ``physics`` overrides (the env's documented configuration route);
* optionally adds a potential-based shaping reward ``path_progress`` x (decrease of the
  load's arc length to go along the A* path), so detours the path takes around obstacles
  are not penalized by the env's straight-line progress term;
* optionally charges each robot ``own_contact`` in every step in which its own body
  began a contact (the env's per-robot ``collision`` info), on top of the team's
  contact penalty: credit for a contact goes to the robot that made it;
* optionally charges each robot ``own_crossing`` in every step in which the straight segment of its own
  cable crosses an obstacle (the env's ``cable_crosses_obstacle`` info): a robot on the far side of an
  obstacle from the load is pulled into it by its own cable, so the penalty goes to that robot;
* optionally charges each robot ``own_touching`` in every step at whose end a contact of its body is in
  progress (the env's ``touching`` info), and every robot ``load_touching`` in every step at whose end the
  load touches an obstacle: a contact costs for as long as it lasts, where the env's ``collision`` weight and
  ``own_contact`` charge its begin only (a robot held against a wall by its cable begins few contacts);
* optionally charges every robot ``load_near`` x (1 - d / m) in every step at whose end the load's box is
  d < m from an obstacle, m the observation's ``path_margin`` (the clearance the waypoints' path keeps): the
  cost grows as the load closes in, before any contact begins;
* rebuilds the inner env only when the scenario or the physics changed, and
  resets it with a seed drawn from its own generator (seeded by ``reset(seed)``),
  so a run is reproducible from the VecEnv's seed.

The observation and action spaces are those of the wrapped env; they do not
depend on the scenario, so one VecEnv can mix curriculum stages.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping

import numpy as np
from pettingzoo import ParallelEnv

from .observation import WaypointObservation

__all__ = ["TrainingEnv", "RANDOMIZABLE", "physics_overrides", "make_cabletow", "path_length_to_go", "near_cost"]

#: Randomizable quantity -> where it goes in the env's ``physics`` overrides.
RANDOMIZABLE = {
    "load_mass": ("load_presets", None, "mass"),
    "mu_tan": ("load", "mu_tan"),
    "cable_length": ("cable", "length"),
}


def near_cost(d: Any, margin: float) -> Any:
    """``max(0, 1 - d / margin)``: 1 in contact, falling to 0 at ``margin`` (floats or arrays; inf gives 0)."""
    return np.maximum(0.0, 1.0 - np.asarray(d, dtype=float) / float(margin))


def physics_overrides(values: Mapping[str, float], load_preset: str) -> dict[str, Any]:
    """Nested ``physics`` overrides for sampled values (``load_mass`` sets the used preset's mass)."""
    out: dict[str, Any] = {}
    for name, v in values.items():
        if name not in RANDOMIZABLE:
            raise ValueError(f"cannot randomize {name!r}; allowed: {', '.join(RANDOMIZABLE)}")
        if name == "load_mass":
            out.setdefault("load_presets", {})[load_preset] = {"mass": float(v)}
        else:
            group, key = RANDOMIZABLE[name]
            out.setdefault(group, {})[key] = float(v)
    return out


def path_length_to_go(path: np.ndarray, position: np.ndarray) -> float:
    """Arc length of the polyline ``path`` (K, >=2) after the point closest to ``position`` (m)."""
    from .observation import pad_paths, project_batch, to_go_batch

    paths, nseg = pad_paths([np.asarray(path, dtype=float)])
    return float(to_go_batch(nseg, project_batch(paths, nseg, np.asarray(position, dtype=float)[None, :2]))[0])


def _deep_merge(a: dict[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(dict(out[k]), v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def make_cabletow(env_cfg: Mapping[str, Any], scenario: str | None = None,
                  physics: Mapping[str, Any] | None = None, render_mode: str | None = None) -> Any:
    """A raw ``cabletow_v0.parallel_env`` from the training config's ``env`` section."""
    from cabletow_env import cabletow_v0

    kwargs: dict[str, Any] = copy.deepcopy(dict(env_cfg.get("overrides") or {}))
    if physics:
        kwargs["physics"] = _deep_merge(dict(kwargs.get("physics") or {}), physics)
    max_cycles = env_cfg.get("max_cycles") or None
    return cabletow_v0.parallel_env(
        scenario=scenario or env_cfg["scenario"], n_robots=int(env_cfg["n_robots"]), load=env_cfg.get("load") or None,
        max_cycles=max_cycles, render_mode=render_mode, lidar=bool(env_cfg["lidar"]), **kwargs,
    )


class TrainingEnv(ParallelEnv):
    """See module docs. ``randomize`` maps names of :data:`RANDOMIZABLE` to ``[low, high]`` ranges."""

    metadata = {"name": "cabletow_training", "render_modes": []}

    def __init__(self, env_cfg: Mapping[str, Any], obs_cfg: Mapping[str, Any],
                 randomize: Mapping[str, Any] | None = None, scenario: str | None = None,
                 path_progress: float = 0.0, global_state: bool = False, own_contact: float = 0.0,
                 shield: Mapping[str, float] | None = None, own_crossing: float = 0.0,
                 own_touching: float = 0.0, load_touching: float = 0.0, load_near: float = 0.0):
        self.path_progress = float(path_progress)
        #: the LiDAR safety filter applied to every action before the env sees it (agents.shield), or None
        self.shield = None
        if shield:
            from .shield import Shield

            self.shield = Shield(**shield)
        self._last_obs: dict[str, np.ndarray] = {}
        self.own_contact = float(own_contact)
        self.own_crossing = float(own_crossing)
        self.own_touching, self.load_touching = float(own_touching), float(load_touching)
        self.load_near = float(load_near)
        self.global_state = bool(global_state)
        self._to_go: float | None = None
        self._path_id: int | None = None
        self.env_cfg = dict(env_cfg)
        self.obs_cfg = dict(obs_cfg)
        self.randomize = {k: tuple(map(float, v)) for k, v in (randomize or {}).items() if v}
        physics_overrides({k: lo for k, (lo, _) in self.randomize.items()}, "nominal")  # validates the names
        self.scenario = scenario or self.env_cfg["scenario"]
        self._pending_scenario = self.scenario
        self.render_mode = None
        self.rng = np.random.default_rng()
        self._physics: dict[str, Any] = {}
        self._inner = self._build(self.scenario, {})
        self.possible_agents = list(self._inner.possible_agents)
        self.agents: list[str] = []

    def _build(self, scenario: str, physics: Mapping[str, Any]) -> WaypointObservation:
        raw = make_cabletow(self.env_cfg, scenario=scenario, physics=physics)
        o = self.obs_cfg
        return WaypointObservation(raw, k=o["waypoints"], spacing=o["spacing"], clip=o["clip"],
                                   replan_distance=o["replan_distance"], past_goal=o["past_goal"],
                                   crossing=o["crossing"], path_margin=o["path_margin"])

    # -- curriculum ---------------------------------------------------------------
    def set_scenario(self, scenario: str) -> None:
        """Use ``scenario`` from the next reset on."""
        self._pending_scenario = str(scenario)

    @property
    def inner(self) -> WaypointObservation:
        return self._inner

    @property
    def unwrapped(self) -> Any:
        return self._inner.unwrapped

    def observation_space(self, agent: str):
        space = self._inner.observation_space(agent)
        if not self.global_state:
            return space
        from gymnasium import spaces

        from .ctde import GLOBAL_STATE_DIM

        big = np.full(GLOBAL_STATE_DIM, 100.0, np.float32)
        return spaces.Box(np.concatenate([space.low, -big]), np.concatenate([space.high, big]), dtype=np.float32)

    def _with_global(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """CTDE training: append the critic's global state (:func:`agents.ctde.global_state`) to every robot."""
        if not self.global_state or not obs:
            return obs
        from .ctde import global_state

        g = global_state(self._inner)
        return {a: np.concatenate([o, g]) for a, o in obs.items()}

    def action_space(self, agent: str):
        return self._inner.action_space(agent)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        sampled = {k: float(self.rng.uniform(lo, hi)) for k, (lo, hi) in self.randomize.items()}
        preset = self.env_cfg.get("load") or self._inner.unwrapped.spec_.load
        if self._pending_scenario != self.scenario and not self.env_cfg.get("load"):
            from cabletow_env.scenarios import load_scenario_spec

            preset = load_scenario_spec(self._pending_scenario).load
        physics = physics_overrides(sampled, preset) if sampled else {}
        if self._pending_scenario != self.scenario or physics != self._physics:
            self._inner.close()
            self.scenario = self._pending_scenario
            self._physics = physics
            self._inner = self._build(self.scenario, physics)
            if list(self._inner.possible_agents) != self.possible_agents:
                raise RuntimeError("the team changed between curriculum stages; n_robots must stay fixed")
        obs, infos = self._inner.reset(seed=int(self.rng.integers(2**31 - 1)), options=options)
        self.agents = list(self._inner.agents)
        self._last_obs = obs
        if self.shield:
            self.shield.reset(self._inner.unwrapped)
        self._to_go, self._path_id = self._path_to_go()
        return self._with_global(obs), infos

    def _path_to_go(self) -> tuple[float, int]:
        """Arc length of the A* load path left after the load's closest point on it (m), and the path's id."""
        path = self._inner.features.path
        return path_length_to_go(path, self._inner.unwrapped.snapshot().load.position), id(path)

    @property
    def shield_filtered(self) -> int:
        """Robot steps whose command the shield changed (since construction)."""
        return self.shield.filtered if self.shield else 0

    def filter_actions(self, actions: Mapping[str, Any]) -> dict[str, Any]:
        """``actions`` through the shield (if configured), judged by the observations the policy acted on."""
        if not self.shield or not actions:
            return dict(actions)
        return self.shield.filter_dict({k: np.clip(np.asarray(a, dtype=float), -1.0, 1.0) if k in self._last_obs
                                        else a for k, a in actions.items()}, self._last_obs)

    def step(self, actions):
        obs, rew, term, trunc, infos = self._inner.step(self.filter_actions(actions))
        self._last_obs = obs
        self.agents = list(self._inner.agents)
        if self.path_progress:
            to_go, pid = self._path_to_go()
            # potential-based shaping (Ng et al. 1999) with the path's arc length to go as the potential;
            # skipped on the step where the path was replanned (the potential changed meaning)
            bonus = self.path_progress * (self._to_go - to_go) if pid == self._path_id else 0.0
            self._to_go, self._path_id = to_go, pid
            rew = {a: r + bonus for a, r in rew.items()}
        if self.own_contact:
            # the env's "collision" info: this robot's body began a contact in this step
            rew = {a: r - (self.own_contact if infos.get(a, {}).get("collision") else 0.0) for a, r in rew.items()}
        if self.own_crossing:
            # the env's "cable_crosses_obstacle" info: this robot's cable segment crosses an obstacle now
            rew = {a: r - (self.own_crossing if infos.get(a, {}).get("cable_crosses_obstacle") else 0.0)
                   for a, r in rew.items()}
        if self.own_touching:
            rew = {a: r - (self.own_touching if infos.get(a, {}).get("touching") else 0.0) for a, r in rew.items()}
        if self.load_touching and self._inner.unwrapped.world.touch[0] > 0:
            rew = {a: r - self.load_touching for a, r in rew.items()}
        if self.load_near:
            cost = self.load_near * near_cost(self._inner.unwrapped.load_clearance(), self._inner.features.path_margin)
            rew = {a: r - cost for a, r in rew.items()}
        return self._with_global(obs), rew, term, trunc, infos

    def close(self) -> None:
        self._inner.close()
