"""``cabletow bench planner``: centralized replan time against the number of robots (the paper's Fig. 9).

For each team size the ``scaling_gap`` scenario (a 2.4 m gap between two
obstacles) is reset and driven towards its goal.  Every ``--replan-period``
seconds of simulated time the SAME snapshot is planned by

* ``parallel``:        mode enumeration (Alg. 1; all 2^n modes for n <= 3, the mode budget above)
                       solved in a forked process pool,
* ``sequential``:      the same enumeration solved one mode after another in this process,
* ``complementarity``: one NLP with the Scholtes-relaxed complementarity (8) for every cable
                       (small n only, ``--comp-max-n``; capped at ``--comp-time-cap`` seconds per replan),

each planner keeping its own warm starts.  Between replans the robots track
the parallel planner's plan (else the sequential one's) with a simple
proportional velocity tracker, so every replan starts from a real simulated
state.  The local goal is the point ``--local-goal-distance`` ahead of the
load on the straight line to the goal (the scenario's gap is on that line).

Reported per team size and variant: median and max replan wall time, the
median IPOPT CPU time summed over the modes of a replan (all processes: on a
machine shared with other jobs the wall time of the parallel variant says
little about its speed-up, the CPU sum says what work was done), the share of
replans whose chosen plan succeeded, IPOPT iterations per mode, and the
median selection metric (12) of the chosen plan (lower is better; it compares
the plans' quality across variants on the same snapshots).
The first replan of an episode is cold (no warm start) and is included.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from cabletow_env.geometry import wrap_angle

__all__ = ["add_arguments", "run", "bench_planner"]

VARIANTS = ("parallel", "sequential", "complementarity")
TARGETS = {3: 0.25, 6: 1.5, 12: 3.0}  # s, median replan time targets on the 2-core machine (parallel variant)
DECENTRALIZED_TARGET_MS = 10.0  # median per robot and step


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, nargs="+", default=list(range(1, 13)), help="team sizes (1..12)")
    p.add_argument("--replans", type=int, default=10, help="replans per team size (10 x 1 s takes the team through the gap)")
    p.add_argument("--replan-period", type=float, default=1.0, help="simulated seconds between replans")
    p.add_argument("--local-goal-distance", type=float, default=2.0, help="m ahead of the load")
    p.add_argument("--obstacle-radius", type=float, default=6.0, help="m: obstacles passed to the planner")
    p.add_argument("--scenario", default="scaling_gap")
    p.add_argument("--load", default=None, help="load preset (default: the scenario's)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    p.add_argument("--comp-max-n", type=int, default=3, help="largest n for the complementarity baseline")
    p.add_argument("--comp-time-cap", type=float, default=30.0, help="s per complementarity replan")
    p.add_argument("--workers", type=int, default=2, help="processes of the parallel variant")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="CentralizedConfig override (repeatable), e.g. --set horizon=12")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--decentralized-steps", type=int, default=200,
                   help="closed-loop steps of the decentralized planner's own benchmark (0 = skip it)")
    p.add_argument("--json", default=None, help="write the results here")
    p.add_argument("--plot", default=None, help="draw replan time vs number of robots here (png/pdf)")


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--set expects KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        val = yaml.safe_load(v)
        if isinstance(val, str):  # YAML 1.1 reads "1e-3" as a string
            try:
                val = float(val)
            except ValueError:
                pass
        out[k.strip()] = val
    return out


def _tracker_actions(snap, plan, gain: float = 1.5) -> dict[str, np.ndarray]:
    """Velocity commands (robot frame, normalised) that follow the plan's robot trajectories."""
    rp = snap.params.robot
    tau = snap.time - plan.start_time
    pos_ref = plan.sample(tau + 0.1, plan.robots)
    vel_ref = plan.sample(tau + 0.1, plan.robot_vel) if plan.robot_vel is not None else np.zeros_like(pos_ref)
    acts = {}
    for i, r in enumerate(snap.robots):
        v = vel_ref[i] + gain * (pos_ref[i] - np.array([r.x, r.y]))
        sp = float(np.hypot(*v))
        if sp > rp.v_sagittal_max:
            v *= rp.v_sagittal_max / sp
        c, s = math.cos(r.theta), math.sin(r.theta)
        vb = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        yaw = 0.0
        if sp > 0.15:
            err = wrap_angle(math.atan2(v[1], v[0]) - r.theta)
            yaw = 2.0 * err
        a = np.array([vb[0] / rp.v_sagittal_max, vb[1] / rp.v_lateral_max, yaw / rp.yaw_rate_max])
        acts[f"robot_{i}"] = np.clip(a, -1, 1).astype(np.float32)
    return acts


