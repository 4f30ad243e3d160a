"""``cabletow select``: pick a checkpoint by evaluating the candidates on validation seeds.

    cabletow select runs/train/X [ppo:other.zip ...] --scenario open_field narrow_gap ... \\
        --episodes 10 --seed 20000 --json select.json --copy-best agents/checkpoints/X.zip

A candidate is a policy spec (``ppo:PATH``, ``expert``, ...), a policy zip, or a ``cabletow train``
run directory, which stands for every ``checkpoints/step_<N>.zip`` it kept (``train.keep_checkpoints:
0`` keeps them all).  Every candidate runs the same seeded episodes (seeds ``seed .. seed + episodes
- 1`` on each scene) through the shared evaluation path, on the local or the Ray backend, as one
sweep of independent tasks.

**Ranking**, best first: the higher *score* (``mean``: mean success over the scenes; ``min``: the
lowest scene's success), then fewer contacts per episode (mean over the scenes), then the shorter
mean time to goal over the scenes where the candidate succeeded at all.  The score is what the
targets are stated in (success per scene); contacts and time only break ties, so a candidate never
wins by failing fast.

Why a separate step: the evaluations inside a training run use 2 episodes per scene (seeds
10000+), and a run's ``best.zip`` is the first of the ties at 100 % of those; picking among 5 or 10
kept checkpoints needs more episodes than a run can afford between updates.  The validation seeds
must be disjoint from the demonstration seeds and from the seeds the published tables use (0-19):
a checkpoint picked on the test seeds would be tuned to them.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["CRITERIA", "expand_candidates", "rank", "select", "add_arguments", "run"]

CRITERIA = ("mean", "min")
_STEP = re.compile(r"^step_(\d+)\.zip$")


def expand_candidates(items: Sequence[str]) -> list[str]:
    """Policy specs of ``items``: a run directory becomes its ``checkpoints/step_<N>.zip`` in step order,
    a ``.zip`` file becomes ``ppo:FILE``, anything else is taken as a spec.  Duplicates are dropped."""
    out: list[str] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            steps = sorted((int(m.group(1)), z) for z in (p / "checkpoints").glob("step_*.zip")
                           if (m := _STEP.match(z.name)))
            if not steps:
                raise ValueError(f"candidate {item!r} is a directory without checkpoints/step_<N>.zip files; give "
                                 "a cabletow train run directory, a policy zip or a policy spec like ppo:PATH")
            out += [f"ppo:{z}" for _, z in steps]
        elif p.suffix == ".zip" and ":" not in item:  # "shield:ppo:X.zip" is a spec, not a file
            if not p.is_file():
                raise ValueError(f"candidate {item!r}: no such file")
            out.append(f"ppo:{p}")
        else:
            out.append(item)
    return list(dict.fromkeys(out))


def _score(scenes: Mapping[str, Mapping[str, Any]], criterion: str) -> float:
    succ = [float(s["success_rate"]) for s in scenes.values()]
    return float(np.mean(succ)) if criterion == "mean" else float(min(succ))


def rank(candidates: Sequence[Mapping[str, Any]], criterion: str = "mean") -> list[dict[str, Any]]:
    """``candidates`` (``{"policy", "scenes": {name: evaluation summary}}``) with ``score``,
    ``contacts_mean`` and ``time_to_goal_mean_s`` added, best first (module docs)."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    rows = []
    for c in candidates:
        scenes = c["scenes"]
        if not scenes:
            raise ValueError(f"candidate {c.get('policy')!r} has no evaluated scenes")
        contacts = [s["collisions_mean"] for s in scenes.values() if s.get("collisions_mean") is not None]
        times = [s["time_to_goal_mean_s"] for s in scenes.values() if s.get("time_to_goal_mean_s") is not None]
        touch = [s["contact_time_mean_s"] for s in scenes.values() if s.get("contact_time_mean_s") is not None]
        rows.append({**c, "score": _score(scenes, criterion),
                     "contacts_mean": float(np.mean(contacts)) if contacts else float("inf"),
                     "contact_time_mean_s": float(np.mean(touch)) if touch else None,
                     "time_to_goal_mean_s": float(np.mean(times)) if times else None})
    return sorted(rows, key=lambda r: (-r["score"], r["contacts_mean"],
                                       r["time_to_goal_mean_s"] if r["time_to_goal_mean_s"] is not None else float("inf")))


