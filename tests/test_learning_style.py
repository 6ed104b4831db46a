"""Style modulation (paper Eq. 26-31) on LASA recordings embedded in the board plane."""

from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.io.datasets import load_shape
from fmil_drake.learning import ForceMotionSkill, SkillConfig, StyleConfig


def board_demos(name: str, idx: list[int]):
    demos, recs = [], []
    for i in idx:
        r = load_shape(name)[i]
        pos = np.column_stack(
            [np.full(len(r.t), 0.45), 0.1 + 1e-3 * r.pos[:, 0], 0.45 + 1e-3 * r.pos[:, 1]]
        )
        force = 10.0 * np.sin(np.pi * r.t / r.t[-1]) ** 2
        demos.append((r.t, pos, force))
        recs.append(r)
    return demos, recs


@pytest.fixture(scope="module")
def style_skill():
    demos, recs = board_demos("Sshape", [0, 3, 5])
    skill = ForceMotionSkill.learn(
        demos, SkillConfig(style=StyleConfig(energy=1.0), reproduction_nodes=0)
    )
    return demos, recs, skill


def test_demonstrations_are_recovered(style_skill) -> None:
    demos, recs, skill = style_skill
    assert skill.styles.shape == (3, 2)
    for (t, pos, _), r, s in zip(demos, recs, skill.styles):
        out = skill.generate(t, style=s)
        size = 1e-3 * r.size
        assert np.linalg.norm(out.position - pos, axis=1).mean() < 0.01 * size
        assert np.allclose(out.position[0], pos[0], rtol=0, atol=1e-9)


def test_styles_differ_and_the_mean_style_is_not_a_demo(style_skill) -> None:
    demos, recs, skill = style_skill
    t, pos0, _ = demos[0]
    mean_out = skill.generate(t)
    size = 1e-3 * recs[0].size
    assert np.linalg.norm(mean_out.position - pos0, axis=1).mean() > 0.01 * size
    # Each demonstration is drawn by its own style and by no other one: another demonstration's
    # style misses it by >= 4.5% of its size (measured), its own by < 1e-5.
    for i, ((ti, pos_i, _), r) in enumerate(zip(demos, recs)):
        size_i = 1e-3 * r.size
        for j, s in enumerate(skill.styles):
            err = np.linalg.norm(skill.generate(ti, style=s).position - pos_i, axis=1).mean()
            if i == j:
                assert err < 1e-4 * size_i
            else:
                assert err > 0.02 * size_i


def test_styles_interpolate_the_demonstrations(style_skill) -> None:
    demos, recs, skill = style_skill
    t = np.linspace(0.0, skill.duration, 2001)
    s0, s1 = skill.styles[0], skill.styles[1]
    a = skill.generate(t, style=s0).position
    b = skill.generate(t, style=s1).position
    for w in (0.25, 0.5, 0.75):
        mix = skill.generate(t, style=(1 - w) * s0 + w * s1).position
        assert np.allclose(mix, (1 - w) * a + w * b, rtol=0, atol=1e-9)
    # ... and the two styles really draw differently (9% of the shape's size apart, measured),
    # so the interpolation above is not between two copies of one path.
    gap = np.linalg.norm(a - b, axis=1).mean()
    assert gap > 0.04 * 1e-3 * recs[0].size


def test_truncated_style_keeps_most_energy() -> None:
    demos, _ = board_demos("GShape", [0, 1, 2, 4, 6])
    skill = ForceMotionSkill.learn(
        demos, SkillConfig(style=StyleConfig(energy=0.9), reproduction_nodes=0)
    )
    sv = skill.style_model.singular_values
    r = skill.styles.shape[1]
    energy = np.cumsum(sv**2) / np.sum(sv**2)
    # Five deviations from their mean span at most four directions: the fifth value is zero.
    assert sv.shape == (5,) and sv[4] < 1e-10 * sv[0] and sv[3] > 0.1 * sv[0]
    # r is the smallest count reaching 90% (measured: 0.86 with two components, 0.95 with three).
    assert r == 3 and skill.styles.shape == (5, 3)
    assert energy[r - 2] < 0.9 <= energy[r - 1]


def test_style_errors(style_skill) -> None:
    demos, _, skill = style_skill
    with pytest.raises(ValueError, match="style must be 2"):
        skill.generate(1.0, style=[1.0, 2.0, 3.0])
    single = ForceMotionSkill.learn([demos[0]], SkillConfig(reproduction_nodes=0))
    with pytest.raises(ValueError, match="no styles"):
        single.generate(1.0, style=[0.0])
