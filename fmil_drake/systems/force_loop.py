"""The contact loop's model, and the force layer's settings derived from it.

The force layer closes a loop through the world: its offset moves the tool into the surface
(stiffness k, identified by the press test), the momentum observer and the Kalman filter see
the force after the measurement's age, and the layer integrates the error.  Per control
period T, with the layer's output one period ahead and the measurement ``d`` periods old:

    L(z) = K_f T / (z - 1) * (k + c (1 - z^-1) / T) * z^-(d + 1) * O(z) * F(z)

where O is the observer's first-order pole (its trapezoidal rate, as the Kalman filter
models it) and F the steady-state Kalman filter from the observer's output to the estimate.
The contact is a spring k with a damper c: a lossy tool's force grows with the speed it is
pressed at (Hunt and Crossley's law, c = d F: proportional to the force), so past k / c the
loop's gain stops falling with the frequency (K_f c), and only the estimate's filters bring it
under 1: a soft pad pressed hard (c large) chatters where a pen (c K_f small) does not.
The joint controller is taken as exact (its tracking error is well under the contact's
compression); the margin covers it.

From that model, nothing tuned per scenario:

- the admittance gain K_f is the largest that keeps ``phase_margin_deg`` of phase margin
  at every gain crossover (:func:`admittance_gain`), with the contact's stiffness and damping
  at the force goal: one rule for a pen (5e4 N/m) and a sponge (3e3 N/m, stiffening and
  damped in proportion to the force);
- the search speed is the fastest whose touch-down overshoots the contact threshold by at
  most the allowed force, given how long the estimate takes to show a contact
  (:func:`detection_delay_s`, :func:`search_speed`);
- the standoff covers the stated uncertainty of the surface at the start point
  (:func:`standoff`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .force_kalman_filter import KalmanConfig, filter_matrices


@dataclass(frozen=True)
class ContactLoop:
    """What the force loop is made of (all known to the robot: its rate, its latency, its
    own filter; the stiffness from the press test)."""

    #: Control period T (s).
    period_s: float
    #: Measurement age (s): how old the state and torque are when the layer reads them.
    measurement_age_s: float
    #: The Kalman filter's settings (the observer's lag model among them).
    kalman: KalmanConfig
    #: The observer's rate (1/s), whose pole the loop passes through.
    observer_rate: float

    @property
    def delay_periods(self) -> int:
        """Pure delay in periods: the measurement's age plus the layer's one period ahead."""
        return int(round(self.measurement_age_s / self.period_s)) + 1

    def estimator(self):
        """A stepper ``step(f) -> estimate``: each call is one period, ``f`` the true force
        then, the result the estimate the layer reads then (delay, observer pole, Kalman
        filter), with its state kept between calls."""
        T = self.period_s
        kT = self.observer_rate * T
        a = (1.0 - kT / 2.0) / (1.0 + kT / 2.0)
        Af, Bf = filter_matrices(T, self.kalman, 1)
        b = Bf[:, 0]
        pipe = [0.0] * self.delay_periods
        state = {"x": np.zeros(len(Af)), "z": 0.0}

        def step(f: float) -> float:
            pipe.append(float(f))
            delayed = pipe.pop(0)
            state["z"] = a * state["z"] + (1.0 - a) * delayed
            state["x"] = Af @ state["x"] + b * state["z"]
            return float(state["x"][0])

        return step

    def estimate_response(self, force: np.ndarray) -> np.ndarray:
        """The estimate the layer reads, per period, for a true force sequence ``force``
        (one sample per period)."""
        step = self.estimator()
        return np.array([step(f) for f in np.asarray(force, float)])

    def open_loop(
        self, w: np.ndarray, gain: float, stiffness: float, damping: float = 0.0
    ) -> np.ndarray:
        """L(e^{jwT}) for the admittance ``gain`` (m/(N s)), the contact ``stiffness`` (N/m)
        and its ``damping`` (N s/m)."""
        w = np.asarray(w, float)
        z = np.exp(1j * w * self.period_s)
        contact = stiffness + damping * (1.0 - 1.0 / z) / self.period_s
        return gain * contact * self._shape(w)

    def _shape(self, w: np.ndarray) -> np.ndarray:
        """L / (K_f k) on the frequencies ``w`` (rad/s), vectorized over them."""
        T = self.period_s
        kT = self.observer_rate * T
        a = (1.0 - kT / 2.0) / (1.0 + kT / 2.0)
        Af, Bf = filter_matrices(T, self.kalman, 1)
        m = len(Af)
        z = np.exp(1j * w * T)
        filt = np.linalg.solve(
            z[:, None, None] * np.eye(m) - Af, (Bf[:, 0][None, :] * z[:, None])[..., None]
        )[:, 0, 0]
        return T / (z - 1.0) * z ** (-self.delay_periods) * (1.0 - a) / (z - a) * filt


def _frequencies(loop: ContactLoop) -> np.ndarray:
    return np.geomspace(1e-2, np.pi / loop.period_s * 0.999, 1500)


def _margins(L: np.ndarray) -> tuple[float, float]:
    """(phase margin (deg), gain margin) of the open loop ``L`` on :func:`_frequencies`."""
    under = np.abs(L) < 1.0
    phase = np.degrees(np.unwrap(np.angle(L)))
    if not under[-1]:
        pm = -180.0
    else:
        cross = np.flatnonzero(under & ~np.concatenate([[False], under[:-1]]))
        pm = float(np.min(phase[cross]) + 180.0)
    turns = np.floor((phase + 180.0) / 360.0)
    at = np.flatnonzero(np.diff(turns) != 0) + 1
    gm = float(1.0 / np.abs(L[at]).max()) if at.size else float("inf")
    return pm, gm


def phase_margin_deg(
    loop: ContactLoop, gain: float, stiffness: float, damping: float = 0.0
) -> float:
    """Phase margin (deg) of the contact loop: the least over its gain crossovers (where
    |L| falls through 1; with damping it may rise again), the phase unwrapped from the
    integrator's -90 deg at low frequency (-180: |L| is not under 1 at the Nyquist
    frequency, the gain is too high for any margin)."""
    return _margins(loop.open_loop(_frequencies(loop), gain, stiffness, damping))[0]


def gain_margin(loop: ContactLoop, gain: float, stiffness: float, damping: float = 0.0) -> float:
    """Gain margin of the contact loop: the least 1 / |L| where its phase passes through
    -180 deg (modulo 360; inf where it never does below the Nyquist frequency)."""
    return _margins(loop.open_loop(_frequencies(loop), gain, stiffness, damping))[1]


def crossover_rad_s(
    loop: ContactLoop, gain: float, stiffness: float, damping: float = 0.0
) -> float:
    """The contact loop's first gain crossover (rad/s): its bandwidth."""
    w = _frequencies(loop)
    under = np.flatnonzero(np.abs(loop.open_loop(w, gain, stiffness, damping)) < 1.0)
    return float(w[under[0]]) if under.size else float(w[-1])


