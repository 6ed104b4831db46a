"""ForceMotionSkill: learning, generation, the versioned skill file and its errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmil_drake.learning import (
    SKILL_FILE_VERSION,
    ForceMotionDemonstration,
    ForceMotionSkill,
    SkillConfig,
    SkillFileError,
    Sphere,
)


def board_demos(name: str, idx: list[int]):
    from fmil_drake.io.datasets import load_shape

    demos = []
    for i in idx:
        r = load_shape(name)[i]
        pos = np.column_stack(
            [np.full(len(r.t), 0.45), 0.1 + 1e-3 * r.pos[:, 0], 0.45 + 1e-3 * r.pos[:, 1]]
        )
        demos.append((r.t, pos, 10.0 * np.sin(np.pi * r.t / r.t[-1]) ** 2))
    return demos, None


def drawing(duration: float = 30.0, n: int = 3001):
    t = np.linspace(0.0, duration, n)
    u = t / duration
    pos = np.column_stack(
        [
            np.full(n, 0.45),
            0.05 + 0.1 * u + 0.03 * np.sin(4 * np.pi * u),
            0.4 + 0.08 * np.sin(2 * np.pi * u),
        ]
    )
    force = 10.0 * np.clip(t / 2.0, 0, 1) * np.clip((duration - t) / 2.0, 0, 1)
    return t, pos, force


@pytest.fixture(scope="module")
def skill():
    return ForceMotionSkill.learn([drawing()])


def test_reproduces_motion_and_force(skill) -> None:
    t, pos, force = drawing()
    out = skill.generate(t)
    assert out.position.shape == out.velocity.shape == out.acceleration.shape == (t.size, 3)
    assert out.force.shape == out.force_rate.shape == out.phase.shape == (t.size,)
    assert np.linalg.norm(out.position - pos, axis=1).mean() < 1e-4
    assert np.max(np.abs(out.force - force)) < 0.1
    # The DMP (200 basis functions) already fits: the BLS's first step lowers the forcing
    # residual by less than reproduction_min_gain, so no node is kept or counted.
    assert out.enhancement_nodes == 0 and skill.reproduction is None
    (r0, r1) = [h.metric for h in skill.reproduction_history]
    assert r1 > (1.0 - skill.config.reproduction_min_gain) * r0


def test_reproduction_refinement_cuts_the_residual() -> None:
    """The BLS refinement (Eq. 18-25) of a DMP too coarse for the drawing (10 basis functions):
    its first step (the 20 feature nodes and one enhancement node) cuts the forcing residual
    and the reproduction error by measured factors (4.8x and 5.1x; asserted with a 2x margin).
    The second enhancement node lowers the residual by 0.1 %, under reproduction_min_gain, so
    the refinement stops there and counts one node.  With the default 200 basis functions
    the DMP already fits and no node is kept (test above)."""
    t, pos, _ = drawing()
    plain = ForceMotionSkill.learn([drawing()], SkillConfig(n_basis=10, reproduction_nodes=0))
    refined = ForceMotionSkill.learn([drawing()], SkillConfig(n_basis=10, reproduction_nodes=15))
    before, after, tried = refined.reproduction_history
    assert (before.nodes, after.nodes, tried.nodes) == (0, 1, 2)
    assert refined.enhancement_nodes == 1
    assert tried.metric > (1.0 - refined.config.reproduction_min_gain) * after.metric
    assert before.metric / after.metric > 2.4
    e_plain = np.linalg.norm(plain.generate(t).position - pos, axis=1).mean()
    e_refined = np.linalg.norm(refined.generate(t).position - pos, axis=1).mean()
    assert e_plain > 5e-4  # the coarse DMP alone misses the drawing (7.9e-4 m)
    assert e_plain / e_refined > 2.5


def test_generalizes_start_duration_and_force_goal(skill) -> None:
    t, pos, force = drawing()
    shift = np.array([0.0, 0.05, -0.02])
    out = skill.generate(60.0, start=pos[0] + shift, force_goal=15.0, dt=0.01)
    assert out.t[-1] == pytest.approx(60.0) and out.t.size == 6001
    assert np.linalg.norm(out.position[::2] - (pos + shift), axis=1).max() < 1e-3
    hold = (out.t > 5.0) & (out.t < 55.0)
    assert np.max(np.abs(out.force[hold] - 15.0)) < 0.15
    assert np.allclose(out.phase, np.exp(-np.log(100.0) * out.t / 60.0), rtol=0, atol=1e-12)


def test_demonstration_inputs_and_errors() -> None:
    t, pos, force = drawing(n=501)
    a = ForceMotionSkill.learn((t, pos, force)).generate(t).position
    b = ForceMotionSkill.learn([ForceMotionDemonstration(t, pos, force)]).generate(t).position
    c = ForceMotionSkill.learn([{"t": t, "position": pos, "force": force}]).generate(t).position
    assert np.array_equal(a, b) and np.array_equal(a, c)
    with pytest.raises(ValueError, match="demonstration 0: force must have shape"):
        ForceMotionSkill.learn([(t, pos, force[:-1])])
    with pytest.raises(ValueError, match="demonstration 1: position has 2 columns"):
        ForceMotionSkill.learn([(t, pos, force), (t, pos[:, :2], force)])
    with pytest.raises(ValueError, match="increasing"):
        ForceMotionSkill.learn([(t[::-1], pos, force)])
    with pytest.raises(ValueError, match="at least one"):
        ForceMotionSkill.learn([])


def test_skill_file_round_trip_is_exact(tmp_path: Path) -> None:
    demos, _ = board_demos("Sshape", [0, 2, 4])
    skill = ForceMotionSkill.learn(demos)
    path = skill.save(tmp_path / "skill.npz")
    assert sorted(os.listdir(tmp_path)) == ["skill.npz"]  # no temp file left behind
    loaded = ForceMotionSkill.load(path)
    t = np.linspace(0.0, 4.0, 4001)
    style = 0.3 * skill.styles[0] + 0.7 * skill.styles[2]
    for kwargs in ({}, {"style": style, "force_goal": 12.0}, {"start": [0.45, 0.2, 0.5]}):
        a, b = skill.generate(t, **kwargs), loaded.generate(t, **kwargs)
        for field in ("position", "velocity", "acceleration", "force", "force_rate"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert loaded.config == skill.config
    assert np.array_equal(loaded.styles, skill.styles)
    # saving again replaces the file atomically
    skill.save(path)
    assert sorted(os.listdir(tmp_path)) == ["skill.npz"]


def test_round_trip_with_obstacles_and_defaults(tmp_path: Path, skill) -> None:
    path = skill.save(tmp_path / "s.npz")
    loaded = ForceMotionSkill.load(path)
    t, pos, _ = drawing()
    sph = [Sphere(pos[1500] + np.array([0.0, 0.01, 0.0]), 0.02)]
    a = skill.generate(t, obstacles=sph, d_min=0.02, plane_normal=[-1, 0, 0])
    b = loaded.generate(t, obstacles=sph, d_min=0.02, plane_normal=[-1, 0, 0])
    assert a.clearance_met and np.array_equal(a.position, b.position)


def _rewrite(src: Path, dst: Path, **changes) -> None:
    with np.load(src) as npz:
        data = {k: npz[k] for k in npz.files}
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    np.savez(dst, **data)


def test_corrupted_and_inconsistent_files(tmp_path: Path, skill) -> None:
    good = skill.save(tmp_path / "good.npz")
    assert issubclass(SkillFileError, ValueError)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip file at all")
    with pytest.raises(SkillFileError, match="garbage.npz: not a readable skill file"):
        ForceMotionSkill.load(garbage)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(SkillFileError, match="truncated.npz"):
        ForceMotionSkill.load(truncated)
    with pytest.raises(SkillFileError, match="no such skill file"):
        ForceMotionSkill.load(tmp_path / "missing.npz")
    cases = {
        "version": (
            dict(version=np.array(SKILL_FILE_VERSION + 98)),
            "version 99 is not supported",
        ),
        "format": (dict(format=np.array("something else")), "not a skill file"),
        "shape": (
            dict(motion_weights=np.zeros((199, 3))),
            r"'motion_weights' has shape \(199, 3\), expected \(200, 3\)",
        ),
        "nan": (
            dict(force_weights=np.full((200, 1), np.nan)),
            "'force_weights' contains non-finite",
        ),
        "missing": (dict(motion_goal=None), "missing field 'motion_goal'"),
        "config": (dict(config_json=np.array("{not json")), "inconsistent skill file"),
    }
    for name, (change, message) in cases.items():
        bad = tmp_path / f"{name}.npz"
        _rewrite(good, bad, **change)
        with pytest.raises(SkillFileError, match=message):
            ForceMotionSkill.load(bad)
    # A skill with a reproduction refinement (a coarse DMP keeps one node): its BLS arrays.
    refined = ForceMotionSkill.learn([drawing()], SkillConfig(n_basis=10)).save(
        tmp_path / "refined.npz"
    )
    _rewrite(refined, tmp_path / "bls.npz", repro_bls_weights=np.zeros((3, 3)))
    with pytest.raises(SkillFileError, match="repro_bls_weights"):
        ForceMotionSkill.load(tmp_path / "bls.npz")


def test_learning_never_imports_pydrake() -> None:
    code = (
        "import sys, fmil_drake.learning, fmil_drake.io.datasets; print('pydrake' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    root = Path(__file__).resolve().parents[1] / "fmil_drake" / "learning"
    for src in root.glob("*.py"):
        text = src.read_text()
        assert "import pydrake" not in text and "from pydrake" not in text, src.name
