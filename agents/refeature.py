"""Recompute a recorded episode's waypoint features under other settings, from its stored states.

The waypoint features of a dataset are a cache: they are a function of the scene (obstacles, bounds,
goal), the A* path of the load and the body poses, and the poses are stored (``state``).  To train on
other settings (e.g. ``past_goal: extend``) the episode's scene is rebuilt (the scenario, team size,
load and seed it was recorded with: ``reset(seed)`` draws the same scene), the path is replanned exactly
as during recording (at reset, then whenever the load is farther than ``replan_distance`` from it), and
the features are recomputed from the stored poses.

The replay is checked: the features under the settings the file was recorded with must reproduce the
stored ones (to 1e-3 m), otherwise the episode cannot be replayed (another scene definition or planner)
and :class:`~agents.dataset.DatasetError` names it.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

__all__ = ["body_states_from_state", "replay_waypoints"]

REPLAY_TOL = 1e-3  # m; float32 storage of poses and features is good to ~1e-6 m here


def body_states_from_state(state: np.ndarray, n: int) -> np.ndarray:
    """Body states ``[T, n+1, 6]`` (x, y, theta, vx, vy, omega) from stored ``env.state()`` rows ``[T, S]``."""
    st = np.asarray(state, np.float64)
    rows = st[:, : 7 * (n + 1)].reshape(len(st), n + 1, 7)
    theta = np.arctan2(rows[..., 3], rows[..., 2])
    return np.concatenate([rows[..., :2], theta[..., None], rows[..., 4:7]], axis=2)


def _features(states: np.ndarray, snap0: Any, cfg: Mapping[str, Any]) -> np.ndarray:
    from .observation import BatchWaypointFeatures

    if cfg.get("crossing"):
        from .dataset import DatasetError

        raise DatasetError("the cable-crossing column (waypoints crossing: true) cannot be rebuilt from a recorded "
                           "episode: the files store no crossing flags; load with crossing: false")
    feats = BatchWaypointFeatures(1, k=cfg["k"], spacing=cfg["spacing"], clip=cfg["clip"],
                                  replan_distance=cfg["replan_distance"], past_goal=cfg["past_goal"],
                                  path_margin=cfg["path_margin"])
    feats.reset_world(0, snap0)
    out = np.empty((len(states), states.shape[1] - 1, feats.size), np.float32)
    for t, s in enumerate(states):
        def snapshot(_b: int, s=s) -> Any:  # the scene of reset with the load where it is now
            x, y, th, vx, vy, om = map(float, s[0])
            return dataclasses.replace(snap0, load=dataclasses.replace(snap0.load, x=x, y=y, theta=th, vx=vx,
                                                                       vy=vy, omega=om))
        out[t] = feats(s[None], snapshot)[0][0]
    return out


def replay_waypoints(episode: Any, stored_cfg: Mapping[str, Any], cfg: Mapping[str, Any]) -> np.ndarray:
    """The waypoint features ``[T+1, n, 2k]`` of a stored :class:`agents.dataset.Episode` under ``cfg``;
    ``stored_cfg`` are the settings it was recorded with (checked against its stored features)."""
    from cabletow_env.evaluation import make_env

    from .dataset import DatasetError

    a = episode.attrs
    n = int(a["n_robots"])
    env = make_env(a["scenario"], n_robots=n, load=a.get("load") or None)
    try:
        env.reset(seed=int(a["seed"]))
        snap0 = env.unwrapped.snapshot()
    finally:
        env.close()
    states = body_states_from_state(episode["state"], n)
    where = f"episode {a.get('id')} ({a.get('unit', a['scenario'])})"
    if np.abs(states[0, 0, :2] - [snap0.load.x, snap0.load.y]).max() > REPLAY_TOL:
        raise DatasetError(f"{where}: the scene drawn with its seed does not start where the episode did; "
                           "it cannot be replayed with this version of the scenario")
    if "features/waypoints" in episode:
        again = _features(states, snap0, stored_cfg)
        err = float(np.abs(again - episode["features/waypoints"]).max())
        if err > REPLAY_TOL:
            raise DatasetError(f"{where}: replaying its path does not reproduce its stored waypoint features "
                               f"(max difference {err:.3g} m); it cannot be re-featured")
    return _features(states, snap0, cfg)
