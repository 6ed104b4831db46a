"""A sweep's results: ``results.csv``, ``summary.json``, plots and ``report.md``.

Rebuilt from the trial rows at the end of every run (also a resumed one).  Plots use
matplotlib's object API (no pyplot), like :mod:`fmil_drake.run.plots`.

``results.csv``: one row per trial: ``trial``, ``seed``, each varied field's value (lists and
obstacle layouts as JSON; ``obstacles.count`` beside a layout), ``status``, ``failed_checks``
(``;``-separated), ``reason`` (one line), ``stage``, ``skill`` (which learned skill),
every metric of :data:`METRICS`, the task's own measures (:func:`task_measures`),
``wall_time_s``.

``summary.json``: ``trials``, ``succeeded``, ``success_rate``, ``by_status``,
``failed_checks`` (trials per failed check), ``success_goal`` and ``goal_met``,
``success_by`` (per varied field: trials and successes per value or bin), ``metrics``
(per metric: ``n``, ``mean``, ``min``, ``q05``, ``q25``, ``median``, ``q75``, ``q95``, ``max``
over the trials that produced it), and the run's ``wall_time_s`` and ``workers``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .sweep_file import Sweep

#: Metric columns of ``results.csv`` (a trial's reproduction metrics, its skill's learning
#: figures), in order; ``status`` and ``failures`` have columns of their own.
METRICS = (
    "force_tracking_rmse_N",
    "contact_fraction",
    "tip_path_error_m",
    "tip_path_in_plane_error_m",
    "joint_tracking_error_max_rad",
    "min_obstacle_distance_m",
    "path_min_obstacle_distance_m",
    "max_torque_ratio",
    "reproduction_force_estimate_rmse_N",
    "reproduction_force_estimate_max_error_N",
    "trajectory_similarity_m",
    "observer_force_rmse_N",
    "enhancement_nodes",
    "avoidance_enhancement_nodes",
    "shape_preservation_m",
    "detour_deviation_mean_m",
    "detour_deviation_max_m",
    "max_contact_force_N",
    "surface_offset_m",
    "surface_tilt_deg",
    "surface_estimate_error_m",
    "protective_stop_s",
    "learning_time_s",
    "generation_time_s",
    "realtime_factor",
)


def task_measures(sweep: Sweep) -> tuple[str, ...]:
    """The sweep's task's own success measures (cleaning's ``coverage_fraction``, plugging's
    insertion depth, ...): columns after :data:`METRICS`."""
    from ..io.scenario import task_of

    return tuple(getattr(task_of(sweep.base_scenario), "measure_docs", {}))


def metric_columns(sweep: Sweep) -> list[str]:
    """:data:`METRICS` and the task's measures, the metric columns of ``results.csv``."""
    return list(METRICS) + [k for k in task_measures(sweep) if k not in METRICS]


#: Columns that measure the machine, not the trial (they differ between runs).
TIMING = ("learning_time_s", "generation_time_s", "realtime_factor", "wall_time_s")
#: Trial statuses.
STATUSES = ("ok", "failed", "infeasible", "error")


