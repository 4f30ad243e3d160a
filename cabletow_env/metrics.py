"""Episode metrics, accumulated by the environment step by step.

``env.unwrapped.episode_metrics()`` returns (and ``infos[agent]["episode"]``
carries at the end of an episode) a flat dict:

========================  ===========================================================
``success``               the load's centre reached the goal tolerance
``time_to_goal_s``        simulated time at success (None otherwise)
``steps``                 policy steps taken
``end_reason``            ``success``, ``max_cycles``, ``collision``, ``blowup: ...`` or ``running``
``collisions``            number of contact events (a contact beginning), all kinds
``collisions_by_kind``    ``robot_obstacle``, ``load_obstacle``, ``robot_load``, ``robot_robot``
``cable_crossings``       times a cable's straight segment started crossing an obstacle
``min_clearance_m``       smallest distance between the team (load and robot boxes) and
                          any obstacle over the episode (0 in contact; None without obstacles)
``slack_taut_switches``   changes of any cable's taut flag (the flag has hysteresis:
                          taut at ``length >= taut_on * l0``, slack below ``slack_off * l0``)
``max_overstretch_m``     largest ``length - l0`` seen (constraint-solver stretch)
``max_tension_n``         largest cable tension seen
``load_path_length_m``    distance travelled by the load's centre
``effort_ns``             sum over robots of the traction force magnitude integrated over
                          time (N s), from the drive joints' impulses
========================  ===========================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .physics import COLLISION_KINDS

__all__ = ["EpisodeMetrics"]


class EpisodeMetrics:
    def __init__(self, n_robots: int):
        self.n = n_robots
        self.steps = 0
        self.time = 0.0
        self.success = False
        self.time_to_goal: float | None = None
        self.end_reason = "running"
        self.collisions = dict.fromkeys(COLLISION_KINDS, 0)
        self.cable_crossings = 0
        self.min_clearance = np.inf
        self.switches = 0
        self.max_overstretch = 0.0
        self.max_tension = 0.0
        self.path_length = 0.0
        self.effort = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "success": bool(self.success),
            "time_to_goal_s": None if self.time_to_goal is None else float(self.time_to_goal),
            "steps": int(self.steps),
            "end_reason": self.end_reason,
            "collisions": int(sum(self.collisions.values())),
            "collisions_by_kind": {k: int(v) for k, v in self.collisions.items()},
            "cable_crossings": int(self.cable_crossings),
            "min_clearance_m": None if not np.isfinite(self.min_clearance) else float(self.min_clearance),
            "slack_taut_switches": int(self.switches),
            "max_overstretch_m": float(self.max_overstretch),
            "max_tension_n": float(self.max_tension),
            "load_path_length_m": float(self.path_length),
            "effort_ns": float(self.effort),
        }
