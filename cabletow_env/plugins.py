"""Entry-point lookup shared by the policy and command registries.

The packages built on ``cabletow_env`` (``baselines``, ``agents``, or any
other installed distribution) declare what they provide in their
``pyproject.toml`` under ``[project.entry-points."<group>"]``; this module
reads those declarations with :func:`importlib.metadata.entry_points`, so
``cabletow_env`` never imports a package above it by name.

The same distribution can be visible twice on ``sys.path`` (an editable
install plus a ``*.egg-info`` directory in the working tree); the first entry
point of a name wins, so duplicates are harmless.
"""

from __future__ import annotations

import functools
from importlib import metadata

__all__ = ["entry_points", "INSTALL_HINT"]

INSTALL_HINT = ("its entry points are declared in pyproject.toml and exist only once the project is installed "
                "(pip install -e . or make install)")


@functools.lru_cache(maxsize=None)
def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The entry points of ``group`` by name, in the order the metadata lists them (first of a name wins)."""
    out: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        out.setdefault(ep.name, ep)
    return out
