"""Success of a learned policy against the environment steps it cost, through its training phases.

A *curve* is a JSON list of points ``{"phase", "label", "env_steps", "checkpoint", "scenarios":
{name: summary}}``.  ``env_steps`` counts every environment step the policy's training consumed up
to that point: demonstration steps recorded by the expert (behaviour cloning), the steps the learner
drove while the expert labelled them (DAgger), then PPO's environment steps (agent steps / team size).

* :func:`evaluate_point` evaluates one checkpoint on the shared evaluation path and appends a point;
* :func:`ppo_points` turns a ``cabletow train`` run's ``eval.jsonl`` into points;
* :func:`plot_learning_curve` draws mean success over the evaluated scenes with a 95 % bootstrap band,
  one marker style per phase and the phase boundaries marked; when the points hold the episodes' contact
  events (``cabletow eval --json`` files do), a second panel draws the mean contact events per episode
  with their 95 % bootstrap interval.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from cabletow_env.evaluation import bootstrap_ci, evaluate

__all__ = ["evaluate_point", "ppo_points", "point_from_eval", "plot_learning_curve", "load_curve", "save_curve",
           "add_arguments", "run"]

PHASE_COLOURS = {"bc": "#1f77b4", "dagger": "#ff7f0e", "ppo": "#2ca02c"}


def load_curve(path: str | Path) -> list[dict[str, Any]]:
    p = Path(path)
    return json.loads(p.read_text()) if p.is_file() else []


def save_curve(path: str | Path, points: Sequence[Mapping[str, Any]]) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(list(points), indent=1, default=float))
    tmp.replace(p)


def evaluate_point(checkpoint: str, phase: str, label: str, env_steps: int, scenarios: Sequence[str],
                   episodes: int, seed: int, n_robots: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Evaluate ``ppo:checkpoint`` on ``scenarios`` (seeds ``seed .. seed + episodes - 1``)."""
    out: dict[str, Any] = {"phase": phase, "label": label, "env_steps": int(env_steps), "checkpoint": str(checkpoint),
                           "scenarios": {}, "episodes": []}
    for sc in scenarios:
        r = evaluate(f"ppo:{checkpoint}", sc, episodes, seed=seed, n_robots=n_robots, progress=progress)
        out["scenarios"][sc] = r["summary"]
        out["episodes"] += [{"scenario": sc, "seed": e["seed"], "success": bool(e["success"]),
                             "time_to_goal_s": e["time_to_goal_s"], "collisions": e["collisions"]}
                            for e in r["episodes"]]
    return out


