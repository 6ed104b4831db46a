"""Figures of a run, each answering one question, labelled with units.

Built with matplotlib's object API (``Figure``, no pyplot): writing files never touches the
process's backend or pyplot's state, so notebooks keep their inline figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle


def _figure(*args, figsize, **kwargs):
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def mark_failures(ax, failures, checks=None) -> None:
    """Mark when each failed check happened (``t_s``, spanning to ``t_end_s`` if given): a red
    line or band labelled with the check's name.  ``checks`` limits it to those names."""
    for f in failures or []:
        if f.get("t_s") is None or (checks is not None and f["check"] not in checks):
            continue
        t0, t1 = f["t_s"], f.get("t_end_s")
        if t1 is not None and t1 > t0:
            ax.axvspan(t0, t1, color="tab:red", alpha=0.15, zorder=0)
        ax.axvline(t0, color="tab:red", lw=1.0, ls="--")
        ax.annotate(
            f"failed: {f['check']}",
            (t0, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12),
            textcoords="offset points",
            color="tab:red",
            fontsize=8,
        )


def plot_press(t, commanded, true_force, path: Path) -> Path:
    """Baseline press: commanded vs true contact force."""
    fig, ax = _figure(figsize=(8, 3.5))
    ax.plot(t, commanded, "k--", label="commanded")
    ax.plot(t, true_force, label="true contact normal force (simulator)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pen pressing force [N]")
    ax.set_title("Baseline press: UR5 pen on the whiteboard")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_force_estimation(demos, path: Path, failures=None) -> Path:
    """Paper Fig. 3: true (simulator), observer estimate and Kalman-filtered pressing force,
    one panel per demonstration, with the estimate's error below; each demonstration's failed
    checks (``failures`` entries with ``demonstration`` = its 1-based index) marked."""
    fig, axes = _figure(
        2,
        len(demos),
        figsize=(5 * len(demos), 5.5),
        squeeze=False,
        sharex="col",
        gridspec_kw={"height_ratios": [3, 1]},
    )
    for k, d in enumerate(demos):
        ax, err = axes[0, k], axes[1, k]
        raw = d.force_estimate @ d.board_normal
        ax.plot(d.t, d.true_pressing_force, color="k", lw=1.5, label="true (simulator)")
        ax.plot(d.t, raw, color="tab:orange", lw=0.8, alpha=0.8, label="momentum observer")
        ax.plot(d.t, d.pressing_force, color="tab:blue", lw=1.0, label="Kalman filtered")
        ax.set_title(f"{d.shape}, recording {d.recording}")
        mark_failures(ax, [f for f in failures or [] if f.get("demonstration") == k + 1])
        ax.set_ylabel("pressing force [N]")
        ax.grid(alpha=0.3)
        c = np.asarray(d.in_contact, bool)
        e = np.where(c, d.pressing_force - d.true_pressing_force, np.nan)
        err.plot(d.t, e, color="tab:blue", lw=0.8)
        rms = np.sqrt(np.nanmean(e**2)) if c.any() else float("nan")
        err.set_ylabel("error [N]")
        err.set_xlabel("time [s]")
        err.set_title(f"filtered - true, RMS {rms:.3f} N over contact", fontsize=9)
        err.grid(alpha=0.3)
    axes[0, 0].legend(loc="lower center", fontsize=8)
    return _save(fig, path)


def _board_coords(points: np.ndarray, center, normal) -> np.ndarray:
    """(N, 3) world points -> (N, 2) in-plane coordinates of the board frame (m)."""
    from ..world.scene import board_pose

    R = board_pose(center, normal).rotation().matrix()
    return (np.asarray(points) - np.asarray(center)) @ R[:, :2]


