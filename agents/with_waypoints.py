"""Copy a PPO checkpoint with other waypoint settings that keep its input layout: ``path_margin``.

    python -m agents.with_waypoints SRC.zip DST.zip --path-margin 0.5

The network, its observation statistics and every other recorded setting are copied as they are; only the
recorded waypoint settings change, so the copy acts on waypoints of a path planned with another clearance.
Settings that change what the network reads (``k``, ``spacing``, ``clip``, ``past_goal``, ``crossing``) are
not offered: a network fit to one layout reads another one wrongly.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

__all__ = ["copy_with_waypoints", "main"]


def copy_with_waypoints(src: str | Path, dst: str | Path, path_margin: float) -> dict:
    """Write ``dst``: ``src`` with its recorded ``path_margin`` set; returns the new waypoint settings."""
    from .observation import check_path_margin, waypoint_settings
    from .ppo_policy import META_KEY, PPOPolicy

    path_margin = check_path_margin(path_margin)
    if Path(dst).resolve() == Path(src).resolve():
        raise ValueError(f"destination {str(dst)!r} is the source; write the copy elsewhere")
    pol = PPOPolicy.load(src)
    meta = copy.deepcopy(dict(pol.meta))
    meta["waypoints"] = {**waypoint_settings(meta.get("waypoints")), "path_margin": path_margin}
    setattr(pol.model, META_KEY, meta)
    pol.model.save(str(dst))
    return meta["waypoints"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--path-margin", type=float, required=True, help="m, the A* path's soft clearance (>= 0)")
    a = ap.parse_args(argv)
    print(copy_with_waypoints(a.src, a.dst, a.path_margin))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
