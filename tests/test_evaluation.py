"""Metrics from recorded data (fmil_drake.run.evaluation): the paper's Table 1 trajectory
similarity."""

import numpy as np
import pytest

from fmil_drake.io.demonstrations import Demonstration
from fmil_drake.run.evaluation import trajectory_similarity


def demo(t, tip):
    """A demonstration whose only meaningful fields are its time and tip path."""
    T = len(t)
    z3, z6 = np.zeros((T, 3)), np.zeros((T, 6))
    return Demonstration(
        shape="line",
        recording=0,
        t=np.asarray(t, float),
        q=z6,
        v=z6,
        tau_applied=z6,
        tip_position=np.asarray(tip, float),
        tip_axis=z3,
        tau_ext_estimate=z6,
        force_estimate=z3,
        force_filtered=z3,
        pressing_force=np.zeros(T),
        force_command=np.zeros(T),
        true_force=z3,
        true_pressing_force=np.zeros(T),
        in_contact=np.ones(T, bool),
        board_center=np.zeros(3),
        board_normal=np.array([-1.0, 0.0, 0.0]),
    )


def line(s):
    """A straight stroke at normalized time(s) s: 0.2 m along z, at x = 0.45, y = 0.1."""
    s = np.asarray(s, float)
    return np.column_stack([np.full_like(s, 0.45), np.full_like(s, 0.1), 0.4 + 0.2 * s])


def distance_to_averaged_demo(generated, demos):
    """The former measure, written out independently: distance to the mean demonstration."""
    s = np.linspace(0.0, 1.0, len(generated))
    mean = np.mean(
        [
            [
                np.interp(s, (d.t - d.t[0]) / (d.t[-1] - d.t[0]), d.tip_position[:, j])
                for j in range(3)
            ]
            for d in demos
        ],
        axis=0,
    ).T
    return float(np.linalg.norm(generated - mean, axis=1).mean())


GENERATED = line(np.linspace(0.0, 1.0, 101))


def test_demos_on_both_sides_are_at_their_own_distance_not_zero():
    """Two demonstrations offset by +d and -d from the generated line: each is d away, so the
    paper's measure is d; their average coincides with the line (the old measure said 0)."""
    d = 0.02
    t = np.linspace(0.0, 5.0, 400)
    up = demo(t, line(t / 5.0) + [0.0, d, 0.0])
    down = demo(t, line(t / 5.0) - [0.0, d, 0.0])
    assert trajectory_similarity(GENERATED, [up, down]) == pytest.approx(d, rel=1e-12)
    assert distance_to_averaged_demo(GENERATED, [up, down]) == pytest.approx(0.0, abs=1e-15)


def test_mean_over_demonstrations_of_each_ones_distance():
    """Offsets 0.03 m along y and 0.04 m along z: per-demonstration distances 0.03 and 0.04 m,
    mean 0.035 m (the averaged demonstration would be |(0.015, 0.02)| = 0.025 m away)."""
    t = np.linspace(0.0, 2.0, 300)
    a = demo(t, line(t / 2.0) + [0.0, 0.03, 0.0])
    b = demo(t, line(t / 2.0) + [0.0, 0.0, 0.04])
    assert trajectory_similarity(GENERATED, [a, b]) == pytest.approx(0.035, rel=1e-9)
    assert distance_to_averaged_demo(GENERATED, [a, b]) == pytest.approx(0.025, rel=1e-9)
    assert trajectory_similarity(GENERATED, [a]) == pytest.approx(0.03, rel=1e-9)
    assert trajectory_similarity(GENERATED, [b]) == pytest.approx(0.04, rel=1e-9)


def test_demonstrations_are_compared_in_normalized_time():
    """Demonstrations of other durations, start times and sample counts are resampled to the
    generated path's samples in normalized time: the same stroke, however timed, is at 0."""
    slow = demo(np.linspace(3.0, 13.0, 1001), line(np.linspace(0.0, 1.0, 1001)))
    fast = demo(np.linspace(0.0, 1.5, 57), line(np.linspace(0.0, 1.0, 57)))
    assert trajectory_similarity(GENERATED, [slow, fast]) == pytest.approx(0.0, abs=1e-14)
    # An offset growing linearly in normalized time from 0 to 2d: its mean over the generated
    # path's evenly spaced samples is d.
    d = 0.01
    s = np.linspace(0.0, 1.0, 250)
    growing = demo(2.0 + 4.0 * s, line(s) + np.outer(2.0 * d * s, [0.0, 1.0, 0.0]))
    assert trajectory_similarity(GENERATED, [growing]) == pytest.approx(d, rel=1e-9)
    assert trajectory_similarity(GENERATED, [slow, growing, fast]) == pytest.approx(
        d / 3, rel=1e-9
    )


def test_single_demonstration_equals_the_distance_to_it():
    """With one demonstration the mean over demonstrations is the distance to that one."""
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 4.0, 300))
    t[0], t[-1] = 0.0, 4.0
    wiggly = demo(t, line(t / 4.0) + 0.01 * rng.normal(size=(300, 3)))
    generated = line(np.linspace(0.0, 1.0, 77)) + 0.005 * rng.normal(size=(77, 3))
    value = trajectory_similarity(generated, [wiggly])
    assert value == pytest.approx(distance_to_averaged_demo(generated, [wiggly]), rel=1e-12)
    assert value > 0.005  # a real distance, not a trivial zero
