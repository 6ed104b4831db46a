"""Rhythmic DMPs (continuous wiping): one learned period, then amplitude, frequency and
centre changed at run time, in numpy and inside a Drake diagram."""
from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.learning.rhythmic import RhythmicDMP

PERIOD = 2.0
DT = 0.002


def _wipe(t):
    """A circular wipe with a second harmonic (not a pure sinusoid)."""
    w = 2 * np.pi / PERIOD
    return np.column_stack([0.02 * np.cos(w * t) + 0.005 * np.cos(2 * w * t),
                            0.02 * np.sin(w * t)]) + [0.5, 0.1]


@pytest.fixture(scope="module")
def dmp():
    t = np.arange(0.0, PERIOD, DT)
    return RhythmicDMP(2).fit(t, _wipe(t))


def test_one_period_learned_repeats(dmp):
    t = np.arange(0.0, 3 * PERIOD, DT)
    assert dmp.omega == pytest.approx(2 * np.pi / PERIOD)
    assert np.abs(dmp.rollout(t) - _wipe(t)).max() < 1e-3          # 1 mm on a 40 mm cycle


def test_amplitude_frequency_and_centre_modulate(dmp):
    t = np.arange(0.0, 4 * PERIOD, DT)
    last = t >= 2 * PERIOD                                            # after the transient
    base = dmp.rollout(t)
    big = dmp.rollout(t, amplitude=1.5)
    assert np.ptp(big[last, 1]) / np.ptp(base[last, 1]) == pytest.approx(1.5, rel=0.02)
    fast = dmp.rollout(t, omega=2 * dmp.omega)
    half = int(round(PERIOD / 2 / DT))
    k = np.flatnonzero(last)[0]
    assert np.abs(fast[k:k + 200] - fast[k + half:k + half + 200]).max() < 1e-6
    moved = dmp.rollout(t, centre=[0.55, 0.12])
    assert moved[last].mean(axis=0) == pytest.approx([0.55, 0.12], abs=1e-3)
    # Without the forcing term there is no cycle: the learned weights make it.
    dmp_off = RhythmicDMP(2)
    dmp_off.omega, dmp_off.centre, dmp_off._start = dmp.omega, dmp.centre, dmp._start
    assert np.ptp(dmp_off.rollout(t)[last, 1]) < 0.1 * np.ptp(base[last, 1])


def test_the_generator_changes_amplitude_while_it_runs(dmp):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
    from fmil_drake.systems.rhythmic_generator import RhythmicGenerator
    builder = DiagramBuilder()
    gen = builder.AddSystem(RhythmicGenerator(dmp, DT))
    amp = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(amp.get_output_port(), gen.amplitude_input)
    log = LogVectorOutput(gen.desired_output, builder, DT)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sim.AdvanceTo(3 * PERIOD)
    src_ctx = amp.GetMyMutableContextFromRoot(ctx)
    amp.get_mutable_source_value(src_ctx).SetFromVector([0.5])     # halve it at run time
    sim.AdvanceTo(7 * PERIOD)
    data = log.FindLog(ctx).data().T
    t = log.FindLog(ctx).sample_times()
    before = data[(t > PERIOD) & (t < 3 * PERIOD), 1]
    after = data[t > 5 * PERIOD, 1]
    assert np.ptp(after) / np.ptp(before) == pytest.approx(0.5, rel=0.03)
    # The frequency and centre inputs, unconnected, keep the learned values.
    assert data[t > 5 * PERIOD, :2].mean(axis=0) == pytest.approx(dmp.centre, abs=1e-3)
