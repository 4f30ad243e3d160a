"""``cabletow bench scale``: the same evaluation sweep on the local backend and on Ray, in one run.

    cabletow bench scale [--episodes 16] [--expert-episodes 0] [--address ADDR] [--json runs/bench/scale.json]

For each policy (``scripted`` with ``--episodes``; ``expert`` with ``--expert-episodes``, when > 0)
the sweep of seeded episodes runs first with ``--backend local`` and then as Ray tasks, and the
benchmark prints both wall times, their ratio (local / Ray: the speed-up) and whether every episode's
metrics agree (the compute-time fields aside: act, replan and labelling times).  Ray's per-task overhead is measured too: ``--overhead-tasks``
empty tasks, submitted at once, the wall time per task, in ms.  The Ray start-up (``ray.init``) is
excluded from the sweep times and printed on its own.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from .evaluation import without_compute_times

__all__ = ["add_arguments", "run"]


def _noop(i: int) -> int:
    return i


def sweep(policy: str, scenario: str, episodes: int, n_robots: int | None, address: str | None) -> dict[str, Any]:
    """Wall time of the sweep on both backends, their ratio, and whether the episodes agree."""
    from .backends import EpisodeTask, run_tasks

    tasks = [EpisodeTask(policy, scenario, s, n_robots=n_robots) for s in range(episodes)]
    t0 = time.perf_counter()
    local = run_tasks(tasks, "local", progress=False)
    t_local = time.perf_counter() - t0
    t0 = time.perf_counter()
    remote = run_tasks(tasks, "ray", address, progress=False)
    t_ray = time.perf_counter() - t0
    same = [without_compute_times(a) == without_compute_times(b) for a, b in zip(local, remote)]
    return {"policy": policy, "scenario": scenario, "episodes": episodes, "local_s": t_local, "ray_s": t_ray,
            "speedup": t_local / t_ray, "identical_episodes": int(sum(same)),
            "failed_on_ray": int(sum(bool(r.get("failed")) for r in remote))}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=16, help="scripted episodes per backend")
    parser.add_argument("--expert-episodes", type=int, default=0, help="expert episodes per backend (0: skip)")
    parser.add_argument("--scenario", default="cluttered")
    parser.add_argument("--n-robots", type=int, default=None)
    parser.add_argument("--overhead-tasks", type=int, default=200, help="empty Ray tasks for the overhead figure")
    parser.add_argument("--address", default=None, help="a running Ray cluster ('auto', HOST:PORT); default: local")
    parser.add_argument("--json", help="also write the results to this JSON file")


def run(args: argparse.Namespace) -> int:
    from .backends import _ray, connect

    if args.episodes < 1 or args.expert_episodes < 0 or args.overhead_tasks < 1:
        print("error: --episodes and --overhead-tasks must be >= 1, --expert-episodes >= 0", file=sys.stderr)
        return 2
    ray = _ray()
    t0 = time.perf_counter()
    started = connect(args.address)
    init_s = time.perf_counter() - t0
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        fn = ray.remote(_noop)
        ray.get([fn.remote(i) for i in range(8)])  # worker start-up
        t0 = time.perf_counter()
        ray.get([fn.remote(i) for i in range(args.overhead_tasks)])
        overhead_ms = 1e3 * (time.perf_counter() - t0) / args.overhead_tasks
        print(f"Ray: {cpus:.0f} CPUs, start-up {init_s:.1f} s, {overhead_ms:.2f} ms per empty task "
              f"({args.overhead_tasks} submitted at once)")
        print(f"{'policy':>10} {'episodes':>8} {'local s':>9} {'ray s':>9} {'speed-up':>9} {'identical':>10}")
        rows = []
        for pol, eps in (("scripted", args.episodes), ("expert", args.expert_episodes)):
            if eps < 1:
                continue
            r = sweep(pol, args.scenario, eps, args.n_robots, args.address)
            rows.append(r)
            print(f"{pol:>10} {eps:>8d} {r['local_s']:9.2f} {r['ray_s']:9.2f} {r['speedup']:9.2f} "
                  f"{r['identical_episodes']:>5d}/{eps:<4d}", flush=True)
    finally:
        if started:
            ray.shutdown()
    from .bench import finish_bench

    finish_bench(args.json, {"benchmark": "scale", "scenario": args.scenario, "ray_cpus": cpus, "ray_init_s": init_s,
                             "ray_task_overhead_ms": overhead_ms, "rows": rows})
    return 0
