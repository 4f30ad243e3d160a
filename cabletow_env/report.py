"""``cabletow report``: regenerate every published result from the current code.

    cabletow report run [JOB ...]     # run the jobs of configs/results.yaml (all by default)
    cabletow report tables            # rewrite the result tables of README.md and docs/results.md
    cabletow report check             # exit 1 if a result table differs from its JSON

A job (``configs/results.yaml``) is one ``cabletow`` command line, e.g. an
``eval`` with ``--json docs/results/<job>.json --plot docs/<job>.png``; running
the jobs writes every JSON file and figure the documentation shows.  The pages
(``README.md`` for the main tables, ``docs/results.md`` for the rest; :data:`PAGES`)
hold each evaluation table between the markers ``<!-- table:<job> -->`` and
``<!-- /table:<job> -->``; ``tables`` fills them from the job's JSON with
:func:`cabletow_env.evaluation.markdown_table` (95 % bootstrap intervals
included), so a table cannot drift from the numbers it claims to show
(``tests/test_report.py`` runs ``check``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from .config import ConfigError, config_path, load_yaml
from .evaluation import markdown_table, summarize

__all__ = ["load_jobs", "table_for", "render_readme", "add_arguments", "run", "PAGES"]

#: The pages whose result tables ``tables`` fills and ``check`` checks.
PAGES = ("README.md", "docs/results.md")

_BLOCK = re.compile(r"(<!-- table:(?P<name>[\w.-]+) -->\n)(?P<body>.*?)(<!-- /table:(?P=name) -->)", re.S)


def load_jobs(path: str | Path | None = None) -> dict[str, list[str]]:
    """Job name -> ``cabletow`` argument list, from ``configs/results.yaml`` (or ``path``)."""
    data = load_yaml(path or config_path("results.yaml"))
    jobs = data.get("jobs") if isinstance(data, dict) else None
    if not isinstance(jobs, dict) or not jobs:
        raise ConfigError("results.yaml: expected a mapping 'jobs: {name: \"cabletow arguments\"}'")
    out = {}
    for name, cmd in jobs.items():
        if not isinstance(cmd, str) or not cmd.split():
            raise ConfigError(f"results.yaml: job {name!r} must be a command line string, got {cmd!r}")
        out[str(name)] = cmd.split()
    return out


def _act_table(rows: Sequence[dict]) -> str:
    """``cabletow bench act`` rows as Markdown: per policy and team size, the act time per env step."""
    def ms(v):
        return "-" if v is None else f"{v / 1000:.2f}"

    lines = ["| policy | n | act (ms/step, median) | p90 (ms) | CPU (ms) | torch path (ms) | numpy speed-up |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        sp = r.get("speedup_vs_torch")
        lines.append(f"| {r['policy']} | {r['n_robots']} | {ms(r['act_us_median'])} | {ms(r['act_us_p90'])} | "
                     f"{ms(r.get('act_cpu_us_median'))} | {ms(r.get('torch_act_us_median'))} | "
                     f"{'-' if sp is None else f'{sp:.1f}x'} |")
    return "\n".join(lines)


def table_for(json_path: str | Path) -> str:
    """The Markdown table of an ``eval`` JSON file (its summaries recomputed from the episodes), or of a
    ``bench act`` JSON file."""
    data = json.loads(Path(json_path).read_text())
    if data.get("benchmark") == "act":
        return _act_table(data["rows"])
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise ConfigError(f"{json_path}: not an evaluation result (no 'runs' list)")
    return markdown_table([summarize(r["episodes"]) for r in runs])


def render_readme(text: str, results_dir: str | Path) -> tuple[str, list[str]]:
    """``text`` with every table block refilled; also the names of blocks whose JSON is missing."""
    missing: list[str] = []

    def fill(m: re.Match) -> str:
        p = Path(results_dir) / f"{m['name']}.json"
        if not p.is_file():
            missing.append(m["name"])
            return m.group(0)
        return f"{m.group(1)}{table_for(p)}\n{m.group(4)}"

    return _BLOCK.sub(fill, text), missing


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("run", "tables", "check", "list"))
    p.add_argument("jobs", nargs="*", help="job names (default: all)")
    p.add_argument("--page", action="append", default=None, dest="pages",
                   help=f"a page with result tables (repeatable; default: {', '.join(PAGES)})")
    p.add_argument("--results", default="docs/results", help="where the jobs write their JSON")
    p.add_argument("--config", default=None, help="a results.yaml other than the shipped one")


def run(args: argparse.Namespace) -> int:
    from .cli import main as cli_main

    jobs = load_jobs(args.config)
    unknown = sorted(set(args.jobs) - set(jobs))
    if unknown:
        print(f"error: unknown job(s) {', '.join(unknown)}; known: {', '.join(jobs)}", file=sys.stderr)
        return 2
    if args.action == "list":
        for name, cmd in jobs.items():
            print(f"{name}: cabletow {' '.join(cmd)}")
        return 0
    if args.action == "run":
        for name in args.jobs or list(jobs):
            print(f"== {name}: cabletow {' '.join(jobs[name])}", flush=True)
            rc = cli_main(jobs[name])
            if rc:
                print(f"error: job {name} failed with exit code {rc}", file=sys.stderr)
                return rc
        args.action = "tables"
    status = 0
    for page in args.pages or PAGES:
        status = max(status, _page(Path(page), args))
    return status


def _page(path: Path, args: argparse.Namespace) -> int:
    if not path.is_file():
        print(f"error: no page {path}", file=sys.stderr)
        return 2
    text = path.read_text()
    new, missing = render_readme(text, args.results)
    for name in missing:
        print(f"warning: no {args.results}/{name}.json for the table {name!r} in {path}; run: cabletow report run {name}",
              file=sys.stderr)
    if args.action == "check":
        if new != text:
            print(f"{path}: a result table differs from its JSON; run: cabletow report tables", file=sys.stderr)
            return 1
        print(f"{path}: every result table matches its JSON")
        return 0
    if new != text:
        path.write_text(new)
        print(f"rewrote the result tables in {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover
    p = argparse.ArgumentParser(prog="cabletow report")
    add_arguments(p)
    return run(p.parse_args(argv))
