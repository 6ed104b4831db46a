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

from .dmp import linear_rollout

__all__ = [
    "PeriodicPart",
    "RhythmicConfig",
    "RhythmicDMP",
    "RhythmicState",
    "fade_envelope",
    "loop_turns",
    "periodic_part",
    "shared_phases",
]


@dataclass(frozen=True)
class RhythmicConfig:
    """A rhythmic DMP's settings; as ``skill.rhythm`` of a scenario, also whether the skill
    has one (:class:`~fmil_drake.learning.skill.ForceMotionSkill`: a discrete carrier plus a
    learned loop)."""

    #: The skill splits each demonstration into a slow carrier (the discrete DMPs, motion and
    #: force) and a periodic loop around it (this rhythmic DMP): for wiping in circles.
    enabled: bool = False
    #: Number of von Mises basis functions over one period.
    n_basis: int = 50
    #: The bases' concentration ``h = width * n_basis^2 / (2 pi)^2`` (larger: narrower; 2.5
    #: makes neighbouring bases cross at about 0.7 of their peak).
    width: float = 2.5
    alpha: float = 25.0
    beta: float = 6.25
    #: Learning the loop from demonstrations: phase bins one period is averaged on, and the
    #: range its period is searched in (s).
    phase_bins: int = 200
    min_period_s: float = 0.2
    max_period_s: float = 10.0
    #: The loop fades in over this many periods at the start of a generated motion and out
    #: at its end (the tool starts and ends where the carrier does).
    fade_periods: float = 1.0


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

    def fit(self, t: np.ndarray, y: np.ndarray) -> RhythmicDMP:
        """Learn from one period: ``t`` (T,) uniformly sampled over exactly one period
        (``y`` at ``t[-1] + dt`` would equal ``y[0]``), ``y`` (T, n_dims).  Sets the frequency,
        the centre and the weights; returns self."""
        t = np.asarray(t, float)
        y = np.asarray(y, float).reshape(len(t), -1)
        if y.shape[1] != self.n_dims:
            raise ValueError(f"RhythmicDMP.fit: expected {self.n_dims} columns, got {y.shape[1]}")
        dt = float(np.mean(np.diff(t)))
        period = dt * len(t)
        self.omega = 2.0 * np.pi / period
        self.centre = y.mean(axis=0)
        # Periodic central differences: the period wraps around.
        yd = (np.roll(y, -1, 0) - np.roll(y, 1, 0)) / (2.0 * dt)
        ydd = (np.roll(y, -1, 0) - 2.0 * y + np.roll(y, 1, 0)) / dt**2
        c = self.config
        target = ydd / self.omega**2 - c.alpha * (c.beta * (self.centre - y) - yd / self.omega)
        phi = self.omega * (t - t[0])
        psi = np.exp(self.h * (np.cos(phi[:, None] - self.centres) - 1.0))  # (T, n)
        # Locally weighted regression on a constant per basis (f is a normalized mixture).
        self.weights = (psi.T @ target) / psi.sum(axis=0)[:, None]
        self._start = (float(phi[0]), y[0].copy(), yd[0] / self.omega)
        return self

    def fit_cycles(
        self,
        phases: list[np.ndarray],
        loops: list[np.ndarray],
        period_s: float,
        bins: int | None = None,
    ) -> RhythmicDMP:
        """Learn from many cycles: ``loops[k]`` (T_k, n_dims) at the phases ``phases[k]``
        (T_k,) rad (any number of turns, any speed): averaged per phase bin into one period
        of ``period_s``, then :meth:`fit`.  Returns self."""
        bins = int(bins or self.config.phase_bins)
        k = np.concatenate(
            [np.floor(np.mod(p, 2 * np.pi) / (2 * np.pi) * bins).astype(int) for p in phases]
        ).clip(0, bins - 1)
        y = np.concatenate(
            [np.asarray(v, float).reshape(len(p), -1) for p, v in zip(phases, loops)]
        )
        count = np.bincount(k, minlength=bins).astype(float)
        mean = np.column_stack([np.bincount(k, y[:, j], bins) for j in range(y.shape[1])])
        have = count > 0
        if have.sum() < 4:
            raise ValueError("RhythmicDMP.fit_cycles: fewer than 4 phase bins hold samples")
        mean[have] /= count[have, None]
        if not have.all():  # a bin no sample fell in: periodic interpolation
            c = np.arange(bins)
            for j in range(y.shape[1]):
                mean[~have, j] = np.interp(c[~have], c[have], mean[have, j], period=bins)
        return self.fit(np.arange(bins) * float(period_s) / bins, mean)

    def rest_state(self, centre: np.ndarray | None = None) -> RhythmicState:
        """At rest at the centre, phase 0: where a loop faded in from amplitude 0 starts."""
        g = self.centre if centre is None else np.asarray(centre, float)
        return RhythmicState(0.0, g.copy(), np.zeros(self.n_dims))

    def start_state(self) -> RhythmicState:
        """The state at the start of the learned period (on the cycle: no transient)."""
        phi, y, z = self._start
        return RhythmicState(phi, y.copy(), z.copy())

    def step(
        self,
        s: RhythmicState,
        dt: float,
        omega: float | None = None,
        amplitude: float = 1.0,
        centre: np.ndarray | None = None,
    ) -> tuple[RhythmicState, np.ndarray, np.ndarray]:
        """Advance ``s`` by ``dt`` with the given modulation (defaults: as learned), held over
        the step; returns the new state, the velocity ``y'`` and the acceleration ``y''`` at
        its end (the same exact step as :meth:`rollout_full`)."""
        om = self.omega if omega is None else float(omega)
        g = self.centre if centre is None else np.asarray(centre, float)
        c = self.config
        phi = np.array([s.phase, s.phase + om * dt])
        y, yp, ypp = linear_rollout(
            phi, amplitude * self.forcing(phi), s.y, s.z, g, 1.0, c.alpha, c.beta
        )
        return (
            RhythmicState(float(np.mod(phi[1], 2.0 * np.pi)), y[1], yp[1]),
            om * yp[1],
            om * om * ypp[1],
        )

    def rollout(
        self,
        t: np.ndarray,
        omega=None,
        amplitude=1.0,
        centre=None,
        state: RhythmicState | None = None,
    ) -> np.ndarray:
        """Positions (T, n_dims) at ``t`` (uniform) from ``state`` (default: the learned
        start); ``omega``, ``amplitude``, ``centre`` may be scalars/vectors or per-sample
        arrays (a run-time change)."""
        t = np.asarray(t, float)
        s = state or self.start_state()
        T = len(t)
        om = np.broadcast_to(self.omega if omega is None else np.asarray(omega, float), (T,))
        r = np.broadcast_to(np.asarray(amplitude, float), (T,))
        g = np.broadcast_to(
            self.centre if centre is None else np.asarray(centre, float), (T, self.n_dims)
        )
        return self.rollout_full(t, om, r, g, s)[0]

    def rollout_full(
        self,
        t: np.ndarray,
        omega: np.ndarray,
        amplitude: np.ndarray,
        centre: np.ndarray,
        state: RhythmicState,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (T, n_dims) at ``t`` from ``state`` with
        per-sample modulation (frequency in rad/s, amplitude, centre (T, n_dims)).

        In the phase ``phi`` (``dphi/dt = Omega``) the transformation system is time
        invariant whatever the frequency does (``dy/dphi = z``, ``dz/dphi = alpha (beta (g -
        y) - z) + r f(phi)``), so it is integrated exactly there (``linear_rollout``, the
        amplitude and centre held first-order between samples) on a uniform phase grid as
        fine as the finest time step's, and read back at the samples' phases.  At a constant
        frequency that grid is the samples' own (no interpolation)."""
        c = self.config
        t = np.asarray(t, float)
        om = np.asarray(omega, float)
        amp = np.asarray(amplitude, float)
        g = np.asarray(centre, float)
        if not np.all(om > 0.0):
            raise ValueError("RhythmicDMP: the frequency must be positive")
        phi = state.phase + np.concatenate(
            [[0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) * np.diff(t))]
        )
        constant = bool(np.all(om == om[0]))
        if constant:
            grid = phi
        else:
            step = float(np.min(np.diff(phi)))
            grid = np.linspace(
                phi[0], phi[-1], max(len(t), int(np.ceil((phi[-1] - phi[0]) / step)) + 1)
            )

        def on_grid(v):
            v = np.asarray(v, float)
            if constant:
                return v
            return (
                np.interp(grid, phi, v)
                if v.ndim == 1
                else np.column_stack([np.interp(grid, phi, v[:, j]) for j in range(v.shape[1])])
            )

        # A moving centre is the constant one plus its offset through alpha * beta.
        F = on_grid(amp)[:, None] * self.forcing(grid) + c.alpha * c.beta * on_grid(g - g[0])
        y, yp, ypp = linear_rollout(
            grid, F, state.y.astype(float), state.z.astype(float), g[0], 1.0, c.alpha, c.beta
        )
        if not constant:
            y, yp, ypp = (
                np.column_stack([np.interp(phi, grid, a[:, j]) for j in range(a.shape[1])])
                for a in (y, yp, ypp)
            )
        # Back to time: y' = Omega dy/dphi, y'' = Omega^2 d2y/dphi2 + Omega' dy/dphi.
        om_dot = np.gradient(om, t) if len(t) > 1 else np.zeros_like(om)
        return y, om[:, None] * yp, (om**2)[:, None] * ypp + om_dot[:, None] * yp

    @property
    def loop_radius(self) -> float:
        """The learned cycle's largest distance from its centre (amplitude 1), m."""
        t = np.arange(256) * (2.0 * np.pi / self.omega) / 256
        y = self.rollout(t, state=self.start_state())
        return float(np.linalg.norm(y - self.centre, axis=1).max())

    def state_arrays(self) -> dict[str, np.ndarray]:
        """What a skill file keeps of the learned loop."""
        phi, y, z = self._start
        return {
            "weights": self.weights,
            "omega": np.array(self.omega),
            "centre": self.centre,
            "start_phase": np.array(phi),
            "start_y": y,
            "start_z": z,
        }

    @classmethod
    def from_state_arrays(cls, data: dict, config: RhythmicConfig) -> RhythmicDMP:
        w = np.asarray(data["weights"], float)
        dmp = cls(w.shape[1], config)
        if w.shape[0] != config.n_basis:
            raise ValueError(
                f"rhythm weights have {w.shape[0]} rows, the config {config.n_basis} bases"
            )
        dmp.weights = w
        dmp.omega = float(data["omega"])
        dmp.centre = np.asarray(data["centre"], float)
        dmp._start = (
            float(data["start_phase"]),
            np.asarray(data["start_y"], float),
            np.asarray(data["start_z"], float),
        )
        return dmp


