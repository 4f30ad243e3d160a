"""95 % bootstrap intervals in evaluation summaries, against binomial quantiles worked out by hand."""

import numpy as np

from cabletow_env.evaluation import bootstrap_ci, markdown_table, summarize


def test_success_interval_matches_binomial_quantiles():
    # 18 of 20: resampled success counts are Binomial(20, 0.9).  P(X <= 14) = 0.011 and P(X <= 15) = 0.043,
    # so the 2.5 % quantile is 15 (0.75); P(X <= 19) = 0.878, so the 97.5 % quantile is 20 (1.0).
    lo, hi = bootstrap_ci([1.0] * 18 + [0.0] * 2, resamples=20000)
    assert lo == 0.75 and hi == 1.0
    assert bootstrap_ci([1.0] * 10) == (1.0, 1.0)
    assert bootstrap_ci([]) is None
    # deterministic: the same episodes give the same interval
    assert bootstrap_ci(np.arange(10.0)) == bootstrap_ci(np.arange(10.0))


def _row(success, t):
    return {"policy": "p", "scenario": "s", "n_robots": 3, "load": "nominal", "success": success,
            "time_to_goal_s": t, "collisions": 0, "min_clearance_m": None, "slack_taut_switches": 1,
            "effort_ns": 1.0, "act_time_s_median": 0.001, "end_reason": "success" if success else "max_cycles"}


def test_summary_and_table_carry_the_intervals():
    rows = [_row(True, 10.0), _row(True, 12.0), _row(False, None), _row(True, 14.0)]
    s = summarize(rows)
    assert s["success_rate"] == 0.75
    lo, hi = s["success_ci95"]
    assert 0.0 <= lo < 0.75 < hi <= 1.0
    tlo, thi = s["time_to_goal_ci95_s"]
    assert 10.0 <= tlo <= 12.0 <= thi <= 14.0  # the mean of resamples of {10, 12, 14} stays in [10, 14]
    table = markdown_table([s])
    assert f"75% [{lo:.0%}, {hi:.0%}]" in table and f"12.0 [{tlo:.1f}, {thi:.1f}]" in table


def test_summary_aggregates_by_hand():
    """Four episodes: successes at 10, 12 and 14 s, one timeout; contacts 0, 2, 0, 0; clearances 0.4, None, 0.1,
    0.3; one blow-up. Rates over all episodes, time to goal over the successes, the minimum clearance over the
    episodes that measured one, the median compute per step."""
    rows = [_row(True, 10.0), _row(True, 12.0), _row(False, None), _row(True, 14.0)]
    for r, c, cl, act in zip(rows, (0, 2, 0, 0), (0.4, None, 0.1, 0.3), (0.001, 0.003, 0.002, 0.010)):
        r.update(collisions=c, min_clearance_m=cl, act_time_s_median=act)
    rows[2]["end_reason"] = "blowup: body speed above 20 m/s"
    rows[3]["effort_ns"] = 5.0
    s = summarize(rows)
    assert s["episodes"] == 4 and s["success_rate"] == 0.75
    assert s["time_to_goal_mean_s"] == 12.0                   # (10 + 12 + 14) / 3, the timeout left out
    assert s["collisions_mean"] == 0.5                        # (0 + 2 + 0 + 0) / 4
    assert s["collision_free_rate"] == 0.75                   # three of the four had no contact
    assert s["min_clearance_m"] == 0.1
    assert s["effort_ns_mean"] == 2.0                         # (1 + 1 + 1 + 5) / 4
    assert s["act_time_s_median"] == 0.0025                   # median of 1, 2, 3, 10 ms
    assert s["blowups"] == 1


def test_the_mean_contact_time_counts_episodes_without_contact_as_zero():
    """Contact times 0, 2, 0 and 1 s, and one episode recorded before the metric existed (no key).

    The mean is over the four episodes that measured it, those without contact included as 0 s:
    (0 + 2 + 0 + 1) / 4 = 0.75 s.  Averaging only the episodes with contact gives (2 + 1) / 2 = 1.5 s,
    and counting the old episode as 0 gives 3 / 5 = 0.6 s."""
    rows = [_row(True, 10.0) for _ in range(5)]
    for r, ct in zip(rows, (0.0, 2.0, 0.0, 1.0)):
        r["contact_time_s"] = ct
    assert "contact_time_s" not in rows[4]
    assert summarize(rows)["contact_time_mean_s"] == 0.75


def test_the_mean_cable_switches_is_over_every_episode_not_the_successes():
    """Switches 4, 6, 2 and 0 in a success, two timeouts and a success: the mean is over all four episodes,
    (4 + 6 + 2 + 0) / 4 = 3.0; over the successes alone it would be (4 + 0) / 2 = 2.0."""
    rows = [_row(True, 10.0), _row(False, None), _row(False, None), _row(True, 12.0)]
    for r, k in zip(rows, (4, 6, 2, 0)):
        r["slack_taut_switches"] = k
    assert summarize(rows)["slack_taut_switches_mean"] == 3.0
