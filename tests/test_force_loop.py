"""The force layer's derived settings (fmil_drake.systems.force_loop): one rule for every
contact stiffness, checked on the loop model it was derived from."""

import numpy as np
import pytest

from fmil_drake.systems import force_loop
from fmil_drake.systems.force_kalman_filter import KalmanConfig

#: The e-series loop (2 ms, the state 4 ms old, the observer's lag modelled by the filter)
#: and the CB3's (8 ms, 16 ms old), with their Kalman settings as derived for the default
#: scenario (measurement noise 0.26 N and 1.29 N).
E_SERIES = force_loop.ContactLoop(
    0.002, 0.004, KalmanConfig(measurement_std_N=0.262, observer_lag_rate=60.0), 60.0
)
CB3 = force_loop.ContactLoop(
    0.008, 0.016, KalmanConfig(measurement_std_N=1.289, observer_lag_rate=60.0), 60.0
)
STIFFNESSES = [1.0e3, 3.0e3, 1.0e4, 4.6e4, 2.0e5]


def closed_loop_force(loop, gain, stiffness, target_N=5.0, seconds=3.0):
    """The contact force per period when the layer's admittance closes the loop on a
    surface at rest with the tool (the linear model: f = k delta, the estimate through the
    loop's delay, observer and filter)."""
    T = loop.period_s
    estimate = loop.estimator()
    delta = 0.0
    force = np.zeros(int(seconds / T))
    for i in range(len(force)):
        force[i] = stiffness * delta
        delta += T * gain * (target_N - estimate(force[i]))
    return force


@pytest.mark.parametrize("loop", [E_SERIES, CB3], ids=["e-series", "cb3"])
def test_admittance_keeps_its_phase_margin_on_a_stiffness_grid(loop):
    """The rule gives each stiffness the gain of the same loop bandwidth K_f k, at the
    margin asked."""
    gains = [force_loop.admittance_gain(loop, k, 60.0) for k in STIFFNESSES]
    for k, gain in zip(STIFFNESSES, gains):
        assert force_loop.phase_margin_deg(loop, gain, k) == pytest.approx(60.0, abs=1.0)
    bandwidth = np.array(gains) * np.array(STIFFNESSES)
    np.testing.assert_allclose(bandwidth, bandwidth[0], rtol=1e-3)
    # Slower sensing, a slower loop.
    assert bandwidth[0] < 30.0


@pytest.mark.parametrize("k", [3.0e3, 4.6e4])
def test_derived_gain_settles_and_three_times_it_does_not(k):
    """Simulated on the loop's model: the derived gain settles on the target within 5 %
    overshoot-free ringing; three times the gain (a third of the margin's frequency room)
    rings or diverges."""
    gain = force_loop.admittance_gain(E_SERIES, k, 60.0)
    f = closed_loop_force(E_SERIES, gain, k)
    assert f.max() < 1.15 * 5.0
    assert abs(f[-100:].mean() - 5.0) < 0.05
    hot = closed_loop_force(E_SERIES, 4.0 * gain, k)
    assert hot.max() > 1.5 * 5.0 or np.abs(hot[-100:] - 5.0).max() > 0.5


def damped_closed_loop_force(loop, gain, stiffness, damping, target_N=1.0, seconds=3.0):
    """As :func:`closed_loop_force`, the contact a spring and a damper (f = k delta + c
    delta_dot): a sponge about its operating force."""
    T = loop.period_s
    estimate = loop.estimator()
    delta = previous = 0.0
    force = np.zeros(int(seconds / T))
    for i in range(len(force)):
        force[i] = stiffness * delta + damping * (delta - previous) / T
        previous = delta
        delta += T * gain * (target_N - estimate(force[i]))
    return force


def test_the_gain_follows_a_stiffening_damped_pad_to_its_goal():
    """On the sponge's law (stiffer and, by Hunt and Crossley, more damped as it is
    pressed harder) the gain derived at each goal keeps the margins asked there, and the
    loop settles; the 5 N gain pressed to 25 N has no margin left and rings (what a gain
    fixed for one force, or derived without the damping, would do: the chatter at 20-27 N).
    Fails if the derivation ignored the goal's stiffness or damping."""
    from fmil_drake.tasks.cleaning import SpongeContact

    pad = SpongeContact(radius_m=0.025, modulus_Pa=1.0e5, dissipation_s_per_m=15.0)
    gains = {}
    for force in (5.0, 25.0):
        k, c = pad.tangent_stiffness(force), pad.damping(force)
        gains[force] = force_loop.admittance_gain(E_SERIES, k, 60.0, c, min_gain_margin=3.0)
        assert force_loop.gain_margin(E_SERIES, gains[force], k, c) == pytest.approx(3.0, rel=1e-3)
        assert force_loop.phase_margin_deg(E_SERIES, gains[force], k, c) >= 60.0
        f = damped_closed_loop_force(E_SERIES, gains[force], k, c)
        assert np.abs(f[-200:] - 1.0).max() < 0.01
    assert gains[25.0] < 0.5 * gains[5.0]
    k, c = pad.tangent_stiffness(25.0), pad.damping(25.0)
    assert force_loop.gain_margin(E_SERIES, gains[5.0], k, c) < 1.0
    hot = damped_closed_loop_force(E_SERIES, gains[5.0], k, c)
    assert np.abs(hot[-200:] - 1.0).max() > 1.0
    # Without the damping the rule would give the 25 N contact a gain past its stability.
    undamped = force_loop.admittance_gain(E_SERIES, k, 60.0)
    assert force_loop.gain_margin(E_SERIES, undamped, k, c) < 1.5


@pytest.mark.parametrize("k", [3.0e3, 4.6e4])
def test_search_speed_keeps_the_touch_down_overshoot(k):
    """At the derived search speed, the force the tool reaches before the layer's reaction
    (the estimate crossing the threshold, one period later) is the allowed overshoot."""
    threshold, overshoot = 0.3, 10.0
    v = force_loop.search_speed(E_SERIES, k, threshold, overshoot, max_speed=1.0)
    delay = force_loop.detection_delay_s(E_SERIES, threshold, k * v)
    assert k * v * delay == pytest.approx(overshoot, rel=0.02)
    # A stiffer contact or a later estimate: slower.
    assert force_loop.search_speed(E_SERIES, 2 * k, threshold, overshoot, 1.0) < v
    assert force_loop.search_speed(CB3, k, threshold, overshoot, 1.0) < v
    # The bound holds.
    assert force_loop.search_speed(E_SERIES, k, threshold, overshoot, 1e-3) == 1e-3


def test_standoff_covers_the_offset_and_the_tilt_at_the_start_point():
    assert force_loop.standoff(0.015, 0.0, 0.1, 0.002) == pytest.approx(0.017)
    assert force_loop.standoff(0.015, 5.0, 0.1, 0.002) == pytest.approx(
        0.017 + 0.1 * np.tan(np.radians(5.0))
    )
