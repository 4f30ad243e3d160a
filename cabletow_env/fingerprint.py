"""A fingerprint of the rules a learned policy depends on: physics and observation layout.

A policy trained or cloned on one version of the physics (traction envelope,
friction, cable length, time step) or of the observation layout (which value
sits at which index, LiDAR rays, teammate slots) silently misbehaves on
another.  :func:`env_fingerprint` collects those rules from a built env into a
plain, JSON-able mapping, and :func:`fingerprint_hash` gives it a short stable
name.  Datasets (``cabletow collect``) and checkpoints record both;
:func:`fingerprint_diff` names every rule that differs, so a mismatch is an
error that says what changed.

Left out on purpose, because a policy is expected to work across them: the
team size and the attachment layout (the teammate block has a fixed size), the
load's mass (nominal vs heavy is a scene property, and domain randomization
varies it), the scenario, and the episode length.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Mapping

__all__ = ["env_fingerprint", "fingerprint_hash", "fingerprint_diff", "FINGERPRINT_VERSION"]

#: Bumped when the set of recorded rules changes.
FINGERPRINT_VERSION = 1


def env_fingerprint(env: Any) -> dict[str, Any]:
    """The rules of a built ``cabletow`` env (parallel, AEC or wrapped): physics and observation layout."""
    base = getattr(env, "unwrapped", env)
    for attr in ("params", "layout", "config"):
        if not hasattr(base, attr):
            raise TypeError(f"env_fingerprint needs a cabletow env, got {type(base).__name__} without .{attr}")
    p, layout, cfg = base.params, base.layout, base.config
    robot = {k: float(v) for k, v in vars(p.robot).items()}
    cable = {k: float(v) for k, v in vars(p.cable).items()}
    load = {k: float(getattr(p.load, k)) for k in ("width", "height", "mu_tan", "mu_tor")}
    return {
        "version": FINGERPRINT_VERSION,
        "physics": {"robot": robot, "cable": cable, "load": load, "g": float(p.g),
                    "policy_dt": float(p.policy_dt), "substeps": int(p.substeps),
                    "solver_iterations": int(p.solver_iterations)},
        "cables": {"taut_on": float(cfg["cables"]["taut_on"]), "slack_off": float(cfg["cables"]["slack_off"])},
        "observation": {"size": int(layout.size), "teammates": int(layout.teammates),
                        "lidar_rays": int(layout.lidar_rays), "lidar_range": float(cfg["lidar"]["range"]),
                        "names": list(layout.names), "low": [float(x) for x in layout.low],
                        "high": [float(x) for x in layout.high]},
    }


def fingerprint_hash(fp: Mapping[str, Any]) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of ``fp``."""
    blob = json.dumps(fp, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, Mapping):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: d}


def fingerprint_diff(expected: Mapping[str, Any], actual: Mapping[str, Any]) -> list[str]:
    """One line per rule that differs, ``"physics.robot.f_stall: 14.0 != 10.0"`` (expected first).

    Long lists (observation names and bounds) are reported by their first differing index.
    """
    a, b = _flatten(expected), _flatten(actual)
    lines = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key, "<absent>"), b.get(key, "<absent>")
        if va == vb:
            continue
        if isinstance(va, list) and isinstance(vb, list):
            i = next((k for k, (x, y) in enumerate(zip(va, vb)) if x != y), min(len(va), len(vb)))
            if len(va) != len(vb):
                lines.append(f"{key}: {len(va)} entries != {len(vb)}")
            else:
                lines.append(f"{key}[{i}]: {va[i]!r} != {vb[i]!r}")
        else:
            lines.append(f"{key}: {va!r} != {vb!r}")
    return lines
