"""What a skill generates: motion and pressing force, and what the avoidance made of them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..augmented import RefinementStep
from ..detour import Worst

__all__ = ["GeneratedTrajectory"]


@dataclass
class GeneratedTrajectory:
    """A generated reproduction: motion (T, D) and pressing force (T,) sharing phase and tau."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray
    force_rate: np.ndarray
    phase: np.ndarray
    enhancement_nodes: int = 0
    min_obstacle_distance: float | None = None
    clearance_met: bool | None = None
    #: clearance (m) after 0, 1, 2, ... avoidance nodes (paper Fig. 4d)
    avoidance_history: list[RefinementStep] = field(default_factory=list)
    #: the path before the avoidance refinement, and the avoiding target the nodes learned
    unrefined_position: np.ndarray | None = None
    detour_target: np.ndarray | None = None
    #: where the unrefined path came closest (what the detour is for) and when (s)
    unrefined_worst: Worst | None = None
    unrefined_worst_t: float | None = None
    #: with a rhythm: the carrier (T, D) the loop was added to (``position`` is their sum)
    carrier: np.ndarray | None = None
