"""What a skill learns from: one demonstration's time, path and pressing force, checked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dmp import _validate_time

__all__ = ["ForceMotionDemonstration", "as_demonstration"]


@dataclass(frozen=True)
class ForceMotionDemonstration:
    """One demonstration a skill learns from: ``t`` (T,) s, ``position`` (T, D) m, ``force``
    (T,) N (positive = pressing).

    Not the recorded :class:`fmil_drake.io.demonstrations.Demonstration` (joints, estimates,
    ground truth) that the pipeline takes the tip path and the estimated force from."""

    t: np.ndarray
    position: np.ndarray
    force: np.ndarray


def as_demonstration(demo: object, index: int) -> ForceMotionDemonstration:
    """``demo`` (a :class:`ForceMotionDemonstration`, a dict with its fields or a ``(t,
    position, force)`` tuple) as checked float arrays; ``ValueError`` names demonstration
    ``index`` and what is wrong."""
    if isinstance(demo, ForceMotionDemonstration):
        t, pos, force = demo.t, demo.position, demo.force
    elif isinstance(demo, dict):
        t, pos, force = demo["t"], demo["position"], demo["force"]
    else:
        try:
            t, pos, force = demo  # type: ignore[misc]
        except (TypeError, ValueError):
            raise ValueError(f"demonstration {index}: give (t, position, force) arrays") from None
    try:
        t = _validate_time(t, f"demonstration {index}: t")
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    pos = np.asarray(pos, dtype=float)
    force = (
        np.asarray(force, dtype=float).reshape(-1)
        if np.ndim(force)
        else np.asarray(force, dtype=float)
    )
    if t.shape[0] < 3:
        raise ValueError(f"demonstration {index}: needs at least 3 samples")
    if pos.ndim != 2 or pos.shape[0] != t.shape[0]:
        raise ValueError(
            f"demonstration {index}: position must have shape ({t.shape[0]}, D), got {pos.shape}"
        )
    if force.shape != (t.shape[0],):
        raise ValueError(
            f"demonstration {index}: force must have shape ({t.shape[0]},), got {force.shape}"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(force))):
        raise ValueError(f"demonstration {index}: position or force contains non-finite values")
    return ForceMotionDemonstration(t, pos, force)
