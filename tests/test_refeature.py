"""Re-featuring recorded episodes (agents.refeature): the body states read back from stored env.state() rows."""

from __future__ import annotations

import numpy as np

from agents.refeature import body_states_from_state


def test_body_states_from_a_hand_written_state_row():
    """env.state() holds the load then each robot as (x, y, cos theta, sin theta, vx, vy, omega), then the
    cables, the goal and the time.  One robot: load at (1, 2) turned 0.3 rad moving (0.4, -0.5) at 0.6 rad/s,
    the robot at (-1, 0.5) turned -2.5 rad moving (0.1, 0.2) at -0.3 rad/s; the cable and goal values after
    them are not read."""
    load = [1.0, 2.0, np.cos(0.3), np.sin(0.3), 0.4, -0.5, 0.6]
    robot = [-1.0, 0.5, np.cos(-2.5), np.sin(-2.5), 0.1, 0.2, -0.3]
    state = np.array([load + robot + [0.9, 0.1, 0.2, 1.0, 6.0, 0.0, 0.5]])
    got = body_states_from_state(state, 1)
    assert got.shape == (1, 2, 6)
    np.testing.assert_allclose(got[0], [[1.0, 2.0, 0.3, 0.4, -0.5, 0.6], [-1.0, 0.5, -2.5, 0.1, 0.2, -0.3]],
                               atol=1e-12)
