"""Kalman filter on the sensorless Cartesian tip force (paper Sec. 2.1, Eq. 10).

The paper writes the filter output as F_e = H(t) lambda(t) with "Wiener filter coefficients"
and a "virtual regressor" but gives neither a state model nor noise levels.  Our reading
(docs/DESIGN.md, "Kalman filter"): each Cartesian axis is an independent **constant-rate**
(white-jerk) model, state [F, Fdot]:

    x_{k+1} = A x_k + w_k,   A = [[1, dt], [0, 1]],
    w ~ N(0, q [[dt^3/3, dt^2/2], [dt^2/2, dt]]),      z_k = [1, 0] x_k + v_k,  v ~ N(0, R).

So H = [1, 0] is the regressor and lambda = [F, Fdot] the coefficients.  A constant-rate model
follows the ramps of a pressing force with zero steady-state lag, where a random-walk model lags
by Fdot / (bandwidth).  The noise levels come from configuration; the gain is the steady-state
Kalman gain (solved once at build time with scipy's discrete algebraic Riccati solver, and
cross-checked against Drake's ``DiscreteTimeSteadyStateKalmanFilter`` in the tests); the filter
itself is then a Drake discrete ``LinearSystem``, a few microseconds per step in C++.  The filter's
lag on a sinusoid is reported by
:func:`filter_lag_s`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem


@dataclass
class KalmanConfig:
    #: Measurement noise standard deviation of the observer's tip force (N).  Under a real
    #: sensing profile (``sensing.profile`` e-series or cb3) it is derived from the profile's
    #: current and velocity noise instead (:func:`fmil_drake.world.sensing.kalman_config`), unless
    #: ``derive_from_sensing`` is false.
    measurement_std_N: float = 0.4
    #: Spectral density of the force jerk (N^2 / s^5): how fast the true force may change.
    jerk_psd: float = 1.0e3
    #: Under a real sensing profile: derive ``measurement_std_N`` and model the observer's
    #: first-order lag (``observer_lag_rate``) from the profile and the observer.
    derive_from_sensing: bool = True
    #: The observer's rate k (1/s): the filter's measurement is then a first-order lag of the
    #: force, z+ = a z + (1 - a) F with a = (1 - k T / 2) / (1 + k T / 2) (the observer's own
    #: trapezoidal pole), so the filter undoes the lag instead of adding its own to it.  Null:
    #: no lag model (the measurement is the force).
    observer_lag_rate: float | None = None


def constant_rate_model(dt: float, jerk_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, Q) of one axis of the white-jerk constant-rate model."""
    A = np.array([[1.0, dt], [0.0, 1.0]])
    Q = jerk_psd * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    return A, Q


def axis_model(dt: float, config: KalmanConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, Q, H) of one axis: [F, Fdot], or [F, Fdot, z] with the observer's lag."""
    A, Q = constant_rate_model(dt, config.jerk_psd)
    if config.observer_lag_rate is None:
        return A, Q, np.array([[1.0, 0.0]])
    kT = config.observer_lag_rate * dt
    a = (1.0 - kT / 2.0) / (1.0 + kT / 2.0)
    A3 = np.zeros((3, 3))
    A3[:2, :2] = A
    A3[2, 0], A3[2, 2] = 1.0 - a, a
    Q3 = np.zeros((3, 3))
    Q3[:2, :2] = Q
    Q3[2, 2] = 1e-9 * Q[0, 0]  # (the lag is exact; a floor for the Riccati solver)
    return A3, Q3, np.array([[0.0, 0.0, 1.0]])


def steady_state_gain(dt: float, config: KalmanConfig) -> np.ndarray:
    """Steady-state Kalman gain L of the predict-then-correct filter of one axis."""
    A, Q, H = axis_model(dt, config)
    R = np.array([[config.measurement_std_N**2]])
    # Prior covariance P solves the filtering Riccati equation (dual of control).
    P = scipy.linalg.solve_discrete_are(A.T, H.T, Q, R)
    return (P @ H.T @ np.linalg.inv(H @ P @ H.T + R)).ravel()


def filtered_noise_std(dt: float, config: KalmanConfig) -> float:
    """Standard deviation (N, per axis) of the filtered force where the measurement is white
    noise of ``config.measurement_std_N`` (the force itself constant): the steady state of
    x+ = A_f x + B_f z, the discrete Lyapunov equation X = A_f X A_f^T + B_f R B_f^T."""
    Af, Bf = filter_matrices(dt, config, 1)
    X = scipy.linalg.solve_discrete_lyapunov(Af, config.measurement_std_N**2 * (Bf @ Bf.T))
    return float(np.sqrt(X[0, 0]))


