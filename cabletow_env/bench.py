"""``cabletow bench env``: env steps per second against the bare pymunk stepping they perform.

For each team size and LiDAR setting, two identical worlds are built: one is
stepped through ``env.step`` (commands, physics, observations, reward,
metrics, infos), the other by calling ``space.step(dt)`` ``substeps`` times per
step with the same constant commands set once.  The two are timed in
alternating rounds in one process and the medians of the rounds are reported,
with their ratio (env step time / bare physics time).

With ``--batch B1 B2 ...`` it measures :class:`~cabletow_env.batched.BatchedCableTowEnv` instead: for
each batch size ``B``, team size and LiDAR setting, ``B`` worlds (seeds 0..B-1) are stepped together
with random actions in [-1, 1] (autoresetting); in alternating rounds the same ``B`` worlds are stepped
bare (``substeps`` ``space.step`` calls each, the last batched step's commands kept), so both see the
same contacts.
Rows: ``world_steps_per_s`` (B x batched steps per second), ``bare_physics_us`` (bare physics per world
step), ``batched_us`` (batched step per world step) and ``ratio`` (batched_us / bare_physics_us), medians
of the rounds.

If VMAS is installed (``pip install 'cabletow[vmas]'``; ``--vmas auto``, the default) the batched rows are
joined by VMAS's ``transport`` scenario (n agents push a package; torch on the CPU, one thread) at the
same ``B`` and team size, stepped in the same process after each batch size's rows:
``vmas_world_steps_per_s`` and ``vs_vmas`` (cabletow's world-steps/s over VMAS's).  ``--vmas on`` makes a
missing VMAS an error, ``--vmas off`` skips it.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

__all__ = ["add_arguments", "run", "bench_env", "bench_obstacles", "obstacle_world", "finish_bench"]


def finish_bench(json_path: str | None, result: dict) -> None:
    """What every ``cabletow bench ...`` command ends with: print the load average (these machines are
    shared, so a figure is read beside it), add it to ``result`` and write ``result`` to ``json_path``."""
    import os

    load = os.getloadavg()
    print("load average {:.2f} {:.2f} {:.2f}".format(*load))
    if json_path:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({**result, "load_average": list(load)}, indent=2))
        print(f"wrote {path}")


def add_arguments(p) -> None:
    p.add_argument("--n", type=int, nargs="+", default=[1, 3, 6, 12], help="team sizes")
    p.add_argument("--scenario", default="open_field")
    p.add_argument("--steps", type=int, default=500, help="env steps per round")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--json", default=None)
    p.add_argument("--obstacles", type=int, default=None, metavar="N",
                   help="instead: a world of N boxes; prints reset time, step time and peak memory")
    p.add_argument("--batch", type=int, nargs="+", default=None,
                   help="batch sizes: measure the batched worlds (BatchedCableTowEnv) instead of single envs")
    p.add_argument("--lidar", choices=["off", "on", "both"], default="both", help="LiDAR settings (with --batch)")
    p.add_argument("--vmas", choices=["auto", "on", "off"], default="auto",
                   help="with --batch: also step VMAS's transport at the same B (auto: if VMAS is installed)")


def _make(scenario: str, n: int, lidar: bool):
    from . import cabletow_v0

    env = cabletow_v0.parallel_env(scenario=scenario, n_robots=n, lidar=lidar, max_cycles=10**9)
    env.reset(seed=0)
    return env


def bench_env(scenario: str, n: int, lidar: bool, steps: int, rounds: int) -> dict:
    env = _make(scenario, n, lidar)
    bare = _make(scenario, n, lidar)
    act = {a: np.array([0.3, 0.0, 0.1], dtype=np.float32) for a in env.agents}
    # the bare world gets the same constant command once (what env.step sets each step)
    w = bare.world
    st = w.body_state()
    cmd = np.array([0.3, 0.0, 0.1]) * np.array(bare.params.robot.action_scale)
    c, s = np.cos(st[1:, 2]), np.sin(st[1:, 2])
    w.command(np.column_stack((c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1])), np.full(n, cmd[2]),
              np.zeros(n))
    space, dt, k = w.space, w.dt, bare.params.substeps
    env_t, bare_t = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(act)
        env_t.append((time.perf_counter() - t0) / steps)
        t0 = time.perf_counter()
        for _ in range(steps):
            for _ in range(k):
                space.step(dt)
        bare_t.append((time.perf_counter() - t0) / steps)
    e, b = statistics.median(env_t), statistics.median(bare_t)
    ratios = [x / y for x, y in zip(env_t, bare_t)]
    return {"n_robots": n, "lidar": lidar, "substeps": k, "env_step_us": 1e6 * e, "bare_physics_us": 1e6 * b,
            "env_steps_per_s": 1.0 / e, "bare_steps_per_s": 1.0 / b, "ratio_median": statistics.median(ratios)}


def bench_batched(scenario: str, n: int, lidar: bool, B: int, steps: int, rounds: int) -> dict:
    """Batched worlds against the bare physics of B worlds of the same seeds (see the module docstring)."""
    from .batched import BatchedCableTowEnv

    env = BatchedCableTowEnv(B, scenario=scenario, n_robots=n, lidar=lidar)
    env.reset(seed=0)
    k = env.envs[0].params.substeps
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.0, 1.0, (64, B, n, 3))
    steps = max(4, steps // B)  # batched steps per round: about the same number of world-steps for every B
    bat_t, bare_t = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for t in range(steps):
            env.step(acts[t % 64])
        bat_t.append((time.perf_counter() - t0) / (steps * B))
        bare = env.core.worlds  # the batch's own worlds (a reset may have replaced some), last commands kept
        t0 = time.perf_counter()
        for _ in range(steps):
            for w in bare:
                space, dt = w.space, w.dt
                for _ in range(k):
                    space.step(dt)
        bare_t.append((time.perf_counter() - t0) / (steps * B))
    e, b = statistics.median(bat_t), statistics.median(bare_t)
    return {"batch": B, "n_robots": n, "lidar": lidar, "scenario": scenario, "world_steps_per_s": 1.0 / e,
            "batched_us": 1e6 * e, "bare_physics_us": 1e6 * b,
            "ratio": statistics.median([x / y for x, y in zip(bat_t, bare_t)])}


VMAS_HINT = "install it with: pip install 'cabletow[vmas]' (VMAS 1.5)"


def vmas_available(mode: str) -> bool:
    """Whether to run the VMAS comparison for ``--vmas mode``; ``on`` without VMAS raises, naming the install."""
    if mode == "off":
        return False
    try:
        import vmas  # noqa: F401
    except ImportError:
        if mode == "on":
            raise ValueError(f"--vmas on needs VMAS, which is not installed; {VMAS_HINT}") from None
        return False
    return True


def bench_vmas(B: int, n: int, steps: int, rounds: int) -> float:
    """World-steps per second of VMAS's ``transport`` with ``n`` agents in ``B`` vectorized worlds (CPU, one
    torch thread, constant random actions; transport has no time limit, so nothing resets), median of rounds."""
    import torch
    from vmas import make_env

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = make_env(scenario="transport", num_envs=B, device="cpu", continuous_actions=True, seed=0, n_agents=n)
        env.reset()
        acts = [env.get_random_action(a) for a in env.agents]
        steps = max(4, steps // B)
        for _ in range(3):
            env.step(acts)
        rates = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(steps):
                env.step(acts)
            rates.append(steps * B / (time.perf_counter() - t0))
        return statistics.median(rates)
    finally:
        torch.set_num_threads(threads)


def run_batched(args) -> int:
    import os

    lids = {"off": [False], "on": [True], "both": [False, True]}[args.lidar]
    try:
        with_vmas = vmas_available(args.vmas)
    except ValueError as e:
        print(f"error: {e}")
        return 2
    rows = []
    for n in args.n:
        for lid in lids:
            for B in args.batch:
                r = bench_batched(args.scenario, n, lid, B, args.steps, args.rounds)
                rows.append(r)
                print(json.dumps({k: (round(v, 2) if isinstance(v, float) else v) for k, v in r.items()}), flush=True)
        if with_vmas:
            for B in args.batch:
                v = bench_vmas(B, n, args.steps, args.rounds)
                for r in rows:
                    if r["batch"] == B and r["n_robots"] == n:
                        r["vmas_world_steps_per_s"], r["vs_vmas"] = v, r["world_steps_per_s"] / v
                print(json.dumps({"vmas": "transport", "batch": B, "n_agents": n, "world_steps_per_s": round(v, 2)}),
                      flush=True)
    load = os.getloadavg()
    print(f"scenario {args.scenario}, {args.rounds} rounds, medians; one process; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    vm = " VMAS transport (world steps/s) | cabletow / VMAS |" if with_vmas else ""
    print("| B | n | lidar | world steps/s | batched (us/world-step) | bare physics (us) | ratio |" + vm)
    print("|---|---|---|---|---|---|---|" + ("---|---|" if with_vmas else ""))
    for r in rows:
        extra = f" {r['vmas_world_steps_per_s']:.0f} | {r['vs_vmas']:.2f} |" if with_vmas else ""
        print(f"| {r['batch']} | {r['n_robots']} | {'on' if r['lidar'] else 'off'} | {r['world_steps_per_s']:.0f} | "
              f"{r['batched_us']:.1f} | {r['bare_physics_us']:.1f} | {r['ratio']:.2f} |" + extra)
    if args.json:
        p = Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({"scenario": args.scenario, "rows": rows, "load_average": load}, indent=2))
        print(f"wrote {p}")
    return 0


def bench_lidar_vs_pymunk(scenario: str, n: int, rounds: int, reps: int = 200) -> dict:
    """One LiDAR scan: the env's vectorized scan against a loop of pymunk segment queries (same rays)."""
    import pymunk

    env = _make(scenario, n, True)
    lid, st, w = env._lidar, env._state, env.world
    rmax = lid.max_range
    filt = pymunk.ShapeFilter()
    q = w.space.segment_query_first
    rays = [(tuple(st[i + 1, :2]), float(st[i + 1, 2] + off)) for i in range(n) for off in lid.offsets]

    def pymunk_scan():
        for o, a in rays:
            q(o, (o[0] + rmax * np.cos(a), o[1] + rmax * np.sin(a)), 0.0, filt)

    out = {}
    for name, f in (("vectorized_us", lambda: lid.scan(st)), ("pymunk_queries_us", pymunk_scan)):
        ts = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(reps):
                f()
            ts.append((time.perf_counter() - t0) / reps)
        out[name] = 1e6 * statistics.median(ts)
    out.update(n_robots=n, rays=lid.rays)
    return out


