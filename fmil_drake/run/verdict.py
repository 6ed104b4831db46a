"""Did the run work?  The verdict on a demonstration and on a reproduction.

Each check compares one measure with its limit from ``scenario.checks``
(:class:`~fmil_drake.io.settings.ChecksConfig`, documented in README, "Checks and verdict")
and, when it fails, gives a ``failures`` entry ``{check, value, limit, detail, t_s}``:
``t_s`` says when it happened (the first time, or the worst moment for an RMS measure), so
the plots can mark it.  ``status`` is ``ok`` when nothing failed.

Demonstrations are checked before anything is learned (garbage is never learned): unintended
contact, the sensorless estimate's error against the truth, the teacher's contact with the
surface, torque saturation.  Reproductions: unintended contact, ``d_min`` (whole robot and
tool), contact lost, force tracking, torque saturation, joint tracking, tip path.
"""

from __future__ import annotations

import numpy as np

from ..io.settings import ChecksConfig
from ..world.scene_checks import ContactEvent


def failure(
    check: str, value, limit, detail: str, t: float | None = None, t_end: float | None = None
) -> dict:
    out = {
        "check": check,
        "value": None if value is None else float(value),
        "limit": None if limit is None else float(limit),
        "detail": detail,
        "t_s": None if t is None else float(t),
    }
    if t_end is not None:
        out["t_end_s"] = float(t_end)
    return out


def contact_failures(events: list[ContactEvent], where: str) -> list[dict]:
    """One ``unintended_contact`` failure per contact other than tool tip - surface; its
    value is the peak force (N; None where no contact forces were logged)."""
    return [
        failure(
            "unintended_contact",
            e.peak_force_N,
            0.0,
            f"{where}: {e.describe()}; the force estimate is contaminated while it lasts",
            e.t_start,
            e.t_end,
        )
        for e in events
    ]


def saturation(
    t: np.ndarray, torque: np.ndarray, effort: np.ndarray, cfg: ChecksConfig
) -> tuple[float, float | None]:
    """Share of the steps with any joint at its effort limit, and the first such time."""
    at = (np.abs(torque) >= cfg.saturation_ratio * np.asarray(effort)).any(axis=1)
    return float(at.mean()), (float(t[np.argmax(at)]) if at.any() else None)


def demonstration_failures(
    demo, events: list[ContactEvent], effort: np.ndarray, cfg: ChecksConfig, index: int
) -> list[dict]:
    """The checks of one recorded demonstration (a :class:`Demonstration`)."""
    where = f"demonstration {index + 1} ({demo.shape} recording {demo.recording})"
    out = contact_failures(events, where)
    c = np.asarray(demo.in_contact, bool)
    if c.any():
        e = demo.pressing_force[c] - demo.true_pressing_force[c]
        rmse = float(np.sqrt(np.mean(e**2)))
        if rmse > cfg.max_estimate_rmse_N:
            k = int(np.flatnonzero(c)[np.argmax(np.abs(e))])
            out.append(
                failure(
                    "estimate_error",
                    rmse,
                    cfg.max_estimate_rmse_N,
                    f"{where}: the sensorless force estimate is off the true "
                    f"contact force by {rmse:.2f} N RMS over contact (worst "
                    f"{np.abs(e).max():.1f} N)",
                    demo.t[k],
                )
            )
    pressing = np.asarray(demo.force_command) > 0.5 * max(float(np.max(demo.force_command)), 1e-9)
    if pressing.any():
        frac = float(c[pressing].mean())
        if frac < cfg.min_demo_contact_fraction:
            k = int(np.flatnonzero(pressing & ~c)[0])
            out.append(
                failure(
                    "contact_lost",
                    frac,
                    cfg.min_demo_contact_fraction,
                    f"{where}: the tool touched the surface for only "
                    f"{frac * 100:.0f} % of the teacher's pressing",
                    demo.t[k],
                )
            )
    share, first = saturation(demo.t, demo.tau_applied, effort, cfg)
    if share > cfg.max_saturated_fraction:
        out.append(
            failure(
                "torque_saturation",
                share,
                cfg.max_saturated_fraction,
                f"{where}: a joint was at its effort limit for {share * 100:.1f} % of the steps",
                first,
            )
        )
    for f in out:
        f["demonstration"] = index + 1
    return out


