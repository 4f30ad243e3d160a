"""Baselines without planning: a scripted towing rule and uniform random actions.

``ScriptedPolicy``: every robot walks toward a point one cable length (plus a
small pull margin) ahead of its attachment point, in the direction from the
load to the goal, facing that direction.  The direction is fanned out by up to
``fan_deg`` toward the side of the robot's attachment (so that robots whose
attachments sit side by side do not walk into each other); all cables end up
taut, pulling at the goal; there is no obstacle avoidance and no planning.
It is the lower bound in every comparison.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from cabletow_env.geometry import wrap_angle
from cabletow_env.policy import Policy

__all__ = ["ScriptedPolicy", "RandomPolicy"]


class ScriptedPolicy(Policy):
    name = "scripted"

    def __init__(self, gain: float = 2.0, yaw_gain: float = 2.0, pull_margin: float = 0.5, slow_radius: float = 1.0,
                 fan_deg: float = 25.0):
        for k, v in dict(gain=gain, yaw_gain=yaw_gain, pull_margin=pull_margin, slow_radius=slow_radius).items():
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"ScriptedPolicy: {k} must be a positive number, got {v!r}")
        if not np.isfinite(fan_deg) or not 0 <= fan_deg < 90:
            raise ValueError(f"ScriptedPolicy: fan_deg must be in [0, 90), got {fan_deg!r}")
        self.gain, self.yaw_gain, self.pull_margin, self.slow_radius = gain, yaw_gain, pull_margin, slow_radius
        self.fan = np.radians(fan_deg)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        snap = self.env.unwrapped.snapshot()
        p = snap.params
        load = snap.load.position
        to_goal = np.asarray(snap.goal) - load
        dist = float(np.linalg.norm(to_goal))
        u = to_goal / dist if dist > 1e-9 else np.array([1.0, 0.0])
        heading = np.arctan2(u[1], u[0])
        speed_scale = min(1.0, dist / self.slow_radius)
        scale = np.array(p.robot.action_scale)
        out = {}
        for agent in observations:
            i = int(agent.rsplit("_", 1)[1])
            r = snap.robots[i]
            att = np.asarray(snap.cables[i].attachment_world)
            # lateral position of the attachment across the pulling direction, in [-1, 1]
            side = float(np.dot(att - load, [-u[1], u[0]])) / (0.5 * max(p.load.width, p.load.height))
            d = heading + self.fan * np.clip(side, -1.0, 1.0)
            target = att + (p.cable.length + self.pull_margin) * np.array([np.cos(d), np.sin(d)])
            v_world = self.gain * (target - r.position)
            c, s = np.cos(r.theta), np.sin(r.theta)
            v_robot = np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]])
            yaw = self.yaw_gain * wrap_angle(heading - r.theta)
            cmd = np.array([v_robot[0], v_robot[1], yaw]) / scale
            cmd[:2] *= speed_scale
            out[agent] = np.clip(cmd, -1.0, 1.0).astype(np.float32)
        return out


class RandomPolicy(Policy):
    """Uniform random actions from each agent's action space, seeded at reset."""

    name = "random"

    def reset(self, env, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.rng = np.random.default_rng(seed)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: self.rng.uniform(-1.0, 1.0, size=3).astype(np.float32) for a in observations}