def obstacle_world(n_obstacles: int) -> dict:
    """A scenario mapping with ``n_obstacles`` 0.3 m boxes on a 1.5 m lattice (a square as small as holds
    them), the load starting in a cleared 6 m x 4 m patch at one corner and the goal 6 m ahead of it."""
    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int) or n_obstacles < 0:
        raise ValueError(f"--obstacles must be a non-negative integer, got {n_obstacles!r}")
    pitch = 1.5
    side = 1
    while side * side - 30 < n_obstacles:  # 30 lattice sites, at most, fall in the cleared patch
        side += 1
    size = side * pitch + 4.0
    start, goal = (3.0, 3.0), (9.0, 3.0)
    boxes = []
    for i in range(side):
        for j in range(side):
            if len(boxes) == n_obstacles:
                break
            x, y = 2.0 + i * pitch + 0.75, 2.0 + j * pitch + 0.75
            if x < goal[0] + 2.5 and y < start[1] + 2.5:
                continue
            boxes.append({"box": {"center": [x, y], "size": [0.3, 0.3]}})
    return {"name": f"boxes_{n_obstacles}", "bounds": [0.0, 0.0, size, size],
            "start": {"x": start[0], "y": start[1], "theta": 0.0}, "goal": {"x": goal[0], "y": goal[1]},
            "obstacles": boxes}


