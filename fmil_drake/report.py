"""The run folder's one-page report (``report.md``): the metrics table and the figures."""
from __future__ import annotations

from pathlib import Path

#: What each contract metric means, for the report's table.
METRIC_DOC = {
    "observer_force_rmse_N": ("N", "sensorless force estimate vs true contact force, RMS over "
                              "the demonstrations' contact"),
    "trajectory_similarity_m": ("m", "mean distance of the generated tip path to the "
                                "demonstrated one (paper Table 1)"),
    "learning_time_s": ("s", "learning the skill from the recorded demonstrations"),
    "generation_time_s": ("s", "generating the reproduction (motion, force, obstacle "
                          "refinement)"),
    "enhancement_nodes": ("", "BLS enhancement nodes of the obstacle refinement"),
    "tip_path_error_m": ("m", "simulated pen tip vs generated path, mean over the drawing"),
    "force_tracking_rmse_N": ("N", "true contact force vs desired profile, RMS over the "
                              "drawing"),
    "contact_fraction": ("", "share of the drawing with the pen on the board"),
    "joint_tracking_error_max_rad": ("rad", "max joint tracking error after the first second"),
    "min_obstacle_distance_m": ("m", "smallest robot/pen distance to any obstacle"),
    "max_torque_ratio": ("", "max |torque| / effort limit"),
    "realtime_factor": ("", "simulated seconds per wall second, reproduction"),
}

FIGURES = [
    ("force.png", "Does the pen press as the skill says?  Desired, true and estimated force."),
    ("tip_path.png", "Does the pen draw the demonstrated shape, around the obstacles?"),
    ("joint_tracking.png", "How closely does the RBFNN controller track the joint reference?"),
    ("obstacle_distance.png", "Do the robot and pen keep d_min from the obstacles, and how did "
                              "the BLS refinement get there (paper Fig. 4d)?"),
    ("force_estimation.png", "How good is the sensorless force during the demonstrations "
                             "(paper Fig. 3)?"),
]


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def write_report(out_dir: str | Path, metrics: dict, title: str = "fmil-drake run") -> Path:
    """Write ``out_dir/report.md`` linking the figures and the replay that exist there."""
    out = Path(out_dir)
    lines = [f"# {title}", ""]
    if (out / "replay.html").is_file():
        lines += ["3-D replay of the reproduction (robot, pen, board, obstacles, ink trace): "
                  "[replay.html](replay.html), open it in a browser.", ""]
    lines += ["| metric | value | unit | meaning |", "| --- | --- | --- | --- |"]
    for key, (unit, meaning) in METRIC_DOC.items():
        if key in metrics:
            lines.append(f"| `{key}` | {_fmt(metrics[key])} | {unit} | {meaning} |")
    extra = [k for k in metrics if k not in METRIC_DOC]
    if extra:
        lines += ["", "Run settings and extra measures: " + ", ".join(
            f"`{k}` = {_fmt(metrics[k])}" for k in extra), ""]
    for name, question in FIGURES:
        if (out / name).is_file():
            lines += ["", f"## {question}", "", f"![{name}]({name})"]
    lines += ["", "Files: `metrics.json`, `skill.npz` (the learned skill), `demo_*.npz` (the "
              "recorded demonstrations), `reproduction_log.npz` (the reproduction's logs).", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
