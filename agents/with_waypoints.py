"""Copy a PPO checkpoint with other waypoint settings that keep its input layout: ``path_margin`` and
``replan_distance``.

    python -m agents.with_waypoints SRC.zip DST.zip --path-margin 0.5
    python -m agents.with_waypoints SRC.zip DST.zip --replan-distance 0.3

The network, its observation statistics and every other recorded setting are copied as they are; only the
given waypoint settings change, so the copy acts on waypoints of a path planned with another clearance, or
planned again as soon as the load is ``replan_distance`` metres off it. Settings that change what the network
reads (``k``, ``spacing``, ``clip``, ``past_goal``, ``crossing``) are not offered: a network fit to one layout
reads another one wrongly.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

__all__ = ["copy_with_waypoints", "main"]


def copy_with_waypoints(src: str | Path, dst: str | Path, path_margin: float | None = None,
                        replan_distance: float | None = None) -> dict:
    """Write ``dst``: ``src`` with the given waypoint settings changed (at least one); returns the new settings."""
    from .observation import check_path_margin, check_replan_distance, waypoint_settings
    from .ppo_policy import META_KEY, PPOPolicy

    if path_margin is None and replan_distance is None:
        raise ValueError("give path_margin or replan_distance (or both): nothing to change")
    new: dict[str, float] = {}
    if path_margin is not None:
        new["path_margin"] = check_path_margin(path_margin)
    if replan_distance is not None:
        new["replan_distance"] = check_replan_distance(replan_distance)
    if Path(dst).resolve() == Path(src).resolve():
        raise ValueError(f"destination {str(dst)!r} is the source; write the copy elsewhere")
    pol = PPOPolicy.load(src)
    meta = copy.deepcopy(dict(pol.meta))
    meta["waypoints"] = {**waypoint_settings(meta.get("waypoints")), **new}
    setattr(pol.model, META_KEY, meta)
    pol.model.save(str(dst))
    return meta["waypoints"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--path-margin", type=float, help="m, the A* path's soft clearance (>= 0)")
    ap.add_argument("--replan-distance", type=float, help="m, plan again when the load is farther than this from the path (> 0)")
    a = ap.parse_args(argv)
    if a.path_margin is None and a.replan_distance is None:
        ap.error("give --path-margin or --replan-distance (or both)")
    print(copy_with_waypoints(a.src, a.dst, a.path_margin, a.replan_distance))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
