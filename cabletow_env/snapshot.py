"""A plain, read-only record of the world for planners.

``env.unwrapped.snapshot()`` returns a :class:`Snapshot`.  It holds only numbers,
tuples and read-only numpy arrays, never pymunk objects, so planners (the
expert, the A* global planner, perception) can be written and tested without
the simulator, and a snapshot can be pickled and sent to worker processes.

Conventions: world frame, metres, radians, seconds; cable angles wrapped to
[-pi, pi), body headings as the simulator integrates them (not wrapped).
Robot ``i`` is agent ``robot_i`` and pulls cable ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import box_polygon
from .params import PhysicalParams

__all__ = ["BodyState", "CableState", "Snapshot"]


@dataclass(frozen=True)
class BodyState:
    """Planar rigid-body state: pose (x, y, theta) and twist (vx, vy, omega), world frame."""

    x: float
    y: float
    theta: float
    vx: float
    vy: float
    omega: float

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.vx, self.vy])

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta, self.vx, self.vy, self.omega])


@dataclass(frozen=True)
class CableState:
    """One cable, in the paper's coordinates (Sec. "Configuration").

    ``length`` is l_i, the distance from the attachment point to the robot's
    centre; ``angle`` is theta_i, the direction of e_ri relative to the load's
    heading minus the attachment's nominal direction (0 means the cable leaves
    the load along the attachment's outward direction), wrapped to [-pi, pi);
    ``tension`` is T_i in newtons (>= 0), from the cable joint's impulse in
    the last physics substep; ``taut`` is the flag the environment reports
    (with hysteresis, see the env docs).
    """

    length: float
    angle: float
    tension: float
    taut: bool
    attachment_local: tuple[float, float]
    attachment_world: tuple[float, float]
    crosses_obstacle: bool


@dataclass(frozen=True)
class Snapshot:
    """Everything a planner may know about the world at one instant."""

    time: float
    step: int
    load: BodyState
    robots: tuple[BodyState, ...]
    cables: tuple[CableState, ...]
    #: Convex obstacles, each an (k, 2) read-only array of vertices, anticlockwise.
    obstacles: tuple[np.ndarray, ...]
    goal: tuple[float, float]
    goal_tolerance: float
    #: World bounds (xmin, ymin, xmax, ymax); the world is walled at its bounds.
    bounds: tuple[float, float, float, float]
    params: PhysicalParams
    scenario: str

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    def robot_positions(self) -> np.ndarray:
        return np.array([[r.x, r.y] for r in self.robots])

    def load_corners(self) -> np.ndarray:
        """The load's four corners in the world frame, anticlockwise, shape (4, 2)."""
        lp, b = self.params.load, self.load
        return box_polygon(b.x, b.y, b.theta, lp.width, lp.height)

    def robot_corners(self, i: int) -> np.ndarray:
        """Robot i's footprint corners in the world frame, anticlockwise, shape (4, 2)."""
        rp, r = self.params.robot, self.robots[i]
        return box_polygon(r.x, r.y, r.theta, rp.length, rp.width)
