"""The run folder's one-page report (``report.md``): the metrics table and the figures."""

from __future__ import annotations

from pathlib import Path

#: What each contract metric means, for the report's table.
METRIC_DOC = {
    "observer_force_rmse_N": (
        "N",
        "sensorless force estimate vs true contact force, RMS over the demonstrations' contact",
    ),
    "trajectory_similarity_m": (
        "m",
        "mean distance of the generated tip path to the demonstrated one (paper Table 1)",
    ),
    "learning_time_s": ("s", "learning the skill from the recorded demonstrations"),
    "generation_time_s": ("s", "generating the reproduction (motion, force, obstacle refinement)"),
    "enhancement_nodes": (
        "",
        "BLS enhancement nodes refining the reproduction, counted only "
        "where each lowered the forcing residual by skill.reproduction_min_gain",
    ),
    "tip_path_error_m": ("m", "simulated tool tip vs generated path, mean over the skill"),
    "force_tracking_rmse_N": (
        "N",
        "true contact force vs desired profile, RMS over the skill's contact phase",
    ),
    "contact_fraction": ("", "share of the skill's contact phase with the tool on the surface"),
    "joint_tracking_error_max_rad": ("rad", "max joint tracking error after the first second"),
    "min_obstacle_distance_m": ("m", "smallest robot/tool distance to any obstacle"),
    "max_torque_ratio": ("", "max |torque| / effort limit"),
    "realtime_factor": ("", "simulated seconds per wall second, reproduction"),
    "reproduction_force_estimate_rmse_N": (
        "N",
        "sensorless estimate vs true contact force "
        "during the reproduction, where it closes the "
        "loop (RMS over the skill's contact)",
    ),
    "shape_preservation_m": (
        "m",
        "refined vs unrefined tip path, mean over the samples "
        "farther than d_min + 20 mm from every obstacle (local detours)",
    ),
    "clearance_by_nodes_m": (
        "m",
        "whole-arm clearance after 0, 1, 2, ... BLS enhancement nodes (paper Fig. 4d)",
    ),
    "detour_deviation_mean_m": (
        "m",
        "refined vs unrefined tip path, mean over the whole drawing "
        "(the stricter shape measure: near the obstacles included)",
    ),
    "detour_deviation_max_m": ("m", "refined vs unrefined tip path, largest distance"),
    "rhythm_period_s": ("s", "the learned loop's period (skill.rhythm; at frequency scale 1)"),
    "rhythm_loop_radius_m": ("m", "the learned loop's radius around the carrier (amplitude 1)"),
    "rhythm_turns": ("", "turns of the loop in the generated motion"),
    "max_contact_force_N": ("N", "largest true normal contact force on the tool over the run"),
    "surface_estimate": (
        "m, deg",
        "the real surface as the force layer estimated it "
        "(offset, tilt) against the assumed and, for evaluation, the real one",
    ),
    "protective_stops": ("s, N", "where the force layer retracted past its force limit"),
    "drag_estimate": (
        "",
        "the tool's friction coefficient on the surface as the force layer "
        "estimated it for the drag's feed-forward and, for evaluation, the "
        "materials'",
    ),
}

FIGURES = [
    ("force.png", "Does the tool press as the skill says?  Desired, true and estimated force."),
    ("tip_path.png", "Does the tool tip follow the demonstrated path, around the obstacles?"),
    ("joint_tracking.png", "How closely does the RBFNN controller track the joint reference?"),
    (
        "obstacle_distance.png",
        "Do the robot and tool keep d_min from the obstacles, and how did "
        "the BLS refinement get there (paper Fig. 4d)?",
    ),
    (
        "force_estimation.png",
        "How good is the sensorless force during the demonstrations (paper Fig. 3)?",
    ),
]


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and all(isinstance(x, float) for x in v):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        return "; ".join(_fmt(x) for x in v)
    return str(v)


def verdict_lines(metrics: dict) -> list[str]:
    """The report's opening: the verdict and, when failed, each failed check and when."""
    status = metrics.get("status")
    failures = metrics.get("failures") or []
    if status == "ok":
        lines = ['**Verdict: ok.** Every check passed (README, "Checks and verdict").']
    else:
        stage = metrics.get("stage")
        lines = [
            f"**Verdict: FAILED** ({len(failures)} check(s)"
            + (f", stopped at the {stage}" if stage == "demonstration" else "")
            + "):",
            "",
        ]
        for f in failures:
            when = "" if f.get("t_s") is None else f" (t = {f['t_s']:.2f} s)"
            lines.append(
                f"- `{f['check']}`{when}: {f['detail']} "
                f"[value {_fmt(f.get('value'))}, limit {_fmt(f.get('limit'))}]"
            )
    contacts = metrics.get("unintended_contacts") or []
    if contacts:
        lines += [
            "",
            "Unintended contacts (the force estimate is contaminated while they last):",
            "",
        ]
        for c in contacts:
            force = "" if c.get("peak_force_N") is None else f", peak {c['peak_force_N']:.1f} N"
            lines.append(
                f"- {c['phase']}: {c['robot']} - {c['target']}, t = "
                f"{c['t_start_s']:.3f}-{c['t_end_s']:.3f} s, "
                f"{c['max_depth_m'] * 1e3:.1f} mm deep{force}"
            )
    return lines + [""]


def write_report(out_dir: str | Path, metrics: dict, title: str = "fmil-drake run") -> Path:
    """Write ``out_dir/report.md`` linking the figures and the replay that exist there."""
    out = Path(out_dir)
    lines = [f"# {title}", ""] + verdict_lines(metrics)
    if (out / "replay.html").is_file():
        lines += [
            "3-D replay of the reproduction (robot, pen, board, obstacles, ink trace): "
            "[replay.html](replay.html), open it in a browser.",
            "",
        ]
    lines += ["| metric | value | unit | meaning |", "| --- | --- | --- | --- |"]
    task = _task(metrics)
    docs = METRIC_DOC | getattr(task, "measure_docs", {})
    for key, (unit, meaning) in docs.items():
        if key in metrics:
            lines.append(f"| `{key}` | {_fmt(metrics[key])} | {unit} | {meaning} |")
    extra = [
        k
        for k in metrics
        if k not in docs and k not in ("status", "failures", "unintended_contacts")
    ]
    if extra:
        lines += [
            "",
            "Run settings and extra measures: "
            + ", ".join(f"`{k}` = {_fmt(metrics[k])}" for k in extra),
            "",
        ]
    for name, question in FIGURES + list(getattr(task, "figures", [])):
        if (out / name).is_file():
            lines += ["", f"## {question}", "", f"![{name}]({name})"]
    lines += [
        "",
        "Files: `metrics.json`, `skill.npz` (the learned skill), `demo_*.npz` (the "
        "recorded demonstrations), `reproduction_log.npz` (the reproduction's logs).",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def _task(metrics: dict):
    """The run's task (its own measures and figures), or None when it is not registered."""
    from ..errors import InputError
    from ..tasks import get_task

    try:
        return get_task(metrics.get("task") or "drawing")
    except InputError:
        return None
