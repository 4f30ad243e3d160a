"""The ``cabletow`` command line.

::

    cabletow scenarios
    cabletow run   --policy NAME --scenario S [--n-robots N] [--load L] [--seed K] [--video PATH] [--plot PATH] [--json PATH]
    cabletow eval  --policy NAME [NAME ...] --scenario S [S ...] [--n-robots N] --episodes E --seed K [--json PATH] [--plot PATH]
                   [--backend local|ray] [--address auto|HOST:PORT] [--task-cpus POLICY=CPUS]
    cabletow bench env [--batch B ...] [--obstacles N] [--json PATH]
    cabletow report run|tables|check|list [JOB ...]   (configs/results.yaml -> docs/results, README tables)
    cabletow bench planner ...          (provided by baselines.bench_planner)
    cabletow bench train ...            (provided by agents.bench_train)
    cabletow train --config FILE [--set key=value ...] [--resume RUN_DIR]   (provided by agents.train)
    cabletow collect --policy P --scenario S [S ...] --episodes E --seed K --out FILE.h5   (agents.collect)
    cabletow imitate --data FILE.h5 [...] --out CLONE.zip [--dagger-rounds K --scenario S ...]  (agents.imitation)

Policy names: see :mod:`cabletow_env.policy` (``random``, ``scripted``, ``expert``,
``expert:PATH``, ``ppo:PATH``, ``best``, or ``module:Class``).

``scenarios``, ``run``, ``eval`` and ``bench env`` belong to ``cabletow_env``.
Every other sub-command comes from the entry-point group ``cabletow.commands``:
the entry point's name is the command (``"bench.planner"`` is ``cabletow bench
planner``; a new group name makes a new command group), and its value names a
module or object with ``add_arguments(parser)`` and ``run(args) -> int``.  The
help line is the object's ``HELP`` text, else the first line of its docstring.
Adding a command is one line in ``pyproject.toml``::

    [project.entry-points."cabletow.commands"]
    collect = "agents.collect"

A provider is imported only when the command line reaches it, so
``cabletow run`` does not import torch or CasADi.  A provider that fails to
import leaves its command in place, answering with the import error.
"""

from __future__ import annotations

import argparse
import json
import logging
import re
import sys
from pathlib import Path
from typing import Sequence

from .plugins import entry_points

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


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")


def _check_outputs(args) -> None:
    """Refuse unwritable or misnamed output paths before an episode starts (not after it)."""
    from .video import VIDEO_SUFFIXES, check_writable

    for flag, suffixes in (("json", (".json",)), ("video", VIDEO_SUFFIXES), ("plot", PLOT_SUFFIXES)):
        path = getattr(args, flag, None)
        if not path:
            continue
        if Path(path).suffix.lower() not in suffixes:
            raise ValueError(f"--{flag} {path!r}: the suffix must be one of {', '.join(suffixes)}")
        check_writable(path, f"--{flag}")


def cmd_run(args) -> int:
    from .evaluation import make_env, run_episode
    from .policy import make_policy
    from .progress import progress_bar

    _check_outputs(args)
    render = bool(args.video)
    env = make_env(args.scenario, n_robots=args.n_robots, load=args.load, max_cycles=args.max_cycles,
                   render_mode="rgb_array" if render else None)
    policy = make_policy(args.policy)
    writer = None
    if args.video:
        from .video import VideoWriter

        writer = VideoWriter(args.video, fps=env.metadata["render_fps"])
    bar = progress_bar(env.unwrapped.max_cycles, desc=f"{policy.name} on {args.scenario}", unit="step", leave=False)
    try:
        res = run_episode(env, policy, seed=args.seed, record=True,
                          on_step=lambda k: bar.update(1), frame_sink=writer.append if writer else None)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        bar.close()
        policy.close()
        env.close()
    if writer is not None:
        print(f"wrote {writer.close()}")
    if args.plot:
        from .plotting import plot_trajectory

        title = f"{policy.name} on {args.scenario} (n={res.metrics['n_robots']}, {res.metrics['load']} load, seed {args.seed})"
        print(f"wrote {plot_trajectory(res.snapshots, args.plot, title=title)}")
    print(f"episode metrics ({policy.name}, {args.scenario}, seed {args.seed}):")
    _print_metrics(res.metrics)
    _write_json(args.json, res.metrics)
    return 0