def _local_goal(snap, dist: float) -> np.ndarray:
    p = np.array([snap.load.x, snap.load.y])
    g = np.asarray(snap.goal, float)
    d = g - p
    L = float(np.linalg.norm(d))
    tgt = g if L <= dist else p + d / L * dist
    return np.array([tgt[0], tgt[1], math.atan2(d[1], d[0]) if L > 1e-6 else snap.load.theta])


def bench_planner(n: int, args: argparse.Namespace, overrides: dict[str, Any], progress=None) -> dict[str, Any]:
    from baselines.centralized import CentralizedConfig, CentralizedPlanner
    from baselines.duality import polygon_distance
    from cabletow_env import cabletow_v0

    kw = {"scenario": args.scenario, "n_robots": n, "max_cycles": 10**9}
    if args.load:
        kw["load"] = args.load
    env = cabletow_v0.parallel_env(**kw)
    env.reset(seed=args.seed)
    snap = env.unwrapped.snapshot()
    params = snap.params
    base = CentralizedConfig.from_dict(overrides)
    variants = [v for v in args.variants if v != "complementarity" or n <= args.comp_max_n]
    planners, build = {}, {}
    for v in variants:
        t0 = time.perf_counter()
        if v == "parallel":
            cfg = CentralizedConfig.from_dict({**base.to_dict(), "parallel": True, "workers": args.workers})
        elif v == "sequential":
            cfg = CentralizedConfig.from_dict({**base.to_dict(), "parallel": False})
        else:
            cfg = CentralizedConfig.from_dict({**base.to_dict(), "parallel": False, "modes": "complementarity",
                                               "complementarity_max_time": args.comp_time_cap})
        planners[v] = CentralizedPlanner(params, cfg, seed=args.seed)
        build[v] = time.perf_counter() - t0
    rec: dict[str, Any] = {"n": n, "build_s": build, "config": base.to_dict(),
                           "variants": {v: {"time_s": [], "cpu_s": [], "metric12": [], "success": [], "iters": [], "n_solves": [], "n_failed": [],
                                            "mode": []} for v in variants},
                           "load_path": []}
    prev = {v: None for v in variants}
    drive = None
    try:
        for r in range(args.replans):
            snap = env.unwrapped.snapshot()
            rec["load_path"].append([snap.load.x, snap.load.y, snap.load.theta])
            goal = _local_goal(snap, args.local_goal_distance)
            lp = np.array([[snap.load.x, snap.load.y]])
            obstacles = [o for o in snap.obstacles if polygon_distance(lp, np.asarray(o, float)) <= args.obstacle_radius]
            for v in variants:
                plan = planners[v].plan(snap, goal, obstacles, prev=prev[v])
                d = rec["variants"][v]
                d["time_s"].append(plan.solve_time)
                d["cpu_s"].append(float(sum(m.get("cpu", 0.0) for m in plan.per_mode)))
                d["metric12"].append(float(plan.metric12))
                d["success"].append(bool(plan.success))
                d["iters"].append([int(m["iters"]) for m in plan.per_mode])
                d["n_solves"].append(plan.n_solves)
                d["n_failed"].append(plan.n_failed)
                d["mode"].append(list(plan.mode))
                if plan.success:
                    prev[v] = plan
            drive = prev.get("parallel") or prev.get("sequential") or next((p for p in prev.values() if p), drive)
            if progress is not None:
                progress.update(1)
            if drive is None:
                continue
            steps = max(1, int(round(args.replan_period / params.policy_dt)))
            for _ in range(steps):
                s = env.unwrapped.snapshot()
                env.step(_tracker_actions(s, drive))
                if not env.agents:
                    break
            if not env.agents:
                break
        s = env.unwrapped.snapshot()
        rec["load_path"].append([s.load.x, s.load.y, s.load.theta])
        rec["episode"] = {k: v for k, v in env.unwrapped.episode_metrics().items()
                          if k in ("end_reason", "collisions", "collisions_by_kind")}
    finally:
        for p in planners.values():
            p.close()
        env.close()
    for v, d in rec["variants"].items():
        ts = d["time_s"]
        its = [i for row in d["iters"] for i in row]
        d["median_s"] = statistics.median(ts) if ts else float("nan")
        d["max_s"] = max(ts) if ts else float("nan")
        d["cpu_median_s"] = statistics.median(d["cpu_s"]) if ts else float("nan")
        d["metric12_median"] = statistics.median(d["metric12"]) if ts else float("nan")
        d["success_rate"] = float(np.mean(d["success"])) if ts else float("nan")
        d["iters_median"] = statistics.median(its) if its else float("nan")
    return rec


