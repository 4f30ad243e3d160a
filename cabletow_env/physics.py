"""The pymunk world: load, robots, cables, obstacles, and how they are driven.

Modelling choices (top-down 2D, no gravity in the plane):

* **Load**: a dynamic box.  Ground friction is a :class:`pymunk.PivotJoint`
  and a :class:`pymunk.GearJoint` to the static body with ``max_bias = 0``:
  velocity constraints whose force (torque) is capped at ``mu_tan * m * g``
  (``mu_tor * m * g``), i.e. Coulomb friction solved inside Chipmunk (the
  pattern of pymunk's top-down "tank" example).
* **Robots**: dynamic boxes.  Each is driven through a kinematic control body
  and a pivot + gear joint with ``max_bias = 0``: the joint makes the robot's
  velocity track the control body's velocity with a force capped by the
  traction limit and a torque capped by ``tau_max``.  Velocities are never
  set directly, so a cable snapping taut gives a finite, force-limited jerk.
  The traction cap follows the force-speed envelope of
  :meth:`RobotParams.traction`, evaluated once per policy step.
* **Cables**: :class:`pymunk.SlideJoint` with ``min = 0``, ``max = l0`` from
  the attachment point to the robot's centre: inactive while slack, a
  pulling-only distance constraint when taut (the complementarity (8)).
  Tension = joint impulse / substep duration.  Cable shapes do not exist, so
  cables pass through obstacles (the paper's model ignores wrapping).
* **Contacts**: robots, load, obstacles and the walls at the bounds collide.

The control loop runs inside Chipmunk: one policy step sets the control
bodies' velocities and traction caps, then calls ``space.step`` ``substeps``
times, with no Python between substeps.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pymunk
import pymunk.batch as batch

from .geometry import attachment_world, cable_length_angle
from .params import PhysicalParams

__all__ = ["World", "CT_LOAD", "CT_ROBOT", "CT_OBSTACLE"]

CT_LOAD, CT_ROBOT, CT_OBSTACLE = 1, 2, 3
WALL_RADIUS = 0.05  # m, radius of the wall segments at the world bounds
CAT_LOAD, CAT_ROBOT, CAT_OBSTACLE, CAT_WALL = 0b0001, 0b0010, 0b0100, 0b1000

# Collision kinds reported in infos and metrics.
KIND_ROBOT_OBSTACLE = "robot_obstacle"
KIND_LOAD_OBSTACLE = "load_obstacle"
KIND_ROBOT_LOAD = "robot_load"
KIND_ROBOT_ROBOT = "robot_robot"
COLLISION_KINDS = (KIND_ROBOT_OBSTACLE, KIND_LOAD_OBSTACLE, KIND_ROBOT_LOAD, KIND_ROBOT_ROBOT)

_FIELDS = (batch.BodyFields.BODY_ID | batch.BodyFields.POSITION | batch.BodyFields.ANGLE
           | batch.BodyFields.VELOCITY | batch.BodyFields.ANGULAR_VELOCITY)


def traction_caps(rp, speeds: np.ndarray) -> np.ndarray:
    """Drive force caps (N) at the robots' speeds, any shape: :meth:`RobotParams.traction`, the one envelope."""
    return np.asarray(rp.traction(np.asarray(speeds, dtype=float)), dtype=float)


