"""Gain design of the RBFNN controllers (docs/DESIGN.md, "Gains"): the gains derived from the
control period, the measurement latency and the mass-matrix diagonal, the rule on given ones,
and the switching thresholds from the nominal model's inverse dynamics."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import InputError
from ..learning.rbf_network import RBFNetwork
from .rbfnn_config import RBFNNConfig

__all__ = [
    "MAX_P2_RATIO",
    "ideal_weight_bound",
    "inertia_scaled_p2",
    "latency_gain_factor",
    "resolve_gains",
]

#: Largest ``P2_k T / M_kk`` accepted for given gains (the explicit velocity loop is unstable
#: at 2); the derived gains use ``RBFNNConfig.p2_ratio``, below it.
MAX_P2_RATIO = 0.65


def inertia_scaled_p2(
    mass_matrix_diagonal, time_step: float, ratio: float = RBFNNConfig.p2_ratio
) -> np.ndarray:
    """``P2_k = ratio * M_kk / T``: velocity-loop gains a fixed fraction of the discrete
    stability limit ``P2 T / M_kk < 2`` of an explicit velocity feedback."""
    return ratio * np.asarray(mass_matrix_diagonal, float) / time_step


def latency_gain_factor(latency_cycles: float) -> float:
    """How much of the zero-latency gains a loop with ``d`` periods of measurement latency
    keeps: ``1 / (2 d + 1)``.  The velocity loop crosses over near ``P2 / M = p2_ratio / T``;
    its delay is d periods of measurement plus half a period of command hold, so its phase lag
    there is ``p2_ratio (d + 1/2)``.  Keeping that at the zero-latency value (``p2_ratio / 2``)
    divides the gains by ``2 d + 1``: 1/3 at the profiles' one period.  (The scalar bound of
    ``x+ = x - a x_{k-1}``, 1/2, does not hold for the arm: its inertia coupling makes a joint's
    effective inertia ``1 / (M^-1)_kk`` smaller than ``M_kk``.)"""
    return 1.0 / (2 * float(latency_cycles) + 1)


def resolve_gains(
    config: RBFNNConfig, mass_matrix_diagonal, period: float, latency_cycles: int = 0
) -> RBFNNConfig:
    """A copy of ``config`` with ``p1``/``p2`` derived where null, for the control ``period``,
    the measurement latency (``latency_cycles`` periods: the derived ``p2`` and the limit on a
    given one shrink by :func:`latency_gain_factor`, and so does the adaptation bandwidth) and
    the model's mass-matrix diagonal at the start pose, and the adaptation bandwidth
    capped at ``adaptation_loop_ratio`` times the velocity loop's bandwidth
    ``min_k P2_k / M_kk`` (and ``max_adaptation_per_period / period``).  Raises
    :class:`~fmil_drake.errors.InputError` naming ``rbfnn.p2`` when given gains break
    ``P2_k T / M_kk <= MAX_P2_RATIO`` (or ``rbfnn.p1`` when ``P1 T >= 1``)."""
    M = np.asarray(mass_matrix_diagonal, float)
    n = len(M)
    if latency_cycles and config.latency_compensation:
        latency_cycles = min(float(config.compensated_delay_cycles), float(latency_cycles))
    delay = latency_gain_factor(latency_cycles)
    p1 = [config.p1_ratio * delay / period] * n if config.p1 is None else list(config.p1)
    p2 = (
        list(inertia_scaled_p2(M, period, config.p2_ratio * delay))
        if config.p2 is None
        else list(config.p2)
    )
    if len(p1) != n or len(p2) != n:
        raise InputError(f"rbfnn.p1/p2: expected {n} values each")
    ratio = np.asarray(p2) * period / M / delay
    if ratio.max() > MAX_P2_RATIO:
        k = int(ratio.argmax())
        raise InputError(
            f"rbfnn.p2[{k}]: P2 x control period / M_kk = {ratio[k]:.2f} at the "
            f"start pose, above {MAX_P2_RATIO} (the discrete velocity loop is "
            "unstable at 2): lower it, or leave rbfnn.p2 null to derive it from "
            f"the period ({period:g} s) and the model"
        )
    if max(p1) * period >= 1.0:
        raise InputError(
            f"rbfnn.p1: P1 x control period = {max(p1) * period:.2f}, must be "
            "below 1 (leave it null to derive it)"
        )
    gamma = min(
        config.adaptation_bandwidth,
        config.max_adaptation_per_period * delay / period,
        config.adaptation_loop_ratio * float(np.min(np.asarray(p2) / M)),
    )
    max_slope = config.barrier_max_slope
    if max_slope is None and config.barrier_max_loop_gain is not None:
        max_slope = list(
            config.barrier_max_loop_gain**2 * M / (np.asarray(p2) * np.asarray(p1) * period**2)
        )
    return replace(config, p1=p1, p2=p2, adaptation_bandwidth=gamma, barrier_max_slope=max_slope)


def ideal_weight_bound(
    model, desired_samples: np.ndarray, config: RBFNNConfig, max_samples: int = 1000
) -> list[float]:
    """Switching thresholds W_bar_k: ``config.w_bar_ratio`` times the norm of the least-squares
    weights with which this controller's network reproduces the nominal ``model``'s
    free-space inverse dynamics tau = M Qdd_d + C Qd_d - tau_g along the desired trajectory
    (rows [Q_d, Qd_d, Qdd_d]); the norm is floored at 1 % of the joint's effort limit (N m),
    for joints that need almost nothing.  The switching delta-modification assumes
    such a bound on the ideal weights: the leak stays off while the weights stay within it."""
    X = np.asarray(desired_samples, float)
    n = X.shape[1] // 3
    if len(X) > max_samples:
        X = X[np.linspace(0, len(X) - 1, max_samples).astype(int)]
    floors = np.repeat(np.asarray(config.min_half_range, float), n)
    full = np.asarray(desired_samples, float)
    net = RBFNetwork.from_samples(
        full,
        config.n_centres,
        config.width_factor,
        config.min_width,
        floors,
        config.bias_node,
        config.placement_samples,
    )
    ctx = model.CreateDefaultContext()
    tau = np.empty((len(X), n))
    from pydrake.multibody.tree import MultibodyForces

    forces = MultibodyForces(model)
    for i, row in enumerate(X):
        model.SetPositionsAndVelocities(ctx, np.concatenate([row[:n], row[n : 2 * n]]))
        model.CalcForceElementsContribution(ctx, forces)
        tau[i] = model.CalcInverseDynamics(ctx, row[2 * n :], forces)
    Phi = net.phi_batch(X)  # the network's input (q, Qd_d, Qdd_d), q ~ Q_d
    W, *_ = np.linalg.lstsq(Phi, tau, rcond=1e-6)
    floor = 0.01 * np.asarray(config.effort_limits, float)
    return list(config.w_bar_ratio * np.maximum(np.linalg.norm(W, axis=0), floor))
