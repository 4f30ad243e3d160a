"""``cabletow bench train``: PPO training throughput, with env copies in one and in two processes.

    cabletow bench train [--steps 30000] [--processes 1,2] [--json runs/bench/train.json]

For each process count the same PPO setup (``configs/train``'s defaults, the
waypoint observation, VecNormalize) learns for ``--steps`` agent steps in a
scratch directory, without evaluation or checkpoints, and the wall time of
``model.learn`` gives

* ``env_steps_per_s``: team env steps (one step of every robot) per second,
  including PPO's gradient updates (what a training run achieves);
* ``agent_steps_per_s``: the same in SB3's units (env steps x team size).

With ``n_processes = 1`` every env copy steps in the learner's process; with
2 the copies are split between two worker processes (the learner waits for
them), so on a 2-core machine the gain is bounded by the update time.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "run", "measure"]


def measure(n_processes: int, steps: int, scenario: str, n_robots: int, copies: int,
            start_method: str, warmup: int = 2048) -> dict[str, Any]:
    """Train ``steps`` agent steps with ``n_processes`` env processes; return throughput figures."""
    import torch

    from .train import _make_model, build_vec_env, resolve_config

    torch.set_num_threads(1)
    cfg = resolve_config(data={
        "env": {"scenario": scenario, "n_robots": n_robots},
        "train": {"n_copies": copies, "n_processes": n_processes, "start_method": start_method,
                  "total_timesteps": steps, "eval_every": 0},
    })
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
        "n_processes": n_processes,
        "n_copies": copies,
        "agent_steps": int(done),
        "wall_s": round(wall, 3),
        "agent_steps_per_s": round(done / wall, 1),
        "env_steps_per_s": round(done / n_robots / wall, 1),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=30_000, help="agent steps to learn per measurement")
    parser.add_argument("--processes", default="1,2", help="comma-separated process counts to measure")
    parser.add_argument("--scenario", default="open_field")
    parser.add_argument("--n-robots", type=int, default=3)
    parser.add_argument("--copies", type=int, default=4, help="env copies (VecEnv slots = copies x robots)")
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
    print(f"PPO training throughput: {args.scenario}, {args.n_robots} robots, {args.copies} env copies, "
          f"{args.steps} agent steps per row")
    print(f"{'processes':>9} {'env steps/s':>12} {'agent steps/s':>14} {'wall s':>8}")
    for p in procs:
        r = measure(p, args.steps, args.scenario, args.n_robots, args.copies, args.start_method)
        rows.append(r)
        print(f"{p:>9d} {r['env_steps_per_s']:>12.1f} {r['agent_steps_per_s']:>14.1f} {r['wall_s']:>8.2f}")
    result = {"benchmark": "train", "scenario": args.scenario, "n_robots": args.n_robots, "steps": args.steps,
              "python": platform.python_version(), "machine": platform.machine(), "rows": rows}
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=2))
        print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - `python -m agents.bench_train`
    parser = argparse.ArgumentParser(prog="cabletow bench train", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
