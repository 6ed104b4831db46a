"""Style modulation (paper Eq. 26-31) on LASA recordings embedded in the board plane."""
from __future__ import annotations

import numpy as np
import pytest

from fmil_drake.datasets import load_shape
from fmil_drake.learning import ForceMotionSkill, SkillConfig, StyleConfig


def board_demos(name: str, idx: list[int]):
    demos, recs = [], []
    for i in idx:
        r = load_shape(name)[i]
        pos = np.column_stack([np.full(len(r.t), 0.45), 0.1 + 1e-3 * r.pos[:, 0], 0.45 + 1e-3 * r.pos[:, 1]])
        force = 10.0 * np.sin(np.pi * r.t / r.t[-1]) ** 2
        demos.append((r.t, pos, force))
        recs.append(r)
    return demos, recs


@pytest.fixture(scope="module")
def style_skill():
    demos, recs = board_demos("Sshape", [0, 3, 5])
    skill = ForceMotionSkill.learn(demos, SkillConfig(style=StyleConfig(energy=1.0), reproduction_nodes=0))
    return demos, recs, skill


def test_demonstrations_are_recovered(style_skill) -> None:
    demos, recs, skill = style_skill
    assert skill.styles.shape == (3, 2)
    for (t, pos, _), r, s in zip(demos, recs, skill.styles):
        out = skill.generate(t, style=s)
        size = 1e-3 * r.size
        assert np.linalg.norm(out.position - pos, axis=1).mean() < 0.01 * size
        assert np.allclose(out.position[0], pos[0], atol=1e-9)


def test_styles_differ_and_the_mean_style_is_not_a_demo(style_skill) -> None:
    demos, recs, skill = style_skill
    t, pos0, _ = demos[0]
    mean_out = skill.generate(t)
    size = 1e-3 * recs[0].size
    assert np.linalg.norm(mean_out.position - pos0, axis=1).mean() > 0.01 * size


def test_styles_interpolate_the_demonstrations(style_skill) -> None:
    demos, recs, skill = style_skill
    t = np.linspace(0.0, skill.duration, 2001)
    s0, s1 = skill.styles[0], skill.styles[1]
    a = skill.generate(t, style=s0).position
    b = skill.generate(t, style=s1).position
    for w in (0.25, 0.5, 0.75):
        mix = skill.generate(t, style=(1 - w) * s0 + w * s1).position
        assert np.allclose(mix, (1 - w) * a + w * b, atol=1e-9)
        # in between: closer to the mix of the two than either demonstration is to the other
        gap = np.linalg.norm(a - b, axis=1).mean()
        assert np.linalg.norm(mix - a, axis=1).mean() == pytest.approx(w * gap, rel=1e-6)


def test_truncated_style_keeps_most_energy() -> None:
    demos, _ = board_demos("GShape", [0, 1, 2, 4, 6])
    skill = ForceMotionSkill.learn(demos, SkillConfig(style=StyleConfig(energy=0.9), reproduction_nodes=0))
    sv = skill.style_model.singular_values
    r = skill.styles.shape[1]
    assert 1 <= r < 5
    assert np.sum(sv[:r] ** 2) / np.sum(sv**2) >= 0.9


def test_style_errors(style_skill) -> None:
    demos, _, skill = style_skill
    with pytest.raises(ValueError, match="style must be 2"):
        skill.generate(1.0, style=[1.0, 2.0, 3.0])
    single = ForceMotionSkill.learn([demos[0]], SkillConfig(reproduction_nodes=0))
    with pytest.raises(ValueError, match="no styles"):
        single.generate(1.0, style=[0.0])
