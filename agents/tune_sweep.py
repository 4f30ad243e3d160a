"""``cabletow tune``: a Ray Tune sweep of ``cabletow train`` runs over a config value and seeds.

    cabletow tune --config open_field --param ppo.learning_rate=1e-4,3e-4 --seeds 0 1 2 \\
        [--set KEY=VALUE ...] [--cpus-per-trial 1] [--address ADDR] [--out runs/tune/NAME]

Every trial is one ``cabletow train`` run (SB3 or, with ``--set train.framework=rllib``, RLlib) of
the config with ``--set`` applied, one value of ``--param`` and one ``train.seed``; its run directory
is ``OUT/<param>=<value>,seed=<s>``.  A trial reports its final evaluation (``train.eval_every``
must be > 0): the success rate (the mean over the scenes the run evaluates: ``env.scenario``, or ``env.mix``) and
the mean collisions.  The table printed at the end (and ``OUT/results.json``) gives every trial and, per value,
the mean success over the seeds, so a hyperparameter is chosen on more than one seed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any, Sequence

import yaml

__all__ = ["sweep", "add_arguments", "run"]

HELP = "sweep a training config value over seeds with Ray Tune"


def _trial(config: dict[str, Any]) -> dict[str, Any]:
    """One Tune trial: a full ``cabletow train`` run; returns (and reports) its final evaluation."""
    from ray import tune

    from .train import resolve_config, train

    cfg = resolve_config(data=config["base"], sets=[f"{config['param']}={config['value']}",
                                                    f"train.seed={config['seed']}"])
    run_dir = Path(config["out"]) / f"{config['param']}={config['value']},seed={config['seed']}"
    if cfg["train"]["framework"] == "rllib":
        from .rllib_train import train_rllib

        summary = train_rllib(cfg, run_dir, progress=False)
    else:
        summary = train(cfg, run_dir, progress=False)
    ev = summary.get("final_eval") or {}
    # both frameworks report {"step", "stage", scenario: result, ...}: the mean over the evaluated scenes
    scenes = [v for v in ev.values() if isinstance(v, dict) and "success_rate" in v]
    metrics = {"success_rate": statistics.mean(float(r["success_rate"]) for r in scenes) if scenes else float("nan"),
               "mean_collisions": statistics.mean(float(r["mean_collisions"] or 0.0) for r in scenes) if scenes else 0.0,
               "num_timesteps": int(summary["num_timesteps"]), "run_dir": str(run_dir)}
    tune.report(metrics)
    return metrics


def sweep(config: str | Path | None, param: str, values: Sequence[Any], seeds: Sequence[int], sets: Sequence[str] = (),
          out: str | Path = "runs/tune/sweep", cpus_per_trial: int = 1, address: str | None = None) -> list[dict[str, Any]]:
    """Run the sweep (see module docs); one record per trial, in (value, seed) order."""
    import ray
    from ray import tune

    from cabletow_env.backends import connect

    from .train import ConfigError, resolve_config

    if not values or not seeds:
        raise ValueError("a sweep needs at least one value and one seed")
    base = resolve_config(config, sets)  # a bad config or --set fails here, before any trial
    if base["train"]["eval_every"] == 0:
        raise ConfigError("cabletow tune ranks trials by their final evaluation: train.eval_every must be > 0")
    for v in values:
        resolve_config(data=base, sets=[f"{param}={v}"])  # unknown key or bad value: a clear error now
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    started = connect(address)
    try:
        trainable = tune.with_resources(_trial, {"cpu": int(cpus_per_trial)})
        space = {"base": base, "param": param, "out": str(out), "value": tune.grid_search(list(values)),
                 "seed": tune.grid_search(list(seeds))}
        tuner = tune.Tuner(trainable, param_space=space,
                           tune_config=tune.TuneConfig(metric="success_rate", mode="max"),
                           run_config=tune.RunConfig(storage_path=str(out / "tune"), name="trials", verbose=0))
        grid = tuner.fit()
        rows = []
        for res in grid:
            m = dict(res.metrics or {})
            rows.append({"value": res.config["value"], "seed": res.config["seed"],
                         "success_rate": m.get("success_rate"), "mean_collisions": m.get("mean_collisions"),
                         "num_timesteps": m.get("num_timesteps"), "run_dir": m.get("run_dir"),
                         "error": None if res.error is None else f"{type(res.error).__name__}: {res.error}"})
    finally:
        if started:
            ray.shutdown()
    rows.sort(key=lambda r: (str(r["value"]), r["seed"]))
    (out / "results.json").write_text(json.dumps({"param": param, "trials": rows}, indent=2, default=str))
    return rows


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="training config YAML (configs/train/*.yaml)")
    p.add_argument("--param", required=True, metavar="KEY=V1,V2,...", help="the config value to sweep")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed overrides (repeatable)")
    p.add_argument("--cpus-per-trial", type=int, default=1)
    p.add_argument("--address", default=None, help="a running Ray cluster ('auto', HOST:PORT); default: local")
    p.add_argument("--out", default=None, help="where the trials' runs go (default runs/tune/<config name>)")


def run(args: argparse.Namespace) -> int:
    from .train import ConfigError

    key, sep, vals = args.param.partition("=")
    if not sep or not key or not vals:
        print(f"error: --param expects KEY=V1,V2,... (e.g. ppo.learning_rate=1e-4,3e-4), got {args.param!r}",
              file=sys.stderr)
        return 2
    values = [yaml.safe_load(v) for v in vals.split(",") if v.strip()]
    out = args.out or str(Path("runs") / "tune" / (Path(args.config).stem if args.config else "default"))
    try:
        rows = sweep(args.config, key, values, args.seeds, args.set, out, args.cpus_per_trial, args.address)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{key:>24} {'seed':>5} {'success':>8} {'collisions':>11}")
    for r in rows:
        s = "-" if r["success_rate"] is None else f"{r['success_rate']:.2f}"
        c = "-" if r["mean_collisions"] is None else f"{r['mean_collisions']:.1f}"
        print(f"{str(r['value']):>24} {r['seed']:>5d} {s:>8} {c:>11}" + (f"  {r['error']}" if r["error"] else ""))
    for v in dict.fromkeys(str(r["value"]) for r in rows):
        ok = [r["success_rate"] for r in rows if str(r["value"]) == v and r["success_rate"] is not None]
        if ok:
            print(f"{key} = {v}: mean success {statistics.mean(ok):.2f} over {len(ok)} seeds")
    print(f"wrote {Path(out) / 'results.json'}")
    return 0 if all(r["error"] is None for r in rows) else 1