class World:
    """One pymunk space holding the team, the load and the obstacles."""

    def __init__(self, params: PhysicalParams, bounds: Sequence[float], obstacles: Sequence[np.ndarray],
                 load_pose: Sequence[float], robot_poses: np.ndarray):
        self.params = params
        self.n = params.n_robots
        self.dt = params.physics_dt
        lp, rp, cp = params.load, params.robot, params.cable
        space = pymunk.Space()
        space.iterations = params.solver_iterations
        space.gravity = (0.0, 0.0)
        self.space = space

        # obstacles and walls (static)
        self.obstacle_shapes = []
        obs_filter = pymunk.ShapeFilter(categories=CAT_OBSTACLE)
        for poly in obstacles:
            s = pymunk.Poly(space.static_body, [tuple(map(float, v)) for v in poly])
            s.collision_type, s.filter, s.friction, s.elasticity = CT_OBSTACLE, obs_filter, 0.5, 0.0
            self.obstacle_shapes.append(s)
        x0, y0, x1, y1 = map(float, bounds)
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        self.wall_shapes = []
        wall_filter = pymunk.ShapeFilter(categories=CAT_WALL)
        for a, b in zip(corners, corners[1:] + corners[:1]):
            s = pymunk.Segment(space.static_body, a, b, WALL_RADIUS)
            s.collision_type, s.filter, s.friction, s.elasticity = CT_OBSTACLE, wall_filter, 0.5, 0.0
            self.wall_shapes.append(s)
        space.add(*self.obstacle_shapes, *self.wall_shapes)

        # load with Coulomb ground friction
        load = pymunk.Body(lp.mass, lp.moment)
        load.position = (float(load_pose[0]), float(load_pose[1]))
        load.angle = float(load_pose[2])
        ls = pymunk.Poly.create_box(load, (lp.width, lp.height))
        ls.collision_type, ls.friction, ls.elasticity = CT_LOAD, 0.5, 0.0
        ls.filter = pymunk.ShapeFilter(categories=CAT_LOAD)
        self.load_friction = pymunk.PivotJoint(space.static_body, load, (0, 0), (0, 0))
        self.load_friction.max_bias = 0.0
        self.load_friction.max_force = lp.friction_force
        self.load_torsion = pymunk.GearJoint(space.static_body, load, 0.0, 1.0)
        self.load_torsion.max_bias = 0.0
        self.load_torsion.max_force = lp.friction_torque
        space.add(load, ls, self.load_friction, self.load_torsion)
        self.load, self.load_shape = load, ls

        # robots, their control bodies and drives, and the cables
        self.robots, self.robot_shapes, self.controls, self.drives, self.steers, self.cables = [], [], [], [], [], []
        robot_filter = pymunk.ShapeFilter(categories=CAT_ROBOT)
        for i in range(self.n):
            b = pymunk.Body(rp.mass, rp.moment)
            b.position = (float(robot_poses[i, 0]), float(robot_poses[i, 1]))
            b.angle = float(robot_poses[i, 2])
            s = pymunk.Poly.create_box(b, (rp.length, rp.width))
            s.collision_type, s.friction, s.elasticity, s.filter = CT_ROBOT, 0.5, 0.0, robot_filter
            ctrl = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            ctrl.position = b.position
            ctrl.angle = b.angle
            drive = pymunk.PivotJoint(ctrl, b, (0, 0), (0, 0))
            drive.max_bias, drive.max_force = 0.0, rp.f_stall
            steer = pymunk.GearJoint(ctrl, b, 0.0, 1.0)
            steer.max_bias, steer.max_force = 0.0, rp.tau_max
            att = tuple(map(float, params.attachments[i]))
            cable = pymunk.SlideJoint(load, b, att, (0, 0), 0.0, cp.length)
            cable.collide_bodies = True
            space.add(b, s, ctrl, drive, steer, cable)
            self.robots.append(b)
            self.robot_shapes.append(s)
            self.controls.append(ctrl)
            self.drives.append(drive)
            self.steers.append(steer)
            self.cables.append(cable)

        self.attachments = np.array(params.attachments, dtype=float).reshape(self.n, 2)
        self._att_alpha = np.arctan2(self.attachments[:, 1], self.attachments[:, 0])

        # collision bookkeeping: events (contact begins) during the current policy step
        self._body_index = {load: -1}
        for i, b in enumerate(self.robots):
            self._body_index[b] = i
        self.step_events: list[tuple[str, int]] = []
        # contacts in progress, kept by begin/separate pairs (Chipmunk calls separate exactly once for every
        # arbiter whose begin it called): touch[0] counts the load's contacts with obstacles, touch[1 + i]
        # robot i's contacts of any kind (obstacles, the load, teammates)
        self.touch = np.zeros(self.n + 1, dtype=np.int64)
        space.on_collision(CT_ROBOT, CT_OBSTACLE, begin=self._begin_robot_obstacle, separate=self._end_robot_one)
        space.on_collision(CT_LOAD, CT_OBSTACLE, begin=self._begin_load_obstacle, separate=self._end_load_obstacle)
        space.on_collision(CT_ROBOT, CT_LOAD, begin=self._begin_robot_load, separate=self._end_robot_one)
        space.on_collision(CT_ROBOT, CT_ROBOT, begin=self._begin_robot_robot, separate=self._end_robot_robot)

        # batch read of body state: rows in space order, mapped to [load, robot_0..n-1]
        self._buf = batch.Buffer()
        batch.get_space_bodies(space, _FIELDS, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp).copy()
        self._layout = batch.get_body_layout(_FIELDS)
        want = [load.id] + [b.id for b in self.robots]
        pos = {int(v): k for k, v in enumerate(ids)}
        self._rows = np.array([pos[w] for w in want])
        self._stride = self._layout.float_stride
        self._cols = {f: self._layout[f][0] for f in (batch.BodyFields.POSITION, batch.BodyFields.ANGLE,
                                                       batch.BodyFields.VELOCITY,
                                                       batch.BodyFields.ANGULAR_VELOCITY)}
        c = self._cols
        p, v = c[batch.BodyFields.POSITION], c[batch.BodyFields.VELOCITY]
        # (n+1, 6) indices of [x, y, theta, vx, vy, omega] of [load, robot_0, ...] in the flat float buffer
        cols = np.array([p, p + 1, c[batch.BodyFields.ANGLE], v, v + 1, c[batch.BodyFields.ANGULAR_VELOCITY]])
        self._flat_index = self._rows[:, None] * self._stride + cols[None, :]
        self.tension = np.zeros(self.n)
        self._obstacle_query_filter = pymunk.ShapeFilter(mask=CAT_OBSTACLE)
        # Direct Chipmunk calls for the per-step setters and getters: pymunk's property setters cost
        # 0.8-1.3 us each against 0.2-0.3 us for the C call (measured here), which adds up at 12 robots.
        # pymunk's cffi handles are private, so fall back to the public API if they are not there.
        try:
            from pymunk._chipmunk import lib as _cp

            self._cp_controls = [c._body for c in self.controls]
            self._cp_drives = [d._constraint for d in self.drives]
            self._cp_cables = [c._constraint for c in self.cables]
            self._cp_space = space._space
            self._cp = _cp
        except (ImportError, AttributeError):
            self._cp = None

    # --- collision callbacks: begin (a contact begins: an event) and separate (it ends) ---
    def _begin_robot_obstacle(self, arbiter, space, data):
        i = self._body_index[arbiter.bodies[0]]
        self.step_events.append((KIND_ROBOT_OBSTACLE, i))
        self.touch[1 + i] += 1

    def _begin_load_obstacle(self, arbiter, space, data):
        self.step_events.append((KIND_LOAD_OBSTACLE, -1))
        self.touch[0] += 1

    def _begin_robot_load(self, arbiter, space, data):
        i = self._body_index[arbiter.bodies[0]]
        self.step_events.append((KIND_ROBOT_LOAD, i))
        self.touch[1 + i] += 1

    def _begin_robot_robot(self, arbiter, space, data):
        a, b = (self._body_index[x] for x in arbiter.bodies)
        self.step_events.append((KIND_ROBOT_ROBOT, a))
        self.step_events.append((KIND_ROBOT_ROBOT, b))
        self.touch[1 + a] += 1
        self.touch[1 + b] += 1

    # Chipmunk also calls separate while it frees a space whose shapes are still touching; their bodies are
    # gone by then (``arbiter.bodies`` asserts), and the counts no longer matter: skip those calls.
    def _end_robot_one(self, arbiter, space, data):
        body = arbiter.shapes[0].body
        if body is not None:
            self.touch[1 + self._body_index[body]] -= 1

    def _end_load_obstacle(self, arbiter, space, data):
        self.touch[0] -= 1

    def _end_robot_robot(self, arbiter, space, data):
        for shape in arbiter.shapes:
            if shape.body is not None:
                self.touch[1 + self._body_index[shape.body]] -= 1

    # --- stepping ---
    def command(self, v_world: np.ndarray, yaw_rate: np.ndarray, speeds: np.ndarray) -> None:
        """Set each robot's velocity target (world frame) and its traction cap for this policy step."""
        caps = traction_caps(self.params.robot, speeds)
        self.set_commands(v_world[:, 0].tolist(), v_world[:, 1].tolist(),
                          np.asarray(yaw_rate, dtype=float).tolist(), caps.tolist())

    def set_commands(self, vx: list, vy: list, w: list, caps: list) -> None:
        """Set the control bodies' velocities (world frame) and yaw rates and the drives' force caps (lists of n)."""
        if self._cp is not None:
            set_v, set_w, set_f = self._cp.cpBodySetVelocity, self._cp.cpBodySetAngularVelocity, \
                self._cp.cpConstraintSetMaxForce
            for i in range(self.n):
                body = self._cp_controls[i]
                set_v(body, (vx[i], vy[i]))
                set_w(body, w[i])
                set_f(self._cp_drives[i], caps[i])
            return
        for i in range(self.n):
            c = self.controls[i]
            c.velocity = (vx[i], vy[i])
            c.angular_velocity = w[i]
            self.drives[i].max_force = caps[i]

    def step(self, substeps: int) -> None:
        """Advance ``substeps`` physics steps; cable tensions are read from the last one."""
        self.step_events = []
        dt = self.dt
        # The first substep goes through Space.step (its bookkeeping: mass checks, deferred adds and
        # removals, post-step callbacks); the world never adds or removes anything while stepping, so the
        # others call Chipmunk directly, which saves about 1.2 us of wrapper per substep (5.7 -> 4.5 us
        # measured for 3 robots). Collision callbacks still fire: they are registered in Chipmunk.
        self.space.step(dt)
        if self._cp is not None:
            cp_step, sp = self._cp.cpSpaceStep, self._cp_space
            self.space._locked = True
            try:
                for _ in range(substeps - 1):
                    cp_step(sp, dt)
            finally:
                self.space._locked = False
        else:
            for _ in range(substeps - 1):
                self.space.step(dt)
        inv = 1.0 / dt
        if self._cp is not None:
            get = self._cp.cpConstraintGetImpulse
            self.tension = np.array([get(c) * inv for c in self._cp_cables])
        else:
            self.tension = np.array([c.impulse * inv for c in self.cables])

    def drive_impulse_sum(self) -> float:
        """Sum of the drive joints' impulse magnitudes in the last substep (N s)."""
        if self._cp is not None:
            get = self._cp.cpConstraintGetImpulse
            return float(sum(get(d) for d in self._cp_drives))
        return float(sum(d.impulse for d in self.drives))

    def body_state(self) -> np.ndarray:
        """State rows (n+1, 6): [x, y, theta, vx, vy, omega] of the load, then each robot."""
        buf = self._buf
        buf.clear()
        batch.get_space_bodies(self.space, _FIELDS, buf)
        return np.frombuffer(buf.float_buf(), dtype=np.float64)[self._flat_index]

    def max_penetration(self) -> float:
        """Deepest contact penetration (m) in the last physics substep (0 if none)."""
        buf = self._buf
        buf.clear()
        fields = batch.ArbiterFields.DISTANCE_1 | batch.ArbiterFields.DISTANCE_2 | batch.ArbiterFields.CONTACT_COUNT
        batch.get_space_arbiters(self.space, fields, buf)
        d = np.frombuffer(buf.float_buf(), dtype=np.float64)
        return float(max(0.0, -d.min())) if d.size else 0.0

    def cable_geometry(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Attachment points in the world (n, 2), cable lengths l_i (n,), cable angles theta_i (n,)."""
        lth = state[0, 2]
        a = self.attachments
        att = np.column_stack(attachment_world(state[0, 0], state[0, 1], math.cos(lth), math.sin(lth), a[:, 0], a[:, 1]))
        d = state[1:, :2] - att
        length, ang = cable_length_angle(d[:, 0], d[:, 1], lth, self._att_alpha)
        return att, length, ang

    def shapes_in_collision(self) -> list[str]:
        """Names of team shapes that overlap an obstacle or each other right now (used to reject start poses)."""
        bad = []
        team = [("load", self.load_shape)] + [(f"robot_{i}", s) for i, s in enumerate(self.robot_shapes)]
        for name, shape in team:
            for hit in self.space.shape_query(shape):
                if hit.shape is not shape and hit.shape.body is not shape.body:
                    bad.append(name)
                    break
        return bad

    def cable_crossings(self, attach_world: np.ndarray, robot_xy: np.ndarray, candidates=None) -> np.ndarray:
        """Which cables' straight segments cross an obstacle (pymunk segment queries against obstacles only,
        walls excluded); ``candidates`` (bool per robot) restricts the queries to cables that can reach one."""
        q = self.space.segment_query_first
        filt = self._obstacle_query_filter
        out = np.zeros(self.n, dtype=bool)
        for i in range(self.n):
            if candidates is None or candidates[i]:
                out[i] = q(tuple(attach_world[i]), tuple(robot_xy[i]), 0.0, filt) is not None
        return out