def admittance_gain(
    loop: ContactLoop,
    stiffness: float,
    margin_deg: float,
    damping: float = 0.0,
    min_gain_margin: float = 1.0,
) -> float:
    """The admittance gain K_f (m/(N s)) that leaves the contact loop ``margin_deg`` of
    phase margin and at least ``min_gain_margin`` of gain margin with contact stiffness
    ``stiffness`` (N/m) and damping ``damping`` (N s/m): bisection on log K_f (the margins
    fall as the gain rises).  The gain margin matters with damping: there |L| stays near
    K_f c over a wide band, and a loop with 60 deg at its crossover may still ring where its
    phase passes -180 deg with |L| just under 1."""
    if not stiffness > 0:
        raise ValueError(
            f"admittance_gain: the contact stiffness must be positive, got {stiffness!r}"
        )
    if not damping >= 0:
        raise ValueError(f"admittance_gain: the damping must be >= 0, got {damping!r}")
    unit = loop.open_loop(_frequencies(loop), 1.0, stiffness, damping)  # (L is K_f times it)
    lo, hi = 1e-9, 1.0
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        pm, gm = _margins(mid * unit)
        if pm > margin_deg and gm > min_gain_margin:
            lo = mid
        else:
            hi = mid
    return float(lo)


def detection_delay_s(loop: ContactLoop, threshold_N: float, force_rate_N_s: float) -> float:
    """From the moment the true force crosses ``threshold_N`` on a ramp of
    ``force_rate_N_s``, how long until the estimate does, plus the one period before the
    layer's reaction reaches the reference (s)."""
    T = loop.period_s
    n = int(np.ceil(2.0 / T))
    t = np.arange(n) * T
    force = force_rate_N_s * t
    est = loop.estimate_response(force)
    cross = threshold_N / force_rate_N_s
    seen = np.flatnonzero(est >= threshold_N)
    if not seen.size:
        return 2.0
    return float(max(t[seen[0]] - cross, 0.0) + T)


def search_speed(
    loop: ContactLoop, stiffness: float, threshold_N: float, overshoot_N: float, max_speed: float
) -> float:
    """The fastest approach (m/s, at most ``max_speed``) whose touch-down overshoots the
    contact threshold by at most ``overshoot_N``: k v t_detect = overshoot, solved by fixed
    point (the detection delay depends a little on the ramp's slope)."""
    v = max_speed
    for _ in range(6):
        delay = detection_delay_s(loop, threshold_N, stiffness * v)
        v = min(overshoot_N / (stiffness * delay), max_speed)
    return float(v)


def standoff(
    offset_uncertainty_m: float, tilt_uncertainty_deg: float, lever_m: float, margin_m: float
) -> float:
    """The start's height above the assumed surface (m) that clears every surface within
    the stated uncertainty at the start point: the offset's, the tilt's over the start
    point's distance ``lever_m`` from the surface's pivot (its centre), and a margin."""
    return float(
        offset_uncertainty_m + lever_m * np.tan(np.radians(tilt_uncertainty_deg)) + margin_m
    )
