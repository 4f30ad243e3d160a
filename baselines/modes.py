"""Hybrid-mode candidates for the centralized planner and the selection of the best plan (paper Sec. III-B/C).

A mode is a tuple of 0/1 per cable (0 slack, 1 taut).  For n <= ``enumerate_max_n``
every one of the 2^n modes is solved (Alg. 1).  For larger teams Remark 3 solves
a random subset that changes between replans; ours always contains the previous
best mode, the all-taut mode and the previous best with one random cable
flipped, topped up with distinct random modes up to the budget.
The selection metric (12) is computed by the planner; here it gets the
switching penalty (Hamming distance to the previous best mode) and the choice.
"""

from __future__ import annotations

import itertools
from typing import Any, Sequence

import numpy as np

__all__ = ["all_modes", "candidate_modes", "switch_cost", "select_best"]


def all_modes(n: int) -> list[tuple[int, ...]]:
    """All 2^n modes, all-taut first."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return [tuple(m) for m in itertools.product((1, 0), repeat=n)]


def candidate_modes(n: int, prev: Sequence[int] | None, enumerate_max_n: int, budget: int,
                    rng: np.random.Generator) -> list[tuple[int, ...]]:
    """The modes to solve this replan (distinct, deterministic given the rng state)."""
    if n <= enumerate_max_n:
        return all_modes(n)
    if budget < 1:
        raise ValueError(f"mode budget must be >= 1, got {budget}")
    if prev is not None and len(prev) != n:
        raise ValueError(f"previous mode {tuple(prev)} has {len(prev)} cables, the team has {n}")
    out: list[tuple[int, ...]] = []

    def push(m):
        m = tuple(int(v) for v in m)
        if m not in out and len(out) < budget:
            out.append(m)

    if prev is not None:
        push(prev)
    push((1,) * n)
    if prev is not None:
        flip = list(prev)
        j = int(rng.integers(n))
        flip[j] = 1 - flip[j]
        push(flip)
    tries = 0
    while len(out) < min(budget, 2**n) and tries < 1000:
        push(rng.integers(0, 2, size=n))
        tries += 1
    return out


def switch_cost(mode: Sequence[int], prev: Sequence[int] | None) -> float:
    """Number of cables whose mode differs from the previous best (0 without one)."""
    if prev is None:
        return 0.0
    return float(sum(int(a) != int(b) for a, b in zip(mode, prev)))


def select_best(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Lowest metric among successful solves; if none succeeded, the least-violating one (then lowest metric)."""
    if not records:
        raise ValueError("no solve records to select from")
    ok = [r for r in records if r["success"]]
    if ok:
        return min(ok, key=lambda r: r["metric"])
    return min(records, key=lambda r: (r["violation"], r["metric"]))
