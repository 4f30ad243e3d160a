"""A user's own module, as a test imports it by name: a policy class, a non-policy, and a sub-command provider."""

import numpy as np

from cabletow_env.policy import Policy


class MyPolicy(Policy):
    """Every robot stands still; counts its calls."""

    def __init__(self, gain: float = 0.0):
        self.gain = gain
        self.calls = 0

    def act(self, observations):
        self.calls += 1
        return {a: np.full(3, self.gain, np.float32) for a in observations}


class NamedPolicy(MyPolicy):
    name = "named"


class NotAPolicy:
    def act(self, observations):
        return {}


HELP = "a sub-command from a user's module"


def add_arguments(parser):
    parser.add_argument("--times", type=int, required=True)


def run(args):
    print("collected " * args.times)
    return 7
