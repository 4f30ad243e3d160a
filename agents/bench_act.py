"""``cabletow bench act``: a policy's compute per env step, for each team size.

    cabletow bench act [--policy ppo:generalist expert] [--n 1 3 6 12] [--scenario cluttered]
                       [--steps 200] [--expert-steps 40] [--rounds 1] [--json runs/bench/act.json]

Each policy drives one episode of ``--steps`` steps (``--expert-steps`` for the expert, whose
step costs ~0.1 s) from ``reset(seed=0)``; every ``act`` call is timed and the median and 90th
percentile of the wall time are printed in microseconds, with the median CPU time of the
calling thread (``time.thread_time``: what the call computed, without the time a busy machine
made it wait; for the expert, whose mode solves run in worker processes, it leaves those out).  For a ``ppo:`` policy the same episode also runs
through SB3's ``model.predict`` (the torch path), so the speed-up of the numpy actor is a ratio
measured in one run; the two paths' actions are compared too (they agree to float32 rounding).
The time is what the team policy costs per step: the waypoint lookup, the network for all robots
and, for the expert, its planners.  The env's own step is not included.

``--rounds R`` repeats the whole sweep R times, round by round (every policy and team size once per
round), and reports for each figure the median over the rounds of the per-round figures: a shared
machine's slow spells then fall on every policy alike instead of on whichever ran during them (one
sweep on this 2-core VM gave the same checkpoint 0.9 ms and, a minute later, 1.4 ms with 12 robots).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Any

import numpy as np

__all__ = ["add_arguments", "run", "measure", "combine_rounds"]


def _episode(policy: Any, scenario: str, n: int, steps: int) -> tuple[list[float], list[float], list[np.ndarray]]:
    from cabletow_env.evaluation import make_env

    env = make_env(scenario, n)
    obs, _ = env.reset(seed=0)
    policy.reset(env, seed=0)
    times, cpu, acts = [], [], []
    for _ in range(steps):
        t0, c0 = time.perf_counter(), time.thread_time()
        a = policy.act(obs)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        acts.append(np.stack([a[k] for k in sorted(a)]))
        obs, *_ = env.step(a)
        if not env.agents:
            obs, _ = env.reset(seed=1)
            policy.reset(env, seed=1)
    env.close()
    return times, cpu, acts


def measure(spec: str, scenario: str, n: int, steps: int) -> dict[str, Any]:
    """Median and p90 act time (us) of policy ``spec`` with ``n`` robots; for ``ppo:`` also the torch path."""
    from cabletow_env.policy import make_policy

    policy = make_policy(spec)
    times, cpu, acts = _episode(policy, scenario, n, steps)
    row: dict[str, Any] = {"policy": getattr(policy, "name", spec), "n_robots": n, "steps": len(times),
                           "act_us_median": 1e6 * statistics.median(times),
                           "act_cpu_us_median": 1e6 * statistics.median(cpu),
                           "act_us_p90": 1e6 * float(np.percentile(times, 90))}
    if getattr(policy, "actor", None) is not None:
        policy.actor = None  # the same policy through SB3's model.predict
        t_times, _, t_acts = _episode(policy, scenario, n, steps)
        row["torch_act_us_median"] = 1e6 * statistics.median(t_times)
        row["speedup_vs_torch"] = row["torch_act_us_median"] / row["act_us_median"]
        row["max_action_diff_vs_torch"] = float(max(np.abs(a - b).max() for a, b in zip(acts, t_acts)))
    return row


def combine_rounds(rounds: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per (policy, team size) from the rows of several rounds (each round the same sweep, in the
    same order): every numeric figure is the median over the rounds, ``rounds`` says how many; the
    action check keeps its worst round."""
    if len(rounds) == 1:
        return rounds[0]
    out = []
    for rows in zip(*rounds):
        row: dict[str, Any] = {"policy": rows[0]["policy"], "n_robots": rows[0]["n_robots"], "rounds": len(rows)}
        for key, val in rows[0].items():
            if key in row or not isinstance(val, (int, float)):
                continue
            vals = [r[key] for r in rows]
            row[key] = max(vals) if key == "max_action_diff_vs_torch" else statistics.median(vals)
        out.append(row)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", nargs="+", default=["ppo:generalist"], help="policies to time")
    parser.add_argument("--n", type=int, nargs="+", default=[1, 3, 6, 12], help="team sizes")
    parser.add_argument("--scenario", default="cluttered")
    parser.add_argument("--steps", type=int, default=200, help="timed steps per policy and team size")
    parser.add_argument("--expert-steps", type=int, default=40, help="timed steps for the expert")
    parser.add_argument("--rounds", type=int, default=1,
                        help="repeat the sweep this many times and report medians over the rounds")
    parser.add_argument("--json", help="also write the results to this JSON file")


def run(args: argparse.Namespace) -> int:
    bad = [n for n in args.n if not 1 <= n <= 12]
    if bad:
        print(f"error: --n must be team sizes from 1 to 12, got {bad}", file=sys.stderr)
        return 2
    if args.steps < 1 or args.expert_steps < 1:
        print("error: --steps and --expert-steps must be >= 1", file=sys.stderr)
        return 2
    if args.rounds < 1:
        print(f"error: --rounds must be >= 1, got {args.rounds}", file=sys.stderr)
        return 2
    rounds = []
    for k in range(args.rounds):
        if args.rounds > 1:
            print(f"round {k + 1}/{args.rounds}", file=sys.stderr, flush=True)
        rounds.append([measure(spec, args.scenario, n, args.expert_steps if spec.split(":")[0] == "expert" else args.steps)
                       for spec in args.policy for n in args.n])
    rows = combine_rounds(rounds)
    what = f"median over {args.rounds} rounds of the medians" if args.rounds > 1 else "median (p90) over the timed steps"
    print(f"act time per env step: {args.scenario}, {what}, us")
    print(f"{'policy':>22} {'n':>3} {'act us':>10} {'p90 us':>10} {'cpu us':>10} {'torch us':>10} {'ratio':>7}")
    for r in rows:
        torch_us = f"{r['torch_act_us_median']:10.0f}" if "torch_act_us_median" in r else f"{'-':>10}"
        ratio = f"{r['speedup_vs_torch']:7.1f}" if "speedup_vs_torch" in r else f"{'-':>7}"
        print(f"{r['policy']:>22} {r['n_robots']:>3d} {r['act_us_median']:10.0f} {r['act_us_p90']:10.0f} "
              f"{r['act_cpu_us_median']:10.0f} {torch_us} {ratio}", flush=True)
    from cabletow_env.bench import finish_bench

    finish_bench(args.json, {"benchmark": "act", "scenario": args.scenario, "rows": rows})
    return 0
