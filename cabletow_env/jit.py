"""Numba compilation of the package's few hot loops, cached on disk where numba can write.

The safety filter's projection and detour test (``agents.shield``, ``agents.detour``), the global planner's
Dijkstra heuristic (``baselines.global_planner``), the clearance metric's search (``cabletow_env.geometry``)
and the LiDAR's ray casting (``cabletow_env.lidar``) are plain loops compiled with :func:`njit` on first use:
a second or two per loop, then read from numba's on-disk cache in later processes (``__pycache__`` beside the
source, else numba's user-wide cache directory). Where neither can be written (a read-only install without a
writable home), numba refuses ``cache=True`` when the function is decorated; the loop is then compiled in every
process instead, with the same results. ``NUMBA_DISABLE_JIT=1`` runs the loops as the plain Python they are
written in (slow, for debugging).
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["njit"]


def njit(**options: Any) -> Callable[[Callable], Callable]:
    """``numba.njit(cache=True, **options)``, or without the cache where numba cannot keep one (module docs)."""
    import numba

    def wrap(fn: Callable) -> Callable:
        try:
            return numba.njit(cache=True, **options)(fn)
        except RuntimeError as err:  # numba: "cannot cache function ...: no locator available for file ..."
            if "cannot cache" not in str(err):
                raise
            return numba.njit(**options)(fn)

    return wrap
