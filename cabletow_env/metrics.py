"""Episode metrics, accumulated by the environment step by step.

``env.unwrapped.episode_metrics()`` returns (and ``infos[agent]["episode"]``
carries at the end of an episode) a flat dict:

========================  ===========================================================
``success``               the load's centre reached the goal tolerance
``time_to_goal_s``        simulated time at success (None otherwise)
``steps``                 policy steps taken
``end_reason``            ``success``, ``max_cycles``, ``collision``, ``blowup: ...`` or ``running``
``collisions``            number of contact events (a contact beginning), all kinds; a
                          contact counts once for each robot it involves (a robot-robot
                          contact is two events) and once for the load on an obstacle
``collisions_by_kind``    ``robot_obstacle``, ``load_obstacle``, ``robot_load``, ``robot_robot``
``contact_time_s``        simulated time in which some contact was in progress at the end of a
                          step (a robot touching anything, or the load an obstacle): a robot
                          pressed against a wall for 2 s counts 2 s, however often the contact
                          begins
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

__all__ = ["BatchMetrics", "EpisodeMetrics"]

_FLOAT_FIELDS = ("time", "min_clearance", "max_overstretch", "max_tension", "path_length", "effort", "contact_time")
_INT_FIELDS = ("steps", "switches", "cable_crossings")


class BatchMetrics:
    """Episode metrics of ``B`` worlds as arrays ``[B]`` (``collisions`` is ``[B, 4]`` in the order of
    :data:`COLLISION_KINDS`); the step's metrics stage (:mod:`cabletow_env.stages`) updates them in place."""

    def __init__(self, n_worlds: int, n_robots: int):
        self.B, self.n = int(n_worlds), int(n_robots)
        for f in _FLOAT_FIELDS:
            setattr(self, f, np.zeros(self.B))
        for f in _INT_FIELDS:
            setattr(self, f, np.zeros(self.B, dtype=np.int64))
        self.min_clearance[:] = np.inf
        self.success = np.zeros(self.B, dtype=bool)
        self.time_to_goal = np.full(self.B, np.nan)
        self.end_reason = np.full(self.B, "running", dtype=object)
        self.collisions = np.zeros((self.B, len(COLLISION_KINDS)), dtype=np.int64)

    def copy_row(self, b: int, other: "BatchMetrics", ob: int = 0) -> None:
        """Row ``b`` := row ``ob`` of ``other``."""
        for f in _FLOAT_FIELDS + _INT_FIELDS + ("success", "time_to_goal", "end_reason", "collisions"):
            getattr(self, f)[b] = getattr(other, f)[ob]

    def as_dict(self, b: int = 0) -> dict[str, Any]:
        ttg = self.time_to_goal[b]
        mc = self.min_clearance[b]
        return {
            "success": bool(self.success[b]),
            "time_to_goal_s": None if not np.isfinite(ttg) else float(ttg),
            "steps": int(self.steps[b]),
            "end_reason": str(self.end_reason[b]),
            "collisions": int(self.collisions[b].sum()),
            "collisions_by_kind": {k: int(v) for k, v in zip(COLLISION_KINDS, self.collisions[b])},
            "contact_time_s": float(self.contact_time[b]),
            "cable_crossings": int(self.cable_crossings[b]),
            "min_clearance_m": None if not np.isfinite(mc) else float(mc),
            "slack_taut_switches": int(self.switches[b]),
            "max_overstretch_m": float(self.max_overstretch[b]),
            "max_tension_n": float(self.max_tension[b]),
            "load_path_length_m": float(self.path_length[b]),
            "effort_ns": float(self.effort[b]),
        }


class EpisodeMetrics(BatchMetrics):
    """The metrics of one world: a :class:`BatchMetrics` with ``B = 1`` (the single env's)."""

    def __init__(self, n_robots: int):
        super().__init__(1, n_robots)
