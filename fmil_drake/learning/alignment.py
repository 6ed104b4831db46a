"""Aligning demonstrations in time before they are averaged (beyond the paper).

The skill averages its demonstrations' forcing targets at equal normalized time (Eq. 26-31
model what is left).  People repeat a motion at a varying pace, so at equal normalized time
they are at different places of it; averaged there, a turn that one demonstration reaches
early and another late is cut short (the packaged cleaning's three zig-zag demonstrations
lost 45 mm of one turn).  :func:`align_by_progress` re-times every demonstration onto the
mean pace: each one's progress along its own path (its arc length, normalized) is mapped to
the mean progress of all at the same normalized time, so that equal normalized times are
equal shares of the path in each.  The positions and forces are kept, only their times
change; the durations are kept.  Progress is blended with normalized time (``time_weight``)
so that where a demonstration stands still (pressing in place) the re-timing stays defined
and its slope bounded.  Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["progress", "align_by_progress"]


def progress(position: np.ndarray) -> np.ndarray:
    """Normalized arc length (T,) of a path (T, D): 0 at its start, 1 at its end."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(position, axis=0), axis=1))])
    if s[-1] <= 0.0:
        raise ValueError("a demonstration that does not move cannot be aligned by progress")
    return s / s[-1]


def align_by_progress(
    demos: list[tuple[np.ndarray, np.ndarray, np.ndarray]], time_weight: float = 0.1
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Demonstrations ``(t, position, force)`` re-timed onto their mean progress.

    On a common normalized-time grid the mean progress ``p(x)`` is the mean over the
    demonstrations of their progress at ``x`` (increasing, as each is).  Demonstration ``k`` is
    then sampled, at its own sample times, where its own progress equals ``p`` at that
    normalized time.  One demonstration is returned unchanged."""
    if len(demos) < 2:
        return list(demos)
    if not 0.0 < time_weight <= 1.0:
        raise ValueError(f"time_weight must be in (0, 1], got {time_weight!r}")
    grid = np.linspace(0.0, 1.0, max(len(d[0]) for d in demos))

    def blended(t, pos):
        x = (t - t[0]) / (t[-1] - t[0])
        return x, (1.0 - time_weight) * progress(pos) + time_weight * x

    curves = []
    for t, pos, _ in demos:
        x, p = blended(t, pos)
        curves.append(np.interp(grid, x, p))
    mean = np.maximum.accumulate(np.mean(curves, axis=0))
    out = []
    for t, pos, force in demos:
        x, p_own = blended(t, pos)
        target = np.interp(x, grid, mean)
        # Where the demonstration's own (strictly increasing) progress reaches the target.
        u = np.interp(target, p_own, np.arange(len(p_own), dtype=float))
        i0 = np.floor(u).astype(int).clip(0, len(p_own) - 2)
        w = (u - i0)[:, None]
        new_pos = (1.0 - w) * pos[i0] + w * pos[i0 + 1]
        new_force = (1.0 - w[:, 0]) * force[i0] + w[:, 0] * force[i0 + 1]
        out.append((t, new_pos, new_force))
    return out
