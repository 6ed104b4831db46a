"""Kalman filter on the tip force: gain vs Drake's, one update, ramp tracking, noise."""

import numpy as np
import pytest
from pydrake.systems.estimators import DiscreteTimeSteadyStateKalmanFilter

from fmil_drake.systems.force_kalman_filter import (
    ForceKalmanFilter,
    KalmanConfig,
    constant_rate_model,
    filter_lag_s,
    steady_state_gain,
)

DT = 1e-3


def test_gain_matches_drake_steady_state_kalman():
    """Drake returns the predictor gain L_p = A L of x+ = A x + L_p (z - H x)."""
    cfg = KalmanConfig(measurement_std_N=0.3, jerk_psd=500.0)
    A, Q = constant_rate_model(DT, cfg.jerk_psd)
    L_drake = DiscreteTimeSteadyStateKalmanFilter(
        A, np.array([[1.0, 0.0]]), Q, np.array([[cfg.measurement_std_N**2]])
    )
    np.testing.assert_allclose(A @ steady_state_gain(DT, cfg), L_drake.ravel(), rtol=1e-9)


def test_one_update():
    """The Drake system performs exactly one predict + correct step per period."""
    cfg = KalmanConfig()
    kf = ForceKalmanFilter(cfg, DT)
    ctx = kf.CreateDefaultContext()
    sys_ = kf.linear_system
    sub = sys_.GetMyMutableContextFromRoot(ctx)
    sub.SetDiscreteState(np.array([1.0, 2.0, 3.0, 10.0, 0.0, -10.0]))
    z = np.array([1.5, 2.0, 2.0])
    kf.measurement_input.FixValue(ctx, z)
    np.testing.assert_allclose(kf.force_output.Eval(ctx), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(kf.force_rate_output.Eval(ctx), [10.0, 0.0, -10.0])
    new = sys_.EvalUniquePeriodicDiscreteUpdate(sub).get_vector().value()
    L = steady_state_gain(DT, cfg)
    pred = np.array([1.0, 2.0, 3.0]) + DT * np.array([10.0, 0.0, -10.0])
    np.testing.assert_allclose(new[:3], pred + L[0] * (z - pred))
    np.testing.assert_allclose(new[3:], np.array([10.0, 0.0, -10.0]) + L[1] * (z - pred))


def simulate_filter(cfg, z):
    """Run the Drake system (1-D) over measurements z with a Simulator-free step loop."""
    kf = ForceKalmanFilter(cfg, DT, size=1)
    ctx = kf.CreateDefaultContext()
    sub = kf.linear_system.GetMyMutableContextFromRoot(ctx)
    sub.SetDiscreteState(np.array([z[0], 0.0]))
    out = []
    for zk in z:
        kf.measurement_input.FixValue(ctx, [zk])
        sub.SetDiscreteState(
            kf.linear_system.EvalUniquePeriodicDiscreteUpdate(sub).get_vector().value()
        )
        out.append(kf.force_output.Eval(ctx)[0])
    return np.array(out)


def test_ramp_has_no_steady_state_lag_and_noise_is_reduced():
    cfg = KalmanConfig()
    t = np.arange(0, 3.0, DT)
    ramp = 4.0 * t  # 4 N/s, a pressing ramp
    out = simulate_filter(cfg, ramp)
    assert np.abs(out[t > 1.0] - ramp[t > 1.0]).max() < 1e-6
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, cfg.measurement_std_N, len(t))
    filtered = simulate_filter(cfg, 5.0 + noise)
    assert np.std(filtered[t > 1.0] - 5.0) < 0.5 * cfg.measurement_std_N


def test_lag_is_small_at_drawing_frequencies():
    lag_1hz = filter_lag_s(DT, KalmanConfig(), 1.0)
    assert 0.0 < lag_1hz < 0.01


def test_filtered_noise_std_is_the_filters_output_noise():
    """The steady-state std of the filtered force under white measurement noise (Lyapunov)
    matches a long simulation of the filter, with and without the observer-lag model (the
    CB3's 125 Hz and derived 1.29 N among them)."""
    from fmil_drake.systems.force_kalman_filter import filter_matrices, filtered_noise_std

    rng = np.random.default_rng(3)
    for dt, cfg in [
        (DT, KalmanConfig()),
        (0.008, KalmanConfig(measurement_std_N=1.29, observer_lag_rate=150.0)),
    ]:
        Af, Bf = filter_matrices(dt, cfg, 1)
        z = rng.normal(0.0, cfg.measurement_std_N, 100_000)
        x, out = np.zeros(len(Af)), np.empty(len(z))
        for k, zk in enumerate(z):
            x = Af @ x + Bf[:, 0] * zk
            out[k] = x[0]
        expected = filtered_noise_std(dt, cfg)
        assert 0.0 < expected < cfg.measurement_std_N
        assert np.std(out[1000:]) == pytest.approx(expected, rel=0.03)