# ---------------------------------------------------------------------------------------------
# writing the sweep folder's files (the runner writes the trials' with them too)
# ---------------------------------------------------------------------------------------------
def write_atomic(path: Path, data: bytes | str) -> Path:
    """Write ``path`` through a temporary sibling and a rename: never half a file."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _json(data) -> str:
    from ..run.pipeline import jsonable

    return json.dumps(jsonable(data), indent=2) + "\n"


QUANTILES = {"q05": 0.05, "q25": 0.25, "median": 0.5, "q75": 0.75, "q95": 0.95}
#: Bins of a ``uniform`` field in the plots and ``success_by``.
BINS = 5


def value_columns(sweep: Sweep) -> list[str]:
    cols = []
    for v in sweep.vary:
        cols.append(v.field)
        if v.field == "obstacles":
            cols.append("obstacles.count")
        if v.kind == "surface":
            cols += ["board.center", "board.normal"]
    return cols


def columns(sweep: Sweep) -> list[str]:
    return (
        ["trial", "seed"]
        + value_columns(sweep)
        + ["status", "failed_checks", "reason", "stage", "skill"]
        + metric_columns(sweep)
        + ["wall_time_s"]
    )


def flat(sweep: Sweep, row: dict) -> dict:
    """A trial row as ``results.csv`` columns (plain values)."""
    out = {"trial": row["trial"], "seed": row["seed"]}
    for v in sweep.vary:
        out[v.field] = row["values"].get(v.field)
        if v.field == "obstacles":
            out["obstacles.count"] = len(row["values"].get("obstacles") or [])
        if v.kind == "surface":
            for k in ("board.center", "board.normal"):
                out[k] = row["values"].get(k)
    for k in ("status", "failed_checks", "reason", "stage", "skill"):
        out[k] = row.get(k, "")
    metrics = row.get("metrics") or {}
    for k in metric_columns(sweep):
        out[k] = metrics.get(k)
    out["wall_time_s"] = row.get("wall_time_s")
    return out


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def write_results(sweep: Sweep, out: Path, rows: list[dict], run: dict) -> dict:
    """Write every result file; returns the summary."""
    out = Path(out)
    table = [flat(sweep, r) for r in rows]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = columns(sweep)
    w.writerow(cols)
    for r in table:
        w.writerow([_cell(r[c]) for c in cols])
    write_atomic(out / "results.csv", buf.getvalue())
    summary = summarize(sweep, table, run)
    write_atomic(out / "summary.json", _json(summary))
    plots = write_plots(sweep, table, out)
    write_atomic(out / "report.md", report(sweep, table, summary, plots))
    return summary


def _label(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def groups(sweep: Sweep, table: list[dict]) -> dict[str, list[tuple[str, float | None, list]]]:
    """Per varied field: ``[(label, x, rows)]`` per distinct value (``uniform``: per bin;
    ``obstacles``: per count); ``x`` a number where the values are numbers."""
    out = {}
    for v in sweep.vary:
        col = "obstacles.count" if v.field == "obstacles" else v.field
        values = [r[col] for r in table]
        if v.kind == "uniform" and not isinstance(v.low, list):
            edges = np.linspace(v.low, v.high, BINS + 1)
            items = []
            for k in range(BINS):
                lo, hi = edges[k], edges[k + 1]
                members = [
                    r for r in table if lo <= r[col] < hi or (k == BINS - 1 and r[col] == hi)
                ]
                items.append((f"{lo:.4g}..{hi:.4g}", float((lo + hi) / 2), members))
            out[col] = items
            continue
        distinct = sorted(
            {_label(x): x for x in values}.items(), key=lambda kv: (_sort_key(kv[1]), kv[0])
        )
        out[col] = [
            (lab, float(x) if _number(x) else None, [r for r in table if _label(r[col]) == lab])
            for lab, x in distinct
        ]
    return out


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _sort_key(x):
    return (0, float(x), "") if _number(x) or isinstance(x, bool) else (1, 0.0, _label(x))


def _rate(rows: list[dict]) -> float | None:
    return sum(r["status"] == "ok" for r in rows) / len(rows) if rows else None


def summarize(sweep: Sweep, table: list[dict], run: dict) -> dict:
    n = len(table)
    ok = sum(r["status"] == "ok" for r in table)
    checks = Counter(c for r in table for c in (r["failed_checks"] or "").split("; ") if c)
    metrics = {}
    for k in metric_columns(sweep) + ["wall_time_s"]:
        x = np.array(
            [
                r.get(k)
                for r in table
                if isinstance(r.get(k), (int, float)) and np.isfinite(r.get(k))
            ],
            float,
        )
        if not x.size:
            metrics[k] = {"n": 0}
            continue
        metrics[k] = {
            "n": int(x.size),
            "mean": float(x.mean()),
            "min": float(x.min()),
            **{q: float(np.quantile(x, p)) for q, p in QUANTILES.items()},
            "max": float(x.max()),
        }
    rate = ok / n if n else None
    return {
        "sweep": sweep.name,
        "description": sweep.description,
        "trials": n,
        "succeeded": ok,
        "success_rate": rate,
        "by_status": {s: sum(r["status"] == s for r in table) for s in STATUSES},
        "failed_checks": dict(checks.most_common()),
        "success_goal": sweep.success_goal,
        "goal_met": None
        if sweep.success_goal is None or rate is None
        else bool(rate >= sweep.success_goal),
        "success_by": {
            col: {
                lab: {
                    "trials": len(rs),
                    "succeeded": sum(r["status"] == "ok" for r in rs),
                    "success_rate": _rate(rs),
                }
                for lab, _, rs in items
            }
            for col, items in groups(sweep, table).items()
        },
        "metrics": metrics,
        **run,
    }


# ---------------------------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------------------------
COLORS = {"ok": "tab:green", "failed": "tab:red", "infeasible": "tab:gray", "error": "k"}


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")


def _save(fig: Figure, path: Path) -> str:
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())
    return path.name


def write_plots(sweep: Sweep, table: list[dict], out: Path) -> list[str]:
    """Success rate and force RMSE against each varied field; a heat map when two vary."""
    names = []
    by = groups(sweep, table)
    for col, items in by.items():
        fig = Figure(figsize=(10, 3.8))
        a1, a2 = fig.subplots(1, 2)
        xs = np.arange(len(items))
        rates = [(_rate(rs) if rs else np.nan) for _, _, rs in items]
        a1.bar(xs, [np.nan if r is None else r for r in rates], color="tab:green", alpha=0.7)
        for k, (_, _, rs) in enumerate(items):
            a1.annotate(
                f"{sum(r['status'] == 'ok' for r in rs)}/{len(rs)}",
                (k, 1.02),
                ha="center",
                fontsize=8,
            )
        a1.set_ylim(0, 1.12)
        a1.set_ylabel("success rate")
        a1.set_title(f"Success against {col}")
        for k, (_, _, rs) in enumerate(items):
            for j, r in enumerate(rs):
                y = r["force_tracking_rmse_N"]
                if y is None:
                    continue
                jitter = (j / max(len(rs) - 1, 1) - 0.5) * 0.4 if len(rs) > 1 else 0.0
                a2.plot(k + jitter, y, "o", color=COLORS.get(r["status"], "k"), ms=5)
        for s, c in COLORS.items():
            a2.plot([], [], "o", color=c, label=s)
        a2.set_ylabel("force tracking RMSE [N]")
        a2.set_title(f"Force RMSE against {col}")
        a2.legend(fontsize=7, loc="best")
        for ax in (a1, a2):
            ax.set_xticks(
                xs,
                [lab for lab, _, _ in items],
                rotation=30 if len(items) > 4 else 0,
                fontsize=8,
                ha="right" if len(items) > 4 else "center",
            )
            ax.set_xlabel(col)
            ax.grid(alpha=0.3)
        names.append(_save(fig, out / f"by_{_slug(col)}.png"))
    if len(by) >= 2:
        names.append(_heatmap(table, list(by.items()), out / "heatmap.png"))
    return names


def _heatmap(table: list[dict], fields: list, path: Path) -> str:
    """Success rate over the first two varied fields: one panel per value of a third (when
    it has at most four), else success rate and mean force RMSE side by side."""
    (c1, i1), (c2, i2) = fields[:2]
    panels = [("success rate", None, None)]
    if len(fields) >= 3 and len(fields[2][1]) <= 4:
        c3, i3 = fields[2]
        panels = [("success rate", f"{c3} = {lab}", {r["trial"] for r in rs}) for lab, _, rs in i3]
    elif len(fields) == 2:
        panels.append(("mean force RMSE [N]", None, None))
    fig = Figure(figsize=(5 * len(panels), 4.2))
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, (what, title, only) in zip(axes, panels):
        grid = np.full((len(i2), len(i1)), np.nan)
        for a, (_, _, r1) in enumerate(i1):
            for b, (_, _, r2) in enumerate(i2):
                ids = {r["trial"] for r in r1} & {r["trial"] for r in r2}
                if only is not None:
                    ids &= only
                rs = [r for r in table if r["trial"] in ids]
                if not rs:
                    continue
                if what == "success rate":
                    grid[b, a] = _rate(rs)
                else:
                    y = [
                        r["force_tracking_rmse_N"]
                        for r in rs
                        if r["force_tracking_rmse_N"] is not None
                    ]
                    grid[b, a] = np.mean(y) if y else np.nan
        rate = what == "success rate"
        im = ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            cmap="RdYlGn" if rate else "viridis",
            vmin=0 if rate else None,
            vmax=1 if rate else None,
        )
        for (b, a), val in np.ndenumerate(grid):
            if np.isfinite(val):
                ax.text(a, b, f"{val:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(i1)), [lab for lab, _, _ in i1], fontsize=8, rotation=30)
        ax.set_yticks(range(len(i2)), [lab for lab, _, _ in i2], fontsize=7)
        ax.set_xlabel(c1)
        ax.set_ylabel(c2)
        ax.set_title(what if title is None else f"{what}, {title}", fontsize=9)
        fig.colorbar(im, ax=ax)
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------
def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return _label(x)


def report(sweep: Sweep, table: list[dict], summary: dict, plots: list[str]) -> str:
    rate = summary["success_rate"]
    goal = summary["success_goal"]
    lines = [f"# fmil-drake sweep: {sweep.name}", ""]
    if sweep.description:
        lines += [sweep.description, ""]
    verdict = (
        f"**{summary['succeeded']} of {summary['trials']} trials succeeded "
        f"(success rate {rate:.2f})**"
        if rate is not None
        else "**no trials**"
    )
    if goal is not None and rate is not None:
        verdict += f"; goal {goal:.2f} {'met' if summary['goal_met'] else 'not met'}"
    lines += [verdict + ".", ""]
    lines += [
        "| | |",
        "| --- | --- |",
        f"| base | `{sweep.base}` |",
        f"| trials, seed | {sweep.trials}, {sweep.seed} |",
    ]
    for k, v in sweep.set.items():
        lines.append(f"| set `{k}` | `{_label(v)}` |")
    for v in sweep.vary:
        lines.append(f"| vary `{v.field}` | `{json.dumps(v.as_dict())}` |")
    lines.append(
        "| statuses | "
        + ", ".join(f"{n} {s}" for s, n in summary["by_status"].items() if n)
        + " |"
    )
    if summary["failed_checks"]:
        lines.append(
            "| failed checks (trials) | "
            + ", ".join(f"{c} {n}" for c, n in summary["failed_checks"].items())
            + " |"
        )
    wall = summary.get("wall_time_s")
    if wall is not None:
        lines.append(
            f"| this run's wall time | {wall:.1f} s on {summary.get('workers')} worker(s) |"
        )
    lines += [
        "",
        "## Metrics over the trials",
        "",
        "| metric | n | min | q25 | median | q75 | max |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for k, q in summary["metrics"].items():
        if q.get("n"):
            lines.append(
                f"| `{k}` | {q['n']} | "
                + " | ".join(_fmt(q[s]) for s in ("min", "q25", "median", "q75", "max"))
                + " |"
            )
    lines += ["", "## Plots", ""]
    lines += [f"![{p}]({p})" for p in plots]
    value_cols = value_columns(sweep)
    shown = [c for c in value_cols if c != "obstacles"]
    lines += [
        "",
        "## Trials",
        "",
        "| trial | "
        + " | ".join(f"`{c}`" for c in shown)
        + " | status | force RMSE [N] | contact | min obstacle dist [m] | wall [s] | "
        "reason |",
        "| --- " * (len(shown) + 7) + "|",
    ]
    for r in table:
        reason = (r["reason"] or "").replace("|", "/")
        if len(reason) > 160:
            reason = reason[:157] + "..."
        lines.append(
            f"| {r['trial']} | "
            + " | ".join(_fmt(r[c]) for c in shown)
            + f" | {r['status']} | {_fmt(r['force_tracking_rmse_N'])} | "
            f"{_fmt(r['contact_fraction'])} | {_fmt(r['min_obstacle_distance_m'])} | "
            f"{_fmt(r['wall_time_s'])} | {reason} |"
        )
    lines += [
        "",
        "Every trial's full record (failures with values and limits, unintended "
        "contacts) is in `trials/trial_NNNN.json`; the table is `results.csv`.",
        "",
    ]
    return "\n".join(lines)
