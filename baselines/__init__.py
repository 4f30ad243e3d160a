"""The paper's cascaded expert planner and the planning-free baselines.

The policies are registered with ``cabletow_env`` through entry points (:mod:`baselines.plugins`,
``docs/plugins.md``); ``cabletow_env`` never imports this package.
"""