def _plot(results: list[dict[str, Any]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    styles = {"parallel": ("tab:blue", "o"), "sequential": ("tab:orange", "s"), "complementarity": ("tab:red", "^")}
    for v in VARIANTS:
        pts = [(r["n"], r["variants"][v]["median_s"], r["variants"][v]["max_s"]) for r in results if v in r["variants"]]
        if not pts:
            continue
        ns, med, mx = map(np.array, zip(*pts))
        c, m = styles[v]
        ax.plot(ns, med, marker=m, color=c, label=f"{v} (median)")
        ax.plot(ns, mx, marker=m, color=c, ls=":", alpha=0.6, label=f"{v} (max)")
    tn = sorted(TARGETS)
    ax.plot(tn, [TARGETS[k] for k in tn], "k_", ms=18, mew=2, label="target (median, parallel)")
    ax.set_yscale("log")
    ax.set_xlabel("number of robots n")
    ax.set_ylabel("centralized replan time [s]")
    ax.set_title("Computation time vs number of robots")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    bad = [n for n in args.n if not 1 <= n <= 12]
    if bad:
        raise ValueError(f"--n values must be in 1..12, got {bad}")
    if args.replans < 1:
        raise ValueError(f"--replans must be >= 1, got {args.replans}")
    overrides = _parse_overrides(args.overrides)
    results = []
    with tqdm(total=len(args.n) * args.replans, desc="replans", unit="replan") as bar:
        for n in args.n:
            bar.set_postfix(n=n)
            results.append(bench_planner(n, args, overrides, bar))
    hdr = (f"{'n':>3} {'variant':<16} {'median s':>9} {'max s':>8} {'cpu med s':>9} {'success':>8} {'modes':>6} "
           f"{'iters med':>9} {'metric med':>10} {'build s':>8}")
    print(hdr)
    print("-" * len(hdr))
    for r in results:
        for v, d in r["variants"].items():
            modes = statistics.median(d["n_solves"]) if d["n_solves"] else 0
            print(f"{r['n']:>3} {v:<16} {d['median_s']:>9.3f} {d['max_s']:>8.3f} {d['cpu_median_s']:>9.3f} "
                  f"{d['success_rate']:>8.2f} "
                  f"{modes:>6.0f} {d['iters_median']:>9.0f} {d['metric12_median']:>10.2f} {r['build_s'][v]:>8.2f}")
    for r in results:
        ep = r.get("episode", {})
        path = np.asarray(r["load_path"])
        print(f"n={r['n']}: load moved {path[0, 0]:.2f} -> {path[-1, 0]:.2f} m along x; "
              f"collisions {ep.get('collisions_by_kind', {})}; end: {ep.get('end_reason', '?')}")
    verdicts = []
    for r in results:
        if r["n"] in TARGETS and "parallel" in r["variants"]:
            med = r["variants"]["parallel"]["median_s"]
            ok = med <= TARGETS[r["n"]]
            verdicts.append({"n": r["n"], "target_s": TARGETS[r["n"]], "median_s": med, "met": ok})
            print(f"target n={r['n']}: median {med:.3f} s vs {TARGETS[r['n']]} s -> {'met' if ok else 'NOT met'}")
    dec = None
    if args.decentralized_steps > 0:
        from .decentralized import benchmark as bench_decentralized

        # one robot's planner (with a 3-robot team's slots) tracking a line past boxes, the load and a robot
        dec = bench_decentralized(steps=args.decentralized_steps, seed=args.seed)
        ok = dec["median_ms"] <= DECENTRALIZED_TARGET_MS
        print(f"decentralized planner: {dec['solves']} solves, median {dec['median_ms']:.2f} ms (CPU "
              f"{dec['cpu_median_ms']:.2f} ms), p90 {dec['p90_ms']:.2f} ms, max {dec['max_ms']:.2f} ms, failures "
              f"{dec['failures']}; target median {DECENTRALIZED_TARGET_MS:g} ms -> {'met' if ok else 'NOT met'}")
        verdicts.append({"decentralized": True, "target_ms": DECENTRALIZED_TARGET_MS,
                         "median_ms": dec["median_ms"], "met": ok})
    meta = {"machine": platform.platform(), "cpus": os.cpu_count(), "loadavg_end": os.getloadavg(),
            "scenario": args.scenario, "replans": args.replans, "replan_period": args.replan_period,
            "overrides": overrides, "targets": verdicts, "decentralized": dec}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"meta": meta, "results": results}, indent=1, default=float))
        print(f"wrote {args.json}")
    if args.plot:
        _plot(results, args.plot)
        print(f"wrote {args.plot}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
