"""``cabletow bench train``: PPO training throughput, with env copies in one and in two processes.

    cabletow bench train [--steps 30000] [--processes 1,2] [--batched 32] [--json runs/bench/train.json]

For each process count the same PPO setup (``configs/train``'s defaults, the
waypoint observation, VecNormalize) learns for ``--steps`` agent steps in a
scratch directory, without evaluation or checkpoints, and the wall time of
``model.learn`` gives

* ``env_steps_per_s``: team env steps (one step of every robot) per second,
  including PPO's gradient updates (what a training run achieves);
* ``agent_steps_per_s``: the same in SB3's units (env steps x team size).

With ``n_processes = 1`` every env copy steps in the learner's process; with
2 the copies are split between two worker processes (the learner waits for
them), so on a 2-core machine the gain is bounded by the update time.  These
rows use the copy-by-copy path (``train.batched = false``: ``ParallelVecEnv``
over ``TrainingEnv`` copies).  ``--batched B ...`` adds rows for the batched
worlds (``train.batched = true``: ``BatchedVecEnv`` over one
``BatchedTrainingEnv`` of ``B`` worlds), measured in the same run.  Every row
learns at least two full rollouts (``n_steps`` x slots agent steps each).
``--policy ctde`` measures the same with the centralized critic (``ppo.policy: ctde``: every robot's row
carries the global state, which the critic reads).
``--rllib K ...`` adds rows for RLlib's PPO (``train.framework: rllib``) with ``K`` env runners
(0: sampling in the learner's process), the same PPO settings, after one warm-up iteration.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "run", "measure"]


def measure(n_processes: int, steps: int, scenario: str, n_robots: int, copies: int,
            start_method: str, warmup: int = 2048, batched: bool = False, policy: str = "mlp",
            torch_threads: int = 1) -> dict[str, Any]:
    """Train ``steps`` agent steps with ``n_processes`` env processes (or batched worlds); return figures."""
    import torch

    from .train import _make_model, build_vec_env, resolve_config

    torch.set_num_threads(torch_threads)
    cfg = resolve_config(data={
        "env": {"scenario": scenario, "n_robots": n_robots},
        "train": {"n_copies": copies, "n_processes": n_processes, "start_method": start_method,
                  "total_timesteps": steps, "eval_every": 0, "batched": batched, "critic_warmup": 0},
        "ppo": {"policy": policy},
    })
    steps = max(steps, 2 * cfg["ppo"]["n_steps"] * copies * n_robots)
    with tempfile.TemporaryDirectory() as tmp:
        venv = build_vec_env(cfg, seed=0)
        try:
            model = _make_model(cfg, venv, Path(tmp) / "tb")
            model.learn(warmup)  # first rollout, imports, worker start-up
            t0 = time.perf_counter()
            n0 = model.num_timesteps
            model.learn(steps, reset_num_timesteps=False)
            wall = time.perf_counter() - t0
            done = model.num_timesteps - n0
        finally:
            venv.close()
    return {
        "path": "batched" if batched else "copies",
        "policy": policy,
        "torch_threads": torch_threads,
        "n_processes": n_processes,
        "n_copies": copies,
        "agent_steps": int(done),
        "wall_s": round(wall, 3),
        "agent_steps_per_s": round(done / wall, 1),
        "env_steps_per_s": round(done / n_robots / wall, 1),
    }


def measure_rllib(num_env_runners: int, steps: int, scenario: str, n_robots: int, copies: int) -> dict[str, Any]:
    """RLlib PPO (``train.framework: rllib``) with ``num_env_runners`` runners: env steps per second of
    ``algo.train()`` after a first (warm-up) iteration, the same PPO settings as the SB3 rows."""
    import ray
    import torch

    from cabletow_env.backends import connect

    from .rllib_train import build_config
    from .train import resolve_config

    torch.set_num_threads(1)
    cfg = resolve_config(data={
        "env": {"scenario": scenario, "n_robots": n_robots},
        "train": {"n_copies": copies, "total_timesteps": steps, "eval_every": 0, "framework": "rllib"},
        "rllib": {"num_env_runners": num_env_runners},
    })
    started = connect(None) if not ray.is_initialized() else False
    algo = build_config(cfg, n_robots).build_algo()
    try:
        def sampled(res):
            return float(res.get("num_env_steps_sampled_lifetime")
                         or res["env_runners"]["num_env_steps_sampled_lifetime"])

        n0 = sampled(algo.train())  # warm-up: runner start-up, first compile of the module
        t0 = time.perf_counter()
        done = n0
        while (done - n0) * n_robots < steps:
            done = sampled(algo.train())
        wall = time.perf_counter() - t0
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    env_steps = done - n0
    return {"path": f"rllib-{num_env_runners}", "n_processes": num_env_runners, "n_copies": copies,
            "agent_steps": int(env_steps * n_robots), "wall_s": round(wall, 3),
            "agent_steps_per_s": round(env_steps * n_robots / wall, 1), "env_steps_per_s": round(env_steps / wall, 1)}


def measure_waypoints(B: int, scenario: str, n_robots: int, rounds: int = 5, steps: int = 100) -> dict[str, Any]:
    """Cost of the batched waypoint features per world-step: ``B`` training worlds stepped with random
    actions, the feature lookup (with its replan check) timed apart from the rest of the step."""
    import statistics

    import numpy as np

    from .batched_training import BatchedTrainingEnv
    from .train import _EnvFactory, resolve_config

    cfg = resolve_config(data={"env": {"scenario": scenario, "n_robots": n_robots}})
    env = BatchedTrainingEnv([_EnvFactory(cfg, scenario)() for _ in range(B)])
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    feat_t, step_t = [], []
    for _ in range(rounds):
        ft = 0.0
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(rng.uniform(-1, 1, (B, n_robots, 3)))
            t1 = time.perf_counter()
            env.features(env.core.state, env._snapshot)
            ft += time.perf_counter() - t1
        step_t.append((time.perf_counter() - t0 - ft) / (steps * B))
        feat_t.append(ft / (steps * B))
    env.close()
    return {"batch": B, "waypoint_features_us": 1e6 * statistics.median(feat_t),
            "training_env_step_us": 1e6 * statistics.median(step_t)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=30_000, help="agent steps to learn per measurement")
    parser.add_argument("--processes", default="1,2", help="comma-separated process counts to measure")
    parser.add_argument("--scenario", default="open_field")
    parser.add_argument("--n-robots", type=int, default=3)
    parser.add_argument("--copies", type=int, default=4, help="env copies (VecEnv slots = copies x robots)")
    parser.add_argument("--batched", type=int, nargs="*", default=[32],
                        help="also measure batched worlds of these sizes (none: only the copy-by-copy path)")
    parser.add_argument("--rllib", type=int, nargs="*", default=[],
                        help="also measure RLlib PPO with these numbers of env runners (e.g. 0 1 2)")
    parser.add_argument("--torch-threads", type=int, nargs="+", default=[1],
                        help="torch threads of the learner (the PPO update and the rollout's forward passes); "
                             "each batched row is measured with each count")
    parser.add_argument("--policy", default="mlp", choices=["mlp", "ctde"],
                        help="ppo.policy: mlp, or ctde (the critic also reads the global state)")
    parser.add_argument("--start-method", default="forkserver", choices=["forkserver", "fork", "spawn"])
    parser.add_argument("--json", help="also write the results to this JSON file")


def run(args: argparse.Namespace) -> int:
    try:
        procs = [int(p) for p in str(args.processes).split(",") if p.strip()]
    except ValueError:
        print(f"error: --processes must be comma-separated integers, got {args.processes!r}", file=sys.stderr)
        return 2
    if not procs or any(p < 1 or p > args.copies for p in procs):
        print(f"error: each process count must be between 1 and --copies ({args.copies})", file=sys.stderr)
        return 2
    if args.steps < 1:
        print(f"error: --steps must be >= 1, got {args.steps}", file=sys.stderr)
        return 2
    rows = []
    print(f"PPO ({args.policy}) training throughput: {args.scenario}, {args.n_robots} robots, {args.copies} env "
          f"copies, {args.steps} agent steps per row")
    print(f"{'path':>8} {'copies':>6} {'processes':>9} {'env steps/s':>12} {'agent steps/s':>14} {'wall s':>8}")
    wps: list[dict[str, Any]] = []
    for b in args.batched or []:
        w = measure_waypoints(b, args.scenario, args.n_robots)
        print(f"batched waypoint features at B = {b}: {w['waypoint_features_us']:.1f} us per world-step "
              f"(the whole training-env step: {w['training_env_step_us']:.1f} us per world-step)", flush=True)
        wps.append(w)
    if any(k < 1 for k in args.torch_threads):
        print(f"error: --torch-threads must be >= 1, got {args.torch_threads}", file=sys.stderr)
        return 2
    runs = [(p, args.copies, False, 1) for p in procs] + [(1, b, True, k) for b in (args.batched or [])
                                                          for k in args.torch_threads]
    for p, copies, batched, k in runs:
        r = measure(p, args.steps, args.scenario, args.n_robots, copies, args.start_method, batched=batched,
                    policy=args.policy, torch_threads=k)
        rows.append(r)
        print(f"{r['path']:>8} {copies:>6d} {p:>9d} {r['env_steps_per_s']:>12.1f} {r['agent_steps_per_s']:>14.1f} "
              f"{r['wall_s']:>8.2f}" + (f"  ({k} torch threads)" if batched and len(args.torch_threads) > 1 else ""),
              flush=True)
    for k in args.rllib or []:
        r = measure_rllib(k, args.steps, args.scenario, args.n_robots, args.copies)
        rows.append(r)
        print(f"{r['path']:>8} {args.copies:>6d} {k:>9d} {r['env_steps_per_s']:>12.1f} {r['agent_steps_per_s']:>14.1f} "
              f"{r['wall_s']:>8.2f}", flush=True)
    from cabletow_env.bench import finish_bench

    finish_bench(args.json, {"benchmark": "train", "policy": args.policy, "scenario": args.scenario,
                             "n_robots": args.n_robots,
                             "steps": args.steps, "python": platform.python_version(), "machine": platform.machine(),
                             "rows": rows, "waypoints": wps})
    return 0


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - `python -m agents.bench_train`
    parser = argparse.ArgumentParser(prog="cabletow bench train", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
