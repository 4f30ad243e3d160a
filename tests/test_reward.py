"""The shared reward, one term at a time, from steps whose outcome is worked out by hand.

reward = progress x (decrease of the load-goal distance) + success at the goal - collision x new contacts
         - effort x mean squared (clipped) action - time                      (configs/defaults.yaml: reward)

Each test switches the other weights off, so a number that comes out wrong points at one term.
"""

import numpy as np
import pytest
from placed import placed_env, teleport, zero

from cabletow_env.params import G

ONLY = {"progress": 0.0, "success": 0.0, "collision": 0.0, "effort": 0.0, "time": 0.0}


def _weights(**w):
    return {**ONLY, **w}


def _slide_distance(v0, t, mu=0.5):
    """Distance a load sliding at v0 covers in t under Coulomb friction mu g (it does not stop before t here)."""
    return v0 * t - 0.5 * mu * G * t * t


@pytest.mark.parametrize("v0, sign", [(1.0, +1), (-1.0, -1)])
def test_progress_term_is_the_decrease_of_the_distance_to_the_goal(v0, sign):
    """The load, kicked at 1 m/s along x, slides 1 x 0.05 - 0.5 x 4.905 x 0.05^2 = 0.0439 m in one step:
    towards the goal (+x) the term is +2 x 0.0439, away from it -2 x 0.0439 (weight 2)."""
    env = placed_env(n=1, cable=0.9, goal=(6.0, 0.0), reward=_weights(progress=2.0))
    env.reset(seed=0)
    teleport(env, "load", vx=v0)
    _, rewards, *_ = env.step(zero(env))
    want = sign * 2.0 * _slide_distance(1.0, 0.05)
    assert rewards["robot_0"] == pytest.approx(want, rel=0.03)
    assert np.sign(rewards["robot_0"]) == sign


def test_progress_terms_add_up_to_the_distance_covered():
    """Potential-based: over any number of steps the progress rewards sum to d(start) - d(end).  The load,
    kicked at 2 m/s towards the goal 4 m away along +y (the robot is on its +x side, its cable slack), stops
    after 2^2 / (2 x 4.905) = 0.408 m, within 10 steps."""
    env = placed_env(n=1, cable=0.5, goal=(0.0, 4.0), reward=_weights(progress=1.0))
    env.reset(seed=0)
    teleport(env, "load", vy=2.0)
    total = sum(env.step(zero(env))[1]["robot_0"] for _ in range(10))
    assert total == pytest.approx(2.0**2 / (2 * 0.5 * G), rel=0.03)


def test_success_bonus_on_the_step_the_load_is_inside_the_tolerance():
    """Goal 0.2 m from the load's start, tolerance 0.3 m: the first step succeeds.  Nothing moves, so the
    reward is the bonus alone (weight 10, the default), and the episode terminates."""
    env = placed_env(n=2, goal=(0.2, 0.0), tolerance=0.3, reward=_weights(success=10.0))
    env.reset(seed=0)
    _, rewards, term, trunc, infos = env.step(zero(env))
    assert rewards == {"robot_0": 10.0, "robot_1": 10.0}  # one shared value
    assert term == {"robot_0": True, "robot_1": True} and not any(trunc.values())
    ep = infos["robot_0"]["episode"]
    assert ep["success"] and ep["end_reason"] == "success" and ep["time_to_goal_s"] == pytest.approx(0.05)
    assert not env.agents


def test_no_success_bonus_outside_the_tolerance():
    env = placed_env(n=1, goal=(0.5, 0.0), tolerance=0.3, reward=_weights(success=10.0))
    env.reset(seed=0)
    _, rewards, term, *_ = env.step(zero(env))
    assert rewards["robot_0"] == 0.0 and not term["robot_0"]


def test_effort_term_is_the_mean_squared_clipped_action():
    """Two robots, actions (1, 0.5, -0.5) and (3, 0, 0) -> clipped to (1, 0, 0): the mean of the six squares is
    (1 + 0.25 + 0.25 + 1) / 6 = 0.41667, times the weight 0.005."""
    env = placed_env(n=2, cable=0.5, reward=_weights(effort=0.005))
    env.reset(seed=0)
    act = {"robot_0": np.array([1.0, 0.5, -0.5], np.float32), "robot_1": np.array([3.0, 0.0, 0.0], np.float32)}
    _, rewards, *_ = env.step(act)
    assert rewards["robot_0"] == pytest.approx(-0.005 * 2.5 / 6)


def test_time_term_is_paid_every_step():
    env = placed_env(n=1, reward=_weights(time=0.1))
    env.reset(seed=0)
    for _ in range(3):
        assert env.step(zero(env))[1]["robot_0"] == pytest.approx(-0.1)


def test_collision_term_is_paid_per_new_contact():
    """The robot backs into the load (0.73 m behind it); every contact that begins costs the weight 2."""
    env = placed_env(n=1, cable=0.98, reward=_weights(collision=2.0))
    env.reset(seed=0)
    total = 0.0
    for _ in range(40):
        total += env.step({"robot_0": np.array([-1.0, 0.0, 0.0], np.float32)})[1]["robot_0"]
    n = env.episode_metrics()["collisions"]
    assert n >= 1 and total == pytest.approx(-2.0 * n)


def test_no_progress_reward_on_a_blow_up():
    """A load kicked at 25 m/s away from the goal is still faster than 20 m/s after a step (friction takes
    0.25 m/s off): a blow-up, whose step pays no progress term (it would be -2 x 1.24 m here).  A 3 m cable
    at half its length stays slack: the robot is 1.5 m in front of the load and the load slides 1.24 m back."""
    env = placed_env(n=1, cable=0.5, goal=(6.0, 0.0), reward=_weights(progress=2.0),
                     physics={"cable": {"length": 3.0}})
    env.reset(seed=0)
    teleport(env, "load", vx=-25.0)
    _, rewards, term, _, infos = env.step(zero(env))
    assert rewards["robot_0"] == 0.0 and term["robot_0"]
    assert infos["robot_0"]["end_reason"] == "blowup: body speed above 20.0 m/s"
