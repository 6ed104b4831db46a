"""What the teacher does: a LASA handwriting recording laid out on the board, and a human-like
pressing-force profile.  Pure numpy/scipy (no Drake).

Layout: the recording's bounding box is scaled (aspect kept) so its width is
``board.drawing_width_m``, centred on the board centre, with the data set's x along the board's
in-plane x axis and its y along the board's in-plane y (up on a vertical board).  Timing: the
recording's own time is stretched to ``demonstration.duration_s`` (the human's speed profile is
kept) and resampled at the plant period with a cubic spline (positions, velocities and
accelerations consistent).

Force: ramp in, a hold that varies slowly around ``force.goal_N``, ramp out - different for each
recording (seeded by the scenario seed and the recording index).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..io.settings import ForceProfileConfig  # noqa: F401 (re-exported)


@dataclass
class TeachingPath:
    t: np.ndarray  # (T,)
    position: np.ndarray  # (T, 3) on the board surface, world frame
    velocity: np.ndarray  # (T, 3)
    acceleration: np.ndarray  # (T, 3)
    force: np.ndarray  # (T,) pressing force (N)
    lift: np.ndarray  # (T,) height of the reference above the board (m)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def force_profile(
    t: np.ndarray, goal: float, config: ForceProfileConfig, rng: np.random.Generator
) -> np.ndarray:
    """Human-like pressing force over ``t`` (starts and ends at zero)."""
    T = t[-1] - t[0]
    tau = (t - t[0]) / T
    ramp = smoothstep(tau / config.ramp_in_fraction) * smoothstep(
        (1.0 - tau) / config.ramp_out_fraction
    )
    level = 1.0 + config.level_spread * rng.uniform(-1.0, 1.0)
    wobble = np.zeros_like(tau)
    for h in range(1, config.harmonics + 1):
        wobble += rng.normal() / h * np.sin(2 * np.pi * h * tau + rng.uniform(0, 2 * np.pi))
    wobble *= config.variation / max(np.abs(wobble).max(), 1e-12)
    return goal * level * ramp * (1.0 + wobble)


def layout_on_board(pos2d: np.ndarray, X_W_board: np.ndarray, width: float) -> np.ndarray:
    """Map 2-D recording points (N, 2) onto the board surface (N, 3), world frame.

    ``X_W_board`` is the 4x4 pose of the board's surface frame (+z the outward normal).
    """
    lo, hi = pos2d.min(axis=0), pos2d.max(axis=0)
    scale = width / max(hi[0] - lo[0], 1e-12)
    local = (pos2d - 0.5 * (lo + hi)) * scale
    R, c = X_W_board[:3, :3], X_W_board[:3, 3]
    return c + local[:, :1] * R[:, 0] + local[:, 1:2] * R[:, 1]


def ease_time(
    t: np.ndarray, duration: float, ramp: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A time warp ``w(t)`` of [0, duration] onto itself that starts and ends at rest.

    ``w' = c e(t)`` with ``e`` a smoothstep ramp from 0 to 1 over the first ``ramp`` fraction,
    1 in between, and back to 0 over the last; ``c = 1 / (1 - ramp)`` so that ``w(duration) =
    duration``.  Returns ``w, w', w''`` at ``t``."""
    if ramp <= 0.0:
        return t.copy(), np.ones_like(t), np.zeros_like(t)
    r = ramp * duration
    c = 1.0 / (1.0 - ramp)

    def rising(x):  # integral, value and slope of the smoothstep ramp, x in [0, 1]
        return r * (x**3 - 0.5 * x**4), x * x * (3 - 2 * x), 6 * x * (1 - x) / r

    x_in = np.clip(t / r, 0.0, 1.0)
    x_out = np.clip((duration - t) / r, 0.0, 1.0)
    i_in, e_in, de_in = rising(x_in)
    i_out, e_out, de_out = rising(x_out)
    w = np.where(
        t < r,
        i_in,
        np.where(
            t > duration - r, (duration - r) / 1.0 - 0.5 * r + (r * 0.5 - i_out), 0.5 * r + (t - r)
        ),
    )
    w = c * w
    e = np.where(t < r, e_in, np.where(t > duration - r, e_out, 1.0))
    de = np.where(t < r, de_in, np.where(t > duration - r, -de_out, 0.0))
    return w, c * e, c * de


def teaching_path(
    rec_t: np.ndarray,
    rec_pos: np.ndarray,
    X_W_board: np.ndarray,
    width: float,
    duration: float,
    time_step: float,
    goal_force: float,
    config: ForceProfileConfig,
    rng: np.random.Generator,
) -> TeachingPath:
    """The teacher's reference for one recording, sampled at ``time_step``."""
    s = (rec_t - rec_t[0]) / (rec_t[-1] - rec_t[0]) * duration
    keep = np.concatenate([[True], np.diff(s) > 0])
    points = layout_on_board(rec_pos[keep], X_W_board, width)
    spline = CubicSpline(s[keep], points, axis=0, bc_type="natural")
    t = np.arange(int(round(duration / time_step)) + 1) * time_step
    w, wd, wdd = ease_time(t, duration, config.speed_ramp_fraction)
    w = np.clip(w, 0.0, duration)
    d1 = spline(w, 1)
    half = 0.5 * config.ramp_out_fraction
    lift = config.lift_off_m * smoothstep((t / duration - (1.0 - half)) / half)
    return TeachingPath(
        t=t,
        position=spline(w),
        velocity=d1 * wd[:, None],
        acceleration=spline(w, 2) * (wd**2)[:, None] + d1 * wdd[:, None],
        force=force_profile(t, goal_force, config, rng),
        lift=lift,
    )
