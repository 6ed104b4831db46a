"""The contact loop's model, and the force layer's settings derived from it.

The force layer closes a loop through the world: its offset moves the tool into the surface
(stiffness k, identified by the press test), the momentum observer and the Kalman filter see
the force after the measurement's age, and the layer integrates the error.  Per control
period T, with the layer's output one period ahead and the measurement ``d`` periods old:

    L(z) = K_f k T / (z - 1) * z^-(d + 1) * O(z) * F(z)

where O is the observer's first-order pole (its trapezoidal rate, as the Kalman filter
models it) and F the steady-state Kalman filter from the observer's output to the estimate.
The joint controller is taken as exact (its tracking error is well under the contact's
compression); the margin covers it.

From that model, nothing tuned per scenario:

- the admittance gain K_f is the largest that keeps ``phase_margin_deg`` of phase margin
  (:func:`admittance_gain`): one rule for a pen (5e4 N/m) and a sponge (3e3 N/m);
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

    def open_loop(self, w: np.ndarray, gain: float, stiffness: float) -> np.ndarray:
        """L(e^{jwT}) for the admittance ``gain`` (m/(N s)) and contact ``stiffness``."""
        return gain * stiffness * self._shape(np.asarray(w, float))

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


def phase_margin_deg(loop: ContactLoop, gain: float, stiffness: float) -> float:
    """Phase margin (deg) of the contact loop at its first gain crossover, the phase
    unwrapped from the integrator's -90 deg at low frequency (-180: no crossover below the
    Nyquist frequency, the gain is too high for any margin)."""
    T = loop.period_s
    w = np.geomspace(1e-2, np.pi / T * 0.999, 1500)
    L = loop.open_loop(w, gain, stiffness)
    below = np.flatnonzero(np.abs(L) < 1.0)
    if not below.size:
        return -180.0
    phase = np.degrees(np.unwrap(np.angle(L)))
    return float(phase[below[0]] + 180.0)


def admittance_gain(loop: ContactLoop, stiffness: float, margin_deg: float) -> float:
    """The admittance gain K_f (m/(N s)) that leaves the contact loop ``margin_deg`` of
    phase margin with contact stiffness ``stiffness`` (N/m): bisection on log K_f (the
    margin falls as the gain rises)."""
    if not stiffness > 0:
        raise ValueError(
            f"admittance_gain: the contact stiffness must be positive, got {stiffness!r}"
        )
    lo, hi = 1e-9, 1.0
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        if phase_margin_deg(loop, mid, stiffness) > margin_deg:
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