def plot_reproduction(scenario, demos, rep, out_dir: Path) -> list[Path]:
    """The run's figures: force, tip path, joint tracking, obstacle distance."""
    out_dir = Path(out_dir)
    logs, rd = rep.logs, rep.diagram
    t = logs.t
    n = scenario.board_normal
    c = np.asarray(scenario.board.center, float)
    paths = []

    # 1. Force: desired, true, estimated.
    fig, ax = _figure(figsize=(9, 3.8))
    desired = (
        rep.desired_force if rep.desired_force is not None else rd.generator.sample("force", t)
    )
    ax.plot(t, desired, "k--", lw=1.2, label="desired (skill)")
    ax.plot(
        t,
        logs.data["truth"][:, 3],
        color="tab:green",
        lw=1.0,
        label="true contact force (simulator)",
    )
    ax.plot(
        t,
        logs.data["force_filtered"] @ n,
        color="tab:blue",
        lw=0.8,
        alpha=0.8,
        label="sensorless estimate (observer + Kalman)",
    )
    ax.axvspan(rd.timeline.drawing_start, rd.timeline.drawing_end, color="0.93", zorder=0)
    failures = rep.metrics.get("failures")
    mark_failures(
        ax, failures, ("force_tracking", "contact_lost", "unintended_contact", "torque_saturation")
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pen pressing force [N]")
    ax.set_title(
        f"Force tracking: RMSE {rep.metrics['force_tracking_rmse_N']:.3f} N over the "
        "drawing (shaded)"
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="lower center", fontsize=8)
    paths.append(_save(fig, out_dir / "force.png"))

    # 2. Tip path on the board: demonstrations, generated, simulated, obstacles.
    fig, ax = _figure(figsize=(6, 6))
    for i, d in enumerate(demos):
        xy = _board_coords(d.tip_position, c, n)
        ax.plot(
            xy[:, 0], xy[:, 1], color="0.6", lw=0.8, label="demonstrations" if i == 0 else None
        )
    gen = _board_coords(rd.generator.generated.position, c, n)
    ax.plot(gen[:, 0], gen[:, 1], "k--", lw=1.2, label="generated (skill)")
    unrefined = rd.generator.generated.unrefined_position
    if unrefined is not None:
        raw = _board_coords(unrefined, c, n)
        ax.plot(raw[:, 0], raw[:, 1], color="0.6", ls=":", lw=1.0, label="before the BLS nodes")
    sim = _board_coords(rep.tip[rep.drawing], c, n)
    ax.plot(sim[:, 0], sim[:, 1], color="tab:red", lw=1.0, label="simulated pen tip")
    for j, ob in enumerate(scenario.obstacles):
        centre, radius = ob.envelope()
        o = np.asarray(centre, float)
        depth = abs((o - c) @ n)
        oc = _board_coords(o[None], c, n)[0]
        if depth < radius:  # the sphere's (envelope's) cut with the board plane
            rc = np.sqrt(radius**2 - depth**2)
            ax.add_patch(
                Circle(
                    oc,
                    rc,
                    color="tab:orange",
                    alpha=0.35,
                    label=(
                        "obstacle (cut by the board)"
                        if ob.kind == "sphere"
                        else f"{ob.kind}'s spherical envelope (cut)"
                    )
                    if j == 0
                    else None,
                )
            )
        else:  # off the board: its outline seen along the normal
            ax.add_patch(
                Circle(
                    oc,
                    radius,
                    color="tab:orange",
                    alpha=0.15,
                    ls="--",
                    label=f"obstacle {depth * 1e3:.0f} mm off the board (outline)",
                )
            )
        reach = np.sqrt(max((radius + scenario.d_min_m) ** 2 - depth**2, 0.0))
        if reach > 0:  # where the tip would come within d_min of the envelope
            ax.add_patch(
                Circle(
                    oc,
                    reach,
                    fill=False,
                    ls=":",
                    color="tab:orange",
                    label="d_min (tip)" if j == 0 else None,
                )
            )
    ax.set_aspect("equal")
    ax.set_xlabel("board x [m]")
    ax.set_ylabel("board y [m]")
    ax.set_title(f"Tip path: error {rep.metrics['tip_path_error_m'] * 1e3:.2f} mm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    paths.append(_save(fig, out_dir / "tip_path.png"))

    # 3. Joint tracking errors.
    fig, ax = _figure(figsize=(9, 3.8))
    err = rep.reference_q - logs.data["state"][:, : rep.reference_q.shape[1]]
    for j in range(err.shape[1]):
        ax.plot(t, err[:, j] * 1e3, lw=0.8, label=f"joint {j + 1}")
    mark_failures(
        ax, failures, ("joint_tracking", "tip_path", "torque_saturation", "unintended_contact")
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [mrad]")
    ax.set_title(
        f"Joint tracking ({scenario.reproduction.controller} RBFNN): max "
        f"{rep.metrics['joint_tracking_error_max_rad'] * 1e3:.3f} mrad after 1 s"
    )
    ax.grid(alpha=0.3)
    ax.legend(ncol=6, fontsize=7, loc="upper right")
    paths.append(_save(fig, out_dir / "joint_tracking.png"))

    # 4. Obstacle distance over time and against the number of enhancement nodes (Fig. 4d).
    if scenario.obstacles:
        fig, (a1, a2) = _figure(1, 2, figsize=(10, 3.8))
        a1.plot(rep.obstacle_t, rep.obstacle_distance * 1e3, color="tab:red")
        a1.axhline(scenario.d_min_m * 1e3, color="k", ls=":", label="d_min")
        mark_failures(a1, failures, ("d_min", "unintended_contact"))
        a1.set_xlabel("time [s]")
        a1.set_ylabel("robot/pen to obstacle [mm]")
        a1.set_title("Smallest distance, simulated robot and pen")
        a1.legend(fontsize=8)
        a1.grid(alpha=0.3)
        hist = rd.generator.generated.avoidance_history
        if hist:
            a2.plot([h.nodes for h in hist], [h.metric * 1e3 for h in hist], "o-")
        a2.axhline(
            (scenario.d_min_m + scenario.reproduction.clearance_margin_m) * 1e3,
            color="k",
            ls=":",
            label="d_min_m + clearance_margin_m",
        )
        a2.axhline(scenario.d_min_m * 1e3, color="tab:red", ls=":", label="d_min_m")
        a2.set_xlabel("BLS enhancement nodes")
        a2.set_ylabel("whole arm and tool to obstacles [mm]")
        a2.set_title("Refinement (paper Fig. 4d)")
        a2.legend(fontsize=8)
        a2.grid(alpha=0.3)
        paths.append(_save(fig, out_dir / "obstacle_distance.png"))
    return paths
