"""Figures: the paper's recorded-path plot (Fig. 6, right column) and evaluation bar charts.

matplotlib is imported lazily inside the functions, and figures are drawn with
``matplotlib.figure.Figure`` (Agg canvas) without pyplot, so plotting never
opens a window, never changes the global backend and leaks no figures.

:func:`plot_trajectory` follows the paper's Fig. 6: obstacles as grey boxes,
the load's actual path as a black line, the planned load path (if given) in
light orange, the robots' positions as small coloured dots (one colour per
robot, the same colours the renderer uses), and, every ``every`` seconds, the
robot team polygon E_rt (convex hull of the robot positions) and the load
rectangle E_l as blue outlines, with the cables at that instant: taut ones as
solid dark segments, slack ones as dashed grey curves (the renderer's
:func:`~cabletow_env.render.slack_cable_curve`), so a slack/taut switch is
visible in the figure.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .geometry import convex_hull
from .render import ROBOT_COLOURS, slack_cable_curve
from .snapshot import Snapshot

__all__ = ["plot_trajectory", "plot_eval_bars", "team_polygon", "snapshot_indices_every"]

PLAN_COLOUR = "#ffb26b"  # light orange, as in the paper
POLYGON_COLOUR = "#1f4e9c"
TAUT_COLOUR = "#202020"
SLACK_COLOUR = "#64647d"
OBSTACLE_FACE = "#a0a0a0"
OBSTACLE_EDGE = "#5f5f5f"
GOAL_COLOUR = "#2ea043"


def _rgb(i: int) -> tuple[float, float, float]:
    r, g, b = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
    return (r / 255.0, g / 255.0, b / 255.0)


def team_polygon(snap: Snapshot) -> np.ndarray:
    """E_rt: the convex polygon covering the robot team (hull of the robot centres), (k, 2) anticlockwise.

    For three robots it is the paper's triangle; two robots give a segment, one a point.
    """
    return convex_hull(snap.robot_positions())


def snapshot_indices_every(times: Sequence[float], every: float) -> list[int]:
    """Indices of the first sample at or after t0, t0 + every, t0 + 2 every, ..., plus the last sample."""
    if not (isinstance(every, numbers.Real) and every > 0 and math.isfinite(every)):
        raise ValueError(f"every must be a positive number of seconds, got {every!r}")
    idx: list[int] = []
    if len(times) == 0:
        return idx
    next_t = float(times[0])
    for i, t in enumerate(times):
        if t >= next_t - 1e-9:
            idx.append(i)
            while next_t <= t + 1e-9:
                next_t += every
    if idx[-1] != len(times) - 1:
        idx.append(len(times) - 1)
    return idx


def _prepare_path(path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _as_paths(plan_paths: Any) -> list[np.ndarray]:
    """One (k, 2|3) path or a sequence of them -> list of (k, 2) arrays."""
    if plan_paths is None:
        return []
    try:
        arr = np.asarray(plan_paths, dtype=float)
    except (ValueError, TypeError):  # ragged: a sequence of paths of different lengths
        arr = None
    if arr is not None and arr.ndim == 2:
        candidates = [arr]
    elif arr is not None and arr.ndim == 3:
        candidates = list(arr)
    else:
        candidates = [np.asarray(pp, dtype=float) for pp in plan_paths]
    out = []
    for k, a in enumerate(candidates):
        if a.ndim != 2 or a.shape[1] not in (2, 3):
            raise ValueError(f"plan path {k} must be an array of shape (k, 2) or (k, 3), got shape {a.shape}")
        out.append(a[:, :2])
    return out


def plot_trajectory(
    snapshots: Sequence[Snapshot],
    path: str | Path,
    title: str = "",
    every: float = 2.0,
    plan_paths: Any = None,
) -> Path:
    """Write the recorded-path figure of an episode (paper Fig. 6 style) to ``path``; returns the path.

    ``plan_paths``: a planned load path ((k, 2) or (k, 3) array, world frame) or a
    sequence of them (e.g. successive replans), drawn in light orange.
    The file format follows the suffix (PNG, PDF, SVG, ...).
    """
    snaps = list(snapshots)
    if not snaps:
        raise ValueError("plot_trajectory needs at least one Snapshot, got none")
    if not all(isinstance(s, Snapshot) for s in snaps):
        raise ValueError("plot_trajectory needs a sequence of Snapshot records")
    marks = snapshot_indices_every([s.time for s in snaps], every)
    plans = _as_paths(plan_paths)

    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Polygon

    first, last = snaps[0], snaps[-1]
    xmin, ymin, xmax, ymax = first.bounds
    wm, hm = xmax - xmin, ymax - ymin
    fig_w = 8.0
    fig_h = min(12.0, max(3.0, fig_w * hm / wm + 0.8))
    fig = Figure(figsize=(fig_w, fig_h), dpi=150)
    ax = fig.add_subplot(1, 1, 1)

    for obs in first.obstacles:
        ax.add_patch(Polygon(np.asarray(obs), closed=True, facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, lw=0.8, zorder=1))

    for k, pp in enumerate(plans):
        ax.plot(pp[:, 0], pp[:, 1], color=PLAN_COLOUR, lw=2.5, alpha=0.9, zorder=2, solid_capstyle="round",
                label="planned load path" if k == 0 else None)

    # Team polygons E_rt and load rectangles E_l at the marked instants.
    for i in marks:
        s = snaps[i]
        hull = team_polygon(s)
        if len(hull) >= 3:
            ax.add_patch(Polygon(hull, closed=True, fill=False, edgecolor=POLYGON_COLOUR, lw=0.9, alpha=0.8, zorder=3))
        elif len(hull) == 2:
            ax.plot(hull[:, 0], hull[:, 1], color=POLYGON_COLOUR, lw=0.9, alpha=0.8, zorder=3)
        ax.add_patch(Polygon(s.load_corners(), closed=True, fill=False, edgecolor=POLYGON_COLOUR, lw=0.9, alpha=0.8, zorder=3))
        l0 = s.params.cable.length
        for c, r in zip(s.cables, s.robots):
            a, b = c.attachment_world, (r.x, r.y)
            if c.taut:
                ax.plot([a[0], b[0]], [a[1], b[1]], color=TAUT_COLOUR, lw=1.0, zorder=3)
            else:
                pts = slack_cable_curve(a, b, l0)
                ax.plot(pts[:, 0], pts[:, 1], color=SLACK_COLOUR, lw=1.0, ls=(0, (2, 1.5)), zorder=3)

    n = first.n_robots
    pos = np.array([s.robot_positions() for s in snaps if s.n_robots == n])  # (T, n, 2)
    for r in range(n):
        ax.scatter(pos[:, r, 0], pos[:, r, 1], s=3, color=_rgb(r), linewidths=0, zorder=4, label=f"robot {r}")
    load = np.array([[s.load.x, s.load.y] for s in snaps])
    ax.plot(load[:, 0], load[:, 1], color="black", lw=1.6, zorder=5, label="load path")

    ax.plot(*load[0], marker="s", ms=7, color="black", mfc="white", mew=1.5, zorder=6, ls="none", label="start")
    gx, gy = first.goal
    ax.add_patch(Circle((gx, gy), first.goal_tolerance, fill=False, ls="--", edgecolor=GOAL_COLOUR, lw=1.0, zorder=6))
    ax.plot(gx, gy, marker="*", ms=13, color=GOAL_COLOUR, mec="black", mew=0.5, zorder=6, ls="none", label="goal")

    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color=POLYGON_COLOUR, lw=0.9))
    labels.append(r"$\mathbb{E}_{rt}$, $\mathbb{E}_{l}$" + f" every {every:g} s")
    handles += [Line2D([], [], color=TAUT_COLOUR, lw=1.0), Line2D([], [], color=SLACK_COLOUR, lw=1.0, ls=(0, (2, 1.5)))]
    labels += ["taut cable", "slack cable"]
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False, markerscale=1.0)

    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#e6e6e6", lw=0.5, zorder=0)
    ax.set_axisbelow(True)
    sub = f"{first.scenario}, {n} robots, t = {first.time:.1f}-{last.time:.1f} s"
    ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=10)
    out = _prepare_path(path)
    fig.savefig(out, bbox_inches="tight")
    return out


_REQUIRED_ROW_KEYS = ("policy", "scenario", "success_rate")


def plot_eval_bars(rows: Sequence[Mapping[str, Any]], path: str | Path, title: str = "") -> Path:
    """Two bar panels (success rate, mean time to goal) grouped by scenario, one bar per policy.

    Each row: ``{"policy": str, "scenario": str, "success_rate": float in [0, 1],
    "time_to_goal_mean": float | None}``, optionally ``"success_ci95"`` and ``"time_to_goal_ci95"``
    (``(low, high)`` intervals drawn as error bars; else ``"time_to_goal_std"``) and ``"episodes"``
    (shown in the x labels). A missing or None time is marked "n/a"; a zero success bar is drawn as a
    hatched outline so it stays visible.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("plot_eval_bars needs at least one row")
    table: dict[tuple[str, str], Mapping[str, Any]] = {}
    policies: list[str] = []
    scenarios: list[str] = []
    for k, row in enumerate(rows):
        missing = [key for key in _REQUIRED_ROW_KEYS if key not in row]
        if missing:
            raise ValueError(f"row {k} lacks {missing}; each row needs {list(_REQUIRED_ROW_KEYS)} (+ time_to_goal_mean)")
        sr = row["success_rate"]
        if not (isinstance(sr, numbers.Real) and not isinstance(sr, bool) and 0.0 <= sr <= 1.0):
            raise ValueError(f"row {k}: success_rate must be a number in [0, 1], got {sr!r}")
        key = (str(row["policy"]), str(row["scenario"]))
        if key in table:
            raise ValueError(f"row {k} repeats policy {key[0]!r} on scenario {key[1]!r}")
        table[key] = row
        if key[0] not in policies:
            policies.append(key[0])
        if key[1] not in scenarios:
            scenarios.append(key[1])

    from matplotlib.figure import Figure

    n_p = len(policies)
    width = 0.8 / n_p
    fig = Figure(figsize=(max(6.0, 1.2 + 1.4 * len(scenarios) * (0.6 + 0.2 * n_p)), 6.2), dpi=150)
    ax_s, ax_t = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(scenarios), dtype=float)
    t_max = 0.0
    for j, pol in enumerate(policies):
        off = x - 0.4 + width * (j + 0.5)
        colour = _rgb(j)
        for i, sc in enumerate(scenarios):
            row = table.get((pol, sc))
            if row is None:
                continue
            sr = float(row["success_rate"])
            ci = row.get("success_ci95")
            serr = None if not ci else [[max(0.0, sr - float(ci[0]))], [max(0.0, float(ci[1]) - sr)]]
            ax_s.bar(off[i], sr, width * 0.95, color=colour, label=pol, yerr=serr, capsize=2, ecolor="#333333")
            if sr == 0.0:  # a zero bar has no height: outline it so it is seen, not mistaken for a missing run
                ax_s.bar(off[i], 0.015, width * 0.95, bottom=0.0, facecolor="none", edgecolor=colour, hatch="////", lw=0.8)
            top = float(ci[1]) if ci else sr
            ax_s.text(off[i], top + 0.02, f"{sr:.2f}", ha="center", va="bottom", fontsize=7)
            t = row.get("time_to_goal_mean")
            if t is None or not math.isfinite(float(t)):
                ax_t.text(off[i], 0.0, "n/a", ha="center", va="bottom", fontsize=7, rotation=90, color="#555555")
                continue
            std = row.get("time_to_goal_std")
            tci = row.get("time_to_goal_ci95")
            if tci:
                yerr: Any = [[max(0.0, float(t) - float(tci[0]))], [max(0.0, float(tci[1]) - float(t))]]
                hi = float(tci[1])
            else:
                yerr = float(std) if std is not None and math.isfinite(float(std)) else None
                hi = float(t) + (yerr or 0.0)
            ax_t.bar(off[i], float(t), width * 0.95, color=colour, yerr=yerr, capsize=2, ecolor="#333333")
            t_max = max(t_max, hi)
    # One legend entry per policy, whatever scenarios it has.
    handles, labels = ax_s.get_legend_handles_labels()
    seen: dict[str, Any] = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    ax_s.legend(seen.values(), seen.keys(), fontsize=8, ncol=min(n_p, 4), loc="upper center", bbox_to_anchor=(0.5, 1.22), frameon=False)
    ax_s.set_ylim(0.0, 1.12)
    ax_s.set_ylabel("success rate")
    ax_t.set_ylabel("mean time to goal [s]\n(successful episodes)")
    ax_t.set_ylim(0.0, max(1.0, 1.1 * t_max))
    labels_x = []
    for sc in scenarios:
        eps = {table[(p, sc)].get("episodes") for p in policies if (p, sc) in table} - {None}
        labels_x.append(f"{sc}\n(n={eps.pop()})" if len(eps) == 1 else sc)
    ax_t.set_xticks(x)
    ax_t.set_xticklabels(labels_x, fontsize=8)
    for ax in (ax_s, ax_t):
        ax.grid(True, axis="y", color="#e6e6e6", lw=0.6)
        ax.set_axisbelow(True)
    if title:
        fig.suptitle(title, fontsize=10, y=1.02)
    out = _prepare_path(path)
    fig.savefig(out, bbox_inches="tight")
    return out
