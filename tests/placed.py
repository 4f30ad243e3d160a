"""Hand-placed worlds for tests whose expected numbers are worked out on paper.

``placed_env`` builds an environment from a scenario mapping with no start
noise: the load starts exactly at ``start`` and every robot at ``cable`` x l0
from its attachment point, along the attachment's outward direction, facing
away from the load (``cabletow_env.scenarios.formation_poses``).  ``teleport``
moves a body between steps (position, heading and velocity set directly), for
tests that need a pose the controllers would not reach on their own.
"""

from __future__ import annotations

import numpy as np

from cabletow_env import cabletow_v0


def placed_env(n=1, start=(0.0, 0.0, 0.0), cable=0.98, goal=(6.0, 0.0), tolerance=0.3,
               bounds=(-5.0, -5.0, 10.0, 5.0), obstacles=(), **kw):
    """``start`` is (x, y, theta in degrees); ``obstacles`` are scenario entries ({box: ...} or {polygon: ...})."""
    sc = {"name": "placed", "bounds": list(bounds),
          "start": {"x": start[0], "y": start[1], "theta": start[2]},
          "goal": {"x": goal[0], "y": goal[1], "tolerance": tolerance},
          "start_noise": {"xy": 0, "theta": 0, "cable": [cable, cable]},
          "obstacles": list(obstacles)}
    kw.setdefault("lidar", False)
    return cabletow_v0.parallel_env(scenario=sc, n_robots=n, **kw)


def box(center, size, angle=0.0):
    return {"box": {"center": list(center), "size": list(size), "angle": angle}}


def teleport(env, body, x=None, y=None, theta=None, vx=0.0, vy=0.0, omega=0.0):
    """Set a body's pose (unchanged where None) and velocity; ``body`` is ``"load"`` or a robot index."""
    w = env.unwrapped.world
    b = w.load if body == "load" else w.robots[body]
    px, py = b.position
    b.position = (px if x is None else x, py if y is None else y)
    if theta is not None:
        b.angle = theta
    b.velocity = (vx, vy)
    b.angular_velocity = omega
    w.space.reindex_shapes_for_body(b)


def zero(env):
    return {a: np.zeros(3, dtype=np.float32) for a in env.agents}