def fade_envelope(t: np.ndarray, fade_s: float) -> np.ndarray:
    """(T,) 0 -> 1 over ``fade_s`` from ``t[0]`` and back to 0 over the last ``fade_s``
    (raised cosines; shorter fades where the motion is shorter than two)."""
    t = np.asarray(t, float)
    u = t - t[0]
    fade = min(float(fade_s), 0.5 * float(u[-1]))
    if fade <= 0.0:
        return np.ones_like(t)
    edge = np.clip(np.minimum(u, u[-1] - u) / fade, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * edge)


@dataclass
class PeriodicPart:
    """A demonstration split into a slow carrier and a loop around it
    (:func:`periodic_part`)."""

    period_s: float
    carrier: np.ndarray  # (T, D)
    loop: np.ndarray  # (T, D) position - carrier
    phase: np.ndarray  # (T,) rad, unwrapped, increasing
    steady: np.ndarray  # (T,) bool: in full swing (not fading in or out)


def _period_by_autocorrelation(v: np.ndarray, dt: float, lo: float, hi: float) -> float:
    """The lag (s) of the strongest autocorrelation peak of the velocities ``v`` (T, D)
    between ``lo`` and ``hi`` seconds."""
    v = v - v.mean(axis=0)
    T = len(v)
    n = 1 << int(np.ceil(np.log2(2 * T)))
    F = np.fft.rfft(v, n, axis=0)
    ac = np.fft.irfft((F * F.conj()).real, n, axis=0)[:T].sum(axis=1)
    ac /= np.arange(T, 0, -1)  # unbiased
    k0, k1 = max(1, int(lo / dt)), min(T - 1, int(hi / dt))
    if k1 <= k0 + 2:
        raise ValueError(
            f"a demonstration of {T * dt:.2f} s is too short to find a period "
            f"between {lo} and {hi} s"
        )
    # The first zero crossing of the autocorrelation, then its highest peak after it.
    neg = np.flatnonzero(ac[k0:k1] < 0.0)
    start = k0 + (int(neg[0]) if neg.size else 0)
    return float((start + int(np.argmax(ac[start:k1]))) * dt)


