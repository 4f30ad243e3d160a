"""The physical model: one definition for the simulator and the planners.

Every number the pymunk world is built from lives in :class:`PhysicalParams`.
The environment builds its bodies, joints and limits from it, and puts the same
object into every :class:`~cabletow_env.snapshot.Snapshot`, so the expert's
optimizers plan with exactly the masses, friction, force limits and cable
length the simulator uses (the safe-control-gym pattern).

Default values and the arithmetic behind them
---------------------------------------------
The paper's premise (Sec. "Experimental Setup"): one robot can barely move the
*nominal* load (1 kg), cannot move the *heavy* load (5 kg), and the team of
three moves it.  The narrow-gap experiment adds a fourth fact: while Robot 1's
cable is slack, the other TWO robots keep the heavy load moving.  With
``g = 9.81 m/s^2`` and load-ground Coulomb friction ``mu_tan = 0.5`` the force
needed to slide the load is

* nominal: ``mu_tan * m * g = 0.5 * 1 * 9.81 = 4.905 N``
* heavy:   ``mu_tan * m * g = 0.5 * 5 * 9.81 = 24.525 N``

A robot's locomotion controller (the stand-in for the quadruped's MPC) tracks
its velocity command with a traction force limited by a linear force-speed
envelope ``F(v) = F_stall * (1 - |v| / v_free)`` with ``F_stall = 14 N`` and
``v_free = 1.2 m/s`` (a 12 kg A1 pulls about 0.12 of its weight at a stand-
still and can pull less the faster it trots).  Hence

* one robot, heavy load: ``14 N < 24.5 N``: the load does not move at all;
* two robots pulling in the same direction, heavy load:
  ``2 * 14 * (1 - v/1.2) = 24.525`` gives ``v = 0.149 m/s``: they move it,
  slowly (the paper's narrow gap, one cable slack);
* three robots, heavy load: ``3 * 14 * (1 - v/1.2) = 24.525`` gives a steady
  speed ``v = 0.499 m/s``;
* one robot, nominal load: ``14 * (1 - v/1.2) = 4.905`` gives ``v = 0.780 m/s``,
  about three quarters of the robot's 1 m/s command: it moves, but slowly,
  while three robots tow the nominal load at the full commanded 1 m/s
  (``42 * (1 - 1/1.2) = 7 N > 4.905 N``).

Why these two numbers: "one robot cannot, two robots can" needs
``24.525 / 2 < F_stall < 24.525``.  With one friction coefficient for both
loads, the nominal load then needs between 0.2 and 0.4 of a robot's stall
force, so "barely" can only mean "well below the commanded speed", which the
envelope's ``v_free`` sets.  ``F_stall = 14 N, v_free = 1.2 m/s`` keeps the
single robot on the nominal load at about 0.78 m/s and still lets two robots
move the heavy one at about 0.15 m/s (a larger ``F_stall`` would speed both up).
With ``F_stall = 10 N, v_free = 1.5 m/s`` two robots could NOT move the heavy
load (20 N < 24.5 N), so no cable could go slack in the narrow gap.

Torsional friction follows the paper's eq. (2): a resisting torque of
``mu_tor * m * g`` (so ``mu_tor`` is in metres, an effective friction radius;
``mu_tor = 0.1 m`` gives 0.49 N m for the nominal and 2.45 N m for the heavy
load).

Cable length: ``l0 = 1.0 m``.  With the paper's three-robot layout (cables at
the load's right, front and left faces) and all cables taut and normal to the
faces, each side robot's centre is ``0.25 + 1.0 = 1.25 m`` from the load's
centre line, so the team is ``2 * (0.25 + 1.0 + 0.25) = 3.0 m`` wide counting
the side robots' half-lengths, and ``0.5 + 1.0 + 0.25 = 1.75 m`` long from the
load's rear face to the front robot's nose (1.5 m to its centre): the paper's
"3 m wide and 1.6 m long" team.  The 2.2 m gap of ``narrow_gap`` is therefore
narrower than the taut team.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

__all__ = [
    "G",
    "LOAD_PRESETS",
    "LoadParams",
    "RobotParams",
    "CableParams",
    "PhysicalParams",
    "default_attachment_angles",
    "attachment_point",
]

G = 9.81


@dataclass(frozen=True)
class LoadParams:
    """The towed box: rigid, uniform, sliding on the ground with Coulomb friction."""

    mass: float = 1.0  # kg
    width: float = 0.5  # m, along the load's x axis
    height: float = 0.5  # m, along the load's y axis
    mu_tan: float = 0.5  # tangential Coulomb coefficient (eq. 1)
    mu_tor: float = 0.1  # m, torsional coefficient (eq. 2): torque = mu_tor * m * g

    @property
    def moment(self) -> float:
        """Moment of inertia of a uniform box about its centre (kg m^2)."""
        return self.mass * (self.width**2 + self.height**2) / 12.0

    @property
    def friction_force(self) -> float:
        """Force needed to slide the load: mu_tan * m * g (N)."""
        return self.mu_tan * self.mass * G

    @property
    def friction_torque(self) -> float:
        """Torque needed to spin the load: mu_tor * m * g (N m)."""
        return self.mu_tor * self.mass * G


LOAD_PRESETS: dict[str, dict[str, float]] = {
    "nominal": {"mass": 1.0},
    "heavy": {"mass": 5.0},
}


@dataclass(frozen=True)
class RobotParams:
    """A quadruped (A1-sized) seen from above, driven by a velocity-tracking controller."""

    mass: float = 12.0  # kg
    length: float = 0.5  # m, along the heading
    width: float = 0.3  # m
    f_stall: float = 14.0  # N, traction at standstill
    v_free: float = 1.2  # m/s, speed at which the traction envelope reaches zero
    f_min_fraction: float = 0.2  # traction never drops below this fraction of f_stall
    tau_max: float = 5.0  # N m, yaw torque limit of the controller
    v_sagittal_max: float = 1.0  # m/s, |action[0]| = 1 maps here
    v_lateral_max: float = 0.5  # m/s, |action[1]| = 1 maps here
    yaw_rate_max: float = 1.5  # rad/s, |action[2]| = 1 maps here

    @property
    def moment(self) -> float:
        return self.mass * (self.length**2 + self.width**2) / 12.0

    def traction(self, speed):
        """Traction force available at ``speed`` (N): ``f_stall * max(f_min_fraction, 1 - |speed| / v_free)``.

        The one definition of the force-speed envelope: the simulator caps each robot's drive with it
        (:meth:`cabletow_env.physics.World.command`, numpy arrays) and the expert's centralized planner bounds
        its robot forces with it (``baselines.central_nlp``, CasADi symbols).  It is written with ``+ - * /``
        and ``abs()`` only, which floats, numpy arrays and CasADi expressions all support, taking the maximum
        as ``max(a, b) = (a + b + |a - b|) / 2``.
        """
        r = 1.0 - abs(speed) / self.v_free
        f = self.f_min_fraction
        return self.f_stall * 0.5 * (r + f + abs(r - f))

    @property
    def action_scale(self) -> tuple[float, float, float]:
        return (self.v_sagittal_max, self.v_lateral_max, self.yaw_rate_max)


@dataclass(frozen=True)
class CableParams:
    """Massless inextensible cables from the load's surface to each robot's centre."""

    length: float = 1.0  # l0, m
    min_length: float = 0.3  # l_min, m: the planners keep l_i in [l_min, l0]
    # Tolerance on the simulated stretch (constraint solver error), documented and tested.
    overstretch_tolerance: float = 0.02  # m


@dataclass(frozen=True)
class PhysicalParams:
    """Everything physical about the team, the load and the world's timing."""

    load: LoadParams = field(default_factory=LoadParams)
    robot: RobotParams = field(default_factory=RobotParams)
    cable: CableParams = field(default_factory=CableParams)
    n_robots: int = 3
    # Attachment points on the load's surface, in the load frame (m), one per robot.
    attachments: tuple[tuple[float, float], ...] = ()
    g: float = G
    policy_dt: float = 0.05  # s, the decentralized planner / policy rate (20 Hz)
    substeps: int = 10  # physics substeps per policy step
    solver_iterations: int = 20  # Chipmunk iterations per substep

    def __post_init__(self) -> None:
        if not self.attachments:
            angles = default_attachment_angles(self.n_robots)
            pts = tuple(attachment_point(a, self.load.width, self.load.height) for a in angles)
            object.__setattr__(self, "attachments", pts)

    @property
    def physics_dt(self) -> float:
        return self.policy_dt / self.substeps

    def replace(self, **changes: Any) -> "PhysicalParams":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PhysicalParams":
        d = dict(d)
        load = LoadParams(**d.pop("load", {}))
        robot = RobotParams(**d.pop("robot", {}))
        cable = CableParams(**d.pop("cable", {}))
        att = tuple(tuple(map(float, a)) for a in d.pop("attachments", ()) or ())
        return cls(load=load, robot=robot, cable=cable, attachments=att, **d)


def default_attachment_angles(n: int) -> list[float]:
    """Directions (rad, load frame, 0 = front) of the default attachment points.

    n = 3 gives the paper's layout: right (-90 deg), front (0), left (+90 deg),
    numbered anticlockwise as in the paper.  Up to five robots spread evenly over
    the front half; six or more spread evenly around the whole load, starting at
    the right face.
    """
    if n == 1:
        return [0.0]
    if n <= 5:
        return [-math.pi / 2 + k * math.pi / (n - 1) for k in range(n)]
    return [-math.pi / 2 + k * 2 * math.pi / n for k in range(n)]


def attachment_point(angle: float, width: float, height: float) -> tuple[float, float]:
    """Point on the boundary of a width x height box centred at the origin, in direction `angle`."""
    c, s = math.cos(angle), math.sin(angle)
    t = min(
        (width / 2) / abs(c) if abs(c) > 1e-12 else math.inf,
        (height / 2) / abs(s) if abs(s) > 1e-12 else math.inf,
    )
    return (round(c * t, 12), round(s * t, 12))
