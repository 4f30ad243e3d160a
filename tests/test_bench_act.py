"""`cabletow bench act --rounds`: the figures are medians over rounds, the action check the worst round."""

from __future__ import annotations

import subprocess
import sys

from agents.bench_act import combine_rounds


def _row(policy, n, act, p90, diff=None):
    r = {"policy": policy, "n_robots": n, "steps": 200, "act_us_median": act, "act_cpu_us_median": act - 10,
         "act_us_p90": p90}
    if diff is not None:
        r["max_action_diff_vs_torch"] = diff
    return r


def test_rounds_combine_to_the_median_of_each_figure_per_policy_and_team_size():
    # three rounds of the same sweep (A with 1 and 12 robots, B with 1); A/12 has a slow spell in round 2
    rounds = [[_row("A", 1, 500, 600, 1e-7), _row("A", 12, 900, 1000, 2e-7), _row("B", 1, 400, 450)],
              [_row("A", 1, 520, 640, 3e-7), _row("A", 12, 1600, 1900, 1e-7), _row("B", 1, 700, 800)],
              [_row("A", 1, 480, 610, 2e-7), _row("A", 12, 950, 990, 1e-7), _row("B", 1, 410, 430)]]
    out = combine_rounds(rounds)
    assert [(r["policy"], r["n_robots"], r["rounds"]) for r in out] == [("A", 1, 3), ("A", 12, 3), ("B", 1, 3)]
    assert [r["act_us_median"] for r in out] == [500, 950, 410]
    assert [r["act_us_p90"] for r in out] == [610, 1000, 450]
    assert [r["act_cpu_us_median"] for r in out] == [490, 940, 400]
    assert out[0]["max_action_diff_vs_torch"] == 3e-7 and out[1]["max_action_diff_vs_torch"] == 2e-7
    assert "max_action_diff_vs_torch" not in out[2] and out[2]["steps"] == 200
    # one round: its rows as they are
    assert combine_rounds(rounds[:1]) == rounds[0]


def test_rounds_below_one_are_refused_with_the_allowed_range():
    p = subprocess.run([sys.executable, "-m", "cabletow_env.cli", "bench", "act", "--policy", "random", "--rounds", "0"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--rounds must be >= 1, got 0" in p.stderr
