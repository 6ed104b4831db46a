"""The tan-type barrier error transform of the adaptive controller (paper Eq. 34, as read in
:mod:`.rbfnn_controller`'s docstring), its slope, and the knee where a slope cap takes over."""

from __future__ import annotations

import numpy as np

__all__ = ["barrier_transform", "barrier_slope", "barrier_knee"]


def barrier_transform(
    E: np.ndarray, iota: np.ndarray, clip: float = 0.99, knee: np.ndarray | None = None
) -> np.ndarray:
    """sigma = E / cos^2(pi E^2 / (2 iota^2)), |E| clipped to ``clip * iota``; with ``knee``
    (per joint, :func:`barrier_knee`), linear beyond it at its slope there."""
    bound = clip * np.asarray(iota, float) if knee is None else np.asarray(knee, float)
    Ec = np.clip(E, -bound, bound)
    c = np.cos(0.5 * np.pi * (Ec / iota) ** 2)
    sigma = Ec / (c * c)
    if knee is not None:
        sigma = sigma + barrier_slope(bound, iota) * (E - Ec)
    return sigma


def barrier_slope(E: np.ndarray, iota: np.ndarray) -> np.ndarray:
    """dsigma/dE = sec^2(theta) (1 + 4 theta tan(theta)), theta = pi E^2 / (2 iota^2)."""
    theta = 0.5 * np.pi * (np.asarray(E, float) / iota) ** 2
    return (1.0 + 4.0 * theta * np.tan(theta)) / np.cos(theta) ** 2


def barrier_knee(iota: np.ndarray, max_slope: np.ndarray, clip: float) -> np.ndarray:
    """Per joint, the |E| where the barrier's slope reaches ``max_slope`` (at most
    ``clip * iota``; at least 0: a slope cap below 1 leaves no barrier)."""
    iota = np.asarray(iota, float)
    max_slope = np.broadcast_to(np.asarray(max_slope, float), iota.shape)
    lo, hi = np.zeros_like(iota), clip * iota
    for _ in range(60):  # bisection: the slope grows monotonically
        mid = 0.5 * (lo + hi)
        steep = barrier_slope(mid, iota) > max_slope
        hi = np.where(steep, mid, hi)
        lo = np.where(steep, lo, mid)
    return np.where(barrier_slope(clip * iota, iota) <= max_slope, clip * iota, lo)
