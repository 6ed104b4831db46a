"""Metrics computed from logs and recorded data (never builds a diagram)."""

from __future__ import annotations

import numpy as np

from ..io.demonstrations import Demonstration


def contact_phase(d: Demonstration) -> np.ndarray:
    """Samples where the simulator says the pen touches the board (ground truth)."""
    return np.asarray(d.in_contact, bool)


def observer_force_rmse(demos: list[Demonstration]) -> float:
    """RMS of the Kalman-filtered pressing-force estimate minus the true contact normal force,
    over the contact phase of all demonstrations (the contract's ``observer_force_rmse_N``)."""
    errors = [
        d.pressing_force[contact_phase(d)] - d.true_pressing_force[contact_phase(d)] for d in demos
    ]
    e = np.concatenate(errors)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def drawing_mask(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start - 1e-9) & (t <= end + 1e-9)


def _resampled_tip_path(d: Demonstration, T: int) -> np.ndarray:
    """The demonstration's tip path (T, 3) at ``T`` samples evenly spaced in normalized time."""
    s = np.linspace(0.0, 1.0, T)
    x = (d.t - d.t[0]) / (d.t[-1] - d.t[0])
    return np.column_stack([np.interp(s, x, d.tip_position[:, j]) for j in range(3)])


def trajectory_similarity(generated: np.ndarray, demos: list[Demonstration]) -> float:
    """Paper Table 1: the average distance (m) of the generated tip path to the demonstrations.

    Each demonstration's tip path is resampled to the generated path's number of samples in
    normalized time; the generated path's mean pointwise distance to that one demonstration is
    computed, and these per-demonstration distances are averaged over the demonstrations.  (It
    is not the distance to the averaged demonstration, which would hide the spread between
    demonstrations; for a single demonstration the two coincide.)
    """
    T = len(generated)
    per_demo = [
        np.linalg.norm(generated - _resampled_tip_path(d, T), axis=1).mean() for d in demos
    ]
    return float(np.mean(per_demo))


def reproduction_metrics(
    t: np.ndarray,
    drawing: np.ndarray,
    q: np.ndarray,
    q_reference: np.ndarray,
    tip: np.ndarray,
    path: np.ndarray,
    true_force: np.ndarray,
    in_contact: np.ndarray,
    desired_force: np.ndarray,
    torque: np.ndarray,
    effort_limits: np.ndarray,
    settle_s: float = 1.0,
) -> dict:
    """The contract's reproduction metrics from logged, time-aligned arrays.

    ``drawing`` masks the drawing phase; ``tip`` (T, 3) is the simulated pen tip (FK of q) and
    ``path`` (T, 3) the generated path it should trace; forces are pressing forces (N).
    """
    e = true_force[drawing] - desired_force[drawing]
    after = t >= t[0] + settle_s
    return {
        "tip_path_error_m": float(np.linalg.norm(tip[drawing] - path[drawing], axis=1).mean()),
        "force_tracking_rmse_N": float(np.sqrt(np.mean(e**2))),
        "contact_fraction": float(np.mean(in_contact[drawing])),
        "joint_tracking_error_max_rad": float(np.abs(q_reference[after] - q[after]).max()),
        "max_torque_ratio": float((np.abs(torque) / effort_limits).max()),
    }


def event_measures(
    events,
    t: np.ndarray,
    drawing: np.ndarray,
    force_error: np.ndarray,
    obstacle_t: np.ndarray,
    obstacle_distance: np.ndarray,
    recovery_s: float,
    control_period_s: float | None = None,
    replans: list[dict] | None = None,
) -> list[dict]:
    """Per scenario event (:class:`~fmil_drake.io.scenario.EventConfig`): its kind and time,
    the response's latency (a moved goal: the online skill reads it at its next update, one
    ``control_period_s``; an appearing obstacle: the measured wall time of the re-planning
    it started, from ``replans``, the online generator's records; None where nothing is
    re-planned, as for a push, which only the controller answers, or for an obstacle nothing
    reacted to), the smallest obstacle distance from it on (None without obstacles) and the
    largest |true - desired| force over the drawing from it until ``recovery_s`` after it
    ends (None when that window misses the drawing).  A re-planned event also reports its
    nodes, the planned clearance and when the new plan took over (``replan_*``)."""
    out = []
    pending = sorted(replans or [], key=lambda r: r["at_s"])
    for e in events:
        duration = e.push.duration_s if e.push is not None else 0.0
        window = drawing & (t >= e.at_s) & (t <= e.at_s + duration + recovery_s)
        after = obstacle_t >= e.at_s
        latency = control_period_s if e.goal_moves is not None and control_period_s else None
        replan = None
        if e.obstacle_appears is not None:
            # the first re-planning at or after the report (the generator's next update)
            replan = next((r for r in pending if r["at_s"] >= e.at_s - 1e-9), None)
            if replan is not None:
                pending.remove(replan)
                latency = float(replan["wall_s"])
        entry = {
            "kind": e.kind,
            "at_s": float(e.at_s),
            "response_latency_s": latency,
            "min_obstacle_distance_after_m": (
                float(obstacle_distance[after].min()) if after.any() else None
            ),
            "force_error_max_N": (
                float(np.abs(force_error[window]).max()) if window.any() else None
            ),
        }
        if replan is not None:
            entry["replan_cpu_s"] = replan.get("cpu_s")
            entry["replan_switch_s"] = replan.get("switch_s")
            entry["replan_nodes"] = replan.get("nodes")
            entry["replan_clearance_m"] = replan.get("clearance_m")
        out.append(entry)
    return out


def replan_latency_failures(measures: list[dict], budget_s: float | None) -> list[dict]:
    """The verdict's ``replan_latency`` check: a re-planning whose measured compute (its
    thread's CPU time, ``replan_cpu_s``) passed the budget the simulation switched after
    (``reproduction.replan_latency_s``): the run assumed a faster planner than it has.  The
    wall time (``response_latency_s``) is reported, not judged: on a shared machine it
    counts other processes' turns, which the robot's own computer would not have."""
    from .verdict import failure

    if budget_s is None:
        return []
    return [
        failure(
            "replan_latency",
            m["replan_cpu_s"],
            budget_s,
            f"the re-planning for the {m['kind']} at {m['at_s']:g} s took "
            f"{1e3 * m['replan_cpu_s']:.1f} ms of CPU time, past the "
            f"{1e3 * budget_s:.1f} ms after which the new plan took over "
            "(reproduction.replan_latency_s)",
            t=m["at_s"],
        )
        for m in measures
        if m.get("replan_switch_s") is not None and m["replan_cpu_s"] > budget_s
    ]
