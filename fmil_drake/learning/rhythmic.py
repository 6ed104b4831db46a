"""Rhythmic (periodic) dynamic movement primitives, for continuous wiping (issue 15, beyond
the paper, which learns discrete strokes only).

The periodic form of Ijspeert et al. (Neural Computation 25, 2013, Sec. 2.1.2)::

    phi' = Omega
    z'   = Omega * (alpha * (beta * (g - y) - z) + r * f(phi))
    y'   = Omega * z

with ``f(phi) = sum_i psi_i(phi) w_i / sum_i psi_i(phi)`` and von Mises bases
``psi_i = exp(h (cos(phi - c_i) - 1))`` spread over one period.  One period of a
demonstration gives ``Omega`` (its frequency), ``g`` (its mean: the centre of the motion) and
the weights, by locally weighted regression on the target
``f* = y'' / Omega^2 - alpha * (beta * (g - y) - y' / Omega)`` (``r = 1``).  At run time the
three modulation parameters change the motion without relearning:

* the **amplitude** ``r``: the system is linear in ``f``, so in steady state ``y - g`` scales
  by ``r`` exactly;
* the **frequency** ``Omega``: the same cycle, faster or slower (the phase advances at
  ``Omega``);
* the **centre** ``g``: the cycle moves there, after a transient set by ``alpha``, ``beta``.

:class:`RhythmicDMP` integrates with :meth:`~RhythmicDMP.step` (one period of the controller,
the modulation given per step: what ``fmil_drake.systems.rhythmic_generator`` does inside the
diagram) or :meth:`~RhythmicDMP.rollout` (arrays).  Pure numpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RhythmicConfig", "RhythmicDMP", "RhythmicState"]


@dataclass
class RhythmicConfig:
    #: Number of von Mises basis functions over one period.
    n_basis: int = 50
    #: The bases' concentration ``h = width * n_basis^2 / (2 pi)^2`` (larger: narrower; 2.5
    #: makes neighbouring bases cross at about 0.7 of their peak).
    width: float = 2.5
    alpha: float = 25.0
    beta: float = 6.25
    #: Integration substeps per step (semi-implicit Euler on z, then y).
    substeps: int = 4


@dataclass
class RhythmicState:
    """Phase (rad), position and scaled velocity ``z`` (n,) of a rhythmic DMP."""
    phase: float
    y: np.ndarray
    z: np.ndarray


class RhythmicDMP:
    """A periodic DMP over ``n_dims`` coordinates sharing one phase."""

    def __init__(self, n_dims: int, config: RhythmicConfig | None = None):
        self.n_dims = int(n_dims)
        self.config = config or RhythmicConfig()
        n = self.config.n_basis
        self.centres = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        self.h = self.config.width * n * n / (2.0 * np.pi) ** 2
        self.weights = np.zeros((n, self.n_dims))
        self.omega = 2.0 * np.pi
        self.centre = np.zeros(self.n_dims)

    def _basis(self, phi: np.ndarray) -> np.ndarray:
        psi = np.exp(self.h * (np.cos(np.asarray(phi, float)[..., None] - self.centres) - 1.0))
        return psi / psi.sum(axis=-1, keepdims=True)

    def forcing(self, phi) -> np.ndarray:
        """``f(phi)`` (..., n_dims), amplitude 1."""
        return self._basis(phi) @ self.weights

    def fit(self, t: np.ndarray, y: np.ndarray) -> "RhythmicDMP":
        """Learn from one period: ``t`` (T,) uniformly sampled over exactly one period
        (``y`` at ``t[-1] + dt`` would equal ``y[0]``), ``y`` (T, n_dims).  Sets the frequency,
        the centre and the weights; returns self."""
        t = np.asarray(t, float)
        y = np.asarray(y, float).reshape(len(t), -1)
        if y.shape[1] != self.n_dims:
            raise ValueError(f"RhythmicDMP.fit: expected {self.n_dims} columns, got "
                             f"{y.shape[1]}")
        dt = float(np.mean(np.diff(t)))
        period = dt * len(t)
        self.omega = 2.0 * np.pi / period
        self.centre = y.mean(axis=0)
        # Periodic central differences: the period wraps around.
        yd = (np.roll(y, -1, 0) - np.roll(y, 1, 0)) / (2.0 * dt)
        ydd = (np.roll(y, -1, 0) - 2.0 * y + np.roll(y, 1, 0)) / dt ** 2
        c = self.config
        target = ydd / self.omega ** 2 - c.alpha * (c.beta * (self.centre - y) - yd / self.omega)
        phi = self.omega * (t - t[0])
        psi = np.exp(self.h * (np.cos(phi[:, None] - self.centres) - 1.0))     # (T, n)
        # Locally weighted regression on a constant per basis (f is a normalized mixture).
        self.weights = (psi.T @ target) / psi.sum(axis=0)[:, None]
        self._start = (float(phi[0]), y[0].copy(), yd[0] / self.omega)
        return self

    def start_state(self) -> RhythmicState:
        """The state at the start of the learned period (on the cycle: no transient)."""
        phi, y, z = self._start
        return RhythmicState(phi, y.copy(), z.copy())

    def step(self, s: RhythmicState, dt: float, omega: float | None = None,
             amplitude: float = 1.0, centre: np.ndarray | None = None
             ) -> tuple[RhythmicState, np.ndarray, np.ndarray]:
        """Advance ``s`` by ``dt`` with the given modulation (defaults: as learned); returns
        the new state, the velocity ``y'`` and the acceleration ``y''`` at its end."""
        c = self.config
        om = self.omega if omega is None else float(omega)
        g = self.centre if centre is None else np.asarray(centre, float)
        h = dt / c.substeps
        phi, y, z = s.phase, s.y.copy(), s.z.copy()
        for _ in range(c.substeps):
            zd = om * (c.alpha * (c.beta * (g - y) - z) + amplitude * self.forcing(phi))
            z = z + h * zd
            y = y + h * om * z
            phi = phi + h * om
        zd = om * (c.alpha * (c.beta * (g - y) - z) + amplitude * self.forcing(phi))
        return RhythmicState(float(np.mod(phi, 2.0 * np.pi)), y, z), om * z, om * zd

    def rollout(self, t: np.ndarray, omega=None, amplitude=1.0, centre=None,
                state: RhythmicState | None = None) -> np.ndarray:
        """Positions (T, n_dims) at ``t`` (uniform) from ``state`` (default: the learned
        start); ``omega``, ``amplitude``, ``centre`` may be scalars/vectors or per-sample
        arrays (a run-time change)."""
        t = np.asarray(t, float)
        s = state or self.start_state()
        T = len(t)
        om = np.broadcast_to(self.omega if omega is None else np.asarray(omega, float), (T,))
        r = np.broadcast_to(np.asarray(amplitude, float), (T,))
        g = np.broadcast_to(self.centre if centre is None else np.asarray(centre, float),
                            (T, self.n_dims))
        out = np.empty((T, self.n_dims))
        out[0] = s.y
        for k in range(1, T):
            s, _, _ = self.step(s, t[k] - t[k - 1], om[k - 1], r[k - 1], g[k - 1])
            out[k] = s.y
        return out
