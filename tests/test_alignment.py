"""Demonstrations re-timed onto their mean pace before they are averaged
(``skill.time_alignment: progress``, :mod:`fmil_drake.learning.alignment`)."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.learning import ForceMotionSkill, SkillConfig
from fmil_drake.learning.alignment import align_by_progress, progress

T = 6.0
DT = 2e-3


def _square_turn(pace: float):
    """A path out and back around a half circle, walked at a pace that is early (pace > 0)
    or late (< 0) in the first half; a force that follows the path's progress."""
    t = np.arange(0.0, T + 1e-9, DT)
    x = t / T
    u = x + pace / (2 * np.pi) * np.sin(2 * np.pi * x)  # same ends, another pace
    theta = np.pi * u
    pos = np.column_stack([0.1 * np.sin(theta), 0.1 * (1 - np.cos(theta)), 0 * t])
    force = 5.0 + 5.0 * u
    return t, pos, force


def test_equal_times_become_equal_shares_of_the_path():
    demos = [_square_turn(p) for p in (-0.6, 0.0, 0.6)]
    aligned = align_by_progress(demos)
    grids = [progress(p) for _, p, _ in aligned]
    # After: at each sample the three are at nearly the same share of their path (before: up
    # to 19 % apart; what is left is the blend with time, time_weight 0.1), the positions
    # and forces are the same path's, the times unchanged.
    before = np.ptp([progress(p) for _, p, _ in demos], axis=0).max()
    after = np.ptp(grids, axis=0).max()
    assert before > 0.15 and after < 0.1 * before
    for (t0, _, _), (t1, p1, f1) in zip(demos, aligned):
        assert np.array_equal(t0, t1)
        assert np.abs(np.linalg.norm(p1[:, :2] - [0, 0.1], axis=1) - 0.1).max() < 1e-6
        assert np.abs(f1 - (5.0 + 5.0 * np.arccos(1 - p1[:, 1] / 0.1) / np.pi)).max() < 1e-2
    assert align_by_progress(demos[:1]) == demos[:1]


def test_averaging_aligned_demonstrations_keeps_the_turn():
    """Averaged at equal normalized time, the early and the late demonstration cut the half
    circle's corner; aligned first, the skill walks it."""
    demos = [_square_turn(p) for p in (-0.6, 0.6)]
    radius = {}
    for how in ("none", "progress"):
        skill = ForceMotionSkill.learn(demos, SkillConfig(time_alignment=how))
        g = skill.generate(T, dt=DT)
        r = np.linalg.norm(g.position[:, :2] - [0.0, 0.1], axis=1)
        radius[how] = np.abs(r - 0.1).max()
    assert radius["none"] > 0.003  # millimetres off the circle (4.5)
    assert radius["progress"] < 0.05 * radius["none"]  # (0.04 mm)
    with pytest.raises(ValueError, match="time_alignment"):
        ForceMotionSkill.learn(demos, SkillConfig(time_alignment="dtw"))