def _moving_average(y: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Mean of ``y`` (T, D) over samples ``i - half[i] .. i + half[i]`` (clipped)."""
    T = len(y)
    c = np.vstack([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0)])
    i = np.arange(T)
    lo = np.clip(i - half, 0, T - 1)
    hi = np.clip(i + half, 0, T - 1) + 1
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def _loop_frame(loops: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, bool]:
    """The loops' principal plane: centre, axes (2, D) scaled to unit spread, and whether
    the loop is round (else flat: a stroke back and forth along the first axis)."""
    y = np.concatenate(loops)
    mean = y.mean(axis=0)
    _, sv, vt = np.linalg.svd(y - mean, full_matrices=False)
    spread = sv / np.sqrt(len(y))
    round_ = len(sv) > 1 and sv[1] > 0.25 * sv[0]
    axes = vt[:2] / np.maximum(spread[:2, None], 1e-12) if len(sv) > 1 else vt[:1] / spread[0]
    return mean, axes, round_


def _loop_phase(
    loop: np.ndarray, period_s: float, dt: float, frame=None
) -> tuple[np.ndarray, np.ndarray]:
    """The loop's phase (T,) rad, unwrapped, and its normalized radius (T,): the angle in the
    loop's principal plane (``frame``, :func:`_loop_frame`; default its own) where the loop
    is round; on the position-velocity portrait of its main axis where it is flat (a stroke
    back and forth).  Increasing, unless a shared frame says the loop turns the other way."""
    mean, axes, round_ = frame if frame is not None else _loop_frame([loop])
    u = (loop - mean) @ axes[0]
    if round_:
        w = (loop - mean) @ axes[1]
    else:
        w = -np.gradient(u, dt) * period_s / (2.0 * np.pi)
    phase = np.unwrap(np.arctan2(w, u))
    if frame is None and phase[-1] < phase[0]:
        phase = -phase
    return phase, np.hypot(u, w)


def loop_turns(loop: np.ndarray, period_s: float, dt: float) -> float:
    """How many turns a loop (T, D), sampled every ``dt``, makes about its centre (its own
    phase, :func:`_loop_phase`)."""
    phase, _ = _loop_phase(np.asarray(loop, float), period_s, dt)
    return float(abs(phase[-1] - phase[0]) / (2.0 * np.pi))


def shared_phases(parts: list[PeriodicPart], times: list[np.ndarray]) -> list[np.ndarray]:
    """The phases of several demonstrations' loops in one frame (their common principal
    plane), so that the same phase is the same place on the loop in each: what averaging
    them needs (each :class:`PeriodicPart`'s own phase has its own origin)."""
    mean, axes, round_ = _loop_frame([p.loop[p.steady] for p in parts])
    out = []
    for p, t in zip(parts, times):
        dt = float(np.mean(np.diff(t)))
        out.append(_loop_phase(p.loop, p.period_s, dt, (mean, axes, round_))[0])
    turning = sum(np.sign(ph[-1] - ph[0]) for ph in out)
    return [ph if turning >= 0 else -ph for ph in out]


def periodic_part(
    t: np.ndarray, y: np.ndarray, config: RhythmicConfig | None = None
) -> PeriodicPart:
    """Split a demonstration ``y`` (T, D) at uniform times ``t`` into a carrier (its mean
    over one loop around each sample) and the loop.

    The period is first the strongest autocorrelation of the velocities
    (``min_period_s``..``max_period_s``); the carrier is then averaged over one turn of the
    loop's own phase around each sample, twice (a person's loops are not all equally
    fast).  ``steady``: the samples a turn and a half or more from either end with the loop
    at least half its median size."""
    c = config or RhythmicConfig()
    t = np.asarray(t, float)
    y = np.asarray(y, float).reshape(len(t), -1)
    dt = float(np.mean(np.diff(t)))
    period = _period_by_autocorrelation(
        np.gradient(y, dt, axis=0), dt, c.min_period_s, min(c.max_period_s, 0.5 * (t[-1] - t[0]))
    )
    half = np.full(len(t), max(1, int(round(0.5 * period / dt))))
    for _ in range(2):
        carrier = _moving_average(y, half)
        phase, radius = _loop_phase(y - carrier, period, dt)
        # One turn around each sample, on the phase just found.
        lo = np.searchsorted(phase, phase - np.pi)
        hi = np.searchsorted(phase, phase + np.pi)
        half = np.maximum(1, ((hi - lo) // 2)).astype(int)
    carrier = _moving_average(y, half)
    loop = y - carrier
    phase, radius = _loop_phase(loop, period, dt)
    turns = (phase[-1] - phase[0]) / (2.0 * np.pi)
    if turns < 3:
        raise ValueError(
            f"the demonstration holds {turns:.1f} turns of a loop; the rhythm "
            "needs at least 3 to learn one"
        )
    # Full swing: the carrier's average over a turn is biased where the loop grows or
    # shrinks (a fade over a turn, half a turn either side of the sample).
    steady = (
        (phase - phase[0] > 3 * np.pi)
        & (phase[-1] - phase > 3 * np.pi)
        & (radius > 0.5 * np.median(radius))
    )
    if steady.sum() < 4:
        raise ValueError("the demonstration's loop is never in full swing")
    # The period: the mean rate of the phase where the loop is in full swing (near its
    # fading ends the angle of a small loop is noise).
    rate = np.polyfit(t[steady], phase[steady], 1)[0]
    return PeriodicPart(float(2.0 * np.pi / rate), carrier, loop, phase, steady)
