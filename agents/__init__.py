"""Learned decentralized policies: PPO with parameter sharing (Stable-Baselines3).

* :mod:`agents.vec_env` — PettingZoo parallel env -> SB3 VecEnv, one slot per (env copy, robot).
* :mod:`agents.observation` — the env observation plus the next K A* waypoints (shared planner code).
* :mod:`agents.training_env` — the env a training slot group steps: curriculum, domain randomization,
  optional path-progress shaping.
* :mod:`agents.train` — ``cabletow train`` (config, checkpoints, resume, evaluation, TensorBoard).
* :mod:`agents.ppo_policy` — :class:`~agents.ppo_policy.PPOPolicy`, a checkpoint as a team policy.
* :mod:`agents.bench_train` — ``cabletow bench train`` (training throughput).
* :mod:`agents.plugins` — the ``ppo:PATH`` policy factory, declared as an entry point (``docs/plugins.md``).
* ``agents/checkpoints/`` — shipped policies (``cabletow run --policy ppo:generalist``).
"""