def reproduction_failures(
    m: dict,
    series: dict,
    events: list[ContactEvent],
    cfg: ChecksConfig,
    d_min: float,
    force_goal: float,
) -> list[dict]:
    """The checks of a reproduction from its metrics ``m`` and time series ``series``:
    ``t``, ``drawing`` (mask), ``force_error`` (true - desired), ``in_contact``, ``torque``,
    ``effort``, ``joint_error`` (T, n, after the settling time; NaN before), ``tip_error``
    (T,, in the surface's plane, NaN outside the drawing), ``obstacle_t``/``obstacle_distance``.

    The tip-path check uses ``tip_path_in_plane_error_m`` (what was drawn on the surface): on
    an uncertain surface the force layer moves the tool along the normal on purpose.
    """
    out = contact_failures(events, "reproduction")
    t = series["t"]
    dmin = m.get("min_obstacle_distance_m")
    if dmin is not None and dmin < d_min:
        od, ot = series["obstacle_distance"], series["obstacle_t"]
        below = od < d_min
        t0 = float(ot[np.argmax(below)]) if below.any() else None
        t1 = float(ot[len(below) - 1 - np.argmax(below[::-1])]) if below.any() else None
        out.append(
            failure(
                "d_min",
                dmin,
                d_min,
                f"the robot or tool came within {dmin * 1e3:.1f} mm of an obstacle "
                f"(d_min_m {d_min * 1e3:.0f} mm)",
                t0,
                t1,
            )
        )
    frac = m["contact_fraction"]
    if frac < cfg.min_contact_fraction:
        lost = series["drawing"] & ~series["in_contact"]
        out.append(
            failure(
                "contact_lost",
                frac,
                cfg.min_contact_fraction,
                f"the tool touched the surface for only {frac * 100:.1f} % of the "
                "skill's contact phase",
                t[np.argmax(lost)] if lost.any() else None,
            )
        )
    limit = max(cfg.force_rmse_floor_N, cfg.force_rmse_fraction * force_goal)
    rmse = m["force_tracking_rmse_N"]
    if not rmse <= limit:
        err = np.where(series["drawing"], np.abs(series["force_error"]), 0.0)
        rule = (
            f"max({cfg.force_rmse_floor_N:g} N, "
            f"{cfg.force_rmse_fraction * 100:.0f} % of {force_goal:g} N)"
            if cfg.force_rmse_fraction > 0
            else f"{cfg.force_rmse_floor_N:g} N"
        )
        out.append(
            failure(
                "force_tracking",
                rmse,
                limit,
                f"the contact force missed the desired profile by {rmse:.2f} N RMS (limit {rule})",
                t[int(np.argmax(err))],
            )
        )
    share, first = saturation(t, series["torque"], series["effort"], cfg)
    if share > cfg.max_saturated_fraction:
        out.append(
            failure(
                "torque_saturation",
                share,
                cfg.max_saturated_fraction,
                f"a joint was at its effort limit for {share * 100:.1f} % of the steps",
                first,
            )
        )
    je = m["joint_tracking_error_max_rad"]
    if not je <= cfg.max_joint_error_rad:
        err = np.nan_to_num(np.abs(series["joint_error"]), nan=0.0).max(axis=1)
        out.append(
            failure(
                "joint_tracking",
                je,
                cfg.max_joint_error_rad,
                f"a joint was {je:.3g} rad off its reference",
                t[int(np.argmax(err))],
            )
        )
    tip = m.get("tip_path_in_plane_error_m", m["tip_path_error_m"])
    if not tip <= cfg.max_tip_path_error_m:
        err = np.nan_to_num(series["tip_error"], nan=0.0)
        out.append(
            failure(
                "tip_path",
                tip,
                cfg.max_tip_path_error_m,
                f"the tool tip was {tip * 1e3:.1f} mm off the generated path on "
                "average over the skill (in the surface's plane)",
                t[int(np.argmax(err))],
            )
        )
    return out
