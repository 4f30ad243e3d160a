"""The ``cabletow`` command line.

::

    cabletow scenarios
    cabletow run   --policy NAME --scenario S [--n-robots N] [--load L] [--seed K] [--video PATH] [--plot PATH] [--json PATH]
    cabletow eval  --policy NAME [NAME ...] --scenario S [S ...] [--n-robots N] --episodes E --seed K [--json PATH] [--plot PATH]
    cabletow bench env [--batch B ...] [--json PATH]
    cabletow bench planner ...          (baselines.bench_planner)
    cabletow bench train ...            (agents.bench_train)
    cabletow train --config FILE [--set key=value ...] [--resume RUN_DIR]

Policy names: ``random``, ``scripted``, ``expert``, ``expert:PATH``, ``ppo:PATH``, ``best``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["main"]


def _write_json(path: str | None, data) -> None:
    if path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(data, indent=2, default=float))
        print(f"wrote {p}")


def cmd_scenarios(args) -> int:
    from .scenarios import load_scenario_spec, scenario_names

    for name in scenario_names():
        spec = load_scenario_spec(name)
        print(f"{name:14s} {spec.description}  [n={spec.n_robots}, load={spec.load}, max_cycles={spec.max_cycles}]")
    return 0


def _print_metrics(m: dict) -> None:
    width = max(len(k) for k in m)
    for k, v in m.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        elif isinstance(v, list) and len(v) > 8:
            v = f"[{len(v)} values]"
        print(f"  {k:<{width}}  {v}")


def cmd_run(args) -> int:
    from tqdm.auto import tqdm

    from .evaluation import make_env, run_episode
    from .policy import make_policy

    render = bool(args.video)
    env = make_env(args.scenario, n_robots=args.n_robots, load=args.load, max_cycles=args.max_cycles,
                   render_mode="rgb_array" if render else None)
    policy = make_policy(args.policy)
    bar = tqdm(total=env.unwrapped.max_cycles, desc=f"{policy.name} on {args.scenario}", unit="step", leave=False)
    try:
        res = run_episode(env, policy, seed=args.seed, record=True, render=render,
                          on_step=lambda k: bar.update(1))
    finally:
        bar.close()
        policy.close()
        env.close()
    if args.video:
        from .video import write_video

        print(f"wrote {write_video(res.frames, args.video, fps=env.metadata['render_fps'])}")
    if args.plot:
        from .plotting import plot_trajectory

        title = f"{policy.name} on {args.scenario} (n={res.metrics['n_robots']}, {res.metrics['load']} load, seed {args.seed})"
        print(f"wrote {plot_trajectory(res.snapshots, args.plot, title=title)}")
    print(f"episode metrics ({policy.name}, {args.scenario}, seed {args.seed}):")
    _print_metrics(res.metrics)
    _write_json(args.json, res.metrics)
    return 0


def cmd_eval(args) -> int:
    from .evaluation import evaluate, markdown_table

    per = {}
    for item in args.episodes_for or []:
        name, _, num = item.rpartition("=")
        if not name or not num.isdigit() or int(num) < 1:
            raise ValueError(f"--episodes-for expects POLICY=EPISODES (e.g. expert=5), got {item!r}")
        per[name] = int(num)
    unknown = set(per) - set(args.policy)
    if unknown:
        raise ValueError(f"--episodes-for names {', '.join(sorted(unknown))}, which is not among --policy")
    out = {"runs": []}
    summaries = []
    for pol in args.policy:
        for sc in args.scenario:
            for n in args.n_robots or [None]:
                r = evaluate(pol, sc, per.get(pol, args.episodes), seed=args.seed, n_robots=n, load=args.load)
                out["runs"].append(r)
                summaries.append(r["summary"])
    out["summary"] = summaries
    table = markdown_table(summaries)
    print(table)
    _write_json(args.json, out)
    if args.plot:
        from .plotting import plot_eval_bars

        rows = [{"policy": s["policy"] if s["n_robots"] is None else f"{s['policy']} (n={s['n_robots']})",
                 "scenario": s["scenario"], "success_rate": s["success_rate"],
                 "time_to_goal_mean": s["time_to_goal_mean_s"]} for s in summaries]
        print(f"wrote {plot_eval_bars(rows, args.plot)}")
    return 0


def _external(module: str):
    """Sub-commands that live in baselines/ and agents/ (imported only when used)."""
    return importlib.import_module(module)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cabletow", description="Cable-towed load manipulation by robot teams.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenarios", help="list the scenarios")
    s.set_defaults(func=cmd_scenarios)

    def episode_args(q):
        q.add_argument("--scenario", default="narrow_gap", help="scenario name or YAML path")
        q.add_argument("--load", default=None, help="load preset: nominal or heavy (default: the scenario's)")
        q.add_argument("--seed", type=int, default=0)

    r = sub.add_parser("run", help="run one episode, write video/plot, print metrics")
    r.add_argument("--policy", default="best", help="random, scripted, expert, expert:PATH (a YAML expert config), ppo:PATH or best")
    episode_args(r)
    r.add_argument("--n-robots", type=int, default=None)
    r.add_argument("--max-cycles", type=int, default=None)
    r.add_argument("--video", default=None, help="write an mp4 or gif")
    r.add_argument("--plot", default=None, help="write a paper-style trajectory plot (png/pdf/svg)")
    r.add_argument("--json", default=None, help="write the metrics as JSON")
    r.set_defaults(func=cmd_run)

    e = sub.add_parser("eval", help="evaluate policies over seeded episodes")
    e.add_argument("--policy", nargs="+", required=True)
    e.add_argument("--scenario", nargs="+", required=True)
    e.add_argument("--n-robots", type=int, nargs="+", default=None)
    e.add_argument("--load", default=None)
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--episodes-for", action="append", metavar="POLICY=E",
                   help="a different number of episodes for one policy (e.g. expert=5); repeatable")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--json", default=None)
    e.add_argument("--plot", default=None, help="bar plot of success rate and time to goal")
    e.set_defaults(func=cmd_eval)

    b = sub.add_parser("bench", help="benchmarks")
    bsub = b.add_subparsers(dest="bench", required=True)
    be = bsub.add_parser("env", help="env steps per second vs bare pymunk stepping")
    from .bench import add_arguments as add_bench_env
    add_bench_env(be)
    be.set_defaults(func=lambda a: _external("cabletow_env.bench").run(a))
    for name, module, helptext in (("planner", "baselines.bench_planner", "expert planner replan times"),
                                   ("train", "agents.bench_train", "PPO training throughput")):
        q = bsub.add_parser(name, help=helptext)
        try:
            _external(module).add_arguments(q)
            q.set_defaults(func=lambda a, m=module: _external(m).run(a))
        except ImportError as ex:
            q.set_defaults(func=lambda a, ex=ex, m=module: _unavailable(m, ex))

    t = sub.add_parser("train", help="train PPO agents")
    try:
        _external("agents.train").add_arguments(t)
        t.set_defaults(func=lambda a: _external("agents.train").run(a))
    except ImportError as ex:
        t.set_defaults(func=lambda a, ex=ex: _unavailable("agents.train", ex))
    return p


def _unavailable(module: str, ex: Exception) -> int:
    print(f"error: {module} is not available: {ex}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as ex:
        print(f"error: {ex}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
