"""Metrics computed from logs and recorded data (never builds a diagram)."""
from __future__ import annotations

import numpy as np

from .demonstrations import Demonstration


def contact_phase(d: Demonstration) -> np.ndarray:
    """Samples where the simulator says the pen touches the board (ground truth)."""
    return np.asarray(d.in_contact, bool)


def observer_force_rmse(demos: list[Demonstration]) -> float:
    """RMS of the Kalman-filtered pressing-force estimate minus the true contact normal force,
    over the contact phase of all demonstrations (the contract's ``observer_force_rmse_N``)."""
    errors = [d.pressing_force[contact_phase(d)] - d.true_pressing_force[contact_phase(d)]
              for d in demos]
    e = np.concatenate(errors)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")
