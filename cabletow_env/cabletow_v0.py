"""cabletow_v0: n legged robots tow one box through obstacles with cables.

==================  ==========================================================
Import              ``from cabletow_env import cabletow_v0``
API                 parallel (``parallel_env``), AEC (``env``, via ``parallel_to_aec``)
Agents              ``robot_0`` ... ``robot_{n-1}``, n from 1 to 12
Action              ``Box(-1, 1, (3,), float32)``: sagittal velocity, lateral velocity,
                    yaw rate, in the robot's frame; scaled by 1.0 m/s, 0.5 m/s,
                    1.5 rad/s (``physics.robot``); out-of-range values are clipped;
                    NaN/inf, None, strings, bools, complex numbers, masked
                    arrays, wrong shape, missing or unknown agents raise
                    ``ValueError`` naming the agent; the step does not happen
Observation         ``Box(float32)`` of size 22 + 3k + rays (table below)
State               ``Box(float32)`` of size 10 + 11 n (``state()``)
Reward              one shared team reward, the same value for every agent
Rates               policy at 20 Hz, 10 physics substeps (pymunk, 200 Hz)
==================  ==========================================================

The paper's system ("Collaborative Navigation and Manipulation of a
Cable-towed Load by Multiple Quadrupedal Robots"): a rigid box load with
Coulomb ground friction (eqs. 1-2), robots that track velocity commands with
a force-limited controller (the stand-in for each quadruped's locomotion
controller), and massless inextensible cables that are slack below their
length l0 and pull only when taut (the complementarity (8)).  Physics runs in
pymunk; see :mod:`cabletow_env.physics` for how, and
:mod:`cabletow_env.params` for the parameter values and the arithmetic that
makes one robot unable to move the heavy load while three can.

Keyword arguments
-----------------
``scenario``      name (``open_field``, ``narrow_gap``, ``diagonal_gap``, ``cluttered``,
                  ``scaling_gap``, ``random``), path to a YAML file, or a mapping
``n_robots``      team size 1..12 (default: the scenario's)
``load``          load preset, ``nominal`` (1 kg) or ``heavy`` (5 kg)
``max_cycles``    policy steps before truncation (default: the scenario's)
``render_mode``   None, ``"human"`` (pygame window) or ``"rgb_array"`` (H x W x 3 uint8)
``lidar``         True/False, or a ray count (turns it on)
``physics``, ``lidar_config``, ``observation``, ``cables``, ``reward``, ``termination``:
                  overrides of the sections of ``configs/defaults.yaml``; unknown keys
                  raise ``ValueError`` naming them and the allowed ones.

Observation (per agent, float32; see :mod:`cabletow_env.observation`)
---------------------------------------------------------------------
====  ==========================================  ==============
idx   meaning                                     bounds
====  ==========================================  ==============
0-1   own position x, y (world, m)                +-50
2-3   own heading cos(phi), sin(phi)              +-1
4-5   own velocity vx, vy (robot frame, m/s)      +-5
6     own yaw rate (rad/s)                        +-10
7-8   load centre relative to robot (robot fr.)   +-20
9-10  load heading rel. to robot cos, sin         +-1
11-12 load velocity relative to robot (robot fr.) +-10
13    load yaw rate (rad/s)                       +-10
14    cable length l_i / l0                       0..3
15    cable angle theta_i (rad)                   +-pi
16    cable tension T_i (N)                       0..200
17    cable taut flag (0/1, with hysteresis)      0..1
18-19 goal relative to load (robot frame, m)      +-50
20-21 attachment point rel. to robot (robot fr.)  +-20
22..  k = 4 nearest teammates: dx, dy (robot      +-50, mask 0..1
      frame, m), mask (1 = present); padded
..end 64 LiDAR ranges / range (6 m), ray j at     0..1
      heading + 2 pi j / 64 (absent if lidar off)
====  ==========================================  ==============

Reward, termination, infos
--------------------------
Reward = ``progress`` x (decrease of the load-goal distance, a potential-based
term) + ``success`` at the goal - ``collision`` x new contact events -
``effort`` x mean squared action - ``time``; weights in ``reward``.
An episode terminates on success (load centre within the goal tolerance), on
a physics blow-up (non-finite state, a body faster than ``max_speed``, or a
contact deeper than ``max_penetration``: ``infos[agent]["end_reason"]`` says
which), and optionally at the first collision (``termination.on_collision``);
it is truncated at ``max_cycles``.  ``infos[agent]`` carries the cable's
``cable_length``, ``cable_angle``, ``tension``, ``taut`` and
``cable_crosses_obstacle``, a ``collision`` flag (the robot's body began a
contact in this step) and a ``touching`` flag (a contact of the robot's body
is in progress at the end of the step, however long ago it began); at the end of an
episode also ``episode`` (the metrics of :mod:`cabletow_env.metrics`) and
``end_reason``.

Planners read ``env.unwrapped.snapshot()``, a plain
:class:`~cabletow_env.snapshot.Snapshot` of the world (no pymunk objects).
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .env import CableTowEnv

__all__ = ["env", "parallel_env", "raw_env"]

raw_env = CableTowEnv


class _AECWrapper(parallel_to_aec_wrapper):
    """``parallel_to_aec_wrapper`` that checks each action when it is given, before buffering it.

    The stock wrapper buffers every agent's action and validates them only when the last agent has
    acted; a rejected action then stays in the buffer and every later ``step()`` fails until
    ``reset()``.  Here a bad action raises at its own agent's turn, nothing is buffered and the turn
    does not advance, so the caller can retry with a valid action."""

    def step(self, action):
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            self.env.unwrapped.check_action(agent, action)
        try:
            super().step(action)
        except Exception:
            # the parallel step refused the joint action: drop this agent's entry so a retry starts clean
            if agent in self._actions:
                self._actions[agent] = None
            raise


def parallel_env(**kwargs) -> CableTowEnv:
    """The parallel environment (the native API)."""
    return CableTowEnv(**kwargs)


def env(**kwargs):
    """The AEC environment: :func:`parallel_env` behind a ``parallel_to_aec`` wrapper that checks each
    action at its agent's turn (order enforced by ``OrderEnforcingWrapper``)."""
    return OrderEnforcingWrapper(_AECWrapper(CableTowEnv(**kwargs)))
