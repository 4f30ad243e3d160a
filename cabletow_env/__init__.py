"""cabletow: teams of legged robots towing one load with cables (PettingZoo, pymunk).

``from cabletow_env import cabletow_v0`` gives the environment; see its
docstring for the documentation page.  Importing this package registers

* ``cabletow/CableTow-v0`` in PettingZoo's parallel and AEC registries, and
* ``cabletow/CableTowCentralized-v0`` in Gymnasium's registry: one agent whose
  action is all robots' actions concatenated (for plain Gymnasium/SB3 users,
  :mod:`cabletow_env.joint_action`).

In a process that has not imported ``cabletow_env``, Gymnasium's ``module:id``
form imports it first: ``gymnasium.make("cabletow_env:cabletow/CableTowCentralized-v0")``.
Gymnasium 1.x (1.4.0 installed) has no entry-point plugin loading (the
``gymnasium.envs`` group of gym 0.2x is gone) and PettingZoo 1.27's registry
has none either, so a bare id needs this package imported; PettingZoo users
write ``from cabletow_env import cabletow_v0`` as for PettingZoo's own envs.
RLlib and other config-driven frameworks: :mod:`cabletow_env.rllib`.
"""

from __future__ import annotations

__version__ = "0.1.0"


def _register() -> None:
    import gymnasium
    import pettingzoo

    pettingzoo.register("parallel", "cabletow/CableTow-v0", entry_point="cabletow_env.cabletow_v0:parallel_env")
    pettingzoo.register("aec", "cabletow/CableTow-v0", entry_point="cabletow_env.cabletow_v0:env")
    if "cabletow/CableTowCentralized-v0" not in gymnasium.registry:
        gymnasium.register("cabletow/CableTowCentralized-v0",
                           entry_point="cabletow_env.joint_action:JointActionEnv")


_register()