def _distinct_labels(specs: Sequence[str], runs: list[dict]) -> None:
    """Give policies that would share a table label (two ``ppo:`` files of one name) their names as given."""
    per_run = [spec for spec in specs for _ in range(len(runs) // max(1, len(specs)))]
    labels: dict[str, set[str]] = {}
    for spec, r in zip(per_run, runs):
        labels.setdefault(r["summary"]["policy"], set()).add(spec)
    clash = {lab for lab, given in labels.items() if len(given) > 1}
    for spec, r in zip(per_run, runs):
        if r["summary"]["policy"] in clash:
            r["summary"]["policy"] = spec
            for ep in r["episodes"]:
                ep["policy"] = spec


def _task_cpus(items, policies) -> dict[str, int]:
    """``--task-cpus expert=2 ...`` as {policy name: CPUs per episode}."""
    out = {}
    names = {p.split(":")[0] for p in policies}
    for item in items or []:
        name, _, num = item.rpartition("=")
        if not name or not num.isdigit() or int(num) < 1:
            raise ValueError(f"--task-cpus expects POLICY=CPUS with CPUS >= 1 (e.g. expert=2), got {item!r}")
        if name not in names:
            raise ValueError(f"--task-cpus names {name!r}, which is not among --policy ({', '.join(sorted(names))})")
        out[name] = int(num)
    return out


def cmd_eval(args) -> int:
    from .evaluation import markdown_table

    _check_outputs(args)

    per = {}
    for item in args.episodes_for or []:
        name, _, num = item.rpartition("=")
        if not name or not num.isdigit() or int(num) < 1:
            raise ValueError(f"--episodes-for expects POLICY=EPISODES (e.g. expert=5), got {item!r}")
        per[name] = int(num)
    unknown = set(per) - set(args.policy)
    if unknown:
        raise ValueError(f"--episodes-for names {', '.join(sorted(unknown))}, which is not among --policy")
    cpus = _task_cpus(args.task_cpus, args.policy)
    from .backends import SweepInterrupted
    from .evaluation import EvalGroup, evaluate_sweep

    # one sweep: on Ray every episode of every (policy, scenario, team size) is in flight together
    groups = [EvalGroup(pol, sc, per.get(pol, args.episodes), args.seed, n, args.load, cpus.get(pol.split(":")[0]))
              for pol in args.policy for sc in args.scenario for n in args.n_robots or [None]]
    out: dict = {}
    try:
        out["runs"] = evaluate_sweep(groups, backend=args.backend, address=args.address)
    except SweepInterrupted as stop:  # keep what finished
        out["runs"] = [dict(r, interrupted=True) for r in stop.runs]
        out["summary"] = [r["summary"] for r in out["runs"]]
        out["interrupted"] = True
        _write_json(args.json, out)
        done = sum(len(r["episodes"]) for r in out["runs"])
        print(f"interrupted: {done} finished episodes" + (f" kept in {args.json}" if args.json else ""),
              file=sys.stderr)
        return 130
    summaries = [r["summary"] for r in out["runs"]]
    _distinct_labels(args.policy, out["runs"])
    out["summary"] = summaries
    table = markdown_table(summaries)
    print(table)
    _write_json(args.json, out)
    if args.plot:
        from .plotting import plot_eval_bars

        rows = [{"policy": s["policy"] if s["n_robots"] is None else f"{s['policy']} (n={s['n_robots']})",
                 "scenario": s["scenario"], "success_rate": s["success_rate"],
                 "time_to_goal_mean": s["time_to_goal_mean_s"], "success_ci95": s.get("success_ci95"),
                 "time_to_goal_ci95": s.get("time_to_goal_ci95_s"), "episodes": s["episodes"]} for s in summaries]
        print(f"wrote {plot_eval_bars(rows, args.plot)}")
    return 0


COMMAND_GROUP = "cabletow.commands"


def _command_help(obj) -> str | None:
    """A provider's ``HELP`` text, else the first line of its docstring without a leading ````cabletow x````: ."""
    text = getattr(obj, "HELP", None) or (getattr(obj, "__doc__", None) or "").strip().split("\n")[0]
    return re.sub(r"^``[^`]*``:\s*", "", text) or None


def _add_commands(sub, groups: dict, argv: Sequence[str]) -> None:
    """Sub-commands declared in the entry-point group ``cabletow.commands`` (see module docs).

    Only the providers the command line can reach are imported: ``cabletow run ...`` imports
    none of them, ``cabletow bench planner ...`` only that one, ``cabletow --help`` all.
    """
    words = [w for w in argv if not w.startswith("-")]
    builtin = set(sub.choices)
    for ep in entry_points(COMMAND_GROUP).values():
        path = ep.name.split(".")
        if len(path) == 1 and path[0] in builtin:
            continue  # the built-in command wins over a provider of the same name
        if len(path) > 2 or not all(path):
            continue  # names are "cmd" or "group.cmd"
        if len(path) == 2 and path[0] not in groups:
            if path[0] in builtin:
                continue
            g = sub.add_parser(path[0], help=f"{path[0]} commands")
            groups[path[0]] = g.add_subparsers(dest=path[0], required=True)
        parent = sub if len(path) == 1 else groups[path[0]]
        # reachable: the command line names this command, or stops at a level that lists it (help)
        if not (words[:len(path)] == path or path[:len(words)] == words):
            parent.add_parser(path[-1])
            continue
        q = None
        try:
            obj = ep.load()
            q = parent.add_parser(path[-1], help=_command_help(obj))
            obj.add_arguments(q)
            q.set_defaults(func=obj.run)
        except ImportError as ex:
            q = q or parent.add_parser(path[-1])
            q.set_defaults(func=lambda a, ex=ex, v=ep.value: _unavailable(v, ex))
        except AttributeError as ex:
            raise SystemExit(f"error: command {' '.join(path)!r} ({ep.value}) must provide add_arguments(parser) "
                             f"and run(args): {ex}") from None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; ``argv`` (default ``sys.argv[1:]``) decides which provided commands are imported."""
    p = argparse.ArgumentParser(prog="cabletow", description="Cable-towed load manipulation by robot teams.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenarios", help="list the scenarios")
    s.set_defaults(func=cmd_scenarios)

    def episode_args(q):
        q.add_argument("--scenario", default="narrow_gap", help="scenario name or YAML path")
        q.add_argument("--load", default=None, help="load preset: nominal or heavy (default: the scenario's)")
        q.add_argument("--seed", type=int, default=0)

    r = sub.add_parser("run", help="run one episode, write video/plot, print metrics")
    r.add_argument("--policy", default="best", help="random, scripted, expert, expert:PATH (a YAML expert config), ppo:PATH, best, "
                        "or module:Class (your own Policy subclass)")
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
    e.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="run episodes here one by one (local) or as one Ray task each (ray)")
    e.add_argument("--address", default=None,
                   help="with --backend ray: 'auto' (a running cluster) or HOST:PORT; default: RAY_ADDRESS if set, "
                        "else a Ray of this command's own")
    e.add_argument("--task-cpus", action="append", metavar="POLICY=CPUS",
                   help="CPUs per episode for one policy (e.g. expert=2: the expert's mode pool); repeatable")
    e.set_defaults(func=cmd_eval)

    b = sub.add_parser("bench", help="benchmarks")
    bsub = b.add_subparsers(dest="bench", required=True)
    be = bsub.add_parser("env", help="env steps per second vs bare pymunk stepping")
    from . import bench

    bench.add_arguments(be)
    be.set_defaults(func=bench.run)
    rp = sub.add_parser("report", help="regenerate the published results and the README's tables")
    from . import report

    report.add_arguments(rp)
    rp.set_defaults(func=report.run)
    _add_commands(sub, {"bench": bsub}, sys.argv[1:] if argv is None else argv)
    return p


def _unavailable(module: str, ex: Exception) -> int:
    print(f"error: {module} is not available: {ex}", file=sys.stderr)
    return 2


def _show_info_logs() -> None:
    """The package's INFO messages (e.g. a planner compiling its NLP once per machine) on stderr, for the command
    line only: a library user's logging configuration is left alone."""
    log = logging.getLogger("cabletow")
    if not any(getattr(h, "_cabletow_cli", False) for h in log.handlers):
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        h._cabletow_cli = True
        log.addHandler(h)
        log.setLevel(logging.INFO)


def main(argv: Sequence[str] | None = None) -> int:
    _show_info_logs()
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as ex:
        print(f"error: {ex}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