def bench_obstacles(n_obstacles: int, n: int, lidar: bool, steps: int, rounds: int) -> dict:
    """Reset time (median of ``rounds`` resets), step time (median over rounds of ``steps`` steps) and
    the process's peak resident memory, in a world of ``n_obstacles`` boxes."""
    import resource

    from . import cabletow_v0

    t0 = time.perf_counter()
    env = cabletow_v0.parallel_env(scenario=obstacle_world(n_obstacles), n_robots=n, lidar=lidar,
                                   max_cycles=10**9)
    make_s = time.perf_counter() - t0
    resets = []
    for k in range(rounds):
        t0 = time.perf_counter()
        env.reset(seed=k)
        resets.append(time.perf_counter() - t0)
    act = {a: np.array([0.3, 0.0, 0.1], dtype=np.float32) for a in env.agents}
    step_t = []
    for _ in range(rounds):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(act)
        step_t.append((time.perf_counter() - t0) / steps)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    return {"obstacles": n_obstacles, "n_robots": n, "lidar": lidar, "make_s": make_s,
            "reset_s_median": statistics.median(resets), "step_ms_median": 1e3 * statistics.median(step_t),
            "peak_rss_mb": rss}


def run(args) -> int:
    from tqdm.auto import tqdm

    if args.obstacles is not None:
        rows = [bench_obstacles(args.obstacles, n, lid, args.steps, args.rounds) for n in args.n for lid in (False, True)]
        print(f"{args.obstacles} boxes, {args.rounds} rounds x {args.steps} steps, medians; one process, "
              f"{platform.processor() or platform.machine()}")
        print("| n | lidar | env made (s) | reset (s) | step (ms) | peak RSS so far (MB) |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['n_robots']} | {'on' if r['lidar'] else 'off'} | {r['make_s']:.2f} | "
                  f"{r['reset_s_median']:.3f} | {r['step_ms_median']:.2f} | {r['peak_rss_mb']:.0f} |")
        if args.json:
            p = Path(args.json)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(json.dumps({"obstacles": args.obstacles, "rows": rows}, indent=2))
            print(f"wrote {p}")
        return 0
    if getattr(args, "batch", None):
        if any(b < 1 for b in args.batch):
            print(f"error: --batch sizes must be >= 1, got {args.batch}")
            return 2
        return run_batched(args)

    rows = []
    combos = [(n, lid) for n in args.n for lid in (False, True)]
    for n, lid in tqdm(combos, desc="bench env", unit="config"):
        rows.append(bench_env(args.scenario, n, lid, args.steps, args.rounds))
    by = {(r["n_robots"], r["lidar"]): r for r in rows}
    print(f"scenario {args.scenario}, {args.rounds} rounds x {args.steps} steps, medians; one process, "
          f"{platform.processor() or platform.machine()}")
    print("| n | lidar | env steps/s | env step (us) | bare physics (us) | ratio env/bare | lidar cost (us) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        extra = ""
        if r["lidar"] and (r["n_robots"], False) in by:
            extra = f"{r['env_step_us'] - by[(r['n_robots'], False)]['env_step_us']:.0f}"
        print(f"| {r['n_robots']} | {'on' if r['lidar'] else 'off'} | {r['env_steps_per_s']:.0f} | "
              f"{r['env_step_us']:.0f} | {r['bare_physics_us']:.0f} | {r['ratio_median']:.2f} | {extra} |")
    lid = bench_lidar_vs_pymunk(args.scenario, 3, args.rounds)
    print(f"one {lid['rays']}-ray LiDAR scan for 3 robots: vectorized {lid['vectorized_us']:.0f} us, "
          f"pymunk segment_query_first loop {lid['pymunk_queries_us']:.0f} us")
    if args.json:
        p = Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({"scenario": args.scenario, "rows": rows, "lidar_scan": lid}, indent=2))
        print(f"wrote {p}")
    return 0
