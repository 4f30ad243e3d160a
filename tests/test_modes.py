"""The centralized planner's hybrid-mode candidates and plan selection (baselines.modes), by hand."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.modes import candidate_modes, select_best, switch_cost


@pytest.mark.parametrize("seed", range(20))
def test_the_mode_budget_always_holds_the_previous_best_the_all_taut_mode_and_a_one_flip_neighbour(seed):
    """Remark 3's subset for 6 robots: budget 1 is the previous best alone, budget 2 adds the all-taut mode,
    budget 3 adds the previous best with exactly one cable flipped (Hamming distance 1), whatever the rng
    draws; without a previous best the all-taut mode comes first.  A random top-up would hold the all-taut
    mode only by chance (1 in 64 per draw)."""
    prev = (1, 0, 1, 0, 1, 0)
    assert candidate_modes(6, prev, 3, 1, np.random.default_rng(seed)) == [prev]
    assert candidate_modes(6, prev, 3, 2, np.random.default_rng(seed)) == [prev, (1,) * 6]
    c = candidate_modes(6, prev, 3, 3, np.random.default_rng(seed))
    assert c[:2] == [prev, (1,) * 6] and switch_cost(c[2], prev) == 1
    c = candidate_modes(6, None, 3, 4, np.random.default_rng(seed))
    assert c[0] == (1,) * 6 and len(set(c)) == 4


def test_without_a_successful_solve_the_least_violating_mode_is_chosen_then_the_lowest_metric():
    """All three solves failed: B and C violate their constraints by 0.1, A by 0.5; of B and C, C has the
    lower metric (3 < 9).  The metric alone would pick A (1.0), the worst-violating plan."""
    recs = [{"mode": "A", "success": False, "violation": 0.5, "metric": 1.0},
            {"mode": "B", "success": False, "violation": 0.1, "metric": 9.0},
            {"mode": "C", "success": False, "violation": 0.1, "metric": 3.0}]
    assert select_best(recs)["mode"] == "C"
    assert select_best(recs + [{"mode": "D", "success": True, "violation": 0.3, "metric": 50.0}])["mode"] == "D"