def filter_lag_s(dt: float, config: KalmanConfig, frequency_hz: float) -> float:
    """Group delay (s) of the steady-state filter (force output) at ``frequency_hz``, from
    its own input (the observer's output)."""
    A, _, H = axis_model(dt, config)
    L = steady_state_gain(dt, config).reshape(-1, 1)
    m = len(A)
    Af = (np.eye(m) - L @ H) @ A
    e0 = np.zeros((1, m))
    e0[0, 0] = 1.0

    def phase(w: float) -> float:
        z = np.exp(1j * w * dt)
        return np.angle((e0 @ np.linalg.solve(z * np.eye(m) - Af, L * z))[0, 0])

    w = 2 * np.pi * frequency_hz
    dw = 1e-3 * w
    return -(phase(w + dw) - phase(w - dw)) / (2 * dw)


def filter_matrices(
    dt: float, config: KalmanConfig, size: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """(A_f, B_f) of the steady-state filter x+ = A_f x + B_f z for ``size`` axes.

    State layout [F (size), Fdot (size)] (and [z (size)] with the lag model); predict with A,
    correct with the gain L: x+ = (I - L H) A x + L z.
    """
    A1, _, H1 = axis_model(dt, config)
    L1 = steady_state_gain(dt, config).reshape(-1, 1)
    Af1 = (np.eye(len(A1)) - L1 @ H1) @ A1
    eye = np.eye(size)
    return np.kron(Af1, eye), np.kron(L1, eye)


class ForceKalmanFilter(Diagram):
    """Steady-state Kalman filter of a 3-D force, one constant-rate model per axis.

    Built from Drake's own discrete ``LinearSystem`` (the steady-state filter is linear and
    time-invariant, so it runs in C++: no Python per step) and a ``Demultiplexer``.
    Input ``measurement`` (3).  Outputs ``force`` (3, filtered) and ``force_rate`` (3).
    The state starts at zero (no force), as the pen does in every diagram of this project.
    """

    def __init__(self, config: KalmanConfig, time_step: float, size: int = 3, tare_s: float = 0.0):
        super().__init__()
        Af, Bf = filter_matrices(time_step, config, size)
        builder = DiagramBuilder()
        states = len(Af)
        self.linear_system = builder.AddNamedSystem(
            "kalman_linear_system",
            LinearSystem(
                Af, Bf, np.eye(states)[: 2 * size], np.zeros((2 * size, size)), time_step
            ),
        )
        split = builder.AddNamedSystem("split", Demultiplexer([size, size]))
        builder.Connect(self.linear_system.get_output_port(), split.get_input_port())
        builder.ExportInput(self.linear_system.get_input_port(), "measurement")
        force = split.get_output_port(0)
        if tare_s > 0:
            force = _add_tare(builder, force, size, time_step, tare_s)
        builder.ExportOutput(force, "force")
        builder.ExportOutput(split.get_output_port(1), "force_rate")
        builder.BuildInto(self)
        self.measurement_input = self.GetInputPort("measurement")
        self.force_output = self.GetOutputPort("force")
        self.force_rate_output = self.GetOutputPort("force_rate")


def _add_tare(builder, force, size: int, time_step: float, tare_s: float):
    """Zero the estimate at ``tare_s`` (as a user zeroes a force sensor in free space, URScript's
    ``zero_ftsensor()``): the mean of the filtered force over the samples before ``tare_s``
    (equal weights: a discrete ``LinearSystem`` accumulating u T / tare_s) sampled once at
    ``tare_s`` (a ``ZeroOrderHold`` whose only sample falls there) and subtracted from then on.
    Drake primitives only.  Equal weights are the least-variance mean of the window; the
    first-order mean it replaces (time constant tare_s / 3) weighted the last 0.17 s, and
    under CB3 (0.5 N of estimate noise) it read +0.80 and +0.74 N (seeds 0 and 1)
    where the untared estimate averaged 0.3 N over the search's first second."""
    from pydrake.systems.primitives import Adder, Gain, ZeroOrderHold

    mean = builder.AddNamedSystem(
        "tare_mean",
        LinearSystem(
            np.eye(size),
            (time_step / tare_s) * np.eye(size),
            np.eye(size),
            np.zeros((size, size)),
            time_step,
        ),
    )
    hold = builder.AddNamedSystem("tare_sample", ZeroOrderHold(1.0e9, size, offset_sec=tare_s))
    negate = builder.AddNamedSystem("tare_negate", Gain(-1.0, size))
    total = builder.AddNamedSystem("tared_force", Adder(2, size))
    builder.Connect(force, mean.get_input_port())
    builder.Connect(mean.get_output_port(), hold.get_input_port())
    builder.Connect(hold.get_output_port(), negate.get_input_port())
    builder.Connect(force, total.get_input_port(0))
    builder.Connect(negate.get_output_port(), total.get_input_port(1))
    return total.get_output_port()