def select(candidates: Sequence[str], scenarios: Sequence[str], episodes: int, seed: int,
           n_robots: int | None = None, load: str | None = None, criterion: str = "mean", backend: str = "local",
           address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Evaluate every candidate spec on every scene and rank them; the result holds the ranking
    (``ranking``, best first, with per-scene summaries), the ``best`` spec and the settings."""
    from cabletow_env.backends import EpisodeTask, run_tasks
    from cabletow_env.evaluation import summarize

    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if not candidates or not scenarios:
        raise ValueError("select needs at least one candidate and one scenario")
    tasks = [EpisodeTask(c, sc, seed + k, n_robots, load) for c in candidates for sc in scenarios
             for k in range(episodes)]
    rows = run_tasks(tasks, backend, address, progress, desc=f"select among {len(candidates)}")
    per: dict[str, dict[str, list[dict[str, Any]]]] = {c: {sc: [] for sc in scenarios} for c in candidates}
    for t, r in zip(tasks, rows):  # rows come in task order
        per[t.policy][t.scenario].append(r)
    cands = [{"policy": c, "scenes": {sc: summarize(eps) for sc, eps in per[c].items()}} for c in candidates]
    ranking = rank(cands, criterion)
    return {"criterion": criterion, "scenarios": list(scenarios), "episodes": episodes,
            "seeds": [seed, seed + episodes - 1], "n_robots": n_robots, "load": load,
            "best": ranking[0]["policy"], "ranking": ranking}


def table(result: Mapping[str, Any]) -> str:
    """The ranking as a Markdown table: success and contacts per scene, the score, the tie-breaks, and the
    contact time per episode (mean over the scenes; not a tie-break)."""
    scs = result["scenarios"]
    lines = ["| rank | candidate | " + " | ".join(scs) + " | score | contacts/ep | time to goal (s) | contact time (s/ep) |",
             "|---|---|" + "---|" * len(scs) + "---|---|---|---|"]
    for i, r in enumerate(result["ranking"], 1):
        cells = [f"{r['scenes'][sc]['success_rate']:.0%} ({r['scenes'][sc]['collisions_mean'] or 0:.1f})" for sc in scs]
        t = "-" if r["time_to_goal_mean_s"] is None else f"{r['time_to_goal_mean_s']:.1f}"
        ct = r.get("contact_time_mean_s")
        lines.append(f"| {i} | {r['policy']} | " + " | ".join(cells)
                     + f" | {r['score']:.2f} | {r['contacts_mean']:.1f} | {t} | {'-' if ct is None else f'{ct:.1f}'} |")
    return "\n".join(lines)


def add_arguments(p: Any) -> None:
    p.add_argument("candidates", nargs="+", metavar="CANDIDATE",
                   help="cabletow train run directories (their kept checkpoints), policy zips or policy specs")
    p.add_argument("--scenario", nargs="+", required=True, help="scenes to evaluate on")
    p.add_argument("--episodes", type=int, default=10, help="episodes per scene and candidate")
    p.add_argument("--seed", type=int, default=20000,
                   help="first validation seed (keep it disjoint from training, demonstration and test seeds)")
    p.add_argument("--n-robots", type=int, default=None)
    p.add_argument("--load", default=None)
    p.add_argument("--criterion", choices=CRITERIA, default="mean",
                   help="score: mean success over the scenes, or the lowest scene's success")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="with --backend ray: 'auto' or HOST:PORT")
    p.add_argument("--json", default=None, help="write the ranking with every summary here")
    p.add_argument("--copy-best", default=None, metavar="PATH", help="copy the best candidate's zip here")
    p.add_argument("--no-progress", action="store_true")


def run(args: Any) -> int:
    try:
        cands = expand_candidates(args.candidates)
        if args.copy_best and not all(c.startswith("ppo:") for c in cands):
            raise ValueError("--copy-best copies a policy zip; every candidate must then be a ppo checkpoint")
        result = select(cands, args.scenario, args.episodes, args.seed, args.n_robots, args.load, args.criterion,
                        args.backend, args.address, progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(table(result))
    print(f"best: {result['best']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=1, default=float))
    if args.copy_best:
        dst = Path(args.copy_best)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(result["best"][len("ppo:"):], dst)
        print(f"copied {result['best'][len('ppo:'):]} to {dst}")
    return 0