def ppo_points(run: str | Path, n_robots: int, env_steps_offset: int) -> list[dict[str, Any]]:
    """Points from a PPO run's ``eval.jsonl`` (the file, or the run directory holding it; agent steps /
    ``n_robots`` + offset = env steps)."""
    p = Path(run)
    p = p / "eval.jsonl" if p.is_dir() else p
    pts = []
    for line in p.read_text().splitlines() if p.is_file() else []:
        rec = json.loads(line)
        # eval.jsonl rows: {"step", "stage", "wall_s", <scenario>: {"success_rate", ...}, ...}
        scen = {k: v for k, v in rec.items() if isinstance(v, Mapping) and "success_rate" in v}
        pts.append({"phase": "ppo", "label": f"ppo {rec.get('step', 0)}",
                    "env_steps": int(env_steps_offset + int(rec.get("step", 0)) // max(1, n_robots)),
                    "checkpoint": "", "scenarios": scen, "episodes": []})
    return pts


def _mean_success(point: Mapping[str, Any]) -> tuple[float, tuple[float, float] | None]:
    eps = point.get("episodes") or []
    if eps:
        v = [float(e["success"]) for e in eps]
        return float(np.mean(v)), bootstrap_ci(v)
    rates = [s["success_rate"] for s in point["scenarios"].values()]
    return float(np.mean(rates)), None


def _mean_contacts(point: Mapping[str, Any]) -> tuple[float, tuple[float, float]] | None:
    """Mean contact events per episode over all of the point's episodes and its 95 % bootstrap interval, or
    None when not every episode records them (a PPO run's own evaluations do not)."""
    eps = point.get("episodes") or []
    if not eps or any("collisions" not in e for e in eps):
        return None
    v = [float(e["collisions"]) for e in eps]
    return float(np.mean(v)), bootstrap_ci(v)


def plot_learning_curve(points: Sequence[Mapping[str, Any]], path: str | Path, title: str = "",
                        expert: float | None = None) -> Path:
    """Mean success over the evaluated scenes vs environment steps, phases coloured and separated."""
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = sorted(points, key=lambda p: p["env_steps"])
    contacts = [_mean_contacts(p) for p in pts]
    with_contacts = [k for k, c in enumerate(contacts) if c is not None]
    fig = Figure(figsize=(7.0, 6.0 if with_contacts else 4.0), dpi=120)
    ax = fig.add_subplot(2 if with_contacts else 1, 1, 1)
    xs = np.array([max(1, p["env_steps"]) for p in pts], float)
    ms = [_mean_success(p) for p in pts]
    ys = np.array([m[0] for m in ms])
    ax.plot(xs, ys, color="#444444", lw=1, zorder=1)
    axes = [ax]
    if with_contacts:
        cx = fig.add_subplot(2, 1, 2, sharex=ax)
        axes.append(cx)
        cy = np.array([contacts[k][0] for k in with_contacts])
        cx.plot(xs[with_contacts], cy, color="#444444", lw=1, zorder=1)
        for m, (k, y) in enumerate(zip(with_contacts, cy)):
            lo, hi = contacts[k][1]
            colour = PHASE_COLOURS.get(pts[k]["phase"], "#444444")
            cx.errorbar(xs[k], y, yerr=[[y - lo], [hi - y]], color=colour, capsize=3, lw=1, marker="o", ms=5, ls="none")
            # numbered, with a key: the late fine-tunings sit too close together for their names
            cx.annotate(str(m + 1), (xs[k], y), textcoords="offset points", fontsize=7,
                        xytext=(4, 4) if m % 2 == 0 else (4, -11))
        key = "\n".join(f"{m + 1} {pts[k]['label']}" for m, k in enumerate(with_contacts))
        cx.text(0.01, 0.03, key, transform=cx.transAxes, ha="left", va="bottom", fontsize=6,
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0.5})
        # symmetric log: the contacts fall by two orders of magnitude and may reach 0
        cx.set_yscale("symlog", linthresh=1.0)
        cx.set_ylim(bottom=0)
        cx.set_ylabel("contact events per episode\n(mean, 95% CI)")
        cx.grid(alpha=0.3)
    for phase, colour in PHASE_COLOURS.items():
        idx = [k for k, p in enumerate(pts) if p["phase"] == phase]
        if not idx:
            continue
        ax.scatter(xs[idx], ys[idx], color=colour, s=36, zorder=3, label=phase.upper() if phase != "dagger" else "DAgger")
        for k in idx:
            ci = ms[k][1]
            if ci is not None:
                ax.errorbar(xs[k], ys[k], yerr=[[ys[k] - ci[0]], [ci[1] - ys[k]]], color=colour, capsize=3, lw=1)
    for a, b in zip(pts[:-1], pts[1:]):  # phase boundaries
        if a["phase"] != b["phase"]:
            for axis in axes:
                axis.axvline(np.sqrt(max(1, a["env_steps"]) * max(1, b["env_steps"])), color="#999999", ls=":", lw=1)
    if expert is not None:
        ax.axhline(expert, color="#d62728", ls="--", lw=1, label="expert")
    ax.set_xscale("log")
    ax.set_ylim(-0.03, 1.03)
    axes[-1].set_xlabel("environment steps used for training (log)")
    ax.set_ylabel("success rate (mean over scenes, 95% CI)")
    scen = sorted({s for p in pts for s in p["scenarios"]})
    ax.set_title(title or f"learned policy on {', '.join(scen)}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    return path


def point_from_eval(path: str | Path, phase: str, label: str, env_steps: int) -> dict[str, Any]:
    """A point from a ``cabletow eval --json`` file: its per-scene summaries and every episode's success."""
    data = json.loads(Path(path).read_text())
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise ValueError(f"{path}: not a 'cabletow eval --json' result (no 'runs' list)")
    return {"phase": phase, "label": label, "env_steps": int(env_steps), "checkpoint": str(path),
            "scenarios": {r["summary"]["scenario"]: r["summary"] for r in runs},
            "episodes": [{"scenario": e["scenario"], "seed": e["seed"], "success": bool(e["success"]),
                          **({"collisions": int(e["collisions"])} if "collisions" in e else {})}
                         for r in runs for e in r["episodes"]]}


def main(argv: Sequence[str] | None = None) -> int:
    """``cabletow curve``: draw a learning curve from evaluation files (see :func:`add_arguments`)."""
    import argparse

    p = argparse.ArgumentParser(prog="cabletow curve", description=main.__doc__)
    add_arguments(p)
    return run(p.parse_args(argv))


HELP = "draw a learning curve (success vs environment steps, phases marked) from evaluation files"


def add_arguments(p: Any) -> None:
    p.add_argument("--point", action="append", default=[], metavar="PHASE:LABEL:ENV_STEPS:EVAL_JSON",
                   help="a checkpoint's 'cabletow eval --json' result (phase bc, dagger or ppo); repeatable")
    p.add_argument("--ppo-eval", action="append", default=[], metavar="EVAL_JSONL",
                   help="a 'cabletow train' run's eval.jsonl: one PPO point per evaluation; repeatable (successive "
                        "runs, each started from the one before)")
    p.add_argument("--ppo-offset", action="append", type=int, default=[],
                   help="env steps before each --ppo-eval run (its BC data and the earlier runs), in the same order")
    p.add_argument("--n-robots", type=int, default=3, help="team size of the PPO run (agent steps / n = env steps)")
    p.add_argument("--expert", type=float, default=None, help="the expert's success rate, drawn as a line")
    p.add_argument("--title", default="")
    p.add_argument("--out", required=True, help="figure path (png/pdf/svg)")
    p.add_argument("--json", default=None, help="also write the curve's points")


def run(args: Any) -> int:
    import sys

    pts = []
    for item in args.point:
        parts = item.split(":", 3)
        if len(parts) != 4 or parts[0] not in PHASE_COLOURS or not parts[2].isdigit():
            print(f"error: --point expects PHASE:LABEL:ENV_STEPS:EVAL_JSON with PHASE in "
                  f"{', '.join(PHASE_COLOURS)}, got {item!r}", file=sys.stderr)
            return 2
        pts.append(point_from_eval(parts[3], parts[0], parts[1], int(parts[2])))
    offsets = args.ppo_offset or [0] * len(args.ppo_eval)
    if len(offsets) != len(args.ppo_eval):
        print(f"error: {len(args.ppo_eval)} --ppo-eval files but {len(offsets)} --ppo-offset values; give one "
              "offset per file (in the same order) or none", file=sys.stderr)
        return 2
    for path, offset in zip(args.ppo_eval, offsets):
        if not Path(path).is_file():
            print(f"error: --ppo-eval {path} does not exist", file=sys.stderr)
            return 2
        pts += ppo_points(path, args.n_robots, offset)
    if not pts:
        print("error: give at least one --point or --ppo-eval", file=sys.stderr)
        return 2
    print(f"wrote {plot_learning_curve(pts, args.out, title=args.title, expert=args.expert)}")
    if args.json:
        save_curve(args.json, pts)
    return 0
